"""What `--policy` names, as one small record for every kind of policy: a checkpoint (the
scenario's shipped one by default), a checkpoint behind the keep-clear shield, or a scripted
baseline. Every evaluating command (the eval, the sweeps, the benches) loads its policy here.

    actor = policies.load(spec, scenario, shield=False)   # rl.task.actor.Actor(act, hidden_dim, name, target_view)
    policies.check_layout(actor, cfg)                       # fails clearly on another token layout
"""
from __future__ import annotations

import os
import pathlib
import sys

import jax
import numpy as np

from rl.baselines import BASELINES, agent_speed, heading_gain, scripted
from rl.task.actor import Actor
from rl.task.scenarios import get as get_scenario

ROOT = pathlib.Path(__file__).resolve().parent.parent


class PolicyError(ValueError):
    """A --policy value that names no usable policy (a missing or corrupt file, a shield on a script)."""


def checkpoint_path(spec: str | None, scenario: str) -> str | None:
    """The checkpoint a --policy value names: None for a baseline name, and for no value where the
    scenario has no shipped policy (the circle baseline runs then); else the given or shipped path."""
    if spec in BASELINES:
        return None
    path = spec or str(ROOT / get_scenario(scenario).policy)
    return None if spec is None and not os.path.exists(path) else path


def target_view_of(path: str) -> str:
    """The target view (rl.task.TaskConfig.target_view) a checkpoint was trained with."""
    from rl.learn.checkpoint import CheckpointError, load as load_checkpoint
    try:
        return load_checkpoint(path).config.task.get("target_view", "all")
    except CheckpointError as e:
        raise PolicyError(str(e)) from None


def load(spec: str | None, scenario: str, shield: bool = False) -> Actor:
    """The policy a --policy value names for `scenario`: a checkpoint path, a baseline name, or None
    for the scenario's shipped policy (the circle where none is shipped, with a note on stderr);
    with `shield`, a checkpoint runs behind the keep-clear shield (eval/shield.py)."""
    if spec in BASELINES:
        if shield:
            raise PolicyError(f"the shield wraps a checkpoint; the {spec} baseline runs as it is "
                              "(the circle keeps clear by itself)")
        return scripted(spec)
    from rl.learn.checkpoint import CheckpointError
    from rl.learn.policy import Policy

    path = checkpoint_path(spec, scenario)
    if path is None:
        shipped = get_scenario(scenario).policy
        print(f"note: no shipped policy for {scenario} at {shipped}; using the circle baseline", file=sys.stderr)
        return scripted("circle")
    if not os.path.exists(path):
        raise PolicyError(f"policy file not found: {path} (give a checkpoint path or one of {', '.join(BASELINES)})")
    try:
        policy = Policy.load(path)
    except CheckpointError as e:
        raise PolicyError(str(e)) from None
    view = target_view_of(path)
    name = os.path.relpath(path, ROOT) if path.startswith(str(ROOT)) else path
    if shield:
        from eval.shield import shielded
        return shielded(policy, heading_gain(), agent_speed(), name, view)
    return policy.as_actor(name, view)


def check_layout(actor: Actor, cfg) -> None:
    """Fail clearly (PolicyError) if the actor cannot read this task's observations (another token
    layout, another action shape): one reset of the surrogate with a few particles, one action, traced
    for their shapes alone (`jax.eval_shape`: run op by op they cost a CPU half a minute)."""
    from eval.runner import make_env
    from rl.task.worlds.surrogate import SurrogateDynamics
    env, params = make_env(cfg, SurrogateDynamics(), n_particles=16)
    obs, _ = jax.eval_shape(jax.vmap(env.reset, in_axes=(0, None)), jax.random.split(jax.random.PRNGKey(0), 1), params)
    hidden = jax.ShapeDtypeStruct(obs.tokens.shape[:2] + (actor.hidden_dim,), np.float32)
    try:
        action, _ = jax.eval_shape(actor.act, obs, hidden, jax.random.PRNGKey(0))
    except Exception as e:  # noqa: BLE001 - any failure to act on these observations is a layout mismatch
        raise PolicyError(f"policy {actor.name} was built for another observation layout than this task's "
                          f"(tokens of {obs.tokens.shape[-1]} features, {obs.tokens.shape[-2]} entities): {e}") from None
    if action.shape != obs.action_mask.shape[:-1]:
        raise PolicyError(f"policy {actor.name} returned actions of shape {action.shape}, "
                          f"expected {obs.action_mask.shape[:-1]}")
