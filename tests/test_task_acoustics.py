"""Ranging and communication statistics (docs/task.md), with stated tolerances."""
import jax
import jax.numpy as jnp
import numpy as np

from rl.task import acoustics


def test_range_statistics():
    agents = jnp.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    target = jnp.array([[30.0, 40.0, -10.0], [500.0, 0.0, -10.0]])  # the second is out of range
    keys = jax.random.split(jax.random.PRNGKey(0), 20000)
    r, ok = jax.vmap(lambda k: acoustics.ranges(k, agents, target, 10.0, 0.1, 450.0))(keys)
    r, ok = np.asarray(r), np.asarray(ok)
    true = np.sqrt(30**2 + 40**2 + 10**2)
    err = r[:, 0, 0] - true
    # 20000 samples: the mean's sd is 0.07 m, the sd's is 0.05 m, the loss rate's 0.2%.
    assert abs(err.mean()) < 0.3
    assert abs(err.std() - 10.0) < 0.3
    assert abs(1 - ok[:, 0, 0].mean() - 0.1) < 0.01
    assert abs(1 - ok[:, 1, 0].mean() - 0.1) < 0.01
    assert not ok[:, 0, 1].any()  # 500 m > 450 m
    assert abs(1 - ok[:, 1, 1].mean() - 0.1) < 0.01  # 400 m: heard

def test_range_limit_is_true_range():
    agents = jnp.array([[0.0, 0.0, 0.0]])
    near, far = jnp.array([[449.0, 0.0, 0.0]]), jnp.array([[451.0, 0.0, 0.0]])
    keys = jax.random.split(jax.random.PRNGKey(1), 2000)
    ok_near = jax.vmap(lambda k: acoustics.ranges(k, agents, near, 10.0, 0.0, 450.0)[1])(keys)
    ok_far = jax.vmap(lambda k: acoustics.ranges(k, agents, far, 10.0, 0.0, 450.0)[1])(keys)
    assert ok_near.all() and not ok_far.any()


def test_link_loss():
    agents = jnp.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [0.0, 1400.0, 0.0], [2000.0, 0.0, 0.0]])
    keys = jax.random.split(jax.random.PRNGKey(2), 20000)
    rec = np.asarray(jax.vmap(lambda k: acoustics.links(k, agents, 0.1, 1500.0))(keys))
    assert rec[:, np.arange(4), np.arange(4)].all()  # one always has one's own data
    assert abs(1 - rec[:, 0, 1].mean() - 0.1) < 0.01
    assert abs(1 - rec[:, 2, 0].mean() - 0.1) < 0.01
    assert not rec[:, 0, 3].any() and not rec[:, 3, 0].any()  # 2000 m > 1500 m
    assert not rec[:, 1, 2].any()  # hypot(1000, 1400) = 1720 m
    # Links are independent per direction.
    both = (rec[:, 0, 1] & rec[:, 1, 0]).mean()
    assert abs(both - 0.81) < 0.015
