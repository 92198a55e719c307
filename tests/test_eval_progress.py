"""The eval's progress and failure paths: a rollout run in chunks for its progress bar gives the
numbers of one whole run (one compiled program) in both worlds, a world that goes non-finite is
named with its episode and step while the other world's results are still written, and no results
file ever holds a bare NaN."""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest

from eval import gazebo_like
from eval.configs import get_config
from eval.runner import Diverged, check_finite, chunk_length, make_env, rollout
from rl.baselines import BASELINES, HIDDEN_DIMS
from rl.task.actor import Actor
from sim import atomic


@pytest.mark.parametrize("steps, length", [(300, 15), (1000, 50), (997, 50), (23, 2), (7, 1), (1, 1)])
def test_chunk_length(steps, length):
    assert chunk_length(steps) == length
    assert math.ceil(steps / length) <= 2 * 20  # about 20 calls, never hundreds


@pytest.mark.slow
def test_chunked_rollout_is_the_whole_scan(capsys):
    from rl.task.worlds.surrogate import SurrogateDynamics
    cfg = dataclasses.replace(get_config("1v1slow"), steps=5)  # 5: chunks of one step
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=64)
    actor = Actor(BASELINES["random"](7.0, 1.0), HIDDEN_DIMS["random"], "random", "all")
    whole = rollout(env, params, actor, 3, cfg.steps, seed=4)
    chunked = rollout(env, params, actor, 3, cfg.steps, seed=4, progress="test",
                      show_progress=True)
    assert "test:" in capsys.readouterr().err  # the bar was drawn
    for a, b in zip(whole[1:], chunked[1:]):
        np.testing.assert_array_equal(a, b)
    assert whole[0].keys() == chunked[0].keys()
    for key in whole[0]:
        np.testing.assert_array_equal(whole[0][key], chunked[0][key], err_msg=key)


@pytest.mark.slow
def test_the_eval_gives_the_same_figures_on_a_terminal_or_not(tmp_path):
    # The same command twice, as a user runs it: stderr a pipe (no bar, the rollout in one call),
    # then a pseudo-terminal (the bar on, the rollout in parts), compiled programs kept in a fresh
    # cache. Every figure of both worlds bit for bit, and the bar's run compiled no program the
    # first did not (the cache holds as many): two programs of one loop can differ in their last
    # bits, which MJX grows into metres over an episode (5v5: 17.0 against 16.1 m, seen 2026-12-23).
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios

    root = str(pathlib.Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cache = tmp_path / "cache"
    runs, programs = {}, {}
    for bar in (False, True):
        out = tmp_path / ("bar" if bar else "pipe")
        cmd = [sys.executable, "-m", "eval.gazebo_like", "--config", "1v1slow", "--world", "both",
               "--episodes", "2", "--steps", "4", "--particles", "16", "--policy", "circle",
               "--out", str(out), "--compile-cache", str(cache)]
        leader, follower = pty.openpty() if bar else (None, subprocess.PIPE)
        if bar:  # a terminal's size: tqdm draws nothing on one of 0 columns
            fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        try:
            proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=follower)
            if bar:
                os.close(follower)
                err = b""
                while True:  # drain the terminal, or the child blocks on a full one
                    try:
                        chunk = os.read(leader, 4096)
                    except OSError:  # the child closed it
                        break
                    if not chunk:
                        break
                    err += chunk
                stdout = proc.communicate(timeout=600)[0]
            else:
                stdout, err = proc.communicate(timeout=600)
        finally:
            if leader is not None:
                os.close(leader)
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, (stdout + err).decode(errors="replace")[-3000:]
        assert (b"env-steps" in err) == bar  # the bar was drawn on the terminal only
        runs[bar] = json.loads((out / "results.json").read_text())
        programs[bar] = sorted(p.name for p in cache.iterdir() if p.name.endswith("-cache"))
    assert programs[False] and programs[True] == programs[False]
    for results in runs.values():
        results.pop("wall_s_total")
        for metrics in results["worlds"].values():
            metrics.pop("wall_s")
    assert set(runs[True]["worlds"]) == {"mjx", "surrogate"}
    assert runs[True] == runs[False]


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
    from sim import cli
    calls = []
    monkeypatch.setattr(cli, "enable_compile_cache", calls.append)
    with pytest.raises(SystemExit):  # an unknown config: refused after the cache is set up
        gazebo_like.main(["--config", "nope", *flags])
    want = cli.default_compile_cache() if expected == "default" else expected
    assert calls == [want]
    assert cli.default_compile_cache().endswith("lrauv-mjx/jax")


def test_the_default_cache_is_under_the_users_cache_folder(monkeypatch, tmp_path):
    from sim import cli
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cli.default_compile_cache() == str(tmp_path / "lrauv-mjx" / "jax")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cli.default_compile_cache() == str(tmp_path / "home" / ".cache" / "lrauv-mjx" / "jax")
