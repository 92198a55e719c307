"""A small TransfMAPPO run on the real task (1v1, slow 0.3x target, tracking reward, a short
horizon and a small particle filter) must clearly beat the random valid policy within a few CPU
minutes. Two seeds train at once (the run is one pure function of its key, vmapped) and are judged
on their mean: one seed's 100k steps is a noisy draw (measured 2026-12-17, return trained / random
1.03 and 1.66 on seeds 0 and 1), so they train 300k, with 2 PPO epochs per update instead of the
preset's 4 and a smaller transformer than the presets' (one block of 32-wide embeddings, 4 heads,
feed-forward 64: the network's passes are most of this CPU run's time). Measured 2026-12-18 on 2
cores with the course-fitted heading models: return 1.23 and 1.43 x random (mean 1.33), tracking
error 0.82 and 0.80 x, 123 s; the presets' network (2 blocks of 64, 8 heads, 128) 1.45 and 0.71 x
in 225 s, 2 blocks of 32 1.35 and 0.78 x in 163 s (all at 200k). With the tracks' spread and velocity
in the tokens (32 features, 2026-12-23) 200k gave 1.23 x in the mean, under the margin; 300k gives
1.32 and 0.81 x (returns 11.15 and 11.25 against 8.47), 98 s on 2 cores with a warm cache."""
import jax
import numpy as np
import pytest

from rl.baselines import random_act
from rl.learn.evaluate import evaluate
from rl.learn.mappo import MAPPO
from rl.learn.policy import Policy
from rl.learn.presets import get_preset, make_env
from rl.task.actor import Actor

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out

HORIZON = 64
STEPS = 300_000
SEEDS = 2


def test_transfmappo_beats_random_on_slow_1v1():
    config = get_preset(
        "1v1slow", cpu=True, num_envs=32, num_steps=32, total_steps=STEPS, log_every=20, update_epochs=2,
        embed_dim=32, ff_dim=64, n_heads=4, n_blocks=1,
        task=dict(n_agents=1, n_targets=1, tracker="pf", n_particles=200),
        task_params=dict(reward_kind="tracking", target_speed=0.3, horizon=HORIZON))
    env, params = make_env(config)
    algo = MAPPO(config, env, params)
    states, _ = jax.jit(jax.vmap(algo.train))(jax.random.split(jax.random.PRNGKey(config.seed), SEEDS))
    key = jax.random.PRNGKey(7)
    random = evaluate(env, params, Actor(random_act, 1, "random", "all"), 128, HORIZON, key)
    trained = []
    for i in range(SEEDS):
        policy = Policy(config, jax.tree.map(lambda leaf: leaf[i], states.actor.params))
        trained.append(evaluate(env, params, policy.as_actor("trained", "all", greedy=False), 128,
                                HORIZON, key))
    print(f"random {random}\ntrained {trained}")
    ret = np.mean([t["return"] for t in trained])
    err = np.mean([t["tracking_error"] for t in trained])
    assert ret > 1.25 * random["return"], (ret, random["return"])
    assert err < 0.9 * random["tracking_error"], (err, random["tracking_error"])
