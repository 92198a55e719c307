"""Write tests/data/eval_golden.json: the eval's metrics on the tests' quick settings, per golden row.

    python scripts/make_eval_golden.py

tests/test_eval.py checks the eval against these numbers bit for bit, so a change that should move
no number (a refactor) shows that it did not. Regenerate them only when the numbers are meant to
move (new heading models, a new task rule) and say so in the commit. The rows are the configs'
circle runs in the worlds tests/test_eval.py runs them in, and two shipped policies in the surrogate.
"""
from __future__ import annotations

import json
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_eval import QUICK, WORLDS  # noqa: E402  (the settings are the tests')

from eval import gazebo_like  # noqa: E402
from sim import atomic  # noqa: E402

OUT = ROOT / "tests" / "data" / "eval_golden.json"
KEEP = ("distance_all_pairs_mean", "distance_nearest_mean", "follow_rate", "min_agent_distance", "p_collision",
        "p_lose_step", "p_lose_target", "tracking_error_mean", "tracking_error_per_episode", "tracking_error_std")


def rows() -> dict:
    """Golden name -> the eval's arguments (besides --out)."""
    no_policy = [a for a in QUICK if a not in ("--policy", "circle")]
    out = {f"{config} circle": ["--config", config, "--world", world, *QUICK] for config, world in WORLDS.items()}
    for config in ("1v1slow", "3v3"):
        out[f"{config} shipped"] = ["--config", config, "--world", "surrogate", *no_policy]
    return dict(sorted(out.items()))


def main() -> None:
    golden = {}
    for name, args in rows().items():
        with tempfile.TemporaryDirectory() as tmp:
            worlds = gazebo_like.main([*args, "--out", tmp])["worlds"]
        golden[name] = {world: {k: metrics.get(k) for k in KEEP} for world, metrics in sorted(worlds.items())}
        print(name, {w: round(m["tracking_error_mean"], 3) for w, m in golden[name].items()}, flush=True)
    atomic.write_bytes(OUT, (json.dumps(golden, indent=1, sort_keys=True) + "\n").encode())
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
