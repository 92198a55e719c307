"""Assemble the coefficients file, validate it with rl.task.heading_models, write it atomically."""
from __future__ import annotations

import hashlib
import os

from rl.task import heading_models
from sim import atomic


def sha256_of(path: str | os.PathLike) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def build(heading: dict, speed: dict, source: dict) -> dict:
    """The file's object (schema: `rl.task.heading_models.validate`), validated: raises ValueError naming a bad key."""
    obj = {"speed": dict(speed), "heading": heading, "source": dict(source)}
    return heading_models.validate(obj)


def write_atomic(obj: dict, path: str | os.PathLike) -> None:
    """Write JSON to a temporary file next to `path`, then os.replace it into place: a reader never
    sees a half-written file, and a failed write leaves the old file intact."""
    atomic.write_json(path, obj)
