"""Trackers on scripted geometry: three agents circling a target (static, or moving at 0.5x), one
agent circling a 0.3x target (the tuned filter against the paper's parameters), and the particle count
that keeps the 5000-particle filter's accuracy. Measurements: docs/tracker.md."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.task import acoustics, heading_models
from rl.task.env import TaskConfig, UTracking
from rl.task.targets import TURNS
from rl.task.trackers import make_tracker
from rl.task.trackers.particle_filter import CLOCKED, MOTION_PRESETS, PFState, filter_step
from rl.task.worlds.surrogate import SurrogateDynamics

TARGET_Z = -10.0
STEP_S = 30.0
SCHEDULE = TURNS.default_params()  # the task's default targets' turns, as the task tells the filter


def fitted_turn(speed: float) -> float:
    """Rad of heading per rad of rudder of a one-step turn of a vehicle at `speed` m/s: the shipped
    heading models' whole turn (what the surrogate turns a target by over the step and the next)."""
    params = heading_models.to_params(heading_models.load())
    return float(heading_models.held_gain(params, heading_models.prop_for_speed(params, jnp.float32(speed)), STEP_S))


def circling_errors(tracker_name, n_particles, target_speed, n_seeds, n_steps, n_agents=3,
                    radius=80.0, seed=0, motion="clocked", turns=False):
    """Tracking error [seeds, steps, agents] of each agent's tracker while the agents circle the
    (possibly moving) target at `radius`, 1 m/s, phases spread; ranges and links as in the task.
    `turns`: the target turns as the task's do (every 5-15 steps a constant-rate turn over one step
    by +-fitted_turn(speed) * U(0.10, 0.25) rad; the filter is given that law per m/s and that schedule
    as the task gives them)."""
    tracker = make_tracker(tracker_name, n_particles, MOTION_PRESETS[motion])
    gain = fitted_turn(target_speed) if target_speed > 0 else 0.0
    turn_gain = jnp.float32(gain / target_speed if target_speed > 0 else fitted_turn(0.3) / 0.3)

    def episode(key):
        k_head, k_count, key = jax.random.split(key, 3)
        heading = jax.random.uniform(k_head, maxval=2 * jnp.pi)
        countdown = jax.random.randint(k_count, (), 5, 16)

        def step(carry, inputs):
            state, pos, heading, countdown = carry
            t, key = inputs
            k_r, k_c, k_t, k_count, k_size, k_side = jax.random.split(key, 6)
            target = jnp.stack([pos[0], pos[1], TARGET_Z])
            phase = t * STEP_S / radius + jnp.arange(n_agents) * 2 * jnp.pi / n_agents
            agents = target + jnp.stack([radius * jnp.cos(phase), radius * jnp.sin(phase),
                                         jnp.full(n_agents, -TARGET_Z)], -1)
            r, ok = acoustics.ranges(k_r, agents, target[None], 10.0, 0.1, 450.0)
            received = acoustics.links(k_c, agents, 0.1, 1500.0)
            mask = received[:, None, :] & ok.T[None, :, :]
            state, est, est_ok, _ = tracker.update(k_t, state, agents, r, mask,
                                                jnp.array([TARGET_Z]), STEP_S, turn_gain=turn_gain,
                                                schedule=SCHEDULE)
            change = turns & (countdown <= 1)
            side = jnp.where(jax.random.bernoulli(k_side), 1.0, -1.0)
            dpsi = jnp.where(change, side * gain * jax.random.uniform(k_size, minval=0.10, maxval=0.25), 0.0)
            countdown = jnp.where(change, jax.random.randint(k_count, (), 5, 16), countdown - 1)
            chord = target_speed * STEP_S * jnp.sinc(dpsi / (2 * jnp.pi))
            pos = pos + chord * jnp.stack([jnp.cos(heading + dpsi / 2), jnp.sin(heading + dpsi / 2)])
            # the estimate is for the step's end
            err = jnp.linalg.norm(est[:, 0, :2] - pos, axis=-1)
            return (state, pos, heading + dpsi, countdown), err

        keys = jax.random.split(key, n_steps)
        init = (tracker.init(n_agents, 1), jnp.zeros(2), heading, countdown)
        _, err = jax.lax.scan(step, init, (jnp.arange(n_steps), keys))
        return err

    keys = jax.random.split(jax.random.PRNGKey(seed), n_seeds)
    return np.asarray(jax.jit(jax.vmap(episode))(keys))


def test_pf_static_target_converges():
    """From ~14 m in the first steps to ~3.5 m (the paper's parameters: ~6 m, their heading and speed
    random walk keeps a still target drifting a few metres per step in the filter's belief)."""
    err = circling_errors("pf", 1000, 0.0, n_seeds=8, n_steps=40)
    assert np.mean(err[:, :5]) > 10.0
    assert np.mean(err[:, 20:]) < 5.0, np.mean(err[:, 20:])


@pytest.mark.parametrize("motion, turns, limit", [
    ("clocked", True, 13.0),  # ours on the task's targets: 10.8 m
    ("clocked", False, 13.0),  # ... on a target that never turns, off its schedule: 11.3 m
])
def test_pf_moving_target(motion, turns, limit):
    err = circling_errors("pf", 1000, 0.5, n_seeds=8, n_steps=40, motion=motion, turns=turns)
    late = err[:, 10:]
    assert np.mean(late) < limit, np.mean(late)
    assert np.percentile(late, 90) < 2 * limit


@pytest.mark.slow
def test_ours_beats_the_papers_motion_model_one_agent_slow_target():
    """One agent circling a 0.3x target that turns as the task's do, at 50 m (a single range per
    step): our motion model (near-constant velocity, the targets' turns on their schedule,
    roughening) against the paper's parameters."""
    kw = dict(target_speed=0.3, n_seeds=16, n_steps=80, n_agents=1, radius=50.0, turns=True)
    e_paper = circling_errors("pf", 2000, motion="paper", **kw)[:, 30:].mean()
    e_ours = circling_errors("pf", 2000, motion="clocked", **kw)[:, 30:].mean()
    assert e_ours < 0.9 * e_paper, (e_ours, e_paper)  # measured 2026-12-18: 10.22 against 12.68 m


def test_target_turn_gain_is_the_fitted_models():
    """The task gives the filter the targets' own turn law: at each preset's target speed (0.3-0.8x of
    the agents'), turn_gain * speed is the fitted heading models' whole turn there; a particle 20 %
    faster or slower than the target turns within 5 % of what the fitted models say at its own speed
    (the gain grows about in proportion to the speed; measured 2026-12-18: the worst, 3.6 %, at 0.8
    of the slowest target's speed; the gain per m/s is 6.00 at 0.3x to 6.64 at 0.8x)."""
    env = UTracking(TaskConfig(), SurrogateDynamics())
    for fraction in (0.3, 0.5, 0.6, 0.8):
        params = env.default_params(target_speed=fraction)
        v = fraction * float(params.speed_coef * env.config.agent_prop + params.speed_intercept)
        gain = float(env.target_turn_gain(params))
        np.testing.assert_allclose(gain * v, fitted_turn(v), rtol=1e-5)
        for off in (0.8, 1.2):
            assert abs(gain * off * v / fitted_turn(off * v) - 1) < 0.05, (fraction, off)


def test_manoeuvre_ends_on_the_arc():
    """With every particle taking the vehicle's manoeuvre and no other noise, each ends on the arc
    of a constant-rate turn whose size is within the targets' rudder range times gain times speed."""
    n, speed = 512, 0.5
    motion = _still(CLOCKED)
    same = jnp.ones(n)
    p = PFState(x=100.0 * same, y=0.0 * same, heading=0.3 * same, speed=speed * same,
                clock=jnp.full(n, 1, jnp.int32), ready=jnp.bool_(True))  # every clock runs out this step
    obs = jnp.array([[0.0, 0.0, 0.0]])
    gain = 7.0
    new, _ = filter_step(p, jnp.uint32(7), jnp.float32(0.5), obs, jnp.array([100.5]), jnp.array([True]), 0,
                         jnp.float32(0.0), STEP_S, motion, turn_gain=gain, schedule=SCHEDULE)
    dpsi = np.asarray(new.heading) - 0.3
    lo, hi = (gain * speed * r for r in TURNS.rudder)
    assert np.all((np.abs(dpsi) >= lo - 1e-5) & (np.abs(dpsi) <= hi + 1e-5))
    assert 0.3 < np.mean(dpsi > 0) < 0.7  # both ways
    chord = speed * STEP_S * np.sinc(dpsi / (2 * np.pi))
    expect_x = 100.0 + chord * np.cos(0.3 + dpsi / 2)
    expect_y = chord * np.sin(0.3 + dpsi / 2)
    np.testing.assert_allclose(np.asarray(new.x), expect_x, atol=1e-3)
    np.testing.assert_allclose(np.asarray(new.y), expect_y, atol=1e-3)


def test_scheduled_manoeuvre_waits_for_the_clock():
    """CLOCKED: a particle turns (the vehicle's manoeuvre, as above) exactly when its clock runs out
    and then draws a new interval on U{5..15}; the others go straight and count down. Ring particles
    start with clocks in 1..15, more of them short (a renewal process's residual)."""
    n, speed = 3000, 0.5
    motion = _still(CLOCKED)
    clock = jnp.asarray(np.random.default_rng(1).integers(0, 12, n), jnp.int32)
    same = jnp.ones(n)
    p = PFState(x=100.0 * same, y=0.0 * same, heading=0.3 * same, speed=speed * same, clock=clock,
                ready=jnp.bool_(True))
    gain = 6.0
    args = (jnp.uint32(11), jnp.float32(0.5), jnp.zeros((1, 3)), jnp.array([100.0]), jnp.array([True]), 0,
            jnp.float32(0.0), STEP_S, motion)
    new, _ = filter_step(p, *args, turn_gain=gain, schedule=SCHEDULE)
    turned = np.abs(np.asarray(new.heading) - 0.3) > 1e-6
    # equal weights (every particle at the same range): resampling keeps each particle's own slot
    due = np.asarray(clock) <= 1
    np.testing.assert_array_equal(turned, due)
    lo, hi = (gain * speed * r for r in TURNS.rudder)
    assert np.all((np.abs(np.asarray(new.heading) - 0.3)[due] >= lo - 1e-5))
    assert np.all((np.abs(np.asarray(new.heading) - 0.3)[due] <= hi + 1e-5))
    fresh = np.asarray(new.clock)[due]
    assert fresh.min() == 5 and fresh.max() == 15
    np.testing.assert_array_equal(np.asarray(new.clock)[~due], np.asarray(clock)[~due] - 1)
    # a new track: ring clocks
    ring, _ = filter_step(p.replace(ready=jnp.bool_(False)), *args, turn_gain=gain, schedule=SCHEDULE)
    c = np.asarray(ring.clock)
    assert c.min() == 1 and c.max() == 15  # 1..15 at the ring, then counted down (or 5..15 after a turn)
    assert np.mean(c < 5) > np.mean(c >= 10)


def test_least_squares_static_target():
    err = circling_errors("ls", 0, 0.0, n_seeds=8, n_steps=40)
    assert np.mean(err[:, 20:]) < 5.0, np.mean(err[:, 20:])


def test_trackers_spread_hand_derived():
    """The particle filter's spread is its cloud's covariance and its velocity the particles' mean
    one; the least-squares fix's spread is
    sigma^2 (J'J)^-1: four observers due east, west, north and south of a still target at the
    observers' depth have unit Jacobian rows along the axes, J'J = 2 I, so sigma^2 / 2 on each axis."""
    from rl.task.trackers.least_squares import solve
    from rl.task.trackers.particle_filter import cloud_summary
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=4000) * 30.0, rng.normal(size=4000) * 10.0
    y = y + 0.5 * x  # correlated: cov_xy = 0.5 * 900
    heading = np.where(rng.random(4000) < 0.75, 0.0, np.pi / 2)  # 3/4 east, 1/4 north at 0.4 m/s
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    got = np.asarray(jax.jit(cloud_summary)(f32(x), f32(y), f32(heading), f32(np.full(4000, 0.4))))
    c = np.cov(x, y, bias=True)
    np.testing.assert_allclose(got[:3], [c[0, 0], c[1, 1], c[0, 1]], rtol=1e-4)
    share = (heading == 0.0).mean()
    np.testing.assert_allclose(got[3:], [0.4 * share, 0.4 * (1 - share)], rtol=1e-4, atol=1e-6)
    obs = jnp.array([[100.0, 0.0, TARGET_Z], [-100.0, 0.0, TARGET_Z], [0.0, 100.0, TARGET_Z], [0.0, -100.0, TARGET_Z]])
    est, ok, cov = jax.jit(solve)(obs, jnp.full(4, 100.0), jnp.ones(4, bool), jnp.float32(TARGET_Z), 10.0)
    assert bool(ok)
    np.testing.assert_allclose(est[:2], [0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(cov, [50.0, 50.0, 0.0], rtol=1e-4, atol=1e-4)


@pytest.mark.slow
def test_particle_count_2000_as_accurate_as_5000():
    """The training presets' 2000 particles track as well as the task's (the paper's) 5000 in the hardest
    scripted case (one agent, a 0.6 m/s target: a single range per step), to within 10 %; the default
    filter over 48 episodes: 18.03 vs 18.30 m (a straight target is off its schedule,
    docs/tracker.md). 16 episodes are too few to tell: 13 %, -2 % and 14 % apart on three sets."""
    kw = dict(target_speed=0.6, n_seeds=48, n_steps=60, n_agents=1)
    e_ref = circling_errors("pf", 5000, **kw)[:, 20:].mean()
    e_2k = circling_errors("pf", 2000, **kw)[:, 20:].mean()
    assert abs(e_2k - e_ref) < 0.1 * e_ref, (e_2k, e_ref)


def test_systematic_resampling_counts():
    """Every particle gets floor or ceil of N*w offspring, in order; zero weight gets none."""
    from rl.task.trackers.particle_filter import _systematic_parents
    rng = np.random.default_rng(0)
    for n in (8, 100, 2000):
        w = rng.random(n) ** 4
        w[rng.random(n) < 0.3] = 0.0
        for u in (1e-6, 0.37, 1 - 1e-6):
            parent = np.asarray(_systematic_parents(jnp.asarray(w, jnp.float32), jnp.float32(u)))
            assert np.all(np.diff(parent) >= 0)
            counts = np.bincount(parent, minlength=n)
            expect = n * w / w.sum()
            assert np.all(counts >= np.floor(expect - 1e-3)) and np.all(counts <= np.ceil(expect + 1e-3))
            assert counts[w == 0].sum() == 0


def _still(motion=CLOCKED):
    """The motion model with no noise, manoeuvre or roughening: a particle moves only by its speed."""
    return dataclasses.replace(motion, heading_noise=0.0, speed_noise=0.0, turn_prob=0.0, roughen=0.0,
                               roughen_v=0.0)


def test_lost_ping_moves_the_belief_out_of_range():
    """Half the particles 300 m from the observer, half 600 m; the ping is known lost. Within 450 m a
    ping is lost with p 0.1, beyond always: Bayes puts 1/1.1 of the belief beyond range; the paper's
    filter (no silence) keeps the halves."""
    n = 2000
    near = np.random.default_rng(0).permutation(n) < n // 2  # shuffled: systematic resampling aliases a regular pattern
    x = jnp.asarray(np.where(near, 300.0, 600.0), jnp.float32)
    p = PFState(x=x, y=jnp.zeros(n), heading=jnp.zeros(n), speed=jnp.zeros(n),
                clock=jnp.full(n, 9, jnp.int32), ready=jnp.bool_(True))
    obs, r, none = jnp.zeros((1, 3)), jnp.zeros(1), jnp.array([False])
    args = (p, jnp.uint32(3), jnp.float32(0.5), obs, r, none, 0, jnp.float32(0.0), STEP_S, _still())
    gain = dict(turn_gain=7.0, schedule=SCHEDULE)  # the particles are still: no turn moves them
    weighed, _ = filter_step(*args, silence=(jnp.array([True]), jnp.log(0.1), 450.0), **gain)
    ignored, _ = filter_step(*args, **gain)
    assert abs(float(np.mean(np.asarray(weighed.x) > 450.0)) - 1 / 1.1) < 0.005
    assert float(np.mean(np.asarray(ignored.x) > 450.0)) == 0.5
    # a ping that was not lost, or a belief wholly within range, leaves the particles as they are
    for missed, xs in ((False, x), (True, jnp.full(n, 300.0))):
        kept, _ = filter_step(p.replace(x=xs), *args[1:], silence=(jnp.array([missed]), jnp.log(0.1), 450.0),
                              **gain)
        np.testing.assert_array_equal(np.sort(np.asarray(kept.x)), np.sort(np.asarray(xs)))
    # no track yet: a lost ping starts nothing
    fresh, _ = filter_step(p.replace(ready=jnp.bool_(False)), *args[1:],
                           silence=(jnp.array([True]), jnp.log(0.1), 450.0), **gain)
    assert not bool(fresh.ready)


@pytest.mark.slow
def test_task_weighs_lost_pings_only_when_asked():
    """TaskConfig.pf_filter: ours weighs lost pings (an out-of-range target moves the belief), the
    paper's ignores them, anything else is refused by name."""
    with pytest.raises(ValueError, match="pf_filter.*ours, paper"):
        UTracking(TaskConfig(pf_filter="always"), SurrogateDynamics())
    n = 1000
    far = jnp.asarray(np.random.default_rng(1).permutation(n) < n // 2)
    shares = {}
    for mode in ("paper", "ours"):
        env = UTracking(TaskConfig(n_particles=n, pf_filter=mode), SurrogateDynamics())
        params = env.default_params()
        _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)  # op by op: 15 s of a CPU
        agent = state.dyn.pos[0]
        # the target 2 km away (no ping can arrive); the belief split between 100 m and 1 km off
        dyn = state.dyn.replace(pos=state.dyn.pos.at[1, :2].set(agent[:2] + jnp.array([2000.0, 0.0])))
        trk = state.tracker.replace(x=jnp.where(far, agent[0] + 1000.0, agent[0] + 100.0)[None, None],
                                    y=jnp.full((1, 1, n), agent[1]), ready=jnp.ones((1, 1), bool))
        state = state.replace(dyn=dyn, tracker=trk, t=jnp.int32(0))
        _, state, *_ = jax.jit(env.step)(jax.random.PRNGKey(1), state, jnp.array([2]), params)
        shares[mode] = float(jnp.mean(state.tracker.x[0, 0] > agent[0] + 550.0))
    assert abs(shares["paper"] - 0.5) < 0.01 and abs(shares["ours"] - 1 / 1.1) < 0.03, shares


def test_spatial_median_takes_the_heavier_mode():
    """A belief split 70/30 between two points 100 m apart (a range-only mirror image): the mean
    sits 40 m from the heavier mode, the spatial median on it; on one round cloud the two agree."""
    from rl.task.trackers.particle_filter import spatial_median
    rng = np.random.default_rng(0)
    n = 5000
    heavy = rng.random(n) < 0.7
    x = np.where(heavy, -50.0, 50.0) + rng.normal(0, 3.0, n)
    y = rng.normal(0, 3.0, n)
    point = np.asarray(spatial_median(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32)))
    assert abs(point[0] + 50.0) < 3.0 and abs(point[1]) < 1.0, point  # within the mode's spread
    assert abs(x.mean() + 20.0) < 2.0
    x, y = rng.normal(30.0, 20.0, n), rng.normal(-10.0, 20.0, n)
    point = np.asarray(spatial_median(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32)))
    np.testing.assert_allclose(point, [x.mean(), y.mean()], atol=1.0)


def test_the_likelihood_takes_the_noise_it_is_given():
    from rl.task.trackers.particle_filter import _log_likelihood
    x, y = jnp.array([30.0, 0.0]), jnp.array([40.0, 0.0])
    obs, r, mask = jnp.zeros((1, 3)), jnp.array([45.0]), jnp.array([True])
    ll = _log_likelihood(x, y, 0.0, obs, r, mask, sigma=20.0)
    np.testing.assert_allclose(ll, [-0.5 * 5.0 ** 2 / 400.0, -0.5 * 45.0 ** 2 / 400.0], rtol=1e-6)


def test_the_task_gives_its_filter_its_own_range_noise_turn_law_and_schedule():
    """A task of noisier ranges (TaskParams.range_sigma, say in a sweep) must not run a filter that
    believes them 10 m good, nor one of slower targets a filter that turns them as fast ones, nor one
    whose targets turn every 3 steps (eval.sweep --vary dirchange_interval) a filter that expects
    5-15: the task hands the tracker its own sigma, its targets' turn law and their motion's schedule
    every step."""
    import inspect

    env = UTracking(TaskConfig(n_agents=1, n_targets=1, n_particles=32), dynamics=SurrogateDynamics())
    params = env.default_params(dyn_params=env.dynamics.default_params(), interval_min=3, interval_max=3)
    params = params.replace(range_sigma=jnp.float32(37.0), target_speed=jnp.float32(0.3))
    seen, update = [], env.tracker.update
    signature = inspect.signature(update)

    def spy(*args, **kwargs):  # traced: the values are read when the step runs
        bound = signature.bind(*args, **kwargs).arguments
        jax.debug.callback(lambda *v: seen.append(tuple(float(x) for x in v)), bound["sigma"], bound["turn_gain"],
                           *jax.tree.leaves(bound["schedule"]))
        return update(*args, **kwargs)

    object.__setattr__(env.tracker, "update", spy)  # the tracker is a frozen dataclass
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)  # op by op: 20 s of a CPU
    jax.block_until_ready(jax.jit(env.step)(jax.random.PRNGKey(1), state, jnp.zeros(1, jnp.int32), params))
    v = 0.3 * float(params.speed_coef * env.config.agent_prop + params.speed_intercept)
    assert len(seen) == 1 and seen[0][0] == 37.0
    np.testing.assert_allclose(seen[0][1] * v, fitted_turn(v), rtol=1e-5)
    np.testing.assert_allclose(seen[0][2:], [3, 3, *TURNS.rudder], rtol=1e-6)


def test_a_scheduled_filter_needs_the_schedule():
    p = PFState(x=jnp.zeros(8), y=jnp.zeros(8), heading=jnp.zeros(8), speed=jnp.zeros(8),
                clock=jnp.ones(8, jnp.int32), ready=jnp.bool_(True))
    args = (p, jnp.uint32(1), jnp.float32(0.5), jnp.zeros((1, 3)), jnp.ones(1), jnp.array([True]), 0,
            jnp.float32(0.0), STEP_S, CLOCKED)
    with pytest.raises(ValueError, match="schedule"):
        filter_step(*args, turn_gain=7.0)
