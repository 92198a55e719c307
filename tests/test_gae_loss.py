"""GAE against a plain Python loop; PPO's clipped losses and entropy against hand-computed values."""
import math

import jax.numpy as jnp
import numpy as np

from rl.learn import mappo
from rl.learn.mappo import gae


def python_gae(rewards, values, dones, last_value, gamma, lam):
    T = len(rewards)
    adv, running = [0.0] * T, 0.0
    for t in reversed(range(T)):
        next_value = last_value if t == T - 1 else values[t + 1]
        nonterminal = 0.0 if dones[t] else 1.0
        delta = rewards[t] + gamma * next_value * nonterminal - values[t]
        running = delta + gamma * lam * nonterminal * running
        adv[t] = running
    return adv


def test_gae_matches_loop():
    rng = np.random.default_rng(0)
    T, B = 17, 6
    r = rng.normal(size=(T, B)).astype(np.float32)
    v = rng.normal(size=(T, B)).astype(np.float32)
    d = rng.random((T, B)) < 0.2
    last = rng.normal(size=B).astype(np.float32)
    adv, targets = gae(jnp.asarray(r), jnp.asarray(v), jnp.asarray(d), jnp.asarray(last), 0.97, 0.9)
    for b in range(B):
        expected = python_gae(r[:, b], v[:, b], d[:, b], last[b], 0.97, 0.9)
        np.testing.assert_allclose(np.asarray(adv[:, b]), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(targets), np.asarray(adv) + v, rtol=1e-6)


def test_policy_loss_hand_computed():
    logp = jnp.log(jnp.array([0.5, 0.1, 0.3]))
    old = jnp.log(jnp.array([0.25, 0.2, 0.3]))  # ratios 2.0, 0.5, 1.0
    adv = jnp.array([1.0, -2.0, 3.0])
    # min(r A, clip(r, 0.8, 1.2) A): 1.2, min(-1.0, -1.6) = -1.6, 3.0
    expected = -(1.2 - 1.6 + 3.0) / 3
    assert math.isclose(float(mappo.policy_loss(logp, old, adv, 0.2)), expected, rel_tol=1e-5)


def test_value_loss_hand_computed():
    value = jnp.array([1.0, 0.0])
    old = jnp.array([0.5, 0.5])
    target = jnp.array([2.0, 0.4])
    # row 0: unclipped (1-2)^2 = 1, clipped 0.7 -> (0.7-2)^2 = 1.69 -> 1.69
    # row 1: unclipped (0-0.4)^2 = 0.16, clipped 0.3 -> 0.01 -> 0.16
    expected = 0.5 * (1.69 + 0.16) / 2
    assert math.isclose(float(mappo.value_loss(value, old, target, 0.2)), expected, rel_tol=1e-5)


def test_masked_entropy_and_log_prob():
    logits = jnp.array([[0.0, 0.0, -1e9, -1e9, -1e9], [0.0, 0.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(np.asarray(mappo.entropy(logits)), [math.log(2), math.log(5)],
                               rtol=1e-6)
    lp = mappo.log_prob(logits, jnp.array([1, 4]))
    np.testing.assert_allclose(np.asarray(lp), [-math.log(2), -math.log(5)], rtol=1e-6)


def test_normalise():
    x = mappo.normalise(jnp.array([1.0, 2.0, 3.0, 4.0]))
    assert abs(float(x.mean())) < 1e-6 and abs(float(x.std()) - 1.0) < 1e-5
