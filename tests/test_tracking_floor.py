"""bench/tracking_floor.py: the oracle filter's pieces against hand-derived values."""

import numpy as np

from bench import tracking_floor as tf


def test_range_information_of_spread_observers():
    # N observers spread evenly far away: sum of u u^T = N/2 I, so N / (2 sigma^2) per axis
    angles = 2 * np.pi * np.arange(4) / 4 + 0.3
    observers = 1e5 * np.stack([np.cos(angles), np.sin(angles)], -1)
    info = tf.range_information(np.zeros(2), observers)
    np.testing.assert_allclose(info[:2, :2], 4 / (2 * tf.SIGMA ** 2) * np.eye(2), atol=1e-9)
    assert np.all(info[2:] == 0) and np.all(info[:, 2:] == 0)  # ranges say nothing of velocity now


def test_transition_matches_the_turn():
    heading, speed, dpsi = 0.7, 0.5, -0.6
    disp, vel = tf.turn_effect(np.float64(heading), np.float64(speed), np.float64(dpsi))
    v0 = speed * np.array([np.cos(heading), np.sin(heading)])
    moved = tf.transition(dpsi) @ np.r_[0.0, 0.0, v0]
    np.testing.assert_allclose(moved, np.r_[disp, vel], atol=1e-12)
    np.testing.assert_allclose(tf.transition(0.0)[:2, 2:], tf.STEP_S * np.eye(2))


def test_turn_gain_is_the_fitted_models():
    # the targets turn as the shipped heading models say: at a fitted propeller speed's cruising
    # speed, its whole turn (a + a'), and between two fitted speeds, between theirs
    from rl.task import heading_models
    models = heading_models.load()
    law, table = models["speed"], models["heading"]["dt_30"]
    whole = {prop: table[f"prop_{prop}"]["coef"] + table[f"prop_{prop}"]["coef_prev"] for prop in (10, 15, 20)}
    for prop, gain in whole.items():
        np.testing.assert_allclose(tf.heading_gain(law["coef"] * prop + law["intercept"]), gain, rtol=1e-5)
    assert whole[15] < tf.heading_gain(law["coef"] * 17.5 + law["intercept"]) < whole[20]


def test_floor_falls_with_observers_and_knowledge():
    def floor(n, know_sign=False, turns=True):
        scenario = tf.Case("t", n, 0.5, 60.0, turns)
        return np.mean([tf.floor_errors(scenario, 80, seed, know_sign)[20:].mean() for seed in range(4)])

    one, three, five = floor(1), floor(3), floor(5)
    assert one > three > five
    assert floor(3, know_sign=True) < three
    assert floor(3, turns=False) < 0.6 * three  # the turns are what the floor is made of


def test_concentric_orbits_start_together_and_drift_apart():
    """The circle baseline's geometry: every observer starts at one bearing, and the inner one
    circles faster, so one observer's range then three's give the same information at step 0."""
    together = tf.Case("c", 3, 0.5, 80.0, radii=(80.0, 120.0, 160.0))
    spread = tf.Case("s", 3, 0.5, 80.0)
    a, b = tf.floor_errors(together, 60, 0), tf.floor_errors(spread, 60, 0)
    assert a[0] > b[0]  # three ranges along one bearing say little across it
    assert a[20:].mean() > b[20:].mean() * 0.9  # drifted apart, close to spread (within the headroom)


def test_steps_since_turn_by_hand():
    turns = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.3, 0.0])
    np.testing.assert_array_equal(tf.steps_since_turn(turns), [6, 6, 0, 1, 2, 3, 4, 5, 6, 6, 0, 1])


def test_split_by_turn_pools_to_the_mean_and_peaks_after_the_turn(monkeypatch):
    """The bins' errors weighted by their step counts give the pooled steady mean (one seed); the
    error peaks in the steps after a turn, above the straight legs', and knowing the sign lowers it."""
    case = tf.Case("t", 3, 0.8, 80.0)
    monkeypatch.setattr(tf, "CASES", (case,))
    row = tf.run(seeds=1, steps=120)[0]
    since = tf.steps_since_turn(tf.target_path(case, 120, np.random.default_rng(0))[1])[tf.SCORED_FROM:]
    counts = np.array([(since == b).sum() for b in range(tf.SINCE_TURN + 1)])
    unknown = row["by_turn"]["sign unknown"]
    pooled = sum(c * v for c, v in zip(counts, unknown) if c) / counts.sum()
    np.testing.assert_allclose(pooled, row["sign unknown"], rtol=1e-6)
    assert max(unknown[1:3]) > unknown[tf.SINCE_TURN]
    assert row["by_turn"]["sign known"][1] < unknown[1]
    assert "sign unknown, at ping" not in row["by_turn"]
