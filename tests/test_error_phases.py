"""bench/error_phases.py's split by steps since the target's last turn, on paths drawn by hand."""

import numpy as np

from bench import error_phases


def _path(headings):
    """Positions at each step's start [S, 2] of a vehicle going 24 m per step on `headings` [S - 1]."""
    steps = 24.0 * np.stack([np.cos(headings), np.sin(headings)], -1)
    return np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])


def test_steps_since_turn_counts_from_the_first_step_of_each_turn():
    """Straight east for steps 0-4, a turn spread over steps 5 and 6 (0.3 then 0.2 rad), straight to
    step 10, a one-step turn at 11: the count restarts at 5 and at 11 (the second step of a turn
    continues it), and is large before the first turn; a straight path never restarts it."""
    headings = np.r_[np.zeros(5), 0.3, 0.5, np.full(4, 0.5), 0.2, np.full(3, 0.2)]  # steps 0..14
    paths = _path(headings)[:, None, None, :]  # [S = 16, N = 1, T = 1, 2]
    since = error_phases.steps_since_turn(paths)[:, 0, 0]
    assert (since[:5] > 1000).all()
    np.testing.assert_array_equal(since[5:14], [0, 1, 2, 3, 4, 5, 0, 1, 2])
    straight = error_phases.steps_since_turn(_path(np.full(15, 1.0))[:, None, None, :])
    assert (straight > 1000).all()


def test_phases_bins_the_steady_error_by_steps_since_turn():
    """Errors that equal the steps since the turn (capped at the last bin) come back as each bin's
    mean, the shares summing to one."""
    headings = np.r_[np.zeros(30), 0.4, np.full(29, 0.4)]  # a turn at step 30, steps 0..59
    paths = _path(headings)[:, None, :]  # [S = 61, 2] -> [S, N = 1, 2]
    positions = np.concatenate([paths, paths + 100.0], 1)[:, None, :, :]  # [S, N = 1, V = 2: agent, target, 2]
    positions = np.concatenate([positions, np.zeros(positions.shape[:-1] + (1,))], -1)
    since = error_phases.steps_since_turn(positions[:, :, 1:, :2])
    err = np.minimum(since, error_phases.SINCE_TURN).astype(float)
    infos = {"tracking_error": err, "nearest_distance": np.full(err.shape, 50.0),
             "collision": np.zeros(err.shape, bool), "lost": np.zeros(err.shape, bool)}
    record = error_phases.phases(infos, positions)
    for b in record["by_turn"]:
        assert b["error_m"] is None or b["error_m"] == b["steps"]
    assert abs(sum(b["share"] for b in record["by_turn"]) - 1.0) < 1e-9
    assert record["by_turn"][0]["share"] == 1 / 41  # one turn step among steps 20..60
