"""docs/architecture.md kept true: the import rule checked on the import graph (every `import` of
every product module, those inside functions included, parsed with ast), and its two worked
examples run: a 6v6 scenario is one entry of `rl.task.scenarios.SCENARIOS`, and a new target
motion is one file plus its line in `rl.task.env.TARGET_MOTIONS`."""
import ast
import dataclasses
import importlib.util
import pathlib
import subprocess

import jax
import jax.numpy as jnp
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = ("sim", "rl", "surrogate_fit", "eval", "bench", "scripts")
# The floors, lowest first (docs/architecture.md): a module's floor is its longest prefix here.
FLOOR_OF = {"sim": "sim", "rl.task": "task", "rl.baselines": "planners", "rl.info_planner": "planners",
            "surrogate_fit": "surrogate_fit", "rl.learn": "learner", "eval": "eval", "bench": "bench",
            "scripts": "scripts", "rl": "rl"}
# What each floor may import (itself included).
MAY_IMPORT = {
    "sim": {"sim"},
    "task": {"sim", "task"},
    "planners": {"sim", "task", "planners"},
    "surrogate_fit": {"sim", "task", "surrogate_fit"},
    "learner": {"sim", "task", "planners", "learner"},
    "eval": {"sim", "task", "planners", "learner", "eval"},
    "bench": {"sim", "task", "planners", "learner", "eval", "bench"},
    "scripts": {"sim", "task", "planners", "learner", "eval", "scripts"},
    "rl": set(),  # rl/__init__.py: a docstring
}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


def _floor(name: str) -> str:
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in FLOOR_OF:
            return FLOOR_OF[".".join(parts[:n])]
    raise AssertionError(f"{name} is on no floor: add its package to FLOOR_OF and docs/architecture.md")


def import_graph() -> dict[str, set[str]]:
    """module -> the project's modules it imports (a `from package import name` of a submodule
    counts as that submodule)."""
    graph = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            name = _module_name(path)
            package_of = name if path.name == "__init__.py" else name.rpartition(".")[0]
            deps = set()
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    deps.update(alias.name for alias in node.names)
                elif isinstance(node, ast.ImportFrom):
                    base = node.module or ""
                    if node.level:
                        up = package_of.split(".")[: len(package_of.split(".")) - node.level + 1]
                        base = ".".join(up + ([node.module] if node.module else []))
                    for alias in node.names:
                        sub = f"{base}.{alias.name}"
                        deps.add(sub if _is_module(sub) else base)
            graph[name] = {d for d in deps if d.split(".")[0] in PACKAGES and d != name}
    return graph


def test_every_import_goes_down_the_floors():
    graph = import_graph()
    assert {"rl.learn.mappo", "rl.task.env", "sim.world", "eval.runner"} <= set(graph), "the walk is broken"
    upward = sorted(f"{m} ({_floor(m)}) imports {d} ({_floor(d)})" for m, deps in graph.items()
                    for d in deps if _floor(d) not in MAY_IMPORT[_floor(m)])
    assert not upward, "imports against docs/architecture.md's rule:\n" + "\n".join(upward)


def test_the_rule_holds_for_lazy_imports_too():
    """The walk sees imports inside functions (rl.task.scenarios imports the MJX world on use)."""
    assert "rl.task.worlds.mjx" in import_graph()["rl.task.scenarios"]


def _product_lines(word: str) -> list[str]:
    """'path:line' of every product line (not tests/, not docs) naming `word`."""
    out = subprocess.run(["git", "grep", "-n", "-w", word, "--", *(f"{p}/*.py" for p in PACKAGES)],
                         cwd=ROOT, capture_output=True, text=True).stdout
    return [":".join(line.split(":", 2)[:2]) for line in out.splitlines()]


def test_a_6v6_scenario_is_one_entry_of_the_table(monkeypatch):
    """docs/architecture.md, worked example 1: one `Scenario` line, and the env builder, the eval's
    config and the policy loader all have the 6v6; one `Stage` line trains on it."""
    from eval import policies
    from eval.configs import get_config
    from rl.task import scenarios
    from rl.task.targets import SPEED_PRESETS

    monkeypatch.setitem(scenarios.SCENARIOS, "6v6", scenarios.Scenario(
        6, 6, SPEED_PRESETS["moderate"], 300, "follow", 50.0, "policies/fleet.msgpack"))
    cfg = get_config("6v6")
    assert (cfg.n_agents, cfg.n_targets, cfg.steps) == (6, 6, 300)
    env, params = scenarios.make("6v6", n_particles=16)
    actor = policies.load("circle", "6v6")

    @jax.jit
    def one_step(key):
        k_reset, k_act, k_step = jax.random.split(key, 3)
        obs, state = env.reset(k_reset, params)
        hidden = jnp.zeros((1, 6, actor.hidden_dim))
        action, _ = actor.act(jax.tree.map(lambda x: x[None], obs), hidden, k_act)
        return obs, env.step(k_step, state, action[0], params)[2]

    obs, reward = one_step(jax.random.PRNGKey(0))
    assert obs.action_mask.shape[0] == 6 and int(params.horizon) == 300 and reward.shape == (6,)

    from rl.learn import presets
    monkeypatch.setitem(presets.STAGES, "6v6_ft", presets.Stage(presets._fine_tune_stage("6v6"), presets.IMITATION))
    train_env, train_params = presets.make_env(presets.get_preset("6v6_ft", cpu=True))
    assert (train_env.config.n_agents, train_env.config.n_targets) == (6, 6)
    assert float(train_params.target_speed) == float(params.target_speed)


STRAIGHT = '''"""Target motion "straight": the rudder stays at 0, so every target keeps its heading."""
from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.targets import Schedule


@struct.dataclass
class StraightParams:
    rudder: jax.Array  # rad, always 0


@dataclass(frozen=True)
class Straight:
    def default_params(self):
        return StraightParams(rudder=jnp.float32(0.0))

    def start(self, key, n_targets, params):
        return jnp.full(n_targets, params.rudder)

    def step(self, key, rudder, params):
        return rudder, rudder

    def schedule(self, params):
        never = jnp.int32(10**6)
        return Schedule(interval_min=never, interval_max=never, rudder_min=params.rudder,
                        rudder_max=params.rudder)


STRAIGHT = Straight()
'''


def test_a_new_target_motion_is_one_file_and_one_line(tmp_path, monkeypatch):
    """docs/architecture.md, worked example 2: the motion's file (written here as straight.py) and
    one registry line (the `setitem`) give a task whose targets keep their heading, filter and all."""
    from rl.task import TaskConfig, UTracking, env as task_env
    from rl.task.worlds.surrogate import SurrogateDynamics

    (tmp_path / "straight.py").write_text(STRAIGHT)
    spec = importlib.util.spec_from_file_location("straight", tmp_path / "straight.py")
    straight = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(straight)
    monkeypatch.setitem(task_env.TARGET_MOTIONS, "straight", straight.STRAIGHT)  # the one line

    env = UTracking(TaskConfig(n_agents=1, n_targets=2, n_particles=16, target_motion="straight"),
                    dynamics=SurrogateDynamics())
    params = env.default_params(dyn_params=env.dynamics.default_params())
    _, state = env.reset(jax.random.PRNGKey(0), params)
    heading = env.dynamics.kinematics(state.dyn).heading[env.config.n_agents:]
    step = jax.jit(env.step)
    for k in jax.random.split(jax.random.PRNGKey(1), 5):
        _, state, *_ = step(k, state, jnp.zeros(1, jnp.int32), params)
    after = env.dynamics.kinematics(state.dyn).heading[env.config.n_agents:]
    # a turn is >= 0.1 rad of rudder for a step; at rudder 0 only the fitted bias b drifts (~1e-4 rad a step)
    assert jnp.allclose(after, heading, atol=0.01)


def test_the_example_motion_is_named_only_in_its_file_and_the_registry():
    """rl/task/constant_turn.py is the shipped example: outside its own file, product code names it
    only where the registry imports it and on its registry line (rl/task/env.py)."""
    lines = [line for line in _product_lines("constant_turn") if not line.startswith("rl/task/constant_turn.py:")]
    assert {line.split(":")[0] for line in lines} == {"rl/task/env.py"}, lines
    assert len(lines) == 2, lines
