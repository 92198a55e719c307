"""A PettingZoo ParallelEnv over the UTracking task on the MJX world (or the surrogate), one episode
at a time on the CPU, for users who drive vehicles from ordinary Python loops.

    from eval.pettingzoo_env import UTrackingParallelEnv
    env = UTrackingParallelEnv("3v3")                    # a config of eval.configs
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample(observations[a]["action_mask"]) for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

Each agent observes {"tokens" [E, TOKEN_DIM] float32, "token_mask" [E] int8, "action_mask" [5] int8}
(layout: rl.task.spaces); actions are indices of rl.task.spaces.RUDDER_ACTIONS. Episodes end by truncation at
the config's step count. The task logic is rl.task.UTracking itself: this is only an adapter.
"""
from __future__ import annotations

import dataclasses
import functools

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from pettingzoo import ParallelEnv

from eval.configs import get_config
from eval.runner import make_env
from rl.task import spaces


class UTrackingParallelEnv(ParallelEnv):
    metadata = {"name": "lrauv_utracking_v0", "render_modes": []}

    def __init__(self, config: str = "3v3", world: str = "mjx", n_particles: int | None = None,
                 max_steps: int | None = None, target_view: str = "all"):
        from rl.task.scenarios import make_dynamics

        self.cfg = dataclasses.replace(get_config(config), target_view=target_view)
        self.max_steps = max_steps or self.cfg.steps
        self._env, self._params = make_env(self.cfg, make_dynamics(world), n_particles)
        self.possible_agents = [f"agent_{i}" for i in range(self.cfg.n_agents)]
        self.agents: list[str] = []
        self._reset = jax.jit(self._env.reset)
        self._step = jax.jit(self._env.step)
        self._key = jax.random.PRNGKey(0)
        self._state = None
        self._t = 0

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> gymnasium.spaces.Dict:
        n_entities = self.cfg.n_agents + self.cfg.n_targets
        return gymnasium.spaces.Dict({
            "tokens": gymnasium.spaces.Box(-np.inf, np.inf, (n_entities, spaces.TOKEN_DIM), np.float32),
            "token_mask": gymnasium.spaces.MultiBinary(n_entities),
            "action_mask": gymnasium.spaces.MultiBinary(spaces.N_ACTIONS),
        })

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return gymnasium.spaces.Discrete(spaces.N_ACTIONS)

    def _split(self, obs):
        tokens, mask, amask = (np.asarray(obs.tokens), np.asarray(obs.token_mask), np.asarray(obs.action_mask))
        return {a: {"tokens": tokens[i].astype(np.float32), "token_mask": mask[i].astype(np.int8),
                    "action_mask": amask[i].astype(np.int8)} for i, a in enumerate(self.agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, k = jax.random.split(self._key)
        obs, self._state = self._reset(k, self._params)
        self.agents = list(self.possible_agents)
        self._t = 0
        return self._split(obs), {a: {} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        missing = set(self.agents) - set(actions)
        if missing:
            raise ValueError(f"actions missing for {sorted(missing)}")
        act = jnp.asarray([int(actions[a]) for a in self.agents], jnp.int32)
        self._key, k = jax.random.split(self._key)
        obs, state, reward, _, info = self._step(k, self._state, act, self._params)
        self._state, self._t = state, self._t + 1
        observations = self._split(obs)
        metrics = {k: np.asarray(v).tolist() for k, v in info.items()}
        rewards = {a: float(reward[i]) for i, a in enumerate(self.agents)}
        over = self._t >= self.max_steps
        terminations = {a: False for a in self.agents}
        truncations = {a: over for a in self.agents}
        infos = {a: dict(metrics) for a in self.agents}
        if over:
            self.agents = []
        return observations, rewards, terminations, truncations, infos
