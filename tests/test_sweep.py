"""Ocean currents in both worlds and the robustness sweep CLI (eval.sweep), end to end on CPU.

Budget: one MJX compile (the drift test's world advance); the sweep's end-to-end run is on the
surrogate, whose programs compile in seconds."""
from __future__ import annotations

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eval import sweep
from rl.task.worlds.surrogate import SurrogateDynamics
from sim.current import CurrentField
from sim.world import World

CHUNK_S = 30.0
SETTLE_S, MEASURE_S = 120.0, 60.0
TOLERANCE = 0.006  # m/s: 2% of a 0.3 m/s current. Quadratic drag settles as 1/(k t): ~0.003 m/s at 150 s


def _drift_velocity(init, advance, field, pos, heading):
    """Mean velocity [n,3] of vehicles at rest, propeller off, over MEASURE_S after SETTLE_S in `field`."""
    n = len(heading)
    data = init(jnp.asarray(pos, jnp.float32), jnp.asarray(heading, jnp.float32), jnp.zeros(n), jnp.zeros((n, 3)))
    for _ in range(int(SETTLE_S / CHUNK_S)):
        data = advance(data, field, jnp.zeros(n), jnp.zeros(n))
    start = np.asarray(data.qpos[:, :3])
    for _ in range(int(MEASURE_S / CHUNK_S)):
        data = advance(data, field, jnp.zeros(n), jnp.zeros(n))
    return (np.asarray(data.qpos[:, :3]) - start) / MEASURE_S


def _field(velocity, variation=0.0, wavevector=(0.0, 0.0, 0.0), phase=0.0):
    f = CurrentField.uniform(velocity)
    return f.replace(variation=jnp.float32(variation), wavevector=jnp.asarray(wavevector, jnp.float32),
                     phase=jnp.float32(phase))


@pytest.fixture(scope="module")
def mjx_world():
    world = World()
    advance = jax.jit(lambda d, f, r, p: world.advance(d, r, p, CHUNK_S, current=f)[0])
    return world.init, advance


@pytest.mark.slow
def test_propeller_off_vehicle_drifts_with_the_current(mjx_world):
    init, advance = mjx_world
    # Uniform 0.3 m/s northward, vehicles broadside to it (heading east and west): after the settling
    # time they move with the water, at its speed and direction.
    current = np.array([0.0, 0.3, 0.0])
    vel = _drift_velocity(init, advance, _field(current), [[0, 0, -10], [0, 50, -10]], [0.0, math.pi])
    np.testing.assert_allclose(vel, np.stack([current, current]), atol=TOLERANCE)
    # The field is evaluated at each vehicle: along a 400 m wave across x the speed is 1.5x the mean
    # at x = 0 and 0.5x at x = 200 m (the same compiled function: the field is traced).
    wave = _field([0.0, 0.3, 0.0], variation=0.5, wavevector=(2 * math.pi / 400.0, 0.0, 0.0), phase=math.pi / 2)
    vel = _drift_velocity(init, advance, wave, [[0, 0, -10], [200, 0, -10]], [0.0, 0.0])
    np.testing.assert_allclose(vel[:, 1], [0.45, 0.15], atol=TOLERANCE)
    assert np.abs(vel[:, 0]).max() < TOLERANCE


def test_a_uniform_current_shifts_a_turning_vehicle_by_current_times_time(mjx_world):
    # Galilean invariance: drag, fins and added mass all act on the water-relative motion, so a
    # vehicle cruising and turning in a uniform current moves as in still water plus c * t.
    init, advance = mjx_world
    f32 = lambda x: jnp.asarray(np.asarray(x, np.float32))  # noqa: E731 - strong float32: no recompilation
    pos, heading, speed = f32([[0.0, 0, -10], [0, 100, -10]]), f32([0.0, 1.0]), f32([0.96, 0.96])
    rudder, prop = f32([0.2, -0.1]), f32([30.0, 30.0])
    ends = []
    for c in (np.zeros(3), np.array([0.25, -0.15, 0.0])):
        data = init(pos, heading, speed, f32([c, c]))
        for _ in range(2):
            data = advance(data, _field(c), rudder, prop)
        ends.append(np.asarray(data.qpos[:, :3]))
    np.testing.assert_allclose(ends[1] - ends[0], np.tile([0.25 * 60, -0.15 * 60, 0.0], (2, 1)), atol=0.05)


def test_uniform_field_matches_a_uniform_array_current():
    f = CurrentField.uniform([0.2, -0.1, 0.0])
    expected = np.tile(np.float32([0.2, -0.1, 0.0]), (4, 1))
    np.testing.assert_array_equal(f.at(jnp.ones((4, 3)) * 123.0, 77.0), expected)
    r = CurrentField.random(jax.random.PRNGKey(3), 0.4, variation=0.0, swing=0.0)
    speed = np.linalg.norm(np.asarray(r.at(jnp.zeros((1, 3)), 0.0)))
    assert speed == pytest.approx(0.4, rel=1e-5) and float(r.velocity[2]) == 0.0


def test_surrogate_drifts_with_the_same_field():
    dyn = SurrogateDynamics()
    still_water = dyn.default_params()  # the zero field
    pos, heading, speed = jnp.array([[0.0, 0, -5], [100, 0, -5]]), jnp.zeros(2), jnp.ones(2)
    args = (jnp.zeros(2), jnp.full(2, 30.0), 30.0, 1)
    still = dyn.init(None, pos, heading, speed, still_water)
    still, _ = dyn.step(None, still, *args, still_water)
    assert not np.asarray(still.drift).any()
    params = still_water.replace(current=CurrentField.uniform([0.0, 0.2, 0.0]))
    moved = dyn.init(None, pos, heading, speed, params)
    moved, _ = dyn.step(None, moved, *args, params)
    np.testing.assert_allclose(np.asarray(moved.pos - still.pos), [[0, 6.0, 0]] * 2, atol=1e-4)
    np.testing.assert_allclose(np.asarray(moved.heading), np.asarray(still.heading), atol=1e-6)  # no shear
    assert float(moved.t) == 30.0
    np.testing.assert_allclose(np.asarray(dyn.kinematics(moved).vel - dyn.kinematics(still).vel)[:, 1], 0.2, atol=1e-6)


@pytest.mark.slow
def test_sweep_runs_end_to_end(tmp_path):
    # The surrogate world only: the MJX world's drift in the same field is tested above
    # (test_propeller_off_vehicle_drifts_with_the_current), and an MJX compile here cost CI minutes.
    data = sweep.main(["--vary", "current", "--policy", "circle", "--preset", "tiny", "--grid", "0", "0.3",
                       "--world", "surrogate", "--out", str(tmp_path)])
    on_disk = json.loads((tmp_path / "sweep.json").read_text())
    assert on_disk["grid"] == [0.0, 0.3] and len(on_disk["entries"]) == 2
    for entry, value in zip(on_disk["entries"], on_disk["grid"]):
        assert entry["value"] == value and set(entry["worlds"]) == {"surrogate"}
        for metrics in entry["worlds"].values():
            for key in ("tracking_error_mean", "tracking_error_std", "p_collision", "p_lose_target"):
                assert math.isfinite(metrics[key])
    assert (tmp_path / "sweep.png").stat().st_size > 1000
    assert data["training_range"] == [0.0, 0.0]
    # The same seeds with and without a current: the current changed where the vehicles went.
    a, b = (on_disk["entries"][i]["worlds"]["surrogate"]["distance_nearest_mean"] for i in (0, 1))
    assert a != b


def test_sweep_rejects_a_bad_grid(tmp_path):
    with pytest.raises(SystemExit):
        sweep.main(["--vary", "n_agents", "--grid", "1.5", "--preset", "tiny", "--out", str(tmp_path)])
