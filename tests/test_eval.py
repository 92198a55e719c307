"""The evaluation: every config headless (in both worlds for 1v1slow and 5v5), reproducibility,
parity between the worlds, collisions between step ends, clear errors, and the PettingZoo adapter."""
from __future__ import annotations

import json
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cli_checks import refused
from eval import gazebo_like, policies
from eval.configs import get_config
from rl.task import heading_models
from rl.task.scenarios import SCENARIOS
from rl.task.worlds.mjx import MjxDynamics
from rl.task.worlds.surrogate import SurrogateDynamics

RESULT_KEYS = {"tracking_error_mean", "tracking_error_std", "distance_nearest_mean", "distance_all_pairs_mean",
               "p_collision", "p_lose_target", "p_lose_step", "follow_rate", "wall_s"}
QUICK = ["--episodes", "1", "--steps", "3", "--particles", "64", "--policy", "circle"]
# The eval's numbers with these settings (scripts/make_eval_golden.py): first written before the task
# moved to rl/task/ (commit 734d292; the redesign changed no number), rewritten for the course-fitted
# heading models and the filter's turn law read from them (2026-12-18), which move them on purpose, and
# again for the heading models refitted at the derived 2.4 s read lag (2026-12-24).
GOLDEN = json.loads((pathlib.Path(__file__).parent / "data" / "eval_golden.json").read_text())


def assert_golden(name: str, worlds: dict) -> None:
    """`worlds`' metrics as GOLDEN[name]'s (bit for bit here; a relative 1e-5 for another CPU's XLA)."""
    expected = GOLDEN[name]
    assert set(worlds) == set(expected), (set(worlds), set(expected))
    for world, metrics in expected.items():
        for key, value in metrics.items():
            got = worlds[world][key]
            assert (got is None and value is None) or got == pytest.approx(value, rel=1e-5, abs=1e-6), \
                (name, world, key, got, value)


def test_summarise_counts_lost_targets_at_the_last_step_and_at_every_step():
    from eval.runner import summarise

    # 4 steps x 2 episodes x 1 target; episode 0 is lost at steps 1-2 only, episode 1 at the end
    err = np.array([[5.0, 5.0], [60.0, 5.0], [70.0, 5.0], [5.0, 55.0]])[..., None]
    infos = {"tracking_error": err, "lost": err > 50.0, "nearest_distance": np.full_like(err, 100.0),
             "all_pairs_distance": np.full_like(err, 100.0), "follow": np.ones_like(err, bool),
             "collision": np.array([[False, False], [False, True], [False, False], [False, False]]),
             "min_agent_distance": np.full((4, 2), np.inf)}
    m = summarise(infos)
    assert m["p_lose_target"] == 50.0  # the last step: episode 1 only
    assert m["p_lose_step"] == 100.0 * 3 / 8
    assert m["p_collision"] == 50.0 and m["min_agent_distance"] is None
    np.testing.assert_allclose(m["tracking_error_mean"], err.mean())
    assert m["tracking_error_per_episode"] == [35.0, 17.5]


@pytest.fixture(scope="module")
def mjx_dynamics():
    return MjxDynamics()


# Both worlds for the main command's scene (5v5, 10 vehicles); the surrogate alone for the rest, whose
# MJX scenes differ only in their vehicle count (the 2-vehicle MJX world runs in `both_worlds` below):
# each MJX compile costs CI a minute or more.
WORLDS = {"1v1slow": "surrogate", "1v1fast": "surrogate", "3v1": "surrogate", "3v3": "surrogate", "5v5": "both"}


@pytest.mark.slow
@pytest.mark.parametrize("config", list(SCENARIOS))
def test_every_config_runs_headless(config, tmp_path):
    results = gazebo_like.main(["--config", config, "--out", str(tmp_path), "--world", WORLDS[config], *QUICK])
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["config"] == config and on_disk["episodes"] == 1 and on_disk["steps"] == 3
    expected = {"mjx", "surrogate"} if WORLDS[config] == "both" else {WORLDS[config]}
    assert set(on_disk["worlds"]) == expected
    assert ("gap" in on_disk) == (WORLDS[config] == "both")  # the worlds' gap, only where both ran
    for metrics in on_disk["worlds"].values():
        assert RESULT_KEYS <= set(metrics)
        assert all(math.isfinite(metrics[k]) for k in RESULT_KEYS)
    assert (tmp_path / "trajectories.png").stat().st_size > 1000
    assert results["worlds"].keys() == on_disk["worlds"].keys()
    assert_golden(f"{config} circle", on_disk["worlds"])


# The fleet actor's 3v3 row was checked bit for bit by hand (GOLDEN["3v3 shipped"]); the test runs the
# 1v1slow policy alone, which goes through the same loading and acting path at a fifth of the compile.
@pytest.mark.parametrize("config", ["1v1slow"])
def test_the_shipped_policies_give_the_numbers_they_gave_before_the_redesign(config, tmp_path):
    quick = [a for a in QUICK if a not in ("--policy", "circle")]
    results = gazebo_like.main(["--config", config, "--out", str(tmp_path), "--world", "surrogate", *quick])
    assert_golden(f"{config} shipped", results["worlds"])


@pytest.mark.slow
def test_same_seed_gives_identical_results(tmp_path):
    # Spawns, manoeuvres and noise come from the seed's keys in either world; the surrogate's 1v1 is
    # the cheapest program to compile twice (the MJX world's own determinism: tests/test_vehicle.py).
    runs = []
    for i in range(2):
        gazebo_like.main(["--config", "1v1fast", "--world", "surrogate", "--out", str(tmp_path / str(i)),
                          "--seed", "7", *QUICK])
        data = json.loads((tmp_path / str(i) / "results.json").read_text())
        for metrics in data["worlds"].values():
            metrics.pop("wall_s")
        data.pop("wall_s_total")
        runs.append(data)
    assert runs[0] == runs[1]


def _three_vehicles(dyn, rudders):
    """Vehicles 0 and 1 (the agents) start 30 m apart head-on, 2 m offset, rudder 0: they pass
    mid-step. Vehicle 2, far away, follows `rudders` for len(rudders) steps of 30 s at prop 30.
    Returns (trace of the first step, vehicle 2's end position)."""
    params = dyn.default_params()
    law = heading_models.load()["speed"]
    speed = jnp.full(3, law["coef"] * 30.0 + law["intercept"])  # cruise
    pos = jnp.array([[0.0, 0.0, 0.0], [30.0, 2.0, 0.0], [0.0, 1000.0, 0.0]])
    state = dyn.init(None, pos, jnp.array([0.0, math.pi, 0.0]), speed, params)
    step = jax.jit(lambda s, r: dyn.step(None, s, jnp.array([0.0, 0.0, r]), jnp.full(3, 30.0), 30.0, 2, params))
    traces = []
    for r in rudders:
        state, trace = step(state, jnp.float32(r))
        traces.append(trace)
    return traces[0], np.asarray(dyn.kinematics(state).pos[2])


@pytest.fixture(scope="module")
def both_worlds(mjx_dynamics):
    rudders = [0.0, 0.12, 0.24, 0.24, 0.12, 0.0, -0.12, -0.24, -0.12, 0.0]
    return {world: _three_vehicles(dyn, rudders)
            for world, dyn in (("surrogate", SurrogateDynamics()), ("mjx", mjx_dynamics))}


@pytest.mark.slow
def test_one_agent_ends_near_the_same_place_in_both_worlds(both_worlds):
    # A fixed rudder sequence for 10 steps of 30 s from the same start: the dynamics gap, in metres.
    travelled = 10 * 30.0 * 0.96
    gap = float(np.linalg.norm(both_worlds["surrogate"][1] - both_worlds["mjx"][1]))
    assert gap < 0.05 * travelled, f"surrogate and MJX ended {gap:.1f} m apart after {travelled:.0f} m"


@pytest.mark.slow
@pytest.mark.parametrize("world", ["surrogate", "mjx"])
def test_a_crossing_between_step_ends_is_a_collision(world, both_worlds):
    trace = both_worlds[world][0]
    end = np.asarray(trace.end.pos)
    assert np.linalg.norm(end[0] - end[1]) > 10.0  # no collision at either end of the step
    assert float(trace.min_agent_distance) < 10.0  # but there was one along it


@pytest.mark.slow
def test_both_worlds_agree_on_the_closest_approach_along_the_step(both_worlds):
    """The 2 m-offset head-on pass: the surrogate's exact closest approach along its arcs and the
    MJX world's minimum over physics substeps are the same pass (the collision metric and the
    training penalty read the same event in both worlds)."""
    sur, mjx = (float(both_worlds[w][0].min_agent_distance) for w in ("surrogate", "mjx"))
    assert abs(sur - 2.0) < 0.1 and abs(mjx - sur) < 1.5, (sur, mjx)


def test_unknown_config_lists_the_valid_ones(capsys):
    with pytest.raises(SystemExit):
        gazebo_like.main(["--config", "7v7"])
    err = capsys.readouterr().err
    assert "7v7" in err and all(name in err for name in SCENARIOS)


def test_a_new_scenario_is_one_table_entry(monkeypatch, capsys, tmp_path):
    """A team the paper never ran (2 agents on 1 target), with no row in its table: one entry of
    rl.task.scenarios.SCENARIOS, and the eval runs it and prints its table without the paper's rows
    (results.json: "paper": null). A small team: the test is of the table, not of the team's size."""
    from rl.task.scenarios import SPEED, Scenario
    monkeypatch.setitem(SCENARIOS, "2v1", Scenario(2, 1, SPEED["fast"], 300, "tracking", 100.0, "policies/none.msgpack"))
    results = gazebo_like.main(["--config", "2v1", "--out", str(tmp_path), "--world", "surrogate", *QUICK])
    out = capsys.readouterr().out
    assert "2v1: 1 episode of 3 steps" in out and "paper Jax" not in out
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["paper"] is None and on_disk["config"] == "2v1"
    assert math.isfinite(results["worlds"]["surrogate"]["tracking_error_mean"])


def test_missing_policy_file_is_named(tmp_path, capsys):
    missing = str(tmp_path / "nope.msgpack")
    line = refused(gazebo_like.main, ["--config", "1v1slow", "--policy", missing, "--out", str(tmp_path)], capsys)
    assert f"policy file not found: {missing}" in line


@pytest.mark.slow
def test_policy_for_another_observation_layout_is_named():
    def one_by_one_only(obs, hidden, key):  # a policy that only reads 1v1-sized observations
        flat = obs.tokens.reshape(obs.tokens.shape[0], -1)
        weights = jnp.zeros((2 * 15, 5))
        return jnp.argmax(flat @ weights, axis=-1)[:, None].astype(jnp.int32), hidden

    with pytest.raises(policies.PolicyError, match="policy toy was built for another observation layout"):
        policies.check_layout(policies.Actor(one_by_one_only, 1, "toy", "all"), get_config("3v3"))


@pytest.mark.slow
def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test

    from eval.pettingzoo_env import UTrackingParallelEnv

    # The adapter does not depend on the world; the surrogate's program compiles in a fraction of the time.
    env = UTrackingParallelEnv("3v3", world="surrogate", n_particles=64, max_steps=4)
    parallel_api_test(env, num_cycles=8)


@pytest.mark.slow
def test_the_eval_world_takes_the_policys_target_view(tmp_path):
    from types import SimpleNamespace

    from rl.learn import checkpoint
    from rl.learn.presets import get_preset

    path = str(tmp_path / "assigned.msgpack")
    state = SimpleNamespace(actor={}, critic={}, key=np.zeros(2, np.uint32), update=0)
    checkpoint.save(path, state, get_preset("3v3", cpu=True, checkpoint_env_state=False))
    assert policies.target_view_of(path) == "assigned"
    cfg = policies.Actor(None, 1, "x", policies.target_view_of(path)).on(get_config("3v3"))
    assert cfg.target_view == "assigned" and cfg.n_agents == 3 and cfg.task_fields()["target_view"] == "assigned"
    assert policies.load("circle", "3v3").on(get_config("3v3")).target_view == "all"


def test_the_shield_wraps_checkpoints_only(capsys):
    line = refused(gazebo_like.main, ["--config", "3v3", "--policy", "circle", "--shield", "--episodes", "1"], capsys)
    assert "shield wraps a checkpoint" in line


def test_the_fleet_rows_ship_one_actor_that_runs_without_the_shield_unless_asked():
    from rl.baselines import HIDDEN_DIM
    for row in ("3v1", "3v3", "5v5"):
        plain = policies.load(None, row)
        assert plain.name == "policies/fleet.msgpack" and plain.target_view == "assigned"
    shielded = policies.load(None, "3v3", shield=True)
    assert shielded.name == "policies/fleet.msgpack + shield" and shielded.hidden_dim == plain.hidden_dim + HIDDEN_DIM
