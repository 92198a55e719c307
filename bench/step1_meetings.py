"""The circle's meetings at the step after the spawn: could the pair still have parted from there?

Most of the circle's spawn collisions in 5v5 have their first contact in step 1, the step after
the spawn (BENCHMARKS.md "Session 17"). At step 1 an agent has two fixes of each mate, so it knows
its course, but not which of the three first actions it took. This runs the circle for the first
three steps of `--episodes` fresh spawns in the surrogate world (the spawns of
bench/spawn_collisions.py for the same seed), and for each spawn whose first contact is in step 1
takes the pair that met (the closest pair along the step's arcs, flown with the actions they took)
and the best pair of two-step rudder plans from their state at step 1 (each from its own rudder,
one notch of change per step; bench/collision_floor.py's plans and arcs, both agents knowing
everything): a pair is partable from step 1 when those plans keep d_safe.

    python bench/step1_meetings.py [--config 5v5] [--episodes 1000] [--seed 2] [--particles 50] [--out F]

Prints how many step-1 meetings were partable from step 1, and per meeting the gap at step 1, the
best joint clearance and the first and second actions the two took. Partable meetings are the
planner's (each agent chose alone, without knowing the other's first action); the others were
made at the spawn's step.
"""
from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from collision_floor import best_clearance, plan_paths, rudder_plans  # noqa: E402
from eval.baselines import CIRCLE, HIDDEN_DIM, circle_act  # noqa: E402
from eval.configs import CONFIGS, get_team_config  # noqa: E402
from eval.gazebo_like import agent_speed, heading_gain, make_dynamics  # noqa: E402
from eval.runner import make_env, seed_keys  # noqa: E402
from rl import atomic, spaces  # noqa: E402

STEPS = 3  # the spawn's step, the step after it, and one more (the meeting's step is within them)


def first_steps(config: str, episodes: int, seed: int, particles: int):
    """The circle's first STEPS steps of the surrogate world on eval.runner.rollout's keys for
    `seed` (one device): positions [S, N, A, 2] and headings [S, N, A] at each step's start, the
    actions taken [S, N, A] and whether some pair collided in each step [S, N]."""
    cfg = CONFIGS[config]
    env, params = make_env(cfg, make_dynamics("surrogate"), n_particles=particles)
    act = circle_act(heading_gain(), agent_speed(), CIRCLE)
    k_reset, k_run = seed_keys(seed)

    @jax.jit
    def run(k_reset, k_run):
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, episodes), params)
        hidden = jnp.zeros(obs.tokens.shape[:2] + (HIDDEN_DIM,))

        def step(carry, key):
            obs, state, hidden = carry
            k_act, k_env = jax.random.split(key)
            kin = jax.vmap(env.dynamics.kinematics)(state.dyn)
            action, hidden = act(obs, hidden, k_act)
            obs, state, _, _, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(k_env, episodes), state, action, params)
            return (obs, state, hidden), (kin.pos[:, :cfg.n_agents, :2], kin.heading[:, :cfg.n_agents], action,
                                          info["collision"])

        return jax.lax.scan(step, (obs, state, hidden), jax.random.split(k_run, STEPS))[1]

    return tuple(np.asarray(x) for x in run(k_reset, k_run)), float(params.d_safe)


def step1_meetings(config: str, episodes: int, seed: int, particles: int) -> dict:
    (pos, head, action, collided), d_safe = first_steps(config, episodes, seed, particles)
    gain, speed = heading_gain(), agent_speed()
    rudder = np.asarray(spaces.RUDDER_ACTIONS)
    n_agents = pos.shape[2]
    meetings = []
    for e in np.flatnonzero(~collided[0] & collided[1]):
        # the pair that met: the closest along step 1's arcs, each flying the action it took
        paths = [np.asarray(plan_paths(jnp.asarray(pos[1, e, i]), head[1, e, i],
                                       jnp.asarray([[rudder[action[1, e, i]]]]), gain, speed))[0]
                 for i in range(n_agents)]
        gap = {(i, j): np.linalg.norm(paths[i] - paths[j], axis=-1).min()
               for i in range(n_agents) for j in range(i + 1, n_agents)}
        i, j = min(gap, key=gap.get)
        best = float(best_clearance(jnp.asarray(pos[1, e, i]), head[1, e, i], jnp.asarray(pos[1, e, j]),
                                    head[1, e, j], jnp.asarray(rudder_plans(2, int(action[0, e, i]))), gain,
                                    speed, jnp.asarray(rudder_plans(2, int(action[0, e, j])))))
        meetings.append(dict(episode=int(e), pair=[int(i), int(j)],
                             gap_at_step1=float(np.linalg.norm(pos[1, e, i] - pos[1, e, j])),
                             closest_flown=float(gap[i, j]),
                             spawn_gap=float(np.linalg.norm(pos[0, e, i] - pos[0, e, j])),
                             best_joint_clearance=best, partable=best >= d_safe,
                             actions=[[int(action[k, e, i]) for k in (0, 1)], [int(action[k, e, j]) for k in (0, 1)]]))
    return dict(config=config, episodes=episodes, seed=seed, particles=particles, d_safe=d_safe,
                spawns_meeting=int(collided.any(axis=0).sum()), step1_meetings=len(meetings),
                partable=sum(m["partable"] for m in meetings), meetings=meetings)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="5v5", help="an eval config with teammates")
    ap.add_argument("--episodes", type=int, default=1000, help="fresh spawns")
    ap.add_argument("--seed", type=int, default=2, help="seed of the spawns (the eval's is 0)")
    ap.add_argument("--particles", type=int, default=50, help="particles per filter (only the orbit preference uses them)")
    ap.add_argument("--out", help="write the result as JSON here")
    args = ap.parse_args(argv)
    try:
        get_team_config(args.config)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    if args.episodes < 1 or args.particles < 1:
        raise SystemExit(f"error: --episodes and --particles must be at least 1, got {args.episodes} and {args.particles}")
    r = step1_meetings(args.config, args.episodes, args.seed, args.particles)
    print(f"{r['config']}, {r['episodes']} spawns of seed {r['seed']}: {r['spawns_meeting']} meet in the first "
          f"{STEPS} steps, {r['step1_meetings']} first in step 1, of which {r['partable']} were partable from "
          f"step 1 (the best joint plans keep {r['d_safe']:g} m)")
    for m in r["meetings"]:
        print(f"  episode {m['episode']} pair {tuple(m['pair'])}: {m['spawn_gap']:.1f} m at the spawn, "
              f"{m['gap_at_step1']:.1f} m at step 1, best joint clearance {m['best_joint_clearance']:.1f} m; "
              f"actions {m['actions'][0]} / {m['actions'][1]}")
    if args.out:
        atomic.write_json(args.out, r)


if __name__ == "__main__":
    main()
