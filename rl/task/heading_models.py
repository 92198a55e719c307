"""The JaxLrauv heading models: load and validate the coefficients file, expose it as a pytree.

The file (written by `python -m surrogate_fit`, schema checked by `validate`) holds a speed law
v = c*prop + d and, per (step length, propeller speed), a linear heading model
dpsi = a*rudder + a'*previous rudder + b (`coef`, `coef_prev`, `intercept`; a file without
`coef_prev` means a' = 0, the paper's JaxLrauv). The previous step's rudder carries on turning the
vehicle (the servo and the yaw rate take seconds to follow a command), so a rudder held over
consecutive steps turns by a + a' per step, and one held for a single step turns by a over it and
a' over the next (`whole_turn`). Here it becomes `HeadingParams`, a pytree of jnp arrays, so the
surrogate can be vmapped over different model sets without recompiling.

A file that cannot be used is refused as it is loaded, with a `HeadingModelsError` (a ValueError)
naming the file, the key, the value and what it may be: unreadable or not JSON, a key missing, a
number that is not finite (Python's JSON reader takes NaN and Infinity), or one that cannot be
right (a speed law that does not grow with the propeller, a step length <= 0, a negative error).

`source.protocol` (how the samples were collected: "pylrauv" or "mask"), `source.measure` (the
heading change fitted: "course", the direction of the velocity, or "yaw") and, for pylrauv,
`source.read_lag` (how long before each step's end a sample's state was read) are recorded since the
course fit; a file written before has none of them and means mask and yaw (`protocol_of`, `measure_of`).
"""
from __future__ import annotations

import json
import math
from typing import Any

import jax.numpy as jnp
from flax import struct

from sim.scene import MODELS_DIR

DEFAULT_PATH = str(MODELS_DIR / "heading_models.json")

_MODEL_FIELDS = {"coef": "number", "intercept": "number", "mae": "number", "r2": "number",
                 "n": "integer"}
_OPTIONAL_MODEL_FIELDS = {"coef_prev": "number"}  # checked when present; absent = 0
_SOURCE_FIELDS = {"model_sha256": "string", "physics_dt": "number", "command": "string"}
PROTOCOLS = ("pylrauv", "mask")  # surrogate_fit.collect's sample protocols
MEASURES = ("course", "yaw")  # the heading change fitted: of the velocity's direction, or of the bow's
LEGACY = {"protocol": "mask", "measure": "yaw"}  # what a file without the keys was fitted on
_SOURCE_CHOICES = {"protocol": PROTOCOLS, "measure": MEASURES}  # optional keys, checked when present


class HeadingModelsError(ValueError):
    """A coefficients file that cannot be used; the message is one line naming the file and the key."""


def _fail(path: str, expected: str, got: Any) -> None:
    raise HeadingModelsError(f"{path}: expected {expected}, got {type(got).__name__} {got!r:.60}")


def _check(value: Any, kind: str, path: str) -> None:
    ok = {
        "number": isinstance(value, (int, float)) and not isinstance(value, bool)
        and math.isfinite(value),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "string": isinstance(value, str),
        "object": isinstance(value, dict),
    }[kind]
    if not ok:
        expected = {"number": "a finite number", "integer": "an integer", "string": "a string",
                    "object": "an object"}[kind]
        _fail(path, expected, value)


def _get(obj: dict, key: str, kind: str, path: str) -> Any:
    if key not in obj:
        raise HeadingModelsError(f"missing key {path}.{key} (expected {kind})")
    _check(obj[key], kind, f"{path}.{key}")
    return obj[key]


def _suffix_number(key: str, prefix: str, path: str) -> float:
    """'dt_30' -> 30.0; the number in a table key, which is what the lookup interpolates over."""
    try:
        if not key.startswith(prefix):
            raise ValueError
        value = float(key[len(prefix):])
    except ValueError:
        raise HeadingModelsError(f"{path}.{key}: expected a key like '{prefix}30'") from None
    if not math.isfinite(value):  # float() reads 'nan' and 'inf'
        raise HeadingModelsError(f"{path}.{key}: expected a finite number after '{prefix}', like '{prefix}30'")
    return value


def _at_least(value: float, low: float, strict: bool, path: str, why: str) -> None:
    if not (value > low if strict else value >= low):
        _fail(path, f"a number {'>' if strict else '>='} {low:g} ({why})", value)


def validate(obj: Any, source: str = "heading models") -> dict:
    """Return `obj` if it follows the schema, else raise HeadingModelsError naming `source` (the
    file, where there is one) and the key path."""
    try:
        return _validate(obj)
    except HeadingModelsError as e:
        raise HeadingModelsError(f"{source}: {e}") from None


def _validate(obj: Any) -> dict:
    _check(obj, "object", "<root>")
    speed = _get(obj, "speed", "object", "<root>")
    _get(speed, "coef", "number", "speed")
    _get(speed, "intercept", "number", "speed")
    _at_least(speed["coef"], 0, True, "speed.coef", "speed must grow with prop")
    heading = _get(obj, "heading", "object", "<root>")
    if not heading:
        _fail("heading", "at least one 'dt_<seconds>' table", heading)
    for dt_key, table in heading.items():
        _at_least(_suffix_number(dt_key, "dt_", "heading"), 0, True, f"heading.{dt_key}", "a step length, s")
        _check(table, "object", f"heading.{dt_key}")
        if not table:
            _fail(f"heading.{dt_key}", "at least one 'prop_<rad/s>' model", table)
        for prop_key, model in table.items():
            _at_least(_suffix_number(prop_key, "prop_", f"heading.{dt_key}"), 0, False,
                      f"heading.{dt_key}.{prop_key}", "a propeller speed, rad/s")
            path = f"heading.{dt_key}.{prop_key}"
            _check(model, "object", path)
            for field, kind in _MODEL_FIELDS.items():
                _get(model, field, kind, path)
            for field, kind in _OPTIONAL_MODEL_FIELDS.items():
                if field in model:
                    _check(model[field], kind, f"{path}.{field}")
            _at_least(model["mae"], 0, False, f"{path}.mae", "a mean absolute error")
            _at_least(model["n"], 1, False, f"{path}.n", "a count of the fit's samples")
            if model["r2"] > 1:
                _fail(f"{path}.r2", "a number <= 1 (a coefficient of determination)", model["r2"])
    source = _get(obj, "source", "object", "<root>")
    for field, kind in _SOURCE_FIELDS.items():
        _get(source, field, kind, "source")
    _at_least(source["physics_dt"], 0, True, "source.physics_dt", "a physics step, s")
    for field, allowed in _SOURCE_CHOICES.items():
        if field in source and source[field] not in allowed:
            _fail(f"source.{field}", "one of " + ", ".join(repr(a) for a in allowed), source[field])
    if "episode_steps" in source:
        _check(source["episode_steps"], "integer", "source.episode_steps")
        _at_least(source["episode_steps"], 1, False, "source.episode_steps", "steps per episode")
    if "read_lag" in source:
        _check(source["read_lag"], "number", "source.read_lag")
        _at_least(source["read_lag"], 0, False, "source.read_lag", "seconds before a step's end")
    return obj


def protocol_of(models: dict) -> str:
    """How a (validated) file's samples were collected: 'pylrauv' or 'mask' (files written before these keys)."""
    return models.get("source", {}).get("protocol", LEGACY["protocol"])


def measure_of(models: dict) -> str:
    """Which heading change a (validated) file was fitted on: 'course' or 'yaw' (files written before these keys)."""
    return models.get("source", {}).get("measure", LEGACY["measure"])


def load(path: str | None = None) -> dict:
    """Read and validate a coefficients file (default: models/heading_models.json); a file that
    cannot be read or used raises HeadingModelsError naming it."""
    path = path or DEFAULT_PATH
    try:
        with open(path) as f:
            obj = json.load(f)
    except OSError as e:
        raise HeadingModelsError(f"heading models {path}: cannot read: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise HeadingModelsError(f"heading models {path}: not valid JSON: {e}") from None
    return validate(obj, f"heading models {path}")


@struct.dataclass
class HeadingTable:
    """Linear heading models of one step length, sorted by propeller speed."""

    props: jnp.ndarray  # [P] rad/s, ascending
    coef: jnp.ndarray  # [P] rad of heading per rad of this step's rudder
    coef_prev: jnp.ndarray  # [P] rad of heading per rad of the previous step's rudder
    intercept: jnp.ndarray  # [P] rad


@struct.dataclass
class HeadingParams:
    speed_coef: jnp.ndarray  # [] m/s per rad/s
    speed_intercept: jnp.ndarray  # [] m/s
    tables: dict  # 'dt_<seconds>' -> HeadingTable (keys are static structure)


def dt_key(step_s: float) -> str:
    return f"dt_{int(round(step_s))}"


def to_params(models: dict) -> HeadingParams:
    tables = {}
    for key, table in models["heading"].items():
        rows = sorted((_suffix_number(k, "prop_", key), m) for k, m in table.items())
        tables[dt_key(_suffix_number(key, "dt_", "heading"))] = HeadingTable(
            props=jnp.asarray([p for p, _ in rows], jnp.float32),
            coef=jnp.asarray([m["coef"] for _, m in rows], jnp.float32),
            coef_prev=jnp.asarray([m.get("coef_prev", 0.0) for _, m in rows], jnp.float32),
            intercept=jnp.asarray([m["intercept"] for _, m in rows], jnp.float32))
    return HeadingParams(speed_coef=jnp.float32(models["speed"]["coef"]),
                         speed_intercept=jnp.float32(models["speed"]["intercept"]), tables=tables)


def table_for(params: HeadingParams, step_s: float) -> HeadingTable:
    key = dt_key(step_s)
    if key not in params.tables:
        raise ValueError(f"heading models: no table {key!r} for step_s={step_s}; "
                         f"have {sorted(params.tables)}")
    return params.tables[key]


def lookup(params: HeadingParams, prop: jnp.ndarray, step_s: float) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(a, a', b) of dpsi = a*rudder + a'*previous rudder + b at propeller speed `prop` (any shape),
    linear in prop between fitted models and held constant beyond the table's ends."""
    table = table_for(params, step_s)
    return (_interp(prop, table.props, table.coef), _interp(prop, table.props, table.coef_prev),
            _interp(prop, table.props, table.intercept))


def whole_turn(table: HeadingTable, prop: jnp.ndarray) -> jnp.ndarray:
    """a + a' of one table at `prop` (as `lookup` reads them): the heading change per rad of a rudder
    held over consecutive steps, per step, and the whole turn of one held for a single step."""
    return _interp(prop, table.props, table.coef) + _interp(prop, table.props, table.coef_prev)


def held_gain(params: HeadingParams, prop: jnp.ndarray, step_s: float) -> jnp.ndarray:
    """`whole_turn` of the step length's table: rad of heading per rad of a held rudder per step."""
    return whole_turn(table_for(params, step_s), prop)


def _interp(x, xp, fp):
    """jnp.interp for a short table, by comparing against every entry: jnp.interp's binary search
    is a while loop, a per-step cost on GPU for a table of ~15 entries."""
    x = jnp.asarray(x, jnp.float32)
    i = jnp.clip(jnp.sum(x[..., None] >= xp, -1) - 1, 0, max(xp.shape[0] - 2, 0))
    j = jnp.minimum(i + 1, xp.shape[0] - 1)
    span = jnp.where(xp[j] > xp[i], xp[j] - xp[i], 1.0)
    t = jnp.clip((x - xp[i]) / span, 0.0, 1.0)
    return fp[i] + t * (fp[j] - fp[i])


def speed(params: HeadingParams, prop: jnp.ndarray) -> jnp.ndarray:
    """Cruising speed (m/s) at propeller speed `prop`; never negative."""
    return jnp.maximum(params.speed_coef * prop + params.speed_intercept, 0.0)


def prop_for_speed(params: HeadingParams, v: jnp.ndarray) -> jnp.ndarray:
    """The propeller speed whose cruising speed is `v` (inverse of the speed law)."""
    return (v - params.speed_intercept) / params.speed_coef
