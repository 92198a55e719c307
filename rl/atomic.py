"""Atomic file writes: the bytes go to a temporary file in the target's folder, are fsynced, then
`os.replace`d over the target, so a reader never sees half a file and a failed write leaves the old
file intact. Every checkpoint, coefficients file, results file and figure of the project goes
through here."""
from __future__ import annotations

import io
import json
import os
import tempfile


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: str | os.PathLike, obj) -> None:
    write_bytes(path, (json.dumps(obj, indent=1) + "\n").encode())


def save_figure(path: str | os.PathLike, fig, **savefig_kwargs) -> None:
    """A matplotlib figure as a PNG, atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **savefig_kwargs)
    write_bytes(path, buf.getvalue())
