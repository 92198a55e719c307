"""sim/atomic.py: every output file (results, coefficients, checkpoints, figures, videos) gets the mode
the umask gives any new file, and a failed write leaves the old file and no temporary file."""
from __future__ import annotations

import os
import stat
from types import SimpleNamespace

import numpy as np
import pytest

from sim import atomic


@pytest.fixture(params=[0o022, 0o077, 0o002])
def umask(request):
    old = os.umask(request.param)
    yield request.param
    os.umask(old)


def _figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    return fig


def _checkpoint(path):
    from rl.learn import checkpoint
    from rl.learn.presets import get_preset
    state = SimpleNamespace(actor={}, critic={}, key=np.zeros(2, np.uint32), update=0)
    checkpoint.save(path, state, get_preset("1v1", cpu=True, checkpoint_env_state=False))


def _video(path):
    from eval import video
    video.write_video(path, np.zeros((2, 80, 96, 3), np.uint8), fps=10)


WRITERS = {
    "results.json": lambda p: atomic.write_json(p, {"a": 1}),
    "blob.bin": lambda p: atomic.write_bytes(p, b"x"),
    "plot.png": lambda p: atomic.save_figure(p, _figure()),
    "checkpoint.msgpack": _checkpoint,
    "episode.gif": _video,
    "episode.mp4": _video,
}


@pytest.mark.parametrize("name", list(WRITERS))
def test_outputs_respect_the_umask(name, umask, tmp_path):
    path = tmp_path / "sub" / name  # the folder is created too
    WRITERS[name](path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in path.parent.iterdir()] == [name]  # no temporary file left


def test_an_overwritten_file_gets_the_umask_mode_too(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("old")
    os.chmod(path, 0o600)
    old = os.umask(0o022)
    try:
        atomic.write_json(path, {"new": True})
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644 and "new" in path.read_text()


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.mp4"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic.replacing(path, suffix=".mp4") as tmp:
            open(tmp, "wb").write(b"half")
            raise RuntimeError("the writer failed")
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["out.mp4"]
