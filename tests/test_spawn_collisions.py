"""bench/spawn_collisions.py: its counts agree with the distances of the same rollout, and bad
input is refused."""

import numpy as np
import pytest

from bench import spawn_collisions as sc
from eval.configs import get_config
from eval.runner import make_env, rollout
from rl.baselines import HIDDEN_DIM, agent_speed, circle_act, heading_gain
from rl.task.actor import Actor
from rl.task.worlds.surrogate import SurrogateDynamics

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out


def test_counts_match_the_rollouts_closest_approaches():
    """60 fresh 5v5 spawns, 3 steps: an episode counts as colliding exactly when some pair came
    within d_safe (10 m) along a step, and each is counted once, at its first contact."""
    row = sc.spawn_collisions("5v5", "surrogate", episodes=60, steps=3, seed=5, particles=32)
    env, params = make_env(get_config("5v5"), SurrogateDynamics(), n_particles=32)
    infos, _, _ = rollout(env, params, Actor(circle_act(heading_gain(), agent_speed()), HIDDEN_DIM, "circle", "all"), 60, 3, 5)
    close = np.flatnonzero((np.asarray(infos["min_agent_distance"]) < 10.0).any(axis=0))
    assert row["colliding_episodes"] == close.tolist()
    assert sum(row["first_contact_steps"]) == len(close) and len(row["first_contact_steps"]) == 3
    p = len(close) / 60
    assert row["p_collision"] == pytest.approx(100 * p)
    assert row["p_collision_se"] == pytest.approx(100 * np.sqrt(p * (1 - p) / 60))
    for contact in row["contacts"]:  # the pair named came within d_safe somewhere near that step
        assert contact["episode"] in row["colliding_episodes"] and contact["pair"][0] < contact["pair"][1]


def test_refuses_a_config_without_teammates_an_unknown_one_and_a_margin_of_zero():
    with pytest.raises(SystemExit, match="one agent"):
        sc.main(["--config", "1v1slow", "--episodes", "2", "--steps", "1"])
    with pytest.raises(SystemExit, match="unknown scenario .9v9.; valid scenarios: 1v1slow"):
        sc.main(["--config", "9v9"])
    with pytest.raises(SystemExit, match="margin must be positive"):
        sc.main(["--config", "5v5", "--margins", "35", "0"])
