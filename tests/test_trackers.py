"""Trackers on scripted geometry: three agents circling a target (static, or moving at 0.5x), one
agent circling a 0.3x target (the tuned filter against SPEC's parameters), and the particle count
that keeps the 5000-particle filter's accuracy. Measurements: docs/tracker.md."""
import jax
import jax.numpy as jnp
import numpy as np

from rl import acoustics
from rl.trackers import make_tracker

TARGET_Z = -10.0
STEP_S = 30.0
LIMIT_MOVING = 10.0  # tuned ~7.3 m here, SPEC's parameters ~9.7 m


def circling_errors(tracker_name, n_particles, target_speed, n_seeds, n_steps, n_agents=3,
                    radius=80.0, seed=0, motion="tuned"):
    """Tracking error [seeds, steps, agents] of each agent's tracker while the agents circle the
    (possibly moving) target at `radius`, 1 m/s, phases spread; ranges and links as in the task."""
    tracker = make_tracker(tracker_name, n_particles, motion)

    def episode(key):
        k_head, key = jax.random.split(key)
        heading = jax.random.uniform(k_head, maxval=2 * jnp.pi)
        vel = target_speed * jnp.stack([jnp.cos(heading), jnp.sin(heading), 0.0])

        def step(state, inputs):
            t, key = inputs
            k_r, k_c, k_t = jax.random.split(key, 3)
            target = jnp.array([0.0, 0.0, TARGET_Z]) + vel * STEP_S * t
            phase = t * STEP_S / radius + jnp.arange(n_agents) * 2 * jnp.pi / n_agents
            agents = target + jnp.stack([radius * jnp.cos(phase), radius * jnp.sin(phase),
                                         jnp.full(n_agents, -TARGET_Z)], -1)
            r, ok = acoustics.ranges(k_r, agents, target[None], 10.0, 0.1, 450.0)
            received = acoustics.links(k_c, agents, 0.1, 1500.0)
            mask = received[:, None, :] & ok.T[None, :, :]
            state, est, est_ok = tracker.update(k_t, state, agents, r, mask,
                                                jnp.array([TARGET_Z]), STEP_S)
            truth = target + vel * STEP_S  # the estimate is for the step's end
            return state, jnp.linalg.norm(est[:, 0] - truth, axis=-1)

        keys = jax.random.split(key, n_steps)
        _, err = jax.lax.scan(step, tracker.init(n_agents, 1), (jnp.arange(n_steps), keys))
        return err

    keys = jax.random.split(jax.random.PRNGKey(seed), n_seeds)
    return np.asarray(jax.jit(jax.vmap(episode))(keys))


def test_pf_static_target_converges():
    """From ~14 m in the first steps to ~3.5 m (SPEC's parameters: ~6 m, their heading and speed
    random walk keeps a still target drifting a few metres per step in the filter's belief)."""
    err = circling_errors("pf", 1000, 0.0, n_seeds=8, n_steps=40)
    assert np.mean(err[:, :5]) > 10.0
    assert np.mean(err[:, 20:]) < 5.0, np.mean(err[:, 20:])


def test_pf_moving_target():
    err = circling_errors("pf", 1000, 0.5, n_seeds=8, n_steps=40)
    late = err[:, 10:]
    assert np.mean(late) < LIMIT_MOVING, np.mean(late)
    assert np.percentile(late, 90) < 2 * LIMIT_MOVING


def test_tuned_beats_paper_parameters_one_agent_slow_target():
    """One agent circling a 0.3x target at 50 m (a single range per step): the tuned motion model
    (near-constant velocity, manoeuvre mixture, roughening) against SPEC's parameters."""
    kw = dict(target_speed=0.3, n_seeds=16, n_steps=80, n_agents=1, radius=50.0)
    e_paper = circling_errors("pf", 2000, motion="paper", **kw)[:, 30:].mean()
    e_tuned = circling_errors("pf", 2000, motion="tuned", **kw)[:, 30:].mean()
    assert e_tuned < 0.8 * e_paper, (e_tuned, e_paper)


def test_least_squares_static_target():
    err = circling_errors("ls", 0, 0.0, n_seeds=8, n_steps=40)
    assert np.mean(err[:, 20:]) < 5.0, np.mean(err[:, 20:])


def test_particle_count_2000_as_accurate_as_5000():
    """TaskConfig's default (2000 particles) tracks as well as the paper's 5000 in the hardest
    scripted case (one agent, a 0.6x target: a single range per step); tuned filter: 9.5 vs 9.0 m."""
    kw = dict(target_speed=0.6, n_seeds=16, n_steps=60, n_agents=1)
    e_ref = circling_errors("pf", 5000, **kw)[:, 20:].mean()
    e_2k = circling_errors("pf", 2000, **kw)[:, 20:].mean()
    assert abs(e_2k - e_ref) < 0.1 * e_ref, (e_2k, e_ref)


def test_systematic_resampling_counts():
    """Every particle gets floor or ceil of N*w offspring, in order; zero weight gets none."""
    from rl.trackers.particle_filter import _systematic_parents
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
