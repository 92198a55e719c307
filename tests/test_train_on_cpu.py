"""rl.learn.train as the README gives it, on a machine without a GPU: the GPU-sized presets run CPU-sized
unless --full-size is given (with a note saying so), a progress line follows the first update, the
--minutes budget ends the run, and the checkpoint is written before it exits."""
from __future__ import annotations

import argparse
import json

import pytest

from rl.learn import checkpoint, sizes, train as rl_train
from rl.learn.presets import CPU_OVERRIDES
from sim import cli


@pytest.mark.parametrize("flags, backend, expected, noted", [
    ([], "cpu", True, True),             # a CPU: CPU-sized, and the user is told
    ([], "gpu", False, False),           # a GPU: the preset's sizes
    (["--cpu"], "gpu", True, False),     # asked for
    (["--full-size"], "cpu", False, False),
    (["--cpu"], "cpu", True, False),
])
def test_the_run_size_follows_the_backend_unless_asked(flags, backend, expected, noted):
    parser = argparse.ArgumentParser()
    sizes.add_size_args(parser)
    cpu, note = sizes.cpu_sized(parser.parse_args(flags), backend)
    assert cpu is expected
    assert (note is not None) is noted
    if noted:
        assert "--full-size" in note


def test_cpu_and_full_size_exclude_each_other(capsys):
    parser = cli.ArgumentParser(prog="p")
    sizes.add_size_args(parser)
    with pytest.raises(SystemExit) as e:
        parser.parse_args(["--cpu", "--full-size"])
    assert e.value.code == 2 and "not allowed with" in capsys.readouterr().err


@pytest.mark.slow
def test_the_readme_training_command_on_a_cpu(tmp_path, capsys):
    """`python -m rl.learn.train --preset 1v1slow --out runs/1v1slow --minutes 2` (shortened): GPU-sized,
    its first chunk (2048 envs x 128 steps) ran 7 minutes on 2 cores without a line."""
    out = tmp_path / "run"
    # a minute's budget and 4 updates: it ends by whichever comes first (setting up and compiling count;
    # on a loaded 2-core machine that alone is ~40 s)
    rl_train.main(["--preset", "1v1slow", "--out", str(out), "--minutes", "1", "--steps", "4096",
                   "--eval-envs", "0", "--results", str(tmp_path / "results.jsonl")])
    printed = capsys.readouterr().out
    assert "JAX sees no GPU, so the run is CPU-sized" in printed
    assert "update 1/" in printed  # progress from the first update on (log_every 1 CPU-sized)
    ckpt = checkpoint.load(str(out / rl_train.CHECKPOINT))
    assert ckpt.config.num_envs == CPU_OVERRIDES["num_envs"]
    assert ckpt.config.num_steps == CPU_OVERRIDES["num_steps"]
    assert ckpt.update >= 1
    record = json.loads((tmp_path / "results.jsonl").read_text().splitlines()[-1])
    assert record["updates"] == ckpt.update and record["complete"] == (ckpt.update == 4)


def test_the_fine_tunes_have_their_own_cpu_sizing():
    """A stage's CPU sizing goes over CPU_OVERRIDES, its task fields merged into the stage's (the
    team kept, the particles lowered), and only CPU-sized: the GPU sizes stay the preset's."""
    from rl.learn.presets import FINE_TUNE_CPU, get_preset
    cpu, gpu = get_preset("3v3_ft", cpu=True), get_preset("3v3_ft")
    assert (cpu.num_envs, cpu.num_steps, cpu.num_minibatches, cpu.update_epochs) == (
        FINE_TUNE_CPU["num_envs"], FINE_TUNE_CPU["num_steps"], FINE_TUNE_CPU["num_minibatches"],
        FINE_TUNE_CPU["update_epochs"])
    assert cpu.task == {**gpu.task, "n_particles": FINE_TUNE_CPU["task"]["n_particles"]}
    assert gpu.task["n_particles"] != cpu.task["n_particles"] and gpu.num_envs != cpu.num_envs
    assert get_preset("3v3", cpu=True).num_envs == CPU_OVERRIDES["num_envs"]  # the others: the plain sizing
    # an override on the command line still wins over the sizing
    assert get_preset("3v3_ft", cpu=True, update_epochs=4).update_epochs == 4
