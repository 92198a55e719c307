"""Atomic file writes: the bytes go to a temporary file in the target's folder, are fsynced, then
`os.replace`d over the target, so a reader never sees half a file and a failed write leaves the old
file intact. Every checkpoint, coefficients file, results file, figure and video of the project goes
through here. The temporary file is created as `open` would create the target (mode 0o666 less the
umask: 0644 under 022), not 0600 as `tempfile.mkstemp` makes it, so the outputs are as readable as
any other file the user writes."""
from __future__ import annotations

import contextlib
import io
import json
import os
import secrets


def _create_temp(path: str, suffix: str) -> str:
    """The name of a new, empty file next to `path`, of the umask's mode."""
    folder, base = os.path.split(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    while True:  # a random name, taken by another writer once in 2**32 times
        tmp = os.path.join(folder, f".{base}.{secrets.token_hex(4)}{suffix}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return tmp
        except FileExistsError:
            continue


@contextlib.contextmanager
def replacing(path: str | os.PathLike, suffix: str = ".tmp"):
    """The name of a new temporary file next to `path`, for a writer that wants a file name (ffmpeg,
    say): when the block ends it replaces `path`; if the block raises, it is removed instead."""
    tmp = _create_temp(os.fspath(path), suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with replacing(path) as tmp:
        with open(tmp, "wb") as f:  # the file exists: its mode stays the one it was created with
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_json(path: str | os.PathLike, obj) -> None:
    """`obj` as JSON; a NaN or infinity in it is refused (ValueError), not written as the bare
    `NaN` most JSON readers reject."""
    write_bytes(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


def save_figure(path: str | os.PathLike, fig, **savefig_kwargs) -> None:
    """A matplotlib figure as a PNG, atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **savefig_kwargs)
    write_bytes(path, buf.getvalue())
