"""Checkpoints: the whole `RunnerState` (actor and critic parameters and optimiser states, RNG,
update count, and optionally the environments) plus the `TrainConfig`, in one msgpack file.

File layout (flax msgpack): {"format": FORMAT, "version": VERSION, "config": <TrainConfig JSON>,
"update": int, "has_env": bool, "sha256": hex digest of "state", "state": <flax.serialization
bytes of {"actor", "critic", "key", "update"[, "env"]}>}. Writes go to a temporary file in the
same folder, are fsynced, then `os.replace`d over the target, so a reader never sees half a file.
Every failure to read raises `CheckpointError` naming the file and the problem.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass

import jax
import numpy as np
from flax import serialization, traverse_util

from rl.learn.config import TrainConfig
from rl.learn.networks.layers import CLEARANCE_HEAD, CLEARANCE_KNOTS
from rl.task import spaces
from sim import atomic

FORMAT = "lrauv-mappo-checkpoint"
VERSION = 1


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or does not match what it is being loaded into."""


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint as read from disk: its config, update count and raw state dict."""

    path: str
    config: TrainConfig
    update: int
    has_env: bool
    meta: dict
    state: dict


def _payload(state, include_env: bool) -> dict:
    parts = {"actor": state.actor, "critic": state.critic, "key": state.key, "update": state.update}
    if include_env:
        parts["env"] = state.env
    return serialization.to_state_dict(jax.device_get(parts))


def _write(path: str, payload: dict, config: TrainConfig, update: int, has_env: bool, meta: dict) -> None:
    """The file layout of the module docstring, written atomically."""
    state_bytes = serialization.msgpack_serialize(payload)
    record = {"format": FORMAT, "version": VERSION, "config": config.to_json(), "meta": json.dumps(meta),
              "update": int(update), "has_env": bool(has_env),
              "sha256": hashlib.sha256(state_bytes).hexdigest(), "state": state_bytes}
    atomic.write_bytes(path, serialization.msgpack_serialize(record))


def save(path: str, state, config: TrainConfig, meta: dict | None = None) -> None:
    """Write `state` (a single-seed `rl.learn.mappo.RunnerState`), `config` and a small JSON-able `meta`
    dict (e.g. accumulated wall time) to `path` atomically."""
    _write(path, _payload(state, config.checkpoint_env_state), config, state.update,
           config.checkpoint_env_state, meta or {})


def save_actor(path: str, actor_params, config: TrainConfig, update: int, meta: dict | None = None,
               critic_params=None) -> None:
    """A policy file: the actor's parameters only (no optimiser states or envs; the critic's
    parameters too where given, for a warm start), with the config and `meta` (e.g. the lineage);
    `rl.learn.policy.Policy.load` reads it, `rl.learn.train --init` too where it holds the critic."""
    parts = {"actor": {"params": actor_params}}
    if critic_params is not None:
        parts["critic"] = {"params": critic_params}
    _write(path, serialization.to_state_dict(jax.device_get(parts)), config, update, False,
           {**(meta or {}), "actor_only": critic_params is None})


def load(path: str) -> Checkpoint:
    """Read and verify a checkpoint file."""
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint not found: {path}")
    with open(path, "rb") as f:
        raw = f.read()
    try:
        record = serialization.msgpack_restore(raw)
    except Exception as e:  # msgpack raises several unrelated types on garbage
        raise CheckpointError(f"corrupt checkpoint {path}: not a readable msgpack file ({e})") from e
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise CheckpointError(f"corrupt checkpoint {path}: not a {FORMAT} file")
    if record.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {path} has format version {record.get('version')}, "
                              f"this code reads version {VERSION}")
    state_bytes = record.get("state")
    if not isinstance(state_bytes, bytes) or hashlib.sha256(state_bytes).hexdigest() != record.get("sha256"):
        raise CheckpointError(f"corrupt checkpoint {path}: state checksum mismatch")
    try:
        config = TrainConfig.from_json(record["config"])
    except (ValueError, TypeError) as e:
        raise CheckpointError(f"checkpoint {path}: its config does not load: {e}") from e
    state = serialization.msgpack_restore(state_bytes)
    return Checkpoint(path, config, int(record["update"]), bool(record["has_env"]),
                      json.loads(record.get("meta", "{}")), state)


def config_differences(a: TrainConfig, b: TrainConfig, ignore=()) -> list[str]:
    """Names of the fields where `a` and `b` differ (compared through JSON), except `ignore`."""
    da, db = (json.loads(c.to_json()) for c in (a, b))
    return sorted(k for k in da if k not in ignore and da[k] != db.get(k))


def _flat(tree) -> dict:
    return traverse_util.flatten_dict(tree, sep="/") if isinstance(tree, dict) else {"": tree}


def _check_like(path: str, what: str, template, loaded) -> None:
    """Raise naming the first keys / shapes where `loaded` does not fit `template`."""
    t, got = _flat(serialization.to_state_dict(template)), _flat(loaded)
    missing, extra = sorted(set(t) - set(got)), sorted(set(got) - set(t))
    if missing or extra:
        raise CheckpointError(f"checkpoint {path}: {what} does not match this config: "
                              f"missing {missing[:5]}, unexpected {extra[:5]}")
    bad = [f"{k}: {np.shape(got[k])} != {np.shape(v)}" for k, v in t.items()
           if np.shape(got[k]) != np.shape(v)]
    if bad:
        raise CheckpointError(f"checkpoint {path}: {what} has mismatched shapes: {bad[:5]}")


def restore_part(ckpt: Checkpoint, name: str, template):
    """The part `name` ('actor', 'critic', 'env', ...) of the checkpoint, shaped like `template`."""
    if name not in ckpt.state:
        raise CheckpointError(f"checkpoint {ckpt.path} holds no {name!r}")
    _check_like(ckpt.path, name, template, ckpt.state[name])
    return serialization.from_state_dict(template, ckpt.state[name])


EMBEDDING = "body/Dense_0/kernel"  # the actor's first layer: the token features in, one row each


def token_layout(params: dict) -> int:
    """The number of token features the actor parameters were trained on (`spaces.TOKEN_DIM`, or
    one of `spaces.OLDER_TOKEN_DIMS`). An actor without a per-token embedding (the 'rnn' family
    flattens the tokens) counts as today's: a mismatch shows as a shape error on restoring."""
    flat = traverse_util.flatten_dict(params, sep="/")
    rows = [np.shape(v)[0] for k, v in flat.items() if k.endswith(EMBEDDING)]
    return rows[0] if len(rows) == 1 else spaces.TOKEN_DIM


def legacy_layout(params: dict) -> bool:
    """Whether actor parameters were trained on the token layout of `spaces.LEGACY_TOKEN_DIM`."""
    return token_layout(params) == spaces.LEGACY_TOKEN_DIM


def upgrade_actor_params(params: dict) -> dict:
    """Actor parameters of an older layout made to fit today's: the token embedding's kernel gets
    zero rows for the features added since (the mates' broadcast heading went into slots that were
    zero for mates; the rank and the clearances are new), and an actor without the clearance term
    (rl.learn.networks.layers.CLEARANCE_HEAD) gets it at zero; rl.learn.policy.Policy also zeroes the mates'
    heading slots for an actor of `spaces.LEGACY_TOKEN_DIM`, so it acts exactly as it did."""
    rows = token_layout(params)
    if rows != spaces.TOKEN_DIM and rows not in spaces.OLDER_TOKEN_DIMS:
        raise CheckpointError(f"actor trained on {rows} token features; this version reads "
                              f"{spaces.TOKEN_DIM} or the older {', '.join(map(str, spaces.OLDER_TOKEN_DIMS))}")
    flat = traverse_util.flatten_dict(params, sep="/")
    for k, v in list(flat.items()):
        if k.endswith(EMBEDDING) and rows != spaces.TOKEN_DIM:
            pad = np.zeros((spaces.TOKEN_DIM - rows, np.shape(v)[1]), np.asarray(v).dtype)
            flat[k] = np.concatenate([np.asarray(v), pad])
    root = "params/" if any(k.startswith("params/") for k in flat) else ""
    head = f"{root}{CLEARANCE_HEAD}/kernel"
    if head not in flat:
        flat[head] = np.zeros((2 * len(CLEARANCE_KNOTS), 1), np.float32)
    return traverse_util.unflatten_dict(flat, sep="/")


def restore_params(ckpt: Checkpoint, name: str, template_params):
    """Only the parameters of network `name` ('actor' or 'critic'), shaped like `template_params`
    (an actor of an older token layout is upgraded first, `upgrade_actor_params`)."""
    part = ckpt.state.get(name)
    if not isinstance(part, dict) or "params" not in part:
        raise CheckpointError(f"checkpoint {ckpt.path} holds no {name} parameters")
    params = upgrade_actor_params(part["params"]) if name == "actor" else part["params"]
    _check_like(ckpt.path, f"{name} parameters", template_params, params)
    return serialization.from_state_dict(template_params, params)


def restore(ckpt: Checkpoint, template):
    """A full `RunnerState` from `ckpt`; `template` (`MAPPO.init`'s output, or its
    `jax.eval_shape` when the checkpoint holds the envs) gives the structure and, when the
    checkpoint holds no env state, the fresh environments."""
    parts = {name: restore_part(ckpt, name, getattr(template, name))
             for name in ("actor", "critic", "key", "update")}
    env = restore_part(ckpt, "env", template.env) if ckpt.has_env else template.env
    return jax.device_put(template.replace(env=env, **parts))
