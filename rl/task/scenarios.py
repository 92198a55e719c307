"""The named scenarios, each defined once: its team, the targets' speed, the episode length, the
reward its policy is trained for and judged by, the follow radius, the policy shipped for it and the
paper's Table II row where the paper has one. Adding a scenario (a 6v6, say) is one entry of
`SCENARIOS`; the eval, the sweeps, the benches and the PettingZoo adapter all read this table.

`make(scenario, world)` builds a scenario's environment and parameters in either world, the way
`gymnax.make` and MuJoCo Playground's registry do. It is the project's one env builder: the
training stages (rl.learn.presets, which name the scenario whose team, reward and speed they train
on), the eval and its sweeps, imitation and the benches all build their envs here.
"""
from __future__ import annotations

from dataclasses import dataclass

from rl.task.env import TaskConfig, UTracking
from rl.task.targets import SPEED_PRESETS as SPEED

# The worlds behind the task's `Dynamics` seam: the fitted fast surrogate and full MJX physics.
WORLDS = ("surrogate", "mjx")


@dataclass(frozen=True)
class Scenario:
    n_agents: int
    n_targets: int
    target_speed: float  # fraction of the agents' speed
    steps: int  # task steps per episode
    reward: str  # 'tracking' | 'follow' (rl.task.env.REWARD_KINDS)
    follow_radius: float  # m: 100 for fast targets, else 50 (docs/task.md)
    policy: str  # the shipped checkpoint, relative to the repository root
    # Table II: metric -> (JaxLrauv, Gazebo); distances and errors in m, probabilities in %. None
    # where the paper has no such row.
    paper: dict | None = None


def _paper(distance, error, collision, lose) -> dict:
    return {"distance": distance, "tracking_error": error, "p_collision": collision, "p_lose_target": lose}


SCENARIOS: dict[str, Scenario] = {
    "1v1slow": Scenario(1, 1, SPEED["slow"], 300, "tracking", 50.0, "policies/1v1slow.msgpack",
                        _paper((55.2, 59.1), (5.12, 5.89), (0, 0), (0, 0))),
    "1v1fast": Scenario(1, 1, SPEED["fast"], 1000, "tracking", 100.0, "policies/1v1fast.msgpack",
                        _paper((110.2, 121.0), (17.40, 20.33), (0, 0), (5.00, 7.14))),
    # one actor for every team (policies/README.md)
    "3v1": Scenario(3, 1, SPEED["very_fast"], 1000, "tracking", 100.0, "policies/fleet.msgpack",
                    _paper((200.1, 217.6), (2.65, 3.03), (0, 15.32), (0, 0))),
    "3v3": Scenario(3, 3, SPEED["moderate"], 300, "follow", 50.0, "policies/fleet.msgpack",
                    _paper((42.2, 45.3), (4.85, 5.29), (0.5, 5.00), (3.50, 5.00))),
    "5v5": Scenario(5, 5, SPEED["moderate"], 300, "follow", 50.0, "policies/fleet.msgpack",
                    _paper((46.1, 49.2), (3.80, 4.25), (2.1, 10.00), (4.10, 5.26))),
}


def get(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def make_dynamics(world: str):
    """The `Dynamics` of a world by name (the MJX world is imported only when asked for)."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; valid worlds: {', '.join(WORLDS)}")
    if world == "surrogate":
        from rl.task.worlds.surrogate import SurrogateDynamics
        return SurrogateDynamics()
    from rl.task.worlds.mjx import MjxDynamics
    return MjxDynamics()


def make(scenario: str | Scenario | None, world="surrogate", params: dict | None = None, **task):
    """(env, params): the task of `scenario` in `world`.

    `scenario`: a name of SCENARIOS, a `Scenario` (an eval config, its team or length changed by a
    sweep), or None for a task set wholly by `task` and `params` (a training stage's config, which
    holds its scenario's team, reward and speed already; a benchmark's bare team). `world`: a name of
    WORLDS or a `Dynamics`. `task`: TaskConfig fields beyond the team (the target view, the filter,
    the particles); `params`: TaskParams values over the scenario's (horizon, keep-clear, ...)."""
    row = get(scenario) if isinstance(scenario, str) else scenario
    dynamics = make_dynamics(world) if isinstance(world, str) else world
    own = {} if row is None else dict(target_speed=row.target_speed, horizon=row.steps,
                                      reward_kind=row.reward, follow_radius=row.follow_radius)
    team = {} if row is None else dict(n_agents=row.n_agents, n_targets=row.n_targets)
    env = UTracking(TaskConfig(**team, **task), dynamics=dynamics)
    return env, env.default_params(dyn_params=dynamics.default_params(), **{**own, **(params or {})})
