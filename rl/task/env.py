"""UTracking: decentralised range-only tracking of targets by a team of LRAUVs (docs/task.md).

Written once for every world: spawn, target motion, acoustics, trackers, observations, rewards
and metrics live in `rl/task/`; the only world-specific call is `dynamics.init/kinematics/step`
(`rl.task.worlds.surrogate.SurrogateDynamics`, or the MJX world `rl.task.worlds.mjx`), and the
targets' rudders come from a `rl.task.targets.TargetMotion` (TaskConfig.target_motion). Pure JAX;
one environment per call, agents on the leading axis; vmap over environments.

Timing of a step: agents ping the targets at the step's start (ranges from the start positions),
every vehicle moves for `step_s`, and at the end the agents broadcast their position, heading and
ranges (the heading is ours, not the paper's: an LRAUV's state message carries it, and without it
an agent cannot tell a mate's course until it has two fixes; docs/task.md);
each agent's trackers take its own and the received ranges and estimate the targets' positions at
the step's end, which is what the observation and the metrics use.

Auto-reset: on the last step of an episode (`done`) the returned state and observation are those of
a fresh episode. The fresh start is cheap and computed every step (spawn of a few entities, world
init, flags), then selected leaf by leaf; the trackers' big buffers (particles) are never copied or
re-drawn: the reset only clears their "track exists" flags, and a filter without a track builds
itself from its first range inside the normal update (whose ring proposal is computed every step
anyway, for re-initialisation).

`stagger` moves a fresh state to a random step of its episode: learners start their envs that way,
so that rollouts shorter than the horizon see every phase of an episode in every update.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from rl.task import acoustics, clearance, constant_turn, heading_models, observations, rewards, spaces, targets
from rl.task.defaults import PARAM_DEFAULTS
from rl.task.dynamics import Dynamics
from rl.task.spawn import spawn
from rl.task.trackers import TRACK_FIELDS, make_tracker
from rl.task.trackers.particle_filter import FILTERS

REWARD_KINDS = {"tracking": rewards.TRACKING, "follow": rewards.FOLLOW}
# How the targets move (TaskConfig.target_motion): each a `rl.task.targets.TargetMotion`.
TARGET_MOTIONS = {"turns": targets.TURNS, "constant_turn": constant_turn.CONSTANT_TURN}
TARGET_VIEWS = ("all", "assigned")


@dataclass(frozen=True)
class TaskConfig:
    """Static (shape-determining) settings; changing one recompiles."""

    n_agents: int = 1
    n_targets: int = 1
    # The paper's 5000. Training runs 2000 (rl.learn.presets.TRAIN_PARTICLES): as accurate on average
    # (tests/test_trackers.py::test_particle_count), but the eval's lost targets are in the tails,
    # where 5000 lose fewer (3v3, 50 episodes: P(lose) 7.3 -> 2.7 % in MJX; BENCHMARKS.md, "Tracker").
    n_particles: int = 5000
    tracker: str = "pf"  # 'pf' | 'ls'
    # The particle filter (rl.task.trackers.particle_filter.FILTERS): 'ours' (the targets' turns on
    # their schedule, the particles' spatial median, lost pings weighed: a ping known to be lost is
    # evidence that the target is out of range, which pulls back a track that has lost its target;
    # docs/tracker.md) or 'paper' (its motion model, the mean, lost pings ignored), for reference.
    pf_filter: str = "ours"
    # Which targets an agent's observation shows: 'all' (the paper) or 'assigned' (only its own, target
    # i mod T for agent i; observations.visible_targets), so that n-vs-n teams need not learn to split
    # the targets among themselves. Trackers, critic and rewards are the same in both.
    target_view: str = "all"
    target_motion: str = "turns"  # one of TARGET_MOTIONS
    step_s: float = 30.0
    agent_prop: float = 30.0  # rad/s


@struct.dataclass
class TaskParams:
    """Traced settings (vmappable, no recompilation). Build with `UTracking.default_params`."""

    dyn: Any  # world-specific dynamics parameters
    speed_coef: jax.Array  # speed law v = coef*prop + intercept, to pick the targets' prop
    speed_intercept: jax.Array
    heading_gain: jax.Array  # rad of turn per rad of a held rudder per step of the agents (their own motion model)
    # the fitted heading models at the task's step length: the targets' turn law, which the particle
    # filter predicts their manoeuvres with (target_turn_gain), read at their speed of each episode
    turn_table: heading_models.HeadingTable
    horizon: jax.Array  # int32 steps per episode
    target_speed: jax.Array  # fraction of the agents' speed
    motion: Any  # the target motion's parameters (its default_params; overridden by their field names)
    reward_kind: jax.Array  # int32: rewards.TRACKING | rewards.FOLLOW
    follow_radius: jax.Array  # m (the paper: 50, or 100 for fast targets)
    d_safe: jax.Array  # m: a pair closer than this at any instant is a collision (the metric)
    keep_clear: jax.Array  # m: closer than this, the reward is -collision_penalty (the paper: = d_safe)
    collision_penalty: jax.Array  # the paper: 1
    lost_distance: jax.Array  # m: a target is lost when its tracking error is above this
    proximity_weight: jax.Array  # training term (rewards.proximity_score); the paper's rewards: 0
    proximity_near: jax.Array  # m: the term is its whole weight with the nearest agent this close...
    proximity_far: jax.Array  # m: ...and 0 from this far on
    range_sigma: jax.Array
    range_loss: jax.Array
    range_max: jax.Array
    comm_loss: jax.Array
    comm_max: jax.Array
    spawn_min: jax.Array
    spawn_max: jax.Array
    depth_min: jax.Array
    depth_max: jax.Array


@struct.dataclass
class TaskState:
    dyn: Any  # world state
    tracker: Any  # tracker state (big)
    motion: Any  # the target motion's state
    target_z: jax.Array  # [T] the targets' (known) height, -depth
    est: jax.Array  # [A, T, 3] each agent's estimate of each target
    est_ok: jax.Array  # [A, T] bool
    # [A, T, TRACK_FIELDS] each track beyond its point: [var_x, var_y, cov_xy] (m^2), [v_x, v_y] (m/s)
    est_track: jax.Array
    comm_pos: jax.Array  # [A, A, 3] last received position of agent k at agent i
    comm_heading: jax.Array  # [A, A] last received heading of agent k at agent i (broadcast with the position)
    comm_ok: jax.Array  # [A, A] bool
    # [A, A, clearance.MATE_FIELDS] agent i's memory of agent k (fix in the world frame): what its
    # clearance features forecast from (the diagonal is unused)
    mates: jax.Array
    last_action: jax.Array  # [A] int32
    system_error: jax.Array  # [T] tracking error of the agent nearest each target
    t: jax.Array  # int32 steps since the episode start


class UTracking:
    def __init__(self, config: TaskConfig, dynamics: Dynamics):
        if config.n_agents < 1 or config.n_targets < 1:
            raise ValueError("UTracking needs at least one agent and one target")
        if config.target_view not in TARGET_VIEWS:
            raise ValueError(f"unknown target_view {config.target_view!r}; valid: {', '.join(TARGET_VIEWS)}")
        if config.pf_filter not in FILTERS:
            raise ValueError(f"unknown pf_filter {config.pf_filter!r}; valid: {', '.join(FILTERS)}")
        if config.target_motion not in TARGET_MOTIONS:
            raise ValueError(f"unknown target_motion {config.target_motion!r}; valid: {', '.join(TARGET_MOTIONS)}")
        self.config = config
        self.dynamics = dynamics
        self.target_motion = TARGET_MOTIONS[config.target_motion]
        self.filter = FILTERS[config.pf_filter]
        self.tracker = make_tracker(config.tracker, config.n_particles, self.filter.motion, self.filter.estimate)

    @property
    def n_entities(self) -> int:
        return self.config.n_agents + self.config.n_targets

    def default_params(self, dyn_params: Any = None, models_path: str | None = None,
                       **overrides) -> TaskParams:
        """Paper defaults. `target_speed` may be a fraction or a preset name ('fast', ...);
        `reward_kind` an int or 'tracking'/'follow'; the target motion's parameters by their own
        names (e.g. `interval_min` of the turns). The speed law comes from the coefficients file."""
        if isinstance(overrides.get("target_speed"), str):
            overrides["target_speed"] = targets.SPEED_PRESETS[overrides["target_speed"]]
        if isinstance(overrides.get("reward_kind"), str):
            overrides["reward_kind"] = REWARD_KINDS[overrides["reward_kind"]]
        motion = self.target_motion.default_params()
        motion_fields = {f.name for f in fields(motion)}
        unknown = set(overrides) - set(PARAM_DEFAULTS) - motion_fields
        if unknown:
            raise ValueError(f"unknown TaskParams fields {sorted(unknown)}")
        motion = motion.replace(**{k: jnp.asarray(overrides[k], getattr(motion, k).dtype)
                                   for k in motion_fields & set(overrides)})
        models = heading_models.load(models_path)
        if dyn_params is None:
            dyn_params = self.dynamics.default_params()
        values = {k: jnp.asarray(overrides.get(k, v), dt) for k, (v, dt) in PARAM_DEFAULTS.items()}
        values["motion"] = motion
        table = heading_models.table_for(heading_models.to_params(models), self.config.step_s)
        gain = heading_models.whole_turn(table, jnp.float32(self.config.agent_prop))  # a rudder held
        return TaskParams(dyn=dyn_params, speed_coef=jnp.float32(models["speed"]["coef"]),
                          speed_intercept=jnp.float32(models["speed"]["intercept"]),
                          heading_gain=jnp.float32(gain), turn_table=table, **values)

    # -- helpers -----------------------------------------------------------------------------

    def _agent_speed(self, params: TaskParams):
        """The agents' speed (m/s): the speed law at agent_prop."""
        return params.speed_coef * self.config.agent_prop + params.speed_intercept

    def _target_prop(self, params: TaskParams):
        """The targets' propeller speed: the speed law's inverse at their speed."""
        return (params.target_speed * self._agent_speed(params) - params.speed_intercept) / params.speed_coef

    def _props(self, params: TaskParams):
        """Propeller speeds [A+T]: agents at agent_prop, targets at the speed law's inverse."""
        cfg = self.config
        return jnp.concatenate([jnp.full(cfg.n_agents, cfg.agent_prop, jnp.float32),
                                jnp.full(cfg.n_targets, self._target_prop(params), jnp.float32)])

    def target_turn_gain(self, params: TaskParams):
        """The targets' turn law as the particle filter takes it: rad of heading per rad of rudder per
        m/s of speed, the fitted models' whole turn (a + a': a one-step rudder's turn over its step and
        the next) at the targets' propeller speed over their speed (a particle turns by this * its
        speed * its rudder on its step: the gain grows about in proportion to the speed near it). A
        still target's is the slowest vehicle's of the table."""
        v = params.target_speed * self._agent_speed(params)
        coef = heading_models.whole_turn(params.turn_table, self._target_prop(params))
        floor = params.turn_table.props[0] * params.speed_coef + params.speed_intercept
        return coef / jnp.maximum(v, floor)

    def _errors(self, pos, est, est_ok):
        """Per-target metrics from true positions [V,3] and estimates: (all_pairs [A,T],
        nearest_distance [T], tracking_error [T]). An agent without a track counts its own
        position as its guess."""
        n_agents = self.config.n_agents
        all_pairs = acoustics.pairwise_distance(pos[:n_agents], pos[n_agents:])
        err = jnp.where(est_ok, jnp.linalg.norm(est - pos[None, n_agents:], axis=-1), all_pairs)
        nearest = jnp.argmin(all_pairs, axis=0)
        cols = jnp.arange(self.config.n_targets)
        return all_pairs, all_pairs[nearest, cols], err[nearest, cols]

    def _remember(self, mates, received, pos, heading, params: TaskParams):
        """Each agent's memory of its mates after this step's broadcast (`received` [A, A])."""
        n_agents = self.config.n_agents
        seen_pos = jnp.broadcast_to(pos[None, :n_agents, :2], (n_agents, n_agents, 2))
        seen_head = jnp.broadcast_to(heading[None, :n_agents], (n_agents, n_agents))
        update = lambda m, r, p, h: clearance.update_memory(m, r, p, h, params.heading_gain)  # noqa: E731
        return jax.vmap(update)(mates, received, seen_pos, seen_head)

    def _clearance(self, state: TaskState, kin, params: TaskParams):
        """[A, 2, N_ACTIONS] each agent's forecast clearance (m, worst case and likeliest) of each
        action, from its memory of its mates; `observations.CLEARANCE_CAP` without mates."""
        n_agents = self.config.n_agents
        if n_agents == 1:
            return jnp.full((1, 2, spaces.N_ACTIONS), observations.CLEARANCE_CAP, jnp.float32)
        oth = observations.others_index(n_agents)
        mates = state.mates[np.arange(n_agents)[:, None], oth]  # [A, A-1, F]
        rel = mates[..., 0:2] - kin.pos[:n_agents, None, 0:2]
        mates = mates.at[..., 0:2].set(rel)
        speed = self._agent_speed(params)
        plan = lambda h, m: jnp.stack(clearance.action_clearance(  # noqa: E731
            h, m, params.heading_gain, speed, self.config.step_s, observations.CLEARANCE_CAP))
        return jax.vmap(plan)(kin.heading[:n_agents], mates)

    def _fresh(self, key, params: TaskParams, tracker_state) -> TaskState:
        cfg = self.config
        k_spawn, k_dyn, k_motion, k_comm = jax.random.split(key, 4)
        pos, heading = spawn(k_spawn, cfg.n_agents, cfg.n_targets, params.spawn_min,
                             params.spawn_max, params.depth_min, params.depth_max)
        v = params.speed_coef * self._props(params) + params.speed_intercept
        dyn = self.dynamics.init(k_dyn, pos, heading, v, params.dyn)
        kin = self.dynamics.kinematics(dyn)
        motion = self.target_motion.start(k_motion, cfg.n_targets, params.motion)
        # The start positions are broadcast once before the first step (with link losses).
        received = acoustics.links(k_comm, kin.pos[:cfg.n_agents], params.comm_loss, params.comm_max)
        est = jnp.zeros((cfg.n_agents, cfg.n_targets, 3))
        est_ok = jnp.zeros((cfg.n_agents, cfg.n_targets), bool)
        est_track = jnp.zeros((cfg.n_agents, cfg.n_targets, TRACK_FIELDS))
        _, _, system_error = self._errors(kin.pos, est, est_ok)
        return TaskState(dyn=dyn, tracker=tracker_state, motion=motion,
                         target_z=kin.pos[cfg.n_agents:, 2], est=est, est_ok=est_ok,
                         est_track=est_track, comm_pos=jnp.where(received[..., None], kin.pos[None, :cfg.n_agents], 0.0),
                         comm_heading=jnp.where(received, kin.heading[None, :cfg.n_agents], 0.0),
                         comm_ok=received,
                         mates=self._remember(jnp.zeros((cfg.n_agents, cfg.n_agents, clearance.MATE_FIELDS)),
                                              received, kin.pos, kin.heading, params),
                         last_action=jnp.full(cfg.n_agents, 2, jnp.int32),
                         system_error=system_error, t=jnp.int32(0))

    def _observe(self, state: TaskState, params: TaskParams) -> spaces.Observation:
        cfg = self.config
        n_agents = cfg.n_agents
        kin = self.dynamics.kinematics(state.dyn)
        shown = state.est_ok
        if cfg.target_view == "assigned":  # the other targets' tokens read as "no track"
            shown = shown & observations.visible_targets(n_agents, cfg.n_targets)
        tokens, token_mask = observations.actor_tokens(
            kin.pos[:n_agents], kin.heading[:n_agents], state.last_action, state.comm_pos,
            state.comm_heading, state.comm_ok, state.est, shown, state.target_z,
            self._clearance(state, kin, params), state.est_track)
        time_left = 1.0 - state.t.astype(jnp.float32) / params.horizon.astype(jnp.float32)
        world = observations.world_tokens(kin.pos, kin.vel, kin.heading, n_agents,
                                          state.system_error, time_left)
        return spaces.Observation(tokens=tokens, token_mask=token_mask,
                                  action_mask=observations.action_mask(state.last_action),
                                  world_tokens=world)

    # -- API ---------------------------------------------------------------------------------

    def reset(self, key, params: TaskParams):
        cfg = self.config
        state = self._fresh(key, params, self.tracker.init(cfg.n_agents, cfg.n_targets))
        return self._observe(state, params), state

    def stagger(self, key, state: TaskState, params: TaskParams):
        """(obs, state) of a fresh `state` moved to a uniformly random step of the horizon, so its
        episode ends early: learners start their envs this way to spread the episodes' phases."""
        state = state.replace(t=jax.random.randint(key, (), 0, params.horizon, jnp.int32))
        return self._observe(state, params), state

    def step(self, key, state: TaskState, actions, params: TaskParams):
        """actions [A] int32 (indices of spaces.RUDDER_ACTIONS; a disallowed one is moved to the
        nearest allowed). Returns obs, state, reward [A], done [], info (per-step metrics)."""
        cfg = self.config
        n_agents = cfg.n_agents
        k_tgt, k_rng, k_dyn, k_comm, k_trk, k_reset = jax.random.split(key, 6)
        actions = jnp.clip(jnp.asarray(actions, jnp.int32), state.last_action - 1,
                           state.last_action + 1)
        actions = jnp.clip(actions, 0, spaces.N_ACTIONS - 1)
        target_rudder, motion = self.target_motion.step(k_tgt, state.motion, params.motion)
        rudder = jnp.concatenate([jnp.asarray(spaces.RUDDER_ACTIONS, jnp.float32)[actions],
                                  target_rudder])

        start = self.dynamics.kinematics(state.dyn)
        ranges, range_ok = acoustics.ranges(k_rng, start.pos[:n_agents], start.pos[n_agents:],
                                            params.range_sigma, params.range_loss, params.range_max)
        dyn, trace = self.dynamics.step(k_dyn, state.dyn, rudder, self._props(params), cfg.step_s,
                                        n_agents, params.dyn)
        end = trace.end
        received = acoustics.links(k_comm, end.pos[:n_agents], params.comm_loss, params.comm_max)
        mask, missed = acoustics.heard(received, range_ok)
        silence = (missed, params.range_loss, params.range_max) if self.filter.weigh_lost_pings else None
        tracker_state, est, est_ok, est_track = self.tracker.update(
            k_trk, state.tracker, start.pos[:n_agents], ranges, mask, state.target_z, cfg.step_s,
            silence, params.range_sigma, self.target_turn_gain(params),
            self.target_motion.schedule(params.motion))

        all_pairs, nearest, error = self._errors(end.pos, est, est_ok)
        follow = nearest <= params.follow_radius
        reward = rewards.team_reward(params.reward_kind, error, nearest, params.follow_radius,
                                     trace.min_agent_distance_per_agent, params.keep_clear,
                                     params.collision_penalty,
                                     (params.proximity_weight, params.proximity_near, params.proximity_far))
        info = dict(tracking_error=error, nearest_distance=nearest, all_pairs_distance=all_pairs,
                    min_agent_distance=trace.min_agent_distance,
                    collision=trace.min_agent_distance < params.d_safe,
                    lost=error > params.lost_distance, follow=follow)
        t = state.t + 1
        done = t >= params.horizon

        stepped = TaskState(dyn=dyn, tracker=tracker_state, motion=motion,
                            target_z=state.target_z, est=est, est_ok=est_ok, est_track=est_track,
                            comm_pos=jnp.where(received[..., None], end.pos[None, :n_agents], 0.0),
                            comm_heading=jnp.where(received, end.heading[None, :n_agents], 0.0),
                            comm_ok=received,
                            mates=self._remember(state.mates, received, end.pos, end.heading, params),
                            last_action=actions, system_error=error, t=t)
        fresh = self._fresh(k_reset, params, self.tracker.reset(tracker_state, done))
        # Select leaf by leaf; the tracker's buffers are passed through (only flags were reset).
        new = jax.tree.map(lambda a, b: jnp.where(done, a, b),
                           fresh.replace(tracker=None), stepped.replace(tracker=None))
        new = new.replace(tracker=fresh.tracker)
        return self._observe(new, params), new, reward, done, info
