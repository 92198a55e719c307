"""Import MJX quietly: `from mujoco import mjx` prints "Failed to import warp" lines on stdout."""
from __future__ import annotations

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: E402

__all__ = ["mjx"]
