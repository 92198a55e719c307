"""The collision floor of the paper's spawn: in how many episodes can no pair of agents keep clear?

The paper spawns every pair of entities 50-200 m apart with random headings, and the rudder moves one
notch (0.12 rad) per 30 s step from amidships, so two agents spawned close and heading at each
other may be unable to pass 10 m apart whatever they do. For each pair of agents of the task's own
spawns (`UTracking.reset`, the eval's keys for the seed), every pair of rudder plans over the first
`HORIZON` steps (one notch of change per step, all 3^HORIZON plans each) is flown with the fitted
heading model (constant-rate arcs at the speed law's speed, as the surrogate world), and the pair
is unavoidable when even the jointly best plans come closer than d_safe. Both agents are assumed to
know everything and to cooperate, and every other agent is ignored, so the share of episodes with
an unavoidable pair is a lower bound on P(collision) for any policy in the surrogate world (in MJX
a turn also depends on the previous rudder and comes late within the step, BENCHMARKS.md "What the
linear model misses").

    python bench/collision_floor.py [--episodes 50] [--seed 0] [--configs 3v1,3v3,5v5] [--out F]

Prints per config the floor on the eval's episodes (and which episodes), and on `--many` more.
"""
from __future__ import annotations

import argparse
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from eval.configs import get_config, get_team_config
from eval.runner import make_env, seed_keys
from rl.baselines import agent_speed, heading_gain
from rl.task import TaskConfig, spaces
from rl.task.clearance import arc  # the keep-clear planner's own motion model
from rl.task.worlds.surrogate import SurrogateDynamics
from sim import atomic

HORIZON = 3  # steps: by the third, full rudder is reachable (a collision within it under every plan
# pair is unavoidable, so the floor is a lower bound whatever comes after)
SAMPLES = 15  # points per step at which the pair's distance is checked (2 m apart at 1 m/s)
CHUNK = 1000  # pairs flown at once (each is 25 x 25 plans x 45 points)


def rudder_plans(horizon: int = HORIZON, start: int = spaces.N_ACTIONS // 2) -> np.ndarray:
    """[P, horizon] rudder angles (rad): from the notch `start` (amidships at the spawn), one notch
    of change per step (the 3^horizon change sequences, those that the end stops make equal counted
    once)."""
    plans = []
    for changes in itertools.product((-1, 0, 1), repeat=horizon):
        notch = start + np.cumsum(changes)
        plans.append(np.asarray(spaces.RUDDER_ACTIONS)[np.clip(notch, 0, spaces.N_ACTIONS - 1)])
    return np.unique(np.asarray(plans), axis=0)


def plan_paths(pos, heading, plans, gain, speed):
    """Points along each plan, on the circle baseline's arcs: pos [2], heading [] ->
    [P, horizon * SAMPLES, 2] (m)."""
    s = jnp.arange(1, SAMPLES + 1) / SAMPLES
    points, psi, here = [], jnp.full(plans.shape[0], heading), jnp.broadcast_to(pos, (plans.shape[0], 2))
    for k in range(plans.shape[1]):
        dpsi = gain * plans[:, k]
        step = here[:, None, :] + arc(psi[:, None], dpsi[:, None], s[None, :], speed, TaskConfig.step_s)
        points.append(step)
        here, psi = step[:, -1], psi + dpsi
    return jnp.concatenate(points, axis=1)


def best_clearance(pos_a, head_a, pos_b, head_b, plans, gain, speed, plans_b=None):
    """The largest closest approach two agents can keep over the horizon, each flying any plan
    (`plans`, or for the second agent `plans_b` when its rudder starts elsewhere) (m)."""
    path_a = plan_paths(pos_a, head_a, plans, gain, speed)
    path_b = plan_paths(pos_b, head_b, plans if plans_b is None else plans_b, gain, speed)
    # the points start after the pair's starting point, whose gap (>= 50 m at the spawn, over
    # d_safe for any pair that has not met yet) is not what decides
    return jnp.linalg.norm(path_a[:, None] - path_b[None], axis=-1).min(-1).max()


def episode_floor(config: str, n_episodes: int, seed: int):
    """(bool [n_episodes]: some pair of agents cannot keep d_safe apart, best clearance [E, pairs])
    on the eval's spawns for `seed` (eval.runner.rollout's reset keys)."""
    cfg = get_config(config)
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=16)
    k_reset, _ = seed_keys(seed)
    _, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(k_reset, n_episodes), params)
    kin = jax.vmap(env.dynamics.kinematics)(state.dyn)
    pos, head = kin.pos[:, :cfg.n_agents, :2], kin.heading[:, :cfg.n_agents]
    pairs = list(itertools.combinations(range(cfg.n_agents), 2))
    plans = jnp.asarray(rudder_plans())
    gain, speed = heading_gain(), agent_speed()
    clear = jax.jit(jax.vmap(lambda pa, ha, pb, hb: best_clearance(pa, ha, pb, hb, plans, gain, speed)))
    best = np.stack([np.concatenate([np.asarray(clear(pos[c:c + CHUNK, i], head[c:c + CHUNK, i],
                                                      pos[c:c + CHUNK, j], head[c:c + CHUNK, j]))
                                     for c in range(0, n_episodes, CHUNK)]) for i, j in pairs], 1)
    return (best < float(params.d_safe)).any(axis=1), best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=50, help="the eval's episodes (its default count)")
    ap.add_argument("--seed", type=int, default=0, help="the eval's seed")
    ap.add_argument("--many", type=int, default=10000, help="spawns (of seed + 1) for the floor's estimate")
    ap.add_argument("--configs", default="3v1,3v3,5v5", help="eval configs with teammates")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args(argv)
    rows = []
    for name in args.configs.split(","):
        try:
            get_team_config(name)
        except ValueError as err:
            raise SystemExit(f"error: {err}") from None
        eval_hit, _ = episode_floor(name, args.episodes, args.seed)
        many_hit, many_best = episode_floor(name, args.many, args.seed + 1)
        p = float(many_hit.mean())
        rows.append(dict(config=name, floor_pct=100 * p, floor_se_pct=100 * np.sqrt(p * (1 - p) / args.many),
                         tightest_pair_m=float(many_best.min()), eval_episodes=args.episodes,
                         eval_seed=args.seed,
                         eval_unavoidable=[int(e) for e in np.flatnonzero(eval_hit)]))
        r = rows[-1]
        print(f"{name}: P(collision) floor {r['floor_pct']:.2f} +- {r['floor_se_pct']:.2f} % "
              f"({args.many} spawns, the tightest pair parts by {r['tightest_pair_m']:.1f} m at best); "
              f"eval seed {args.seed}: unavoidable in episodes {r['eval_unavoidable']} of {args.episodes}")
    if args.out:
        atomic.write_json(args.out, rows)


if __name__ == "__main__":
    main()
