"""The curriculum driver: stages run after their parents from the parent's weights, a finished
stage is skipped on the next job, a stage whose parent is unfinished is refused, the wall-time
budget is honoured, and export ships a loadable policy (refusing unfinished stages)."""
import json
import os

import pytest

from rl.learn import curriculum
from rl.learn.checkpoint import CheckpointError
from rl.learn.policy import Policy
from rl.learn.presets import IMITATION, STAGES, get_preset
from rl.learn.train import CHECKPOINT

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out

# Tiny networks and batches: one or two CPU updates of 8 envs x 16 steps per stage.
TINY = dict(embed_dim=16, n_heads=2, ff_dim=32, num_envs=8, num_steps=16, num_minibatches=1,
            update_epochs=1, log_every=1)
STEPS = {"1v1": 128, "1v1_h256": 256}


def lines(path):
    with open(path) as f:
        return [line for line in f if line.strip()]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("curriculum"))
    status = curriculum.run(out, ("1v1", "1v1_h256"), STEPS, cpu=True, overrides=TINY,
                            eval_envs=0, quiet=True)
    return out, status


def test_stages_in_order_from_the_parent(trained):
    out, status = trained
    assert status == {"1v1": "trained", "1v1_h256": "trained"}
    child = curriculum.checkpoint.load(os.path.join(out, "1v1_h256", CHECKPOINT))
    assert child.update == 2 and child.config.preset == "1v1_h256"
    assert child.meta["init"] == os.path.join(out, "1v1", CHECKPOINT)
    assert child.meta["reset_critic"] is False
    summary = json.load(open(os.path.join(out, "curriculum.json")))
    assert set(summary["stages"]) == {"1v1", "1v1_h256"}
    assert summary["stages"]["1v1_h256"]["steps"] == 256


def test_each_stage_writes_its_learning_curves(trained):
    """rl.learn.train keeps one history line per chunk (env steps, wall time, return, tracking error,
    collisions) and draws them to the stage's learning.png."""
    out, _ = trained
    history = [json.loads(line) for line in lines(os.path.join(out, "1v1_h256", "history.jsonl"))]
    assert [h["update"] for h in history] == [1, 2] and history[1]["env_steps"] == 256
    assert {"return", "tracking_error", "collision_rate", "wall_s"} <= set(history[0])
    assert os.path.getsize(os.path.join(out, "1v1_h256", "learning.png")) > 1000


def test_finished_stages_are_skipped(trained):
    out, _ = trained
    before = lines(os.path.join(out, "results.jsonl"))
    status = curriculum.run(out, ("1v1", "1v1_h256"), STEPS, cpu=True, overrides=TINY,
                            eval_envs=0, quiet=True)
    assert status == {"1v1": "done", "1v1_h256": "done"}
    assert lines(os.path.join(out, "results.jsonl")) == before


def test_a_finished_stage_of_another_scenario_is_refused(trained):
    out, _ = trained
    other = {**TINY, "task": {"n_agents": 1, "n_targets": 1, "target_view": "assigned"}}
    with pytest.raises(curriculum.CurriculumError, match="1v1.*was trained for task.*move that folder away"):
        curriculum.run(out, ("1v1",), STEPS, cpu=True, overrides=other, eval_envs=0, quiet=True)


def test_a_stage_needs_its_finished_parent(tmp_path):
    with pytest.raises(curriculum.CurriculumError, match="parent 1v1"):
        curriculum.run(str(tmp_path), ("1v1_h256",), STEPS, cpu=True, overrides=TINY, quiet=True)


def test_no_stage_starts_without_time(tmp_path):
    status = curriculum.run(str(tmp_path), ("1v1",), STEPS, minutes=0.5, cpu=True,
                            overrides=TINY, quiet=True)
    assert status == {"1v1": "not started"}
    assert not os.path.exists(os.path.join(tmp_path, "1v1", CHECKPOINT))


def test_export_ships_a_loadable_policy(trained, tmp_path):
    out, _ = trained
    rows = curriculum.export(out, str(tmp_path), {"1v1fast": "1v1_h256"})
    assert len(rows) == 1 and rows[0].startswith("| 1v1fast.msgpack | 1v1_h256 | 1v1 | 256 |")
    shipped = os.path.join(tmp_path, "1v1fast.msgpack")
    assert Policy.load(shipped) is not None
    # actor only: no critic or optimiser state, so less than half the full checkpoint
    ckpt = curriculum.checkpoint.load(shipped)
    assert set(ckpt.state) == {"actor"} and set(ckpt.state["actor"]) == {"params"}
    assert ckpt.meta["actor_only"] and ckpt.meta["lineage"]["source"].endswith(os.path.join("1v1_h256", CHECKPOINT))
    assert os.path.getsize(shipped) < 0.5 * os.path.getsize(os.path.join(out, "1v1_h256", CHECKPOINT))
    with pytest.raises(CheckpointError, match="not found"):
        curriculum.export(out, str(tmp_path), {"3v3": "3v3"})


def test_stage_budgets_are_whole_updates_of_each_preset():
    assert set(curriculum.ORDER) == set(curriculum.STEPS) == {
        s for s in STAGES if s != "1v1slow" and STAGES[s].parent != IMITATION}
    for stage in curriculum.ORDER:
        config = get_preset(stage, total_steps=curriculum.STEPS[stage])
        assert curriculum.STEPS[stage] % config.steps_per_update == 0, stage
        parent = STAGES[stage].parent
        assert parent is None or curriculum.ORDER.index(parent) < curriculum.ORDER.index(stage)
    assert set(curriculum.EXPORT.values()) <= set(curriculum.ORDER)
    assert curriculum.EXPORT == {"1v1fast": "1v1_near", "3v1": "3v1", "3v3": "3v3", "5v5": "5v5"}
    assert [s for s in STAGES if STAGES[s].reset_critic] == ["2v2", "2v1"]


def test_cli_with_a_compile_cache(tmp_path):
    """The CLI end to end in a fresh process: a one-stage curriculum, its summary, and compiled
    programs left in the --compile-cache folder for the next job."""
    import subprocess
    import sys

    tiny = [f"{k}={v}" for k, v in TINY.items()]
    cache = tmp_path / "cache"
    cmd = [sys.executable, "-m", "rl.learn.curriculum", "--out", str(tmp_path / "c"), "--cpu", "--only",
           "1v1", "--steps", "1v1=128", "--eval-envs", "0", "--compile-cache", str(cache),
           "--set", *tiny]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "curriculum: 1v1 trained" in done.stdout
    assert json.load(open(tmp_path / "c" / "curriculum.json"))["status"] == {"1v1": "trained"}
    assert any(cache.iterdir()), "no compiled program was cached"
