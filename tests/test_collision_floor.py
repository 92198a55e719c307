"""bench/collision_floor.py: the plans and the pair's best clearance against hand-derived values."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bench import collision_floor as cf
from rl.baselines import agent_speed, heading_gain
from rl.task import spaces

GAIN, SPEED, STEP_S = heading_gain(), agent_speed(), 30.0
PLANS = jnp.asarray(cf.rudder_plans())
BEST_CLEARANCE = jax.jit(cf.best_clearance)  # one program for every pair below (op by op: 10 s)


def clearance(b_pos, b_heading):
    return float(BEST_CLEARANCE(jnp.zeros(2), 0.0, jnp.asarray(b_pos, jnp.float32), b_heading,
                                   PLANS, GAIN, SPEED))


def test_plans_start_amidships_and_move_one_notch_a_step():
    notch = np.searchsorted(spaces.RUDDER_ACTIONS, np.asarray(PLANS).round(2))
    steps = np.diff(np.concatenate([np.full((len(notch), 1), 2), notch], 1), axis=1)
    assert np.abs(steps).max() == 1
    assert len(PLANS) == 25  # 27 change sequences, two pairs the end stops make equal


def test_head_on_pair_best_clearance_is_both_turning_one_notch_away():
    # Both turn one notch to their own starboard over the first step: arcs of radius R; the gap is
    # (d - 2 R sin t, 2 R (1 - cos t)) at turned angle t, smallest over t before they pass.
    d = 50.0
    radius = SPEED * STEP_S / (GAIN * spaces.RUDDER_ACTIONS[3])
    t = np.linspace(0.0, GAIN * spaces.RUDDER_ACTIONS[3], 20001)
    expect = np.hypot(d - 2 * radius * np.sin(t), 2 * radius * (1 - np.cos(t))).min()
    assert abs(clearance([d, 0.0], np.pi) - expect) < 0.5, (clearance([d, 0.0], np.pi), expect)
    assert expect > 10.0  # the paper's closest spawn can always part, head-on


def test_close_head_on_pair_cannot_part_and_parallel_pair_can():
    assert clearance([30.0, 0.0], np.pi) < 10.0
    assert clearance([0.0, 50.0], 0.0) >= 50.0  # side by side on the same course: hold it


@pytest.mark.slow
def test_eval_spawns_have_no_unavoidable_pair():
    hit, best = cf.episode_floor("3v3", 8, seed=0)
    assert best.shape == (8, 3) and not hit.any() and np.all(best > 10.0)


def test_plans_from_any_notch_are_the_mask_walks():
    # every walk of two steps the action mask allows from the starting notch, each once
    for start in range(spaces.N_ACTIONS):
        walks = {(a, b) for a in range(spaces.N_ACTIONS) for b in range(spaces.N_ACTIONS)
                 if abs(a - start) <= 1 and abs(b - a) <= 1}
        plans = cf.rudder_plans(2, start)
        got = {tuple(int(np.searchsorted(spaces.RUDDER_ACTIONS, round(r, 2))) for r in plan) for plan in plans}
        assert got == walks and len(plans) == len(walks), start
