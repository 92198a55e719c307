"""The tracking-error floor of the paper's sensing model: how well could any tracker do?

A Kalman filter linearised at the true target path, told when the target turns, is run on the
task's measurements (10 m range noise, 10% ping loss, 10% link loss, one ping per 30 s step, the
target's depth known) and its covariance is read at each step's end, where the task scores the
estimate. Between turns the target goes straight at constant speed (no process noise); a turn
step adds the covariance of the turn's effect (heading change +-g*U(0.10, 0.25) rad at a constant
rate over the step: velocity rotated, position moved along the arc). This is the standard
linearised posterior Cramer-Rao benchmark with the manoeuvre noise approximated by a Gaussian of
the same covariance; a second variant also tells the filter the turn's sign (only the magnitude
is unknown), which is more than any tracker knows. Geometry is the best one can give: the
observers are spread evenly round the target and circle it at 1 m/s at `radius`, so their
directions to it are as different as they can be. The last rows set the circle baseline's own
geometry (its concentric orbits; one observer at its mean distance) beside better ones: what a
policy could gain by where it puts the observers alone, with the same tracker.

    python bench/tracking_floor.py [--seeds 64] [--steps 300] [--out floor.json]

Prints, per scenario, the mean error over steps 20+ (each step's expected |error| under the
filter's covariance, averaged over seeds), beside the paper's numbers and ours (docs/tracker.md);
then, for turning targets, the same error by steps since the target's last turn.
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass

import numpy as np

from rl.task import PARAM_DEFAULTS, TaskConfig, heading_models  # the task's own defaults, as eval.sweep reads them
from rl.task.scenarios import SCENARIOS as TABLE
from rl.task.targets import SPEED_PRESETS, TURNS
from sim import atomic


def _task(name: str) -> float:
    return float(PARAM_DEFAULTS[name][0])


SIGMA = _task("range_sigma")  # m, range noise
STEP_S = TaskConfig.step_s
P_PING_LOST = _task("range_loss")
P_LINK_LOST = _task("comm_loss")
AGENT_SPEED = 0.99  # m/s at prop 30 rad/s (the paper)
RUDDER_MIN, RUDDER_MAX = TURNS.rudder  # rad, the task's default targets' turns
TURN_EVERY = TURNS.interval  # steps, inclusive
DEPTH = 0.5 * (_task("depth_min") + _task("depth_max"))  # m, mid of the spawn's depths
SCORED_FROM = 20  # steps: the first ones are the filter's convergence, as in docs/tracker.md
SINCE_TURN = 6  # steps: the split by steps since the target's last turn began ends in a bin of this many and more


@dataclass(frozen=True)
class Case:
    name: str
    n_agents: int
    target_speed: float  # fraction of the agents' speed
    radius: float  # m, observers' orbit round the target
    turns: bool = True
    # m, each observer's own orbit instead (the circle baseline's concentric orbits), all starting
    # at one phase: each then circles at its own angular rate, so their bearings drift apart
    radii: tuple[float, ...] | None = None


CASES = (
    # the Table II rows at the paper's mean distance (Gazebo column)
    *(Case(name, s.n_agents, s.target_speed, s.paper["distance"][1]) for name, s in TABLE.items() if s.paper),
    # docs/tracker.md's scripted cases (our particle filter's numbers there)
    Case("1a 0.3 straight, 50 m", 1, 0.3, 50.0, turns=False),
    Case("1a 0.3 turns, 50 m", 1, 0.3, 50.0),
    Case("3a 0.5 turns, 80 m", 3, 0.5, 80.0),
    Case("5a 0.5 turns, 80 m", 5, 0.5, 80.0),
    # how much a policy's geometry alone could gain over the circle baseline's (the fleet
    # policies' tracking goal is 0.9x the circle's): the circle's own geometry beside the best
    # 3v1: three observers on its concentric orbits (80 / 120 / 160 m) against spread evenly at one radius
    Case("3v1 circle's orbits 80/120/160 m", 3, SPEED_PRESETS["very_fast"], 80.0, radii=(80.0, 120.0, 160.0)),
    Case("3v1 spread evenly, 80 m", 3, SPEED_PRESETS["very_fast"], 80.0),
    Case("3v1 spread evenly, 115 m", 3, SPEED_PRESETS["very_fast"], 115.0),
    # 3v3 / 5v5: one observer per target (the others' ranges rarely reach: mean pair distance > 1 km),
    # at the circle's mean distance (~100 m) and closer
    *(Case(f"1 on 0.5x, {r:.0f} m", 1, SPEED_PRESETS["moderate"], r) for r in (40.0, 60.0, 80.0, 100.0)),
)

# Our tracking error m: in MJX for the Table II rows (BENCHMARKS.md, the five rows on the GPU of
# 2026-12-13: the default policies, 50 episodes, 5000 particles; one H200, the circle's 3v1 and 5v5
# rows on the CPU after its planner changed); for the scripted cases, the particle filter of then (the constant-rate 'tuned' model) in
# tests/test_trackers.py's circling_errors, steps 20+ (docs/tracker.md).
OURS = {
    "1v1slow": 12.97, "1v1fast": 24.00, "3v1": 16.02, "3v3": 18.28, "5v5": 16.95,
    "1a 0.3 straight, 50 m": 9.77, "1a 0.3 turns, 50 m": 11.23, "3a 0.5 turns, 80 m": 9.68,
    "5a 0.5 turns, 80 m": 8.10,
}


def reference(name: str) -> tuple:
    """(paper Jax, paper Gazebo, ours) tracking error m of a case: the paper's from the scenario table."""
    paper = TABLE[name].paper["tracking_error"] if name in TABLE and TABLE[name].paper else (None, None)
    return (*paper, OURS.get(name))


def heading_gain(speed: float) -> float:
    """Rad of heading per rad of rudder of a target's turn at `speed` m/s: the shipped fitted models'
    whole turn (over the turn's step and the next, here all on its step; ~6 per m/s of speed)."""
    params = heading_models.to_params(heading_models.load())
    return float(heading_models.held_gain(params, heading_models.prop_for_speed(params, np.float32(speed)), STEP_S))


def turn_effect(heading, speed, dpsi):
    """Displacement over a step and velocity at its end for a constant-rate turn by dpsi
    (arrays broadcast), heading and speed at the step's start."""
    length = speed * STEP_S * np.sinc(dpsi / (2 * np.pi))
    mid = heading + 0.5 * dpsi
    disp = length[..., None] * np.stack([np.cos(mid), np.sin(mid)], -1)
    vel = np.asarray(speed)[..., None] * np.stack([np.cos(heading + dpsi), np.sin(heading + dpsi)], -1)
    return disp, vel


def turn_noise(heading, speed, gain, sign, rng, samples=4096):
    """Covariance [4, 4] of (position, velocity) after a turn step, over the turn's unknowns: the
    magnitude always, the sign unless `sign` (+1/-1) is given."""
    magnitude = gain * rng.uniform(RUDDER_MIN, RUDDER_MAX, samples)
    signs = np.full(samples, sign) if sign else rng.choice((-1.0, 1.0), samples)
    disp, vel = turn_effect(np.full(samples, heading), np.full(samples, speed), signs * magnitude)
    return np.cov(np.concatenate([disp, vel], -1), rowvar=False)


def target_path(scenario, steps, rng):
    """True target states at each step's start [steps + 1, 4] and the turn (rad, 0 if none) of
    each step [steps]."""
    speed = scenario.target_speed * AGENT_SPEED
    gain = heading_gain(speed)
    heading = rng.uniform(-np.pi, np.pi)
    pos = np.zeros(2)
    states, turns = [np.r_[pos, speed * np.cos(heading), speed * np.sin(heading)]], []
    countdown = rng.integers(TURN_EVERY[0], TURN_EVERY[1] + 1)
    for _ in range(steps):
        dpsi = 0.0
        if scenario.turns and countdown <= 1:
            dpsi = rng.choice((-1.0, 1.0)) * gain * rng.uniform(RUDDER_MIN, RUDDER_MAX)
            countdown = rng.integers(TURN_EVERY[0], TURN_EVERY[1] + 1)
        else:
            countdown -= 1
        disp, vel = turn_effect(np.float64(heading), np.float64(speed), np.float64(dpsi))
        pos, heading = pos + disp, heading + dpsi
        states.append(np.r_[pos, vel])
        turns.append(dpsi)
    return np.array(states), np.array(turns)


def range_information(target_xy, observers):
    """Fisher information [4, 4] about (position, velocity) of one range from each observer
    ([M, 2] horizontal, at the surface; the target DEPTH below)."""
    rel = target_xy - observers
    dist3 = np.sqrt((rel ** 2).sum(-1) + DEPTH ** 2)
    h = np.zeros((rel.shape[0], 4))
    h[:, :2] = rel / dist3[:, None]  # d range / d horizontal position
    return h.T @ h / SIGMA ** 2


def transition(dpsi):
    """Jacobian [4, 4] of (position, velocity) over a step turning by dpsi at a constant rate:
    the velocity rotates by dpsi, the position moves along the arc."""
    def rot(a):
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    f = np.eye(4)
    f[:2, 2:] = STEP_S * np.sinc(dpsi / (2 * np.pi)) * rot(0.5 * dpsi)
    f[2:, 2:] = rot(dpsi)
    return f


def expected_norm(cov2, rng, samples=2048):
    """E|e| for e ~ N(0, cov2) in 2D."""
    z = rng.standard_normal((samples, 2)) @ np.linalg.cholesky(cov2 + 1e-12 * np.eye(2)).T
    return float(np.linalg.norm(z, axis=1).mean())


def floor_errors(scenario, steps, seed, know_sign=False, at_ping=False):
    """Expected |error| [steps] of the oracle filter on episode `seed`, at each step's end (where the
    task scores it) or, `at_ping`, at the step's start just after that step's ranges. The episode
    (path, losses, geometry) depends on the seed alone, so every variant sees the same ones."""
    rng = np.random.default_rng(seed)
    mc = np.random.default_rng([seed, 1])  # the Monte Carlo integrals, apart
    states, turns = target_path(scenario, steps, rng)
    speed = scenario.target_speed * AGENT_SPEED
    gain = heading_gain(speed)
    cov = np.diag([200.0 ** 2, 200.0 ** 2, 0.5 ** 2, 0.5 ** 2])  # broad prior: any tracker starts lost
    phase0 = rng.uniform(0, 2 * np.pi)
    if scenario.radii is None:
        radius = np.full(scenario.n_agents, scenario.radius)
        spread = 2 * np.pi * np.arange(scenario.n_agents) / scenario.n_agents
    else:
        radius, spread = np.asarray(scenario.radii, float), np.zeros(scenario.n_agents)
    omega = AGENT_SPEED * STEP_S / radius  # rad per step of each observer's orbit
    errors = []
    for k in range(steps):
        target = states[k]
        angle = phase0 + spread + omega * k
        observers = target[:2] + radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
        # ranges the estimating agent (observer 0) has: its own ping, the others' through a link
        got = rng.random(scenario.n_agents) > P_PING_LOST
        got[1:] &= rng.random(scenario.n_agents - 1) > P_LINK_LOST
        info = np.linalg.inv(cov) + range_information(target[:2], observers[got])
        cov = np.linalg.inv(info)
        if at_ping:
            errors.append(expected_norm(cov[:2, :2], mc))
        cov = transition(turns[k]) @ cov @ transition(turns[k]).T
        if turns[k] != 0.0:
            heading = np.arctan2(target[3], target[2])
            cov = cov + turn_noise(heading, speed, gain, np.sign(turns[k]) if know_sign else 0, mc)
        cov = 0.5 * (cov + cov.T)
        if not at_ping:
            errors.append(expected_norm(cov[:2, :2], mc))
    return np.array(errors)


# (column, the filter is told the turn's sign, scored at the ping time instead of the step's end)
VARIANTS = (("sign unknown", False, False), ("sign known", True, False), ("sign unknown, at ping", False, True))


def count_since(turning: np.ndarray) -> np.ndarray:
    """Steps since the last turn began [S, ...] from per-step turn flags [S, ...] (a run of turning
    steps is one turn, counted from its first step; large before the first turn)."""
    since = np.empty(turning.shape, np.int64)
    count = np.full(turning.shape[1:], 10**6)
    for k in range(turning.shape[0]):
        starts = turning[k] & ~(turning[k - 1] if k else np.zeros_like(turning[k]))
        count = np.where(starts, 0, count + 1)
        since[k] = count
    return since


def steps_since_turn(turns: np.ndarray) -> np.ndarray:
    """Steps since the last turn [steps] of an episode's turns [steps] (0 on a turn's step), capped
    at SINCE_TURN: the bins of bench/error_phases.py's split."""
    return np.minimum(count_since(turns != 0.0), SINCE_TURN)


def run(seeds: int, steps: int):
    """Per case, each variant's mean error over steps SCORED_FROM+ (averaged over seeds), and for
    turning targets the same split by steps since the last turn (pooled over seeds' steps)."""
    rows = []
    for scenario in CASES:
        row = {"scenario": asdict(scenario), "by_turn": {}}
        since = [steps_since_turn(target_path(scenario, steps, np.random.default_rng(seed))[1])[SCORED_FROM:]
                 for seed in range(seeds)]  # the episodes floor_errors draws
        for column, know_sign, at_ping in VARIANTS:
            errors = [floor_errors(scenario, steps, seed, know_sign, at_ping)[SCORED_FROM:] for seed in range(seeds)]
            row[column] = float(np.mean([e.mean() for e in errors]))
            if scenario.turns and not at_ping:
                e, s = np.concatenate(errors), np.concatenate(since)
                row["by_turn"][column] = [float(e[s == b].mean()) if (s == b).any() else None
                                          for b in range(SINCE_TURN + 1)]
        row["paper_jax"], row["paper_gazebo"], row["ours"] = reference(scenario.name)
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=64, help="random episodes per scenario")
    ap.add_argument("--steps", type=int, default=300, help="steps per episode")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args()
    rows = run(args.seeds, args.steps)
    fmt = lambda x: "" if x is None else f"{x:.2f}"  # noqa: E731
    print("| scenario | " + " | ".join(f"floor m, {c}" for c, _, _ in VARIANTS) + " | paper Jax / Gazebo m | ours m |")
    print("| --- " * (len(VARIANTS) + 3) + "|")
    for r in rows:
        print(f"| {r['scenario']['name']} | " + " | ".join(f"{r[c]:.2f}" for c, _, _ in VARIANTS) +
              f" | {fmt(r['paper_jax'])} / {fmt(r['paper_gazebo'])} | {fmt(r['ours'])} |")
    print("\nfloor m by steps since the target's last turn (steps 20+; compare bench/error_phases.py)")
    print("| scenario | variant | " + " | ".join(str(b) for b in range(SINCE_TURN)) + f" | {SINCE_TURN}+ |")
    print("| --- " * (SINCE_TURN + 3) + "|")
    for r in rows:
        for column, values in r["by_turn"].items():
            print(f"| {r['scenario']['name']} | {column} | " + " | ".join(fmt(v) for v in values) + " |")
    if args.out:
        atomic.write_json(args.out, rows)


if __name__ == "__main__":
    main()
