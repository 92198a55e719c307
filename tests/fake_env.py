"""A tiny stand-in for `rl.task.UTracking` with the same API and observation layout, for testing the
learners without the real task: 2D kinematics, 30 m steps, targets estimated with Gaussian noise,
reward from the agent-target distance (the paper's tracking shape on distance / 4), -1 for pairs
closer than 10 m, fixed horizon with auto-reset.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.spaces import AGENT, N_ACTIONS, RUDDER_ACTIONS, SELF, TARGET, TOKEN_DIM, WORLD_TOKEN_DIM


@struct.dataclass
class FakeParams:
    target_speed: jax.Array  # m/s
    turn_gain: jax.Array  # rad of heading change per step per rad of rudder
    estimate_noise: jax.Array  # m


@struct.dataclass
class FakeState:
    pos: jax.Array  # [V, 2] agents then targets
    heading: jax.Array  # [V]
    last_action: jax.Array  # [A]
    t: jax.Array


class FakeEnv:
    def __init__(self, n_agents=1, n_targets=1, horizon=32, step_m=30.0):
        self.n_agents, self.n_targets, self.horizon, self.step_m = n_agents, n_targets, horizon, step_m

    def default_params(self):
        return FakeParams(jnp.float32(0.3), jnp.float32(2.5), jnp.float32(5.0))

    def _fresh(self, key):
        v = self.n_agents + self.n_targets
        k1, k2, k3 = jax.random.split(key, 3)
        radius = jax.random.uniform(k1, (v,), minval=20.0, maxval=100.0)
        angle = jax.random.uniform(k2, (v,), minval=-jnp.pi, maxval=jnp.pi)
        pos = jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle)], -1)
        heading = jax.random.uniform(k3, (v,), minval=-jnp.pi, maxval=jnp.pi)
        return FakeState(pos, heading, jnp.full((self.n_agents,), 2, jnp.int32), jnp.int32(0))

    def _obs(self, key, s, params):
        a, t = self.n_agents, self.n_targets
        e = a + t
        est = s.pos[a:] + params.estimate_noise * jax.random.normal(key, (a, t, 2))
        rel_agents = s.pos[None, :a] - s.pos[:a, None]  # [A, A, 2]
        # per agent: self, other agents in index order, targets
        order = jnp.array([[i] + [j for j in range(a) if j != i] for i in range(a)])
        rel_agents = jnp.take_along_axis(rel_agents, order[..., None], axis=1)
        rel_targets = est - s.pos[:a, None]
        rel = jnp.concatenate([rel_agents, rel_targets], 1) / 1000.0
        types = jnp.array([SELF] + [AGENT] * (a - 1) + [TARGET] * t)
        tokens = jnp.zeros((a, e, TOKEN_DIM))
        tokens = tokens.at[:, :, 0:2].set(rel)
        tokens = tokens.at[:, :, 3:6].set(jax.nn.one_hot(types, 3)[None])
        tokens = tokens.at[:, :, 6].set(1.0)
        tokens = tokens.at[:, 0, 7].set(jnp.cos(s.heading[:a]))
        tokens = tokens.at[:, 0, 8].set(jnp.sin(s.heading[:a]))
        tokens = tokens.at[:, 0, 9:14].set(jax.nn.one_hot(s.last_action, N_ACTIONS))
        last = s.last_action[:, None]
        idx = jnp.arange(N_ACTIONS)[None]
        action_mask = jnp.abs(idx - last) <= 1
        world = jnp.zeros((a, e, WORLD_TOKEN_DIM))
        world = world.at[:, :, 0:2].set(s.pos[None] / 1000.0)
        world = world.at[:, :, 6].set(jnp.cos(s.heading)[None])
        world = world.at[:, :, 7].set(jnp.sin(s.heading)[None])
        wtypes = jnp.where(jnp.arange(e)[None] == jnp.arange(a)[:, None], SELF,
                           jnp.where(jnp.arange(e)[None] < a, AGENT, TARGET))
        world = world.at[:, :, 8:11].set(jax.nn.one_hot(wtypes, 3))
        world = world.at[:, :, 12].set(1.0 - s.t / self.horizon)
        return dict(tokens=tokens, token_mask=jnp.ones((a, e), bool), action_mask=action_mask,
                    world_tokens=world)

    def reset(self, key, params):
        from rl.task.spaces import Observation
        k1, k2 = jax.random.split(key)
        s = self._fresh(k1)
        return Observation(**self._obs(k2, s, params)), s

    def stagger(self, key, s, params):
        from rl.task.spaces import Observation
        k_t, k_obs = jax.random.split(key)
        s = s.replace(t=jax.random.randint(k_t, (), 0, self.horizon, jnp.int32))
        return Observation(**self._obs(k_obs, s, params)), s

    def step(self, key, s, actions, params):
        from rl.task.spaces import Observation
        a = self.n_agents
        k_turn, k_obs, k_reset = jax.random.split(key, 3)
        rudder = jnp.asarray(RUDDER_ACTIONS)[actions]
        target_turn = jax.random.uniform(k_turn, (self.n_targets,), minval=-0.3, maxval=0.3)
        heading = s.heading + jnp.concatenate([params.turn_gain * rudder, target_turn])
        speed = jnp.concatenate([jnp.ones(a), jnp.full((self.n_targets,), params.target_speed)])
        pos = s.pos + self.step_m * speed[:, None] * jnp.stack([jnp.cos(heading), jnp.sin(heading)], -1)
        s2 = FakeState(pos, heading, actions, s.t + 1)
        d = jnp.linalg.norm(pos[:a, None] - pos[None, a:], axis=-1)  # [A, T]
        nearest = d.min(0)
        e = nearest / 4.0
        tt = jnp.clip((e - 10.0) / 40.0, 0.0, 1.0 - 1e-6)
        per_target = jnp.where(e < 10.0, 1.0, jnp.where(e > 50.0, 0.0, jnp.exp(-2 * tt / (1 - tt))))
        pair = jnp.linalg.norm(pos[:a, None] - pos[None, :a], axis=-1) + 1e6 * jnp.eye(a)
        min_pair = pair.min()
        collision = min_pair < 10.0
        reward = jnp.full((a,), per_target.mean()) - collision.astype(jnp.float32)
        done = s2.t >= self.horizon
        fresh = self._fresh(k_reset)
        s2 = jax.tree.map(lambda f, x: jnp.where(done, f, x), fresh, s2)
        obs = Observation(**self._obs(k_obs, s2, params))
        info = dict(tracking_error=nearest / 4.0, nearest_distance=nearest, all_pairs_distance=d,
                    min_agent_distance=min_pair, collision=collision, lost=nearest / 4.0 > 50.0,
                    follow=nearest < 50.0)
        return obs, s2, reward, done, info
