"""The training configuration: one frozen dataclass, every field documented, unknown keys and values
of the wrong kind rejected (naming the field), so that a bad `--set` fails before anything runs.

`task` and `task_params` are passed through to the environment (`rl.task.TaskConfig(**task)` and
`env.default_params(**task_params)`), so scenario keys are checked by the task itself.
"""
from __future__ import annotations

import dataclasses
import json
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a MAPPO run, apart from the seed of the checkpoint being resumed."""

    preset: str = "custom"
    """Name of the curriculum preset this config came from (for records and checkpoints)."""
    seed: int = 0
    """Seed of the initial parameters, environments and all sampling."""
    network: str = "transformer"
    """Network family: 'transformer' (TransfMAPPO) or 'rnn' (MAPPO-RNN, MLP + GRU)."""
    embed_dim: int = 64
    """Transformer token embedding size (also its recurrent hidden size)."""
    n_heads: int = 8
    """Transformer attention heads per block."""
    n_blocks: int = 2
    """Transformer blocks."""
    ff_dim: int = 128
    """Transformer feed-forward width."""
    rnn_hidden_dim: int = 128
    """GRU hidden size of MAPPO-RNN."""
    rnn_mlp_features: tuple = (128,)
    """Widths of the MLP before the GRU in MAPPO-RNN."""

    task: Mapping[str, Any] = field(default_factory=dict)
    """Keyword arguments of `rl.task.TaskConfig` (static scenario: counts, horizon, tracker, ...)."""
    task_params: Mapping[str, Any] = field(default_factory=dict)
    """Keyword overrides of `UTracking.default_params` (traced values: horizon, target_speed,
    reward_kind, ...)."""

    num_envs: int = 2048
    """Environments stepped in parallel (vmapped); agents stay on an inner axis of each."""
    num_steps: int = 128
    """Rollout length per update, in env steps."""
    total_steps: int = 200_000_000
    """Training length in env steps (one env step = all agents of one env acting once)."""
    update_epochs: int = 4
    """PPO epochs over each rollout."""
    num_minibatches: int = 4
    """Minibatches per epoch, split over whole (env, agent) sequences."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_eps: float = 0.2
    """PPO ratio clip."""
    value_clip_eps: float = 0.2
    """Clip of the value change in the clipped value loss (in scaled-return units)."""
    ent_coef: float = 0.01
    """Entropy bonus coefficient of the actor loss."""
    actor_lr: float = 5e-4
    """Adam learning rate of the actor (start value when annealed)."""
    critic_lr: float = 5e-4
    """Adam learning rate of the critic (start value when annealed)."""
    max_grad_norm: float = 0.5
    """Global-norm gradient clip, per network."""
    anneal_lr: bool = True
    """Anneal both learning rates linearly to zero over `total_steps`."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this before GAE and the value loss (returns near unit scale)."""
    stagger_episodes: bool = True
    """Start each env's first episode at a random step of the horizon (`env.stagger`). Otherwise
    every env starts, ends and resets at once, and with rollouts shorter than an episode each update
    sees one phase of it only (the spawn, or only late steps: the 1024-step stages' training error
    cycled with the episode, 400 m to 3000 m, before this)."""

    log_every: int = 10
    """Updates per jitted chunk; one progress line is printed per chunk."""
    checkpoint_every_s: float = 120.0
    """Seconds of wall time between checkpoints (one is always written at the end)."""
    checkpoint_env_state: bool = True
    """Store the environments' state in checkpoints, so a resumed run is identical to an
    uninterrupted one. Off: envs are reset on resume (smaller files, not bit-exact)."""

    @property
    def n_agents(self) -> int:
        """Agents per environment (from `task`)."""
        return int(self.task.get("n_agents", 1))

    @property
    def batch_size(self) -> int:
        """(env, agent) sequences per rollout."""
        return self.num_envs * self.n_agents

    @property
    def steps_per_update(self) -> int:
        """Env steps per update."""
        return self.num_envs * self.num_steps

    @property
    def num_updates(self) -> int:
        """Updates in the whole run (at least one)."""
        return max(1, self.total_steps // self.steps_per_update)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            self.check_field(f.name, getattr(self, f.name))
        object.__setattr__(self, "rnn_mlp_features", tuple(self.rnn_mlp_features))
        object.__setattr__(self, "task", dict(self.task))
        object.__setattr__(self, "task_params", dict(self.task_params))
        if self.batch_size % self.num_minibatches:
            raise ValueError(f"num_envs * n_agents = {self.batch_size} is not divisible by "
                             f"num_minibatches = {self.num_minibatches}")

    @classmethod
    def check_field(cls, name: str, value) -> None:
        """Raise a ValueError naming the field unless `value` is of its default's kind: true/false,
        a whole number (>= 1 for every count, i.e. all but the seed), a number, a string (a known
        network for `network`), a list, or a mapping."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if name not in fields:
            raise ValueError(f"unknown TrainConfig key {name!r}; known: {', '.join(fields)}")
        f = fields[name]
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        if isinstance(default, bool):
            ok, what = isinstance(value, bool), "true or false"
        elif isinstance(default, int):
            low = None if name == "seed" else 1
            ok = (isinstance(value, numbers.Integral) and not isinstance(value, bool)
                  and (low is None or value >= low))
            what = "a whole number" + ("" if low is None else f" >= {low}")
        elif isinstance(default, float):
            ok, what = isinstance(value, numbers.Real) and not isinstance(value, bool), "a number"
        elif isinstance(default, str):
            ok, what = isinstance(value, str), "a string"
            if ok and name == "network":
                from rl.learn.networks import NETWORKS  # imported here only: it brings flax
                ok, what = value in NETWORKS, f"one of {', '.join(NETWORKS)}"
        elif isinstance(default, tuple):
            ok, what = isinstance(value, (tuple, list)), "a list"
        else:
            ok, what = isinstance(value, Mapping), "a JSON object"
        if not ok:
            raise ValueError(f"{name} must be {what}, got {value!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "TrainConfig":
        """Build from a mapping; unknown keys raise a ValueError naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig keys: {unknown}")
        return cls(**values)

    def replace(self, **overrides) -> "TrainConfig":
        """A copy with `overrides`; unknown keys raise a ValueError naming them."""
        return type(self).from_dict({**self.to_dict(), **overrides})

    def to_dict(self) -> dict:
        """Plain-JSON view of every field."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "TrainConfig":
        return cls.from_dict(json.loads(text))
