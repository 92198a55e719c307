"""TransfMAPPO's invariance to entity order and size; the action mask; both families' shapes; the
policy API on 1v1, 3v3 and 5v5 observations (fake env, same layout as the task)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fake_env import FakeEnv
from rl.learn.config import TrainConfig
from rl.learn.networks import hidden_dim, make_networks
from rl.learn.policy import Policy
from rl.task.spaces import N_ACTIONS, TOKEN_DIM, WORLD_TOKEN_DIM

SMALL = dict(embed_dim=32, n_heads=4, ff_dim=64, rnn_hidden_dim=32, rnn_mlp_features=(32,))


def random_obs(key, b, e):
    k1, k2, k3 = jax.random.split(key, 3)
    tokens = jax.random.normal(k1, (b, e, TOKEN_DIM))
    mask = jax.random.uniform(k2, (b, e)) > 0.3
    mask = mask.at[:, 0].set(True)
    last = jax.random.randint(k3, (b,), 0, N_ACTIONS)
    action_mask = jnp.abs(jnp.arange(N_ACTIONS)[None] - last[:, None]) <= 1
    world = jax.random.normal(k3, (b, e, WORLD_TOKEN_DIM))
    return tokens, mask, action_mask, world


def init_actor(config, e, key=jax.random.PRNGKey(0)):
    actor, critic = make_networks(config)
    tokens, mask, action_mask, world = random_obs(key, 4, e)
    h = jnp.zeros((4, hidden_dim(config)))
    reset = jnp.zeros((4,), bool)
    # jitted: op by op, the initialisers (orthogonal: a QR each) cost a CPU seconds per network
    return actor, jax.jit(actor.init)(key, h, tokens, mask, action_mask, reset), critic, \
        jax.jit(critic.init)(key, h, world, reset)


@pytest.mark.slow
def test_transformer_invariant_to_entity_order():
    config = TrainConfig(**SMALL)
    actor, params, critic, cparams = init_actor(config, 6)
    tokens, mask, action_mask, world = random_obs(jax.random.PRNGKey(1), 4, 6)
    h = jax.random.normal(jax.random.PRNGKey(2), (4, hidden_dim(config)))
    reset = jnp.zeros((4,), bool)
    perm = jnp.array([0, 4, 2, 5, 1, 3])  # self token stays first
    h1, logits = actor.apply(params, h, tokens, mask, action_mask, reset)
    h2, logits_p = actor.apply(params, h, tokens[:, perm], mask[:, perm], action_mask, reset)
    np.testing.assert_allclose(jax.nn.softmax(logits), jax.nn.softmax(logits_p), atol=1e-5)
    np.testing.assert_allclose(h1, h2, atol=1e-5)
    v1 = critic.apply(cparams, h, world, reset)[1]
    v2 = critic.apply(cparams, h, world[:, jnp.array([3, 1, 0, 5, 2, 4])], reset)[1]
    np.testing.assert_allclose(v1, v2, atol=1e-5)
    # masked tokens are ignored entirely
    changed = jnp.where(mask[..., None], tokens, 123.0)
    _, logits_m = actor.apply(params, h, changed, mask, action_mask, reset)
    np.testing.assert_allclose(logits, logits_m, atol=1e-5)


@pytest.mark.parametrize("network", ["transformer", "rnn"])
def test_action_mask_and_reset(network):
    config = TrainConfig(network=network, **SMALL)
    actor, params, _, _ = init_actor(config, 2)
    tokens, mask, action_mask, _ = random_obs(jax.random.PRNGKey(3), 4, 2)
    h = jax.random.normal(jax.random.PRNGKey(4), (4, hidden_dim(config)))
    reset = jnp.array([True, False, True, False])
    h_new, logits = actor.apply(params, h, tokens, mask, action_mask, reset)
    probs = jax.nn.softmax(logits)
    assert np.all(np.asarray(probs)[~np.asarray(action_mask)] == 0.0)
    assert h_new.shape == h.shape
    h_zero, logits_zero = actor.apply(params, jnp.zeros_like(h), tokens, mask, action_mask, reset)
    np.testing.assert_allclose(logits[reset], logits_zero[reset], atol=1e-6)


@pytest.mark.slow
def test_one_actor_runs_1v1_3v3_5v5():
    config = TrainConfig(**SMALL)
    actor, params, _, _ = init_actor(config, 2)
    policy = Policy(config, params)
    for n in (1, 3, 5):
        env = FakeEnv(n, n)
        env_params = env.default_params()
        obs, state = jax.jit(env.reset)(jax.random.PRNGKey(n), env_params)
        step = jax.jit(env.step)
        hidden = policy.initial_hidden(n)
        for t in range(2):
            action, hidden = policy.act(obs, hidden)  # greedy
            assert action.shape == (n,) and hidden.shape == (n, policy.hidden_dim)
            assert bool(jnp.take_along_axis(obs.action_mask, action[:, None], 1).all())
            sampled, _ = policy.act(obs, hidden, jax.random.PRNGKey(t))
            assert bool(jnp.take_along_axis(obs.action_mask, sampled[:, None], 1).all())
            obs, state, _, _, _ = step(jax.random.PRNGKey(t), state, action, env_params)
        # batched over envs too
        batch = jax.tree.map(lambda x: jnp.stack([x, x]), obs)
        action, hidden2 = policy.act(batch, jnp.stack([hidden, hidden]))
        assert action.shape == (2, n) and hidden2.shape == (2, n, policy.hidden_dim)


@pytest.mark.slow
def test_clearance_term_adds_its_hinges_to_each_actions_logit():
    """The actor's clearance term, hand-derived: with weight w on the worst-case 30 m hinge, an
    action forecast to pass a mate at 12 m gets w * (1 - 12/30) added to its logit, one at 45 m
    nothing; with every clearance at its cap (no mates) the term is zero."""
    from rl.learn.networks.layers import CLEARANCE_HEAD, CLEARANCE_KNOTS, HINGE_SCALE
    from rl.task import observations, spaces
    config = TrainConfig(**SMALL)
    actor, params, _, _ = init_actor(config, 3)
    tokens, mask, _, _ = random_obs(jax.random.PRNGKey(2), 1, 3)
    cap = observations.CLEARANCE_CAP / 1000.0
    tokens = tokens.at[:, 0, spaces.CLEARANCE].set(cap)
    h, reset, allowed = jnp.zeros((1, hidden_dim(config))), jnp.zeros((1,), bool), jnp.ones((1, N_ACTIONS), bool)
    base = actor.apply(params, h, tokens, mask, allowed, reset)[1]
    kernel = np.zeros((2 * len(CLEARANCE_KNOTS), 1), np.float32)
    kernel[CLEARANCE_KNOTS.index(30.0)] = -5.0 / HINGE_SCALE  # the worst-case hinges come first, per knot
    weighted = jax.tree.map(lambda x: x, params)
    weighted["params"][CLEARANCE_HEAD]["kernel"] = jnp.asarray(kernel)
    np.testing.assert_allclose(actor.apply(weighted, h, tokens, mask, allowed, reset)[1], base, atol=1e-6)
    near = tokens.at[0, 0, spaces.CLEARANCE.start + 1].set(0.012).at[0, 0, spaces.CLEARANCE.start + 3].set(0.045)
    logits = actor.apply(weighted, h, near, mask, allowed, reset)[1]
    body = actor.apply(params, h, near, mask, allowed, reset)[1]  # the same body, no term
    want = np.asarray(body).copy()
    want[0, 1] += -5.0 * (1 - 12.0 / 30.0)
    np.testing.assert_allclose(logits, want, atol=1e-5)
