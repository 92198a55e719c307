"""The eval's progress and failure paths: a rollout run in chunks for its progress bar gives the
numbers of one whole scan, a world that goes non-finite is named with its episode and step while the
other world's results are still written, and no results file ever holds a bare NaN."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from eval import gazebo_like
from rl.baselines import BASELINES, HIDDEN_DIMS
from eval.configs import get_config
from eval.runner import Diverged, check_finite, chunk_length, make_env, rollout
from rl import atomic


@pytest.mark.parametrize("steps, length", [(300, 15), (1000, 50), (997, 50), (23, 2), (7, 1), (1, 1)])
def test_chunk_length(steps, length):
    assert chunk_length(steps) == length
    assert math.ceil(steps / length) <= 2 * 20  # about 20 calls, never hundreds


@pytest.mark.slow
def test_chunked_rollout_is_the_whole_scan(capsys):
    from rl.task.worlds.surrogate import SurrogateDynamics
    cfg = dataclasses.replace(get_config("1v1slow"), steps=5)  # 5: chunks of one step
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=64)
    act = BASELINES["random"](7.0, 1.0)
    whole = rollout(env, params, act, HIDDEN_DIMS["random"], 3, cfg.steps, seed=4)
    chunked = rollout(env, params, act, HIDDEN_DIMS["random"], 3, cfg.steps, seed=4, progress="test",
                      show_progress=True)
    assert "test:" in capsys.readouterr().err  # the bar was drawn
    for a, b in zip(whole[1:], chunked[1:]):
        np.testing.assert_array_equal(a, b)
    assert whole[0].keys() == chunked[0].keys()
    for key in whole[0]:
        np.testing.assert_array_equal(whole[0][key], chunked[0][key], err_msg=key)


def _infos(steps=6, episodes=4):
    return {"tracking_error": np.ones((steps, episodes, 2), np.float32),
            "min_agent_distance": np.full((steps, episodes), np.inf, np.float32),  # one agent: +inf
            "collision": np.zeros((steps, episodes), bool)}


def test_check_finite_names_the_first_step_then_episode():
    infos, pos = _infos(), np.zeros((6, 4, 2, 3))
    check_finite(infos, pos)  # +inf agent distances are not a divergence
    infos["tracking_error"][4, 3, 1] = np.nan
    pos[4, 1, 0, 2] = np.inf
    infos["tracking_error"][5, 0, 0] = np.nan
    with pytest.raises(Diverged) as e:
        check_finite(infos, pos)
    assert (e.value.step, e.value.episode, e.value.what) == (4, 1, "positions")
    assert str(e.value) == "non-finite positions in episode 1 at step 4; no metrics reported"


def test_a_diverged_world_is_named_and_the_other_world_kept(tmp_path, monkeypatch, capsys):
    real = gazebo_like.evaluate_world

    def evaluate(cfg, dynamics, *args, **kwargs):
        if kwargs.get("progress") == "mjx":
            raise Diverged(7, 212, "positions")
        return real(cfg, dynamics, *args, **kwargs)

    monkeypatch.setattr(gazebo_like, "evaluate_world", evaluate)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        gazebo_like.main(["--config", "1v1slow", "--episodes", "1", "--steps", "2", "--particles", "16",
                          "--policy", "circle", "--out", str(out), "--no-cache"])
    assert e.value.code == 1
    err = capsys.readouterr().err
    assert "error: the mjx world diverged: non-finite positions in episode 7 at step 212" in err
    results = json.loads((out / "results.json").read_text())
    assert list(results["worlds"]) == ["surrogate"]
    assert "episode 7 at step 212" in results["failed"]["mjx"]
    assert (out / "trajectories.png").exists()


def test_results_files_never_hold_a_bare_nan(tmp_path):
    path = tmp_path / "r.json"
    with pytest.raises(ValueError):
        atomic.write_json(path, {"tracking_error_mean": float("nan")})
    assert not path.exists() and not list(tmp_path.iterdir())  # nor a temp file left behind


@pytest.mark.parametrize("flags, expected", [([], "default"), (["--no-cache"], None),
                                             (["--compile-cache", "elsewhere"], "elsewhere")])
def test_the_eval_keeps_compiled_programs_by_default(flags, expected, monkeypatch, capsys):
    from rl import cli
    calls = []
    monkeypatch.setattr(cli, "enable_compile_cache", calls.append)
    with pytest.raises(SystemExit):  # an unknown config: refused after the cache is set up
        gazebo_like.main(["--config", "nope", *flags])
    want = cli.default_compile_cache() if expected == "default" else expected
    assert calls == [want]
    assert cli.default_compile_cache().endswith("lrauv-mjx/jax")


def test_the_default_cache_is_under_the_users_cache_folder(monkeypatch, tmp_path):
    from rl import cli
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cli.default_compile_cache() == str(tmp_path / "lrauv-mjx" / "jax")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cli.default_compile_cache() == str(tmp_path / "home" / ".cache" / "lrauv-mjx" / "jax")
