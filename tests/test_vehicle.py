"""The vehicle model and the MJX world against the Gazebo LRAUV system tests and physical checks."""
from __future__ import annotations

import math
import pathlib
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from sim import scene
from sim.world import World

ROOT = pathlib.Path(__file__).resolve().parent.parent
NINE_DEG = math.radians(9.0)


CHUNK_S = 10.0  # every test advances three vehicles (two agents, one target) in 10 s chunks: one compile


@pytest.fixture(scope="module")
def world():
    return World()


@pytest.fixture(scope="module")
def advance(world):
    return jax.jit(lambda d, r, p: world.advance(d, r, p, CHUNK_S, n_agents=2))


def start(world, speed=(0.0, 0.0, 0.0), heading=(0.0, 0.0, 0.0), pos=None):
    pos = jnp.zeros((3, 3)) if pos is None else jnp.asarray(pos, jnp.float32)
    return world.init(pos, jnp.asarray(heading, jnp.float32), jnp.asarray(speed, jnp.float32))


def run(world, advance, data, rudder, prop, seconds):
    gap = jnp.inf
    for _ in range(int(round(seconds / CHUNK_S))):
        data, g = advance(data, jnp.asarray(rudder, jnp.float32), jnp.asarray(prop, jnp.float32))
        gap = jnp.minimum(gap, g)
    return data, world.state_summary(data), gap


def test_hull_mesh_is_neutrally_buoyant():
    hull = trimesh.load(ROOT / "models" / "meshes" / "lrauv_hull.stl")
    assert hull.is_watertight
    assert hull.volume * 1025.0 == pytest.approx(147.57, rel=0.02)
    length = hull.bounds[1, 0] - hull.bounds[0, 0]
    diameter = hull.bounds[1, 1] - hull.bounds[0, 1]
    assert length == pytest.approx(2.33, abs=0.01) and diameter == pytest.approx(0.3048, abs=0.005)


def test_inertia_matches_spec(world):
    p = world.params
    assert float(p.mass) == pytest.approx(147.57, rel=1e-4)
    np.testing.assert_allclose(np.asarray(p.inertia), [3.2, 56.5, 56.5], rtol=2e-3)
    np.testing.assert_allclose(np.asarray(p.rudder_cp), [-1.05, 0.0, 0.0], atol=1e-6)


def test_model_without_a_coefficient_is_refused(tmp_path):
    shutil.copytree(ROOT / "models" / "meshes", tmp_path / "meshes")
    text = (ROOT / "models" / "lrauv.xml").read_text()
    start = text.index('<numeric name="damping_quadratic"')
    broken = text[:start] + text[text.index("/>", start) + 2:]
    (tmp_path / "lrauv.xml").write_text(broken)
    with pytest.raises(ValueError, match="damping_quadratic"):
        World(model_path=tmp_path / "lrauv.xml")


@pytest.mark.slow
def test_gazebo_speed_from_rest_at_300_rpm(world, advance):
    # Gazebo system test: propeller at 300 rpm (31.4 rad/s) settles at 1.0 +- 0.06 m/s.
    _, s, _ = run(world, advance, start(world), [0.0, 0.0, 0.0], [31.4, 31.4, 31.4], 300.0)
    speed = float(jnp.linalg.norm(s["vel"][0]))
    assert speed == pytest.approx(1.0, abs=0.06)


def test_gazebo_yaw_rate_with_rudder_at_9_degrees(world, advance):
    # Gazebo system test: at 1 m/s with the rudder held at 9 deg the yaw rate is 0.037 +- 0.0023 rad/s.
    # The turn costs speed, so three propeller speeds bracket 1 m/s in the turn; interpolate there.
    props = [30.0, 31.5, 33.0]
    _, s, _ = run(world, advance, start(world, speed=(1.0, 1.0, 1.0)), [NINE_DEG] * 3, props, 200.0)
    speeds = np.linalg.norm(np.asarray(s["vel"]), axis=-1)
    assert speeds[0] < 1.0 < speeds[2]
    yaw_rate = float(np.interp(1.0, speeds, np.asarray(s["yaw_rate"])))
    assert yaw_rate == pytest.approx(0.037, abs=0.0023)


def test_rudder_sign_convention(world, advance):
    # Positive rudder turns the vehicle counter-clockwise seen from above (positive yaw, to port).
    data = start(world, speed=(1.0, 1.0, 1.0), pos=[[0, 0, 0], [0, 100, 0], [0, 200, 0]])
    _, s, _ = run(world, advance, data, [0.2, -0.2, 0.0], [30.0] * 3, 30.0)
    s["pos"] = s["pos"] - jnp.array([[0.0, 0.0, 0.0], [0.0, 100.0, 0.0], [0.0, 200.0, 0.0]])
    assert float(s["yaw_rate"][0]) > 0.02 and float(s["yaw_rate"][1]) < -0.02
    assert float(s["pos"][0, 1]) > 1.0 and float(s["pos"][1, 1]) < -1.0


def test_fin_servo_reaches_9_degrees_in_about_0_8_s_and_respects_limits(world):
    substep = jax.jit(lambda d, r: world.substep(d, r, jnp.full(3, 30.0), jnp.zeros((3, 3))))
    data, rudder = start(world, speed=(1.0, 1.0, 1.0)), jnp.array([NINE_DEG, 1.0, -1.0])
    fins = []
    for _ in range(int(round(5.0 / world.dt))):
        data = substep(data, rudder)
        fins.append(np.asarray(world.state_summary(data)["fins"][:, 0]))
    fins = np.asarray(fins)
    at_0_8_s = fins[int(round(0.8 / world.dt)) - 1, 0]
    assert at_0_8_s == pytest.approx(NINE_DEG, rel=0.06)
    assert fins[:, 0].max() <= NINE_DEG * 1.002  # no overshoot worth the name
    assert fins[-1, 0] == pytest.approx(NINE_DEG, rel=1e-3)  # no steady error
    assert fins[:, 1].max() <= 0.2618 * 1.002 and fins[:, 2].min() >= -0.2618 * 1.002  # limits hold


def test_one_hour_of_random_rudder_is_stable(world, advance):
    rng = np.random.default_rng(0)
    rudders = rng.uniform(-0.24, 0.24, size=(120, 3)).astype(np.float32)
    data = start(world, speed=(1.0, 1.0, 1.0), pos=[[0, 0, -10], [500, 0, -10], [0, 500, -10]])
    speeds, depths = [], []
    for r in rudders:  # 120 x 30 s = one hour, a new random rudder every 30 s
        data, s, _ = run(world, advance, data, r, [30.0] * 3, 30.0)
        speeds.append(np.linalg.norm(np.asarray(s["vel"]), axis=-1))
        depths.append(np.asarray(s["pos"][:, 2]))
    assert np.all(np.isfinite(np.asarray(data.qpos))) and np.all(np.isfinite(np.asarray(data.qvel)))
    assert 0.85 < np.min(speeds) and np.max(speeds) < 1.06
    assert np.max(np.abs(np.asarray(depths) + 10.0)) < 0.5  # neutral buoyancy, elevator at zero


@pytest.mark.slow
def test_heading_change_converges_in_the_physics_step(world, advance):
    # A 30 s step from cruise with the previous rudder held before it, at the default step and at 0.005 s.
    fine = World(timestep=0.005)
    fine_advance = jax.jit(lambda d, r: fine.advance(d, r, jnp.full(3, 30.0), 30.0))
    changes = {}
    for name, w, adv in (("default", world, lambda d, r: run(world, advance, d, r, [30.0] * 3, 30.0)[0]),
                         ("fine", fine, lambda d, r: fine_advance(d, r)[0])):
        data = start(w, speed=(1.0, 1.0, 1.0), pos=[[0, 0, 0], [0, 100, 0], [0, 200, 0]])
        data = adv(data, jnp.array([0.0, -0.24, 0.12]))
        h0 = w.state_summary(data)["heading"]
        data = adv(data, jnp.array([0.24, 0.12, -0.24]))
        changes[name] = np.asarray(w.state_summary(data)["heading"] - h0)
    np.testing.assert_allclose(changes["default"], changes["fine"], rtol=0.01)


@pytest.mark.slow
def test_vehicles_in_one_scene_evolve_as_alone(world, advance):
    # The same three vehicles as one PyMJCF scene and as independent one-vehicle models; then the
    # first vehicle once more with different company: no hidden coupling through the scene.
    together = World(layout="scene", names=scene.vehicle_names(2, 1))
    pos = [[0.0, 0.0, 0.0], [20.0, 5.0, -5.0], [0.0, 80.0, -10.0]]
    heading, speed = (0.3, 2.0, -1.0), (1.0, 0.8, 0.5)
    rudder, prop = jnp.array([0.24, -0.12, 0.0]), jnp.array([30.0, 30.0, 15.0])
    scene_data, scene_gap = jax.jit(lambda d: together.advance(d, rudder, prop, CHUNK_S, n_agents=2))(
        together.init(jnp.asarray(pos), jnp.asarray(heading), jnp.asarray(speed)))
    fast_data, _, fast_gap = run(world, advance, start(world, speed, heading, pos), rudder, prop, CHUNK_S)
    scene_qpos = np.asarray(together.vehicle_qpos_qvel(scene_data)[0])
    np.testing.assert_allclose(scene_qpos, np.asarray(fast_data.qpos), atol=1e-4)
    np.testing.assert_allclose(np.asarray(scene_gap), np.asarray(fast_gap), atol=1e-4)
    other = start(world, (1.0, 0.2, 0.9), (0.3, 0.0, 1.0), [pos[0], [5.0, 5.0, 0.0], [-9.0, 3.0, -1.0]])
    other_data, _, _ = run(world, advance, other, jnp.array([0.24, 0.2, -0.2]), jnp.array([30.0, 5.0, 20.0]), CHUNK_S)
    np.testing.assert_allclose(np.asarray(other_data.qpos[0]), scene_qpos[0], atol=1e-4)


def test_same_inputs_give_identical_outputs(world, advance):
    a, _, _ = run(world, advance, start(world, speed=(1.0, 1.0, 0.5)), [0.1, -0.2, 0.0], [30.0, 20.0, 10.0], 30.0)
    b, _, _ = run(world, advance, start(world, speed=(1.0, 1.0, 0.5)), [0.1, -0.2, 0.0], [30.0, 20.0, 10.0], 30.0)
    assert np.array_equal(np.asarray(a.qpos), np.asarray(b.qpos))
    assert np.array_equal(np.asarray(a.qvel), np.asarray(b.qvel))


def test_closest_approach_is_tracked_along_the_step(world, advance):
    # Two agents pass each other head-on mid-step: the ends are far apart, the minimum is not.
    data = start(world, (1.0, 1.0, 1.0), (0.0, math.pi, 0.0), [[0, 0, 0], [20, 2, 0], [0, 300, -10]])
    data, s, gap = run(world, advance, data, [0.0] * 3, [30.0] * 3, 30.0)
    end = s["pos"]
    assert float(jnp.linalg.norm(end[0] - end[1])) > 25.0
    assert float(gap[0]) < 3.0 and float(gap[1]) < 3.0


def hand_steady_turn(rudder, prop):
    """(speed m/s, yaw rate rad/s) of the steady turn at a held rudder and prop, derived by hand from
    Gazebo's vehicle (osrf/lrauv, docs/fidelity.md), not from sim/hydro.py: in the body frame at the
    centre of mass (x forward, y to port), steady u, v, r balance
      X: -m r v = T - Xuu u^2 + fin_x,   Y: m r u = -Yvv |v| v + fin_y,   N: 0 = -Nrr |r| r - x_f fin_y,
    with T = 0.004312 rho D^4 prop^2 and the fin pair (LiftDrag, cp at the hinge x_f = 1.05 m aft)
    moving at (u, v - x_f r): angle of attack -(rudder + atan2(v - x_f r, u)), lift 0.5 rho A cla
    alpha V^2 across that flow, drag 0.5 rho A cda |alpha| V^2 along it. Added mass does nothing in
    a steady turn (Coriolis off, as in Gazebo)."""
    from scipy.optimize import fsolve

    m, rho, area, cla, cda, x_f = 147.57, 1025.0, 0.0244, 4.13, 0.2, 1.05
    xuu, yvv, nrr = 6.2282, 601.27, 632.698957
    thrust = 0.004312328425753156 * rho * 0.2**4 * prop**2

    def balance(s):
        u, v, r = s
        w = v - x_f * r
        vel = math.hypot(u, w)
        alpha = -(rudder + math.atan2(w, u))
        q = 0.5 * rho * area * vel
        fx, fy = q * (cla * alpha * -w - cda * abs(alpha) * u), q * (cla * alpha * u - cda * abs(alpha) * w)
        return [thrust - xuu * u * u + fx + m * r * v, -yvv * abs(v) * v + fy - m * r * u, -nrr * abs(r) * r - x_f * fy]

    u0 = math.sqrt(thrust / xuu)
    u, v, r = fsolve(balance, [u0, -0.1 * u0, 0.037 * u0], xtol=1e-12)
    return math.hypot(u, v), r


def test_steady_turn_matches_the_hand_derived_balance(world, advance):
    # osrf/lrauv's system-test style (rudder and prop held, the turn measured), against the balance
    # above: every force is quadratic in speed, so the turn's curvature r / V is the same at every prop.
    props = [10.0, 20.0, 30.0]
    v0 = [math.sqrt(0.004312328425753156 * 1025 * 0.2**4 / 6.2282) * p for p in props]
    _, s, _ = run(world, advance, start(world, speed=v0), [NINE_DEG] * 3, props, 300.0)
    speeds = np.linalg.norm(np.asarray(s["vel"]), axis=-1)
    for i, prop in enumerate(props):
        speed, yaw_rate = hand_steady_turn(NINE_DEG, prop)
        assert speeds[i] == pytest.approx(speed, rel=2e-3)
        assert float(s["yaw_rate"][i]) == pytest.approx(yaw_rate, rel=2e-3)
    assert hand_steady_turn(NINE_DEG, 30.0)[1] / hand_steady_turn(NINE_DEG, 30.0)[0] == pytest.approx(
        hand_steady_turn(NINE_DEG, 10.0)[1] / hand_steady_turn(NINE_DEG, 10.0)[0], rel=1e-9)
