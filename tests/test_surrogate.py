"""JaxLrauv surrogate: coefficients file validation and lookup, heading/position update, closest
approach between agents along a step."""
import copy
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.task import heading_models as hm
from rl.task.worlds.surrogate import SurrogateDynamics, SurrogateParams, segment_closest_approach


@pytest.fixture(scope="module")
def models():
    return hm.load()


def test_shipped_file_loads(models):
    assert "dt_30" in models["heading"] and "prop_30" in models["heading"]["dt_30"]


@pytest.mark.parametrize("mutate, message", [
    (lambda m: m["speed"].pop("coef"), "speed.coef"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(coef="1.7"), "heading.dt_30.prop_30.coef"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(n=3.5), "heading.dt_30.prop_30.n"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(coef_prev=float("inf")), "heading.dt_30.prop_30.coef_prev"),
    (lambda m: m["source"].pop("command"), "source.command"),
    (lambda m: m.pop("heading"), "heading"),
    (lambda m: m["heading"].update(dt_x={}), "dt_x"),
])
def test_schema_errors_name_the_key(models, tmp_path, mutate, message):
    bad = copy.deepcopy(models)
    mutate(bad)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        hm.load(str(path))


def _params(coef30=1.7, coef20=1.0, intercept=0.01, coef_prev=None):
    obj = {"speed": {"coef": 0.033, "intercept": 0.0},
           "heading": {"dt_30": {f"prop_{p}": {"coef": c, "intercept": intercept, "mae": 0.0,
                                               "r2": 1.0, "n": 1}
                                 for p, c in ((20, coef20), (30, coef30))}},
           "source": {"model_sha256": "x", "physics_dt": 0.02, "command": "test"}}
    if coef_prev is not None:
        for model in obj["heading"]["dt_30"].values():
            model["coef_prev"] = coef_prev
    return hm.to_params(hm.validate(obj))


def test_lookup_interpolates_across_prop():
    p = _params()
    a, a_prev, b = hm.lookup(p, jnp.array([20.0, 25.0, 30.0, 40.0]), 30.0)
    np.testing.assert_allclose(a, [1.0, 1.35, 1.7, 1.7], rtol=1e-6)
    np.testing.assert_allclose(b, 0.01, rtol=1e-6)
    np.testing.assert_allclose(a_prev, 0.0)  # a file without coef_prev: the paper's model
    with pytest.raises(ValueError, match="dt_60"):
        hm.lookup(p, 30.0, 60.0)
    np.testing.assert_allclose(hm.prop_for_speed(p, hm.speed(p, 17.0)), 17.0, rtol=1e-6)


@pytest.mark.parametrize("mode", ["arc", "turn_then_move"])
def test_step_heading_and_position(mode):
    p = SurrogateParams.still(_params())
    dyn = SurrogateDynamics(mode=mode)
    state = dyn.init(None, jnp.array([[0.0, 0.0, 0.0], [500.0, 0.0, -10.0]]), jnp.array([0.0, 1.0]),
                     jnp.array([0.99, 0.5]), p)
    new, trace = dyn.step(None, state, jnp.array([0.24, 0.0]), jnp.array([30.0, 20.0]), 30.0, 1, p)
    dpsi = 1.7 * 0.24 + 0.01
    np.testing.assert_allclose(new.heading, [dpsi, 1.0 + 0.01], rtol=1e-5)
    length = 0.99 * 30.0
    if mode == "arc":  # chord of a constant-rate turn, at the mid heading
        chord = length * np.sin(dpsi / 2) / (dpsi / 2)
        expect = [chord * np.cos(dpsi / 2), chord * np.sin(dpsi / 2), 0.0]
    else:
        expect = [length * np.cos(dpsi), length * np.sin(dpsi), 0.0]
    np.testing.assert_allclose(new.pos[0], expect, rtol=1e-5, atol=1e-4)
    assert new.pos[1, 2] == -10.0  # constant depth
    np.testing.assert_allclose(trace.end.vel[0], 0.99 * np.array([np.cos(dpsi), np.sin(dpsi), 0]),
                               rtol=1e-5, atol=1e-6)
    assert np.isinf(trace.min_agent_distance)  # one agent: nobody to meet


def test_the_previous_rudder_turns_on():
    """dpsi = a*rudder + a'*previous rudder + b: a rudder held for one step turns by a then a' (the
    next step, rudder 0), one held for two by a then a + a'; the first step's previous rudder is 0."""
    p = SurrogateParams.still(_params(coef_prev=0.4))
    dyn = SurrogateDynamics()
    step = jax.jit(lambda s, r: dyn.step(None, s, r, jnp.full(2, 30.0), 30.0, 1, p)[0])
    state = dyn.init(None, jnp.array([[0.0, 0.0, 0.0], [500.0, 0.0, 0.0]]), jnp.zeros(2), jnp.full(2, 0.99), p)
    headings = []
    for rudder in ([0.2, 0.2], [0.0, 0.2], [0.0, 0.0]):
        state = step(state, jnp.array(rudder))
        headings.append(np.asarray(state.heading))
    turns = np.diff(np.concatenate([np.zeros((1, 2)), headings]), axis=0)
    np.testing.assert_allclose(turns[:, 0], [1.7 * 0.2 + 0.01, 0.4 * 0.2 + 0.01, 0.01], rtol=1e-5)
    np.testing.assert_allclose(turns[:, 1], [1.7 * 0.2 + 0.01, 2.1 * 0.2 + 0.01, 0.4 * 0.2 + 0.01], rtol=1e-5)
    assert float(hm.held_gain(p.heading, 30.0, 30.0)) == pytest.approx(2.1)


def test_closest_approach_catches_crossing_agents():
    # Two agents swap sides through the same point: 60 m apart at both ends, 0 m mid-step.
    p0 = jnp.array([[-30.0, 0, 0], [30.0, 0, 0], [0, 100.0, 0]])
    p1 = jnp.array([[30.0, 0, 0], [-30.0, 0, 0], [0, 130.0, 0]])
    d = np.asarray(segment_closest_approach(p0, p1))
    assert d[0, 1] < 1e-5 and d[1, 0] < 1e-5
    # Agent 2 moves away from the segment's midpoint; its closest approach to 0 is at the start.
    np.testing.assert_allclose(d[0, 2], np.hypot(30, 100), rtol=1e-5)


def test_step_reports_min_distance_along_the_step():
    p = SurrogateParams.still(_params(intercept=0.0))
    dyn = SurrogateDynamics()
    state = dyn.init(None, jnp.array([[-15.0, 0, 0], [15.0, 0, 0], [0, 300.0, -5]]),
                     jnp.array([0.0, jnp.pi, 0.0]), jnp.ones(3), p)
    _, trace = dyn.step(None, state, jnp.zeros(3), jnp.full(3, 30.0), 30.0, 2, p)
    assert float(trace.min_agent_distance) < 1e-3  # both end ~15 m past each other
    np.testing.assert_allclose(trace.min_agent_distance_per_agent, trace.min_agent_distance, atol=1e-6)


def test_closest_approach_follows_the_arc():
    """A hard turn (1.63 rad, ~18 m radius) passes through a still agent placed on the arc's apex:
    caught along the arc, though the straight start->end chord misses it by ~5.6 m."""
    p = SurrogateParams.still(_params(coef30=6.77, coef20=6.77, intercept=0.0))
    dyn = SurrogateDynamics()
    dpsi, length = 6.77 * 0.24, 0.99 * 30.0
    apex = 0.5 * length * np.sinc(dpsi / (4 * np.pi)) * np.array([np.cos(dpsi / 4), np.sin(dpsi / 4), 0])
    state = dyn.init(None, jnp.array([[0.0, 0, 0], apex]), jnp.zeros(2), jnp.array([0.99, 0.0]), p)
    new, trace = dyn.step(None, state, jnp.array([0.24, 0.0]), jnp.array([30.0, 0.0]), 30.0, 2, p)
    chord_miss = float(segment_closest_approach(state.pos, new.pos)[0, 1])
    assert chord_miss > 5.0
    assert float(trace.min_agent_distance) < 0.2
