"""Behaviour cloning with DAgger: a warm start for the fleet policies that needs no GPU.

    python -m rl.learn.imitate --out runs/imitate --minutes 40          # the 2-core CPU preset
    python -m rl.learn.imitate --out runs/imitate --set iterations=400   # any ImitateConfig field

One TransfMAPPO actor (one weight set for every team size) imitates a teacher, a scripted planner
of rl.baselines (`teacher`: the information-seeking `info` by default, or the keep-clear `circle`),
on the fitted surrogate over a mix of scenarios (1v1 to 5v5 and 3v1: the curriculum
presets' tasks and rewards, `rl.learn.presets.STAGES`), on the states the learner itself visits: each
iteration every scenario's envs run `num_steps` steps under the mixture that takes the teacher's
action with probability beta and the student's sampled action otherwise (beta falls linearly from 1
to 0 over `dagger_iterations`, DAgger's schedule, then the student drives alone); the teacher labels
every visited state with its own action (its memory of the mates carried along the student's
trajectory). The actor minimises the cross-entropy to those labels over whole recurrent sequences;
the critic is fitted on the same rollouts to the GAE(lambda) value targets of the scenario's reward,
so that a PPO stage started from the checkpoint (`rl.learn.train --init`) has a value function from its
first update. The gradient of each step is the sum over scenarios (each the mean over its rows).

The run folder holds `checkpoint.msgpack` (an `rl.learn.checkpoint` file: actor and critic with their
Adam states; written every `checkpoint_every_s`, at the end and on SIGTERM / SIGINT; the same
command resumes it, with fresh episodes), `history.jsonl` (one line per iteration and scenario) and, at the end, the learning
curves as a PNG (`--plot`, default docs/learning_imitate.png).
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
import types
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct
from flax.training.train_state import TrainState

from rl.baselines import scripted
from rl.learn import checkpoint
from rl.learn.config import TrainConfig
from rl.learn.curves import plot_curves
from rl.learn.mappo import gae, log_prob
from rl.learn.networks import hidden_dim, make_networks
from rl.learn.presets import BASE, STAGES, get_preset, make_env
from rl.learn.rollout import flat_obs, flatten_agents, replay, rollout
from rl.learn.train import NETWORK_FIELDS, parse_set
from rl.task import heading_models, observations, spaces
from rl.task.actor import Actor
from sim import atomic, cli

CHECKPOINT = "checkpoint.msgpack"
HISTORY = "history.jsonl"
TEACHERS = ("info", "circle")  # the scripted planners worth imitating (rl.baselines)
PANELS = (("agree", "agreement with the teacher"), ("reward", "reward per agent-step"),
          ("tracking_error", "tracking error (m)"), ("collision", "collision rate per step"))


@dataclass(frozen=True)
class ImitateConfig:
    """Everything that defines an imitation run (sized for the 2-core CPU)."""

    scenarios: tuple = ("1v1slow", "1v1_h1024", "2v2", "3v3", "4v4", "5v5", "2v1", "3v1")
    """Curriculum presets (rl.learn.presets.STAGES) whose task and reward each scenario takes."""
    num_envs: int = 16
    """Environments per scenario, stepped in parallel."""
    num_steps: int = 32
    """Steps per env and scenario collected each iteration (one recurrent sequence per agent)."""
    iterations: int = 72
    """Collect-and-fit iterations."""
    epochs: int = 8
    """Gradient steps per iteration, each over all of the iteration's sequences."""
    lr: float = 1e-3
    """Adam learning rate of actor and critic at the start; cosine-annealed to a tenth of it."""
    max_grad_norm: float = 1.0
    """Global-norm gradient clip, per network."""
    dagger_iterations: int = 24
    """Iterations over which the teacher's share of the executed actions falls from 1 to 0."""
    n_particles: int = 500
    """Particles per filter in the scenarios' trackers (the teacher acts on their estimates)."""
    near_weight: float = 4.0
    """Extra weight of a row's cross-entropy when a mate it hears is within `near_distance`: the
    states where the planner keeps clear are rare, and a wrong action there is a collision."""
    near_distance: float = 60.0
    """m: how close a mate makes a state one of those."""
    teacher: str = "info"
    """The scripted planner imitated (rl.baselines.BASELINES): 'info' or 'circle'."""
    seed: int = 0
    """Seed of the parameters, spawns and sampling."""
    checkpoint_every_s: float = 120.0
    """Seconds of wall time between checkpoints."""

    def __post_init__(self):
        object.__setattr__(self, "scenarios", tuple(self.scenarios))
        unknown = [s for s in self.scenarios if s not in STAGES]
        if unknown:
            raise ValueError(f"unknown scenarios {unknown}; valid: {sorted(STAGES)}")
        for name in ("num_envs", "num_steps", "iterations", "epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.teacher not in TEACHERS:
            raise ValueError(f"unknown teacher {self.teacher!r}; valid: {', '.join(TEACHERS)}")
        if self.n_particles < 1 or self.lr <= 0 or self.dagger_iterations < 0 or self.near_weight < 0:
            raise ValueError("n_particles must be at least 1, lr positive, dagger_iterations and "
                             "near_weight at least 0")

    @classmethod
    def from_dict(cls, values: dict) -> "ImitateConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown ImitateConfig keys {unknown}; valid: {sorted(known)}")
        return cls(**values)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def beta(self, iteration: int) -> float:
        """The teacher's share of the executed actions at `iteration` (DAgger's mixture)."""
        if self.dagger_iterations == 0:
            return 0.0
        return max(0.0, 1.0 - iteration / self.dagger_iterations)


def network_config(config: ImitateConfig) -> TrainConfig:
    """The TrainConfig the checkpoint records: the curriculum's network, the n-vs-n task view
    (`assigned`; with one target it is the same as `all`), and the scenarios' particle count."""
    return TrainConfig.from_dict({**{k: BASE[k] for k in BASE if k in NETWORK_FIELDS}, "preset": "imitate",
                                  "seed": config.seed, "checkpoint_env_state": False,
                                  "task": dict(n_agents=5, n_targets=5, target_view="assigned",
                                               n_particles=config.n_particles)})


@struct.dataclass
class Carry:
    """One scenario's envs between iterations."""

    env_state: Any  # [N]
    obs: Any  # Observation [N, A, ...]
    reset: jax.Array  # [B] True where obs is an episode's first
    actor_h: jax.Array  # [B, H]
    critic_h: jax.Array  # [B, H]
    teacher_h: jax.Array  # [N, A, H_teacher]


@struct.dataclass
class Batch:
    """One scenario's iteration, time-major [T, B, ...] (rows env-major, rl.learn.rollout)."""

    obs: Any
    reset: jax.Array
    label: jax.Array  # the teacher's action
    value: jax.Array
    reward: jax.Array
    done: jax.Array
    actor_h0: jax.Array  # [B, H]
    critic_h0: jax.Array


@dataclass(frozen=True)
class DAgger:
    """The collection's behaviour (rl.learn.rollout's hook): each row executes the teacher's action
    with probability `beta`, else a sample of the student; the teacher's label is recorded."""

    teacher: Actor  # a scripted planner (rl.baselines.scripted)
    beta: Any  # the teacher's share of the executed actions

    def split(self, key):
        k_mix, k_act, k_env = jax.random.split(key, 3)
        return (k_mix, k_act), k_env

    def act(self, keys, carry: Carry, logits):
        k_mix, k_act = keys
        label, teacher_h = self.teacher.act(carry.obs, carry.teacher_h, None)
        label = flatten_agents(label)
        student = jax.random.categorical(k_act, logits).astype(jnp.int32)
        return jnp.where(jax.random.uniform(k_mix, student.shape) < self.beta, label, student), (label, teacher_h)

    def finish(self, before: Carry, after: Carry, step):
        label, teacher_h = step.aux
        teacher_h = jnp.where(step.done[:, None, None], 0.0, teacher_h)  # a fresh episode: no memory
        batch = Batch(step.obs, before.reset, label, step.value, flatten_agents(step.reward), step.done_rows,
                      before.actor_h, before.critic_h)
        metrics = {"tracking_error": step.info["tracking_error"].mean(),
                   "collision": step.info["collision"].astype(jnp.float32).mean(),
                   "agree": (jnp.argmax(step.logits, -1) == label).mean(),
                   "reward": step.reward.mean()}
        return after.replace(teacher_h=teacher_h), batch, metrics


class Imitation:
    """The scenarios' envs, the networks and the jitted collect / gradient functions."""

    def __init__(self, config: ImitateConfig, teacher: Actor):
        self.config = config
        self.net_config = network_config(config)
        self.actor, self.critic = make_networks(self.net_config)
        self.hidden = hidden_dim(self.net_config)
        self.teacher = teacher
        self.stages = [get_preset(s).replace(
            task={**get_preset(s).task, "n_particles": config.n_particles, "target_view": "assigned"})
            for s in config.scenarios]
        self.envs = [make_env(stage) for stage in self.stages]
        self.collect = [jax.jit(partial(self._collect, env, params, stage))
                        for (env, params), stage in zip(self.envs, self.stages)]
        self.grads = jax.jit(self._grads)
        # jitted like everything else that runs: op by op, the resets and the init cost a CPU 25 s
        self.resets = [jax.jit(partial(self.reset, env=env, params=params)) for env, params in self.envs]

    def reset(self, key, env, params) -> Carry:
        """Fresh episodes at staggered steps (the phases of an episode in every iteration)."""
        n = self.config.num_envs
        k_reset, k_stagger = jax.random.split(key)
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, n), params)
        obs, state = jax.vmap(env.stagger, in_axes=(0, 0, None))(jax.random.split(k_stagger, n), state, params)
        a = env.config.n_agents
        h = jnp.zeros((n * a, self.hidden))
        return Carry(state, obs, jnp.ones(n * a, bool), h, h, jnp.zeros((n, a, self.teacher.hidden_dim)))

    def init(self, key):
        """(actor, critic, carries) for every scenario."""
        k_actor, k_critic, k_envs = jax.random.split(key, 3)
        carries = [reset(k) for k, reset in zip(jax.random.split(k_envs, len(self.envs)), self.resets)]
        obs = flat_obs(carries[0].obs)
        h = carries[0].actor_h
        actor_params = jax.jit(self.actor.init)(k_actor, h, obs.tokens, obs.token_mask, obs.action_mask,
                                                carries[0].reset)
        critic_params = jax.jit(self.critic.init)(k_critic, h, obs.world_tokens, carries[0].reset)
        c = self.config
        lr = optax.cosine_decay_schedule(c.lr, c.iterations * c.epochs, alpha=0.1)
        tx = optax.chain(optax.clip_by_global_norm(c.max_grad_norm), optax.adam(lr))
        actor = TrainState.create(apply_fn=self.actor.apply, params=actor_params, tx=tx)
        critic = TrainState.create(apply_fn=self.critic.apply, params=critic_params, tx=tx)
        return actor, critic, carries

    def _collect(self, env, params, stage: TrainConfig, actor_params, critic_params, carry: Carry, key, beta):
        """`num_steps` steps of the DAgger mixture: (carry, Batch, metrics of the steps); the value
        targets use the stage's reward scale, discount and lambda, as its PPO stage will."""
        h0 = (carry.actor_h, carry.critic_h)
        carry, batch, last_value, metrics = rollout(
            env, params, partial(self.actor.apply, actor_params), partial(self.critic.apply, critic_params),
            carry, key, self.config.num_steps, DAgger(self.teacher, beta))
        _, targets = gae(batch.reward * stage.reward_scale, batch.value, batch.done, last_value,
                         stage.gamma, stage.gae_lambda)
        batch = batch.replace(value=targets, actor_h0=h0[0], critic_h0=h0[1])
        return carry, batch, jax.tree.map(jnp.mean, metrics)

    def _grads(self, actor_params, critic_params, batch: Batch):
        """Gradients of the cross-entropy to the teacher's labels (rows near a mate weighed up) and
        of the value loss on one scenario's batch (value holds the GAE targets)."""
        obs = batch.obs

        mate = obs.token_mask & (obs.tokens[..., 3 + spaces.AGENT] > 0.5)  # [T, B, E]
        gap = jnp.linalg.norm(obs.tokens[..., 0:2], axis=-1) / observations.KM  # m
        near = jnp.any(mate & (gap < self.config.near_distance), axis=-1)
        weight = 1.0 + self.config.near_weight * near.astype(jnp.float32)

        def actor_loss(p):
            logits = replay(partial(self.actor.apply, p), batch.actor_h0,
                            (obs.tokens, obs.token_mask, obs.action_mask), batch.reset)
            return -(weight * log_prob(logits, batch.label)).sum() / weight.sum()

        def critic_loss(p):
            values = replay(partial(self.critic.apply, p), batch.critic_h0, (obs.world_tokens,), batch.reset)
            return 0.5 * ((values - batch.value) ** 2).mean()

        ce, g_actor = jax.value_and_grad(actor_loss)(actor_params)
        vl, g_critic = jax.value_and_grad(critic_loss)(critic_params)
        return g_actor, g_critic, {"cross_entropy": ce, "value_loss": vl}


def _add(a, b):
    return jax.tree.map(jnp.add, a, b)


@jax.jit
def _apply(actor: TrainState, critic: TrainState, g_actor, g_critic):
    return actor.apply_gradients(grads=g_actor), critic.apply_gradients(grads=g_critic)


def save(path: str, actor, critic, key, iteration: int, net_config: TrainConfig, meta: dict) -> None:
    """An rl.learn.checkpoint file (no env state) that rl.learn.train --init and rl.learn.policy.Policy read."""
    state = types.SimpleNamespace(actor=actor, critic=critic, key=key, update=jnp.asarray(iteration, jnp.int32))
    checkpoint.save(path, state, net_config, meta)


def imitate(config: ImitateConfig, out: str, teacher: Actor,
            minutes: float | None = None, plot: str | None = None, quiet: bool = False,
            init: str | None = None):
    """Run (or resume) the imitation in folder `out`, a fresh one from the weights of the
    checkpoint `init` if given; returns (actor params, history)."""
    start = time.time()
    say = (lambda s: None) if quiet else (lambda s: print(s, flush=True))
    run = Imitation(config, teacher)
    key = jax.random.PRNGKey(config.seed)
    key, k_init = jax.random.split(key)
    actor, critic, carries = run.init(k_init)
    ckpt_path, history_path = os.path.join(out, CHECKPOINT), os.path.join(out, HISTORY)
    iteration, meta, history = 0, {"imitate": config.to_dict()}, []
    if os.path.exists(ckpt_path):
        ckpt = checkpoint.load(ckpt_path)
        if ckpt.meta.get("imitate") != json.loads(json.dumps(config.to_dict())) or ckpt.meta.get("init") != init:
            raise checkpoint.CheckpointError(f"{ckpt_path} was written by another imitation config; "
                                             f"use another --out or the same settings")
        actor = checkpoint.restore_part(ckpt, "actor", actor)
        critic = checkpoint.restore_part(ckpt, "critic", critic)
        key = jnp.asarray(ckpt.state["key"], jnp.uint32)
        iteration, meta = ckpt.update, ckpt.meta
        if os.path.exists(history_path):
            with open(history_path) as f:
                history = [json.loads(line) for line in f if line.strip()]
            history = [h for h in history if h["iteration"] < iteration]
        say(f"imitate: resuming {ckpt_path} at iteration {iteration}")
    elif init:
        ckpt = checkpoint.load(init)
        actor = actor.replace(params=checkpoint.restore_params(ckpt, "actor", actor.params))
        # a shipped actor-only file (policies/fleet.msgpack) starts a fresh critic, fitted on the way
        if "critic" in ckpt.state:
            critic = critic.replace(params=checkpoint.restore_params(ckpt, "critic", critic.params))
        meta["init"] = init
        say(f"imitate: starting from the weights of {init}" + ("" if "critic" in ckpt.state else " (actor only: a fresh critic)"))
    wall0 = meta.get("wall_s", 0.0)
    say(f"imitate: {len(config.scenarios)} scenarios ({', '.join(config.scenarios)}) x {config.num_envs} envs x "
        f"{config.num_steps} steps per iteration, {config.iterations} iterations, teacher share 1 -> 0 "
        f"over {config.dagger_iterations}, {config.n_particles} particles, on {jax.default_backend()}")
    last_save, chunk_s = time.time(), 0.0
    os.makedirs(out, exist_ok=True)

    def checkpoint_now():
        meta["wall_s"] = wall0 + time.time() - start
        save(ckpt_path, actor, critic, key, iteration, run.net_config, meta)
        atomic.write_bytes(history_path, "".join(json.dumps(h) + "\n" for h in history).encode())

    with cli.stop_on_signal() as stop:  # a signal: finish the iteration, checkpoint, exit
        while iteration < config.iterations and stop.signal is None:
            if minutes is not None and time.time() + chunk_s > start + 60.0 * minutes:
                say(f"imitate: --minutes {minutes:g} reached")
                break
            t0 = time.time()
            key, k_iter = jax.random.split(key)
            beta = config.beta(iteration)
            batches, rows = [], []
            for s, k in enumerate(jax.random.split(k_iter, len(run.envs))):
                carries[s], batch, metrics = run.collect[s](actor.params, critic.params, carries[s], k, beta)
                batches.append(batch)
                rows.append({k2: float(v) for k2, v in metrics.items()})
            for _ in range(config.epochs):
                g_actor = g_critic = None
                losses = []
                for batch in batches:
                    ga, gc, info = run.grads(actor.params, critic.params, batch)
                    g_actor = ga if g_actor is None else _add(g_actor, ga)
                    g_critic = gc if g_critic is None else _add(g_critic, gc)
                    losses.append(info)
                actor, critic = _apply(actor, critic, g_actor, g_critic)
            iteration += 1
            wall = wall0 + time.time() - start
            for name, row, loss in zip(config.scenarios, rows, losses):
                history.append({"iteration": iteration, "scenario": name, "beta": beta,
                                "env_steps": iteration * config.num_envs * config.num_steps,
                                "wall_s": round(wall, 2), **row,
                                **{k2: float(v) for k2, v in loss.items()}})
            chunk_s = time.time() - t0 if iteration > 1 else 0.0
            say(f"iteration {iteration}/{config.iterations}  teacher share {beta:.2f}  {time.time() - t0:.1f} s  "
                + "  ".join(f"{n}: agree {r['agree']:.2f} err {r['tracking_error']:.0f} m coll {r['collision']:.4f}"
                            for n, r in zip(config.scenarios, rows)))
            if time.time() - last_save > config.checkpoint_every_s:
                checkpoint_now()
                last_save = time.time()
    checkpoint_now()
    if plot and history:
        plot_curves(plot, history, PANELS, f"rl.learn.imitate: DAgger from the {config.teacher} planner, {iteration} iterations "
                    f"of {config.num_envs} envs x {config.num_steps} steps per scenario", group="scenario")
    say(f"imitate: iteration {iteration}, checkpoint {ckpt_path}" + (f", curves {plot}" if plot and history else ""))
    if stop.signal is not None:
        raise SystemExit(128 + stop.signal)
    return actor.params, history


def main(argv=None):
    p = cli.ArgumentParser(prog="python -m rl.learn.imitate", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="runs/imitate", type=cli.folder, help="run folder (resumed if it holds a checkpoint)")
    p.add_argument("--minutes", type=cli.positive_float, help="stop (with a checkpoint) after this wall time")
    p.add_argument("--init", help="start from this checkpoint's actor and critic (e.g. an earlier imitation)")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="ImitateConfig fields, value as JSON: " + ", ".join(f.name for f in dataclasses.fields(ImitateConfig)))
    p.add_argument("--plot", default="docs/learning_imitate.png", help="learning curves PNG ('' to skip)")
    args = p.parse_args(argv)
    try:
        config = ImitateConfig.from_dict(parse_set(args.set))
    except (ValueError, TypeError) as e:
        p.error(str(e))
    try:
        imitate(config, args.out, scripted(config.teacher), args.minutes, args.plot or None, init=args.init)
    except (checkpoint.CheckpointError, heading_models.HeadingModelsError) as e:
        # a corrupt checkpoint, one of other settings, a coefficients file that cannot be used
        p.error(str(e))


if __name__ == "__main__":
    main()
