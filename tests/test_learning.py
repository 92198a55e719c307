"""A small TransfMAPPO run on the real task (1v1, slow 0.3x target, tracking reward, a short
horizon and a small particle filter) must clearly beat the random valid policy within a few CPU
minutes."""
import jax

from rl.evaluate import evaluate, policy_act, random_act
from rl.policy import Policy
from rl.presets import get_preset, make_env
from rl.train import train

HORIZON = 64
STEPS = 100_000


def test_transfmappo_beats_random_on_slow_1v1(tmp_path):
    config = get_preset(
        "1v1slow", cpu=True, num_envs=32, num_steps=32, total_steps=STEPS, log_every=20,
        task=dict(n_agents=1, n_targets=1, tracker="pf", n_particles=200),
        task_params=dict(reward_kind="tracking", target_speed=0.3, horizon=HORIZON))
    env, params = make_env(config)
    state, _ = train(config, str(tmp_path), env=env, env_params=params, quiet=True)
    policy = Policy(config, state.actor.params)
    key = jax.random.PRNGKey(7)
    random = evaluate(env, params, random_act, 128, HORIZON, key)
    trained = evaluate(env, params, policy_act(policy, greedy=False), 128, HORIZON, key,
                       policy.hidden_dim)
    print(f"random {random}\ntrained {trained}")
    # Measured (100k steps, 2 CPU cores, fitted heading models of ef40ed5): random 12.2 / 92 m,
    # trained 17.3 / 73 m (same 128 episodes).
    assert trained["return"] > 1.25 * random["return"]
    assert trained["tracking_error"] < 0.9 * random["tracking_error"]
