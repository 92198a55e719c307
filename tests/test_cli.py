"""Every CLI as a new user meets it: a bad number, file or name is one line on stderr naming the flag
and its valid range (exit status 2, nothing run; rl.learn.train's bad checkpoints too), usage lines name
`python -m ...` and rl.learn.train's help every preset, the eval writes under the current folder, the
PettingZoo adapter refuses an unknown world, and the printed table flags coarse probabilities."""
from __future__ import annotations

import argparse
import json
from types import SimpleNamespace

import numpy as np
import pytest

from cli_checks import refused
from eval import gazebo_like, runner, sweep
from rl.learn import train as rl_train
from sim import cli
from surrogate_fit import __main__ as surrogate_fit


@pytest.mark.parametrize("check, text, message", [
    (cli.positive_int, "0", "must be a whole number >= 1, got '0'"),
    (cli.positive_int, "-5", ">= 1"),
    (cli.positive_int, "1.5", ">= 1"),
    (cli.positive_int, "abc", ">= 1"),
    (cli.nonnegative_int, "-1", ">= 0"),
    (cli.positive_float, "0", "must be a number > 0, got '0'"),
    (cli.positive_float, "nan", "> 0"),
    (cli.positive_float, "inf", "> 0"),
    (cli.nonnegative_float, "-0.1", ">= 0"),
    (cli.int_at_least(2), "1", ">= 2"),
])
def test_number_checks_refuse_out_of_range_values(check, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message.replace("(", r"\(")):
        check(text)


def test_number_checks_take_valid_values():
    assert cli.positive_int("3e7") == 30_000_000 and cli.positive_int("12345678901234567") == 12345678901234567
    assert cli.nonnegative_int("0") == 0 and cli.positive_float("0.5") == 0.5 and cli.nonnegative_float("0") == 0.0


def test_counted_nouns():
    assert cli.count(1, "episode") == "1 episode" and cli.count(2, "episode") == "2 episodes"


@pytest.mark.parametrize("argv, flag, bound", [
    (["--episodes", "0"], "--episodes", ">= 1"),
    (["--particles", "0"], "--particles", ">= 1"),
    (["--particles", "-5"], "--particles", ">= 1"),
    (["--steps", "-5"], "--steps", ">= 1"),
    (["--video", "x.gif", "--video-fps", "0"], "--video-fps", "> 0"),
    (["--video", "x.gif", "--video-frames", "0"], "--video-frames", ">= 1"),
])
def test_eval_refuses_bad_numbers(argv, flag, bound, capsys):
    line = refused(gazebo_like.main, argv, capsys)
    assert line.startswith("python -m eval.gazebo_like: error: argument " + flag) and bound in line


def test_eval_refuses_an_out_that_is_a_file(tmp_path, capsys):
    existing = tmp_path / "results.json"
    existing.write_text("{}")
    for out in (existing, existing / "sub"):
        line = refused(gazebo_like.main, ["--out", str(out)], capsys)
        assert "argument --out" in line and "is an existing file" in line


@pytest.mark.parametrize("argv, flag", [
    (["--episodes", "0"], "--episodes"),
    (["--steps", "0"], "--steps"),
    (["--particles", "-5"], "--particles"),
    (["--batch", "0"], "--batch"),
    (["--current-period", "0"], "--current-period"),
])
def test_sweep_refuses_bad_numbers(argv, flag, tmp_path, capsys):
    line = refused(sweep.main, ["--vary", "current", "--out", str(tmp_path), *argv], capsys)
    assert line.startswith("python -m eval.sweep: error: argument " + flag)


def test_sweep_refuses_an_empty_training_range(tmp_path, capsys):
    line = refused(sweep.main, ["--vary", "current", "--out", str(tmp_path), "--train-range", "2", "1"], capsys)
    assert "--train-range" in line


@pytest.mark.parametrize("argv, flag", [
    (["--n", "0"], "--n"), (["--n", "1"], "--n"), (["--batch", "0"], "--batch"),
    (["--dts", "30", "-1"], "--dts"), (["--props", "10"], "--props"),
])
def test_surrogate_fit_refuses_bad_numbers(argv, flag, capsys):
    line = refused(surrogate_fit.main, argv, capsys)
    assert line.startswith(f"python -m surrogate_fit: error: argument {flag}")


@pytest.mark.parametrize("argv, expected", [
    (["--num-envs", "0"], "argument --num-envs: must be a whole number >= 1"),
    (["--steps", "-5"], "argument --steps: must be a whole number >= 1"),
    (["--minutes", "-1"], "argument --minutes: must be a number > 0"),
    (["--eval-envs", "-1"], "argument --eval-envs: must be a whole number >= 0"),
    (["--set", "num_envs=abc"], "argument --set: num_envs must be a whole number >= 1, got 'abc'"),
    (["--set", "num_envs=0"], "argument --set: num_envs must be a whole number >= 1"),
    (["--set", "nope=1"], "argument --set: unknown TrainConfig key 'nope'"),
    (["--set", "network=cnn"], "argument --set: network must be one of transformer, rnn"),
    (["--set", "num_envs"], "argument --set: expected KEY=VALUE"),
    (["--cpu", "--num-envs", "3"], "not divisible by num_minibatches"),
])
def test_train_refuses_bad_settings(argv, expected, tmp_path, capsys):
    line = refused(rl_train.main, ["--preset", "1v1slow", "--out", str(tmp_path / "run"), *argv], capsys)
    assert line.startswith("python -m rl.learn.train: error: ") and expected in line
    assert not (tmp_path / "run").exists()


def test_train_refuses_an_unknown_preset_listing_every_one(capsys):
    from rl.learn.presets import STAGES
    line = refused(rl_train.main, ["--preset", "9v9"], capsys)
    assert "9v9" in line and all(repr(name) in line for name in STAGES)


def test_train_refuses_a_corrupt_init(tmp_path, capsys):
    bad = tmp_path / "bad.msgpack"
    bad.write_bytes(b"\x00not a checkpoint")
    line = refused(rl_train.main, ["--preset", "1v1slow", "--cpu", "--init", str(bad), "--out",
                                   str(tmp_path / "run"), "--results", str(tmp_path / "r.jsonl")], capsys)
    assert "corrupt checkpoint" in line and str(bad) in line


def test_train_refuses_to_resume_a_run_of_other_settings(tmp_path, capsys):
    from rl.learn import checkpoint
    from rl.learn.presets import get_preset
    out = tmp_path / "run"
    state = SimpleNamespace(actor={}, critic={}, key=np.zeros(2, np.uint32), update=0)
    other = get_preset("1v1slow", cpu=True, num_envs=8, checkpoint_env_state=False)
    checkpoint.save(str(out / rl_train.CHECKPOINT), state, other)
    line = refused(rl_train.main, ["--preset", "1v1slow", "--cpu", "--out", str(out),
                                   "--results", str(tmp_path / "r.jsonl")], capsys)
    assert "different config" in line and "num_envs" in line


def test_train_help_lists_every_preset(capsys):
    from rl.learn.presets import STAGES
    with pytest.raises(SystemExit) as e:
        rl_train.main(["--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and out.startswith("usage: python -m rl.learn.train")
    assert all(name in out for name in STAGES)


@pytest.mark.parametrize("main, prog", [(gazebo_like.main, "python -m eval.gazebo_like"),
                                        (sweep.main, "python -m eval.sweep")])
def test_usage_names_the_module(main, prog, capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert capsys.readouterr().out.startswith(f"usage: {prog} ")


def test_pettingzoo_refuses_an_unknown_world():
    from eval.pettingzoo_env import UTrackingParallelEnv
    with pytest.raises(ValueError, match="unknown world 'nope'; valid worlds: surrogate, mjx"):
        UTrackingParallelEnv("3v3", world="nope")


def _results(episodes: int) -> dict:
    metrics = dict(distance_nearest_mean=50.0, distance_all_pairs_mean=80.0, tracking_error_mean=5.0,
                   tracking_error_std=1.0, p_collision=0.0, p_lose_target=100.0, p_lose_step=3.0,
                   follow_rate=90.0, wall_s=1.0)
    return {"steps": 1, "episodes": episodes, "worlds": {"surrogate": metrics}}


def test_table_flags_probabilities_from_few_episodes(capsys):
    gazebo_like.print_table("1v1slow", _results(1), 1)
    out = capsys.readouterr().out
    assert "1v1slow: 1 episode of 1 step\n" in out
    row = next(line for line in out.splitlines() if line.startswith("surrogate"))
    assert "0.0* " in row and "100.0* " in row
    assert f"* from 1 episode, fewer than {runner.FEW_EPISODES}" in out
    gazebo_like.print_table("1v1slow", _results(20), 20)
    out = capsys.readouterr().out
    assert "20 episodes of 1 step" in out and "*" not in out


def test_eval_writes_under_the_current_folder_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    gazebo_like.main(["--config", "1v1slow", "--world", "surrogate", "--episodes", "1", "--steps", "2",
                      "--particles", "16", "--policy", "circle"])
    assert json.loads((tmp_path / "out" / "1v1slow" / "results.json").read_text())["episodes"] == 1
    out = capsys.readouterr().out
    assert "1 episode x 2 steps per world" in out and "1 episodes" not in out


def test_train_config_names_a_field_of_the_wrong_kind():
    from rl.learn.config import TrainConfig
    with pytest.raises(ValueError, match="num_envs must be a whole number >= 1, got 'abc'"):
        TrainConfig(num_envs="abc")
    with pytest.raises(ValueError, match="anneal_lr must be true or false"):
        TrainConfig.from_dict({"anneal_lr": "no"})


@pytest.mark.parametrize("argv, flag", [
    (["--minutes", "-1"], "--minutes"), (["--eval-envs", "-1"], "--eval-envs"),
    (["--set", "num_envs=abc"], "--set"), (["--steps", "1v1=0"], "--steps"),
])
def test_curriculum_refuses_bad_settings(argv, flag, tmp_path, capsys):
    from rl.learn import curriculum
    line = refused(curriculum.main, ["--out", str(tmp_path / "c"), *argv], capsys)
    assert line.startswith("python -m rl.learn.curriculum: error: ") and flag in line


@pytest.mark.parametrize("argv, flag", [
    (["--drift-steps", "0"], "--drift-steps"), (["--drift-dt", "-30"], "--drift-dt"),
    (["--drift-episodes", "0"], "--drift-episodes"), (["--preset", "huge"], "--preset"),
])
def test_surrogate_report_refuses_bad_settings(argv, flag, tmp_path, capsys):
    from surrogate_fit import report
    line = refused(report.main, ["--out", str(tmp_path / "r.md"), *argv], capsys)
    assert line.startswith("python -m surrogate_fit.report: error: argument " + flag)


@pytest.mark.parametrize("where", ["a folder", "under a file"])
def test_train_refuses_a_results_file_it_cannot_write_before_training(where, tmp_path, monkeypatch, capsys):
    results = tmp_path if where == "a folder" else tmp_path / "file" / "r.jsonl"
    (tmp_path / "file").write_text("")
    monkeypatch.setattr(rl_train, "train", lambda *a, **k: pytest.fail("training started"))
    line = refused(rl_train.main, ["--preset", "1v1slow", "--cpu", "--out", str(tmp_path / "run"),
                                   "--results", str(results)], capsys)
    assert line.startswith(f"python -m rl.learn.train: error: argument --results: ") and str(results) in line
    assert not (tmp_path / "run").exists()


def test_the_results_check_takes_a_new_file_in_new_folders(tmp_path):
    assert cli.output_file(str(tmp_path / "a" / "b" / "r.jsonl")) == str(tmp_path / "a" / "b" / "r.jsonl")
    (tmp_path / "r.jsonl").write_text("{}\n")
    assert cli.output_file(str(tmp_path / "r.jsonl")) == str(tmp_path / "r.jsonl")


def help_of(main, capsys) -> tuple[dict, str]:
    """({first flag: its help text on one line} of `main --help`, the whole text)."""
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    options = text.split("\noptions:\n", 1)[1].split("\n\n", 1)[0]
    entries, flag = {}, None
    for line in options.splitlines():
        if line.startswith("  -"):
            flag = line.split()[0].rstrip(",")
            entries[flag] = line
        else:
            entries[flag] += " " + line.strip()
    return {f: " ".join(t.split()) for f, t in entries.items()}, " ".join(text.split())


@pytest.mark.parametrize("main", [rl_train.main, gazebo_like.main], ids=["rl.learn.train", "eval.gazebo_like"])
def test_every_flag_says_its_default(main, capsys):
    entries, _ = help_of(main, capsys)
    assert len(entries) > 10
    missing = [flag for flag, text in entries.items()
               if flag != "-h" and "default" not in text and "required" not in text]
    assert not missing, missing


def test_help_says_the_defaults_users_ask_about_and_that_rerunning_resumes(capsys):
    entries, text = help_of(rl_train.main, capsys)
    assert "default 0" in entries["--seed"] and "default runs/results.jsonl" in entries["--results"]
    assert "default: the preset's" in entries["--network"] and "default: the preset's" in entries["--num-envs"]
    assert "default: none" in entries["--set"]
    assert "Running the same command again resumes the run" in text
    assert "exit status 128 + the signal (143 for SIGTERM, 130 for SIGINT)" in text
    entries, _ = help_of(gazebo_like.main, capsys)
    assert "(default 5v5)" in entries["--config"] and "(default 0)" in entries["--seed"]


def test_a_run_stopped_by_sigterm_exits_143_without_its_evaluation(tmp_path, monkeypatch, capsys):
    # the signal arrives before the first chunk: the run writes its checkpoint and record at update 0
    # (only the weights' init is compiled), skips the evaluation and exits as a signalled process
    import contextlib
    import os
    import signal

    real = cli.stop_on_signal

    @contextlib.contextmanager
    def signalled_at_once():
        with real() as stop:
            os.kill(os.getpid(), signal.SIGTERM)  # through the real handler
            yield stop

    monkeypatch.setattr(cli, "stop_on_signal", signalled_at_once)
    monkeypatch.setattr(rl_train, "greedy_eval", lambda *a, **k: pytest.fail("evaluated after SIGTERM"))
    out, results = tmp_path / "run", tmp_path / "r.jsonl"
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as e:
        rl_train.main(["--preset", "1v1slow", "--cpu", "--eval-envs", "4", "--out", str(out),
                       "--results", str(results)])
    assert e.value.code == 128 + signal.SIGTERM == 143
    assert signal.getsignal(signal.SIGTERM) is before
    assert "stopped by SIGTERM at update 0/" in capsys.readouterr().err
    assert (out / rl_train.CHECKPOINT).exists()
    (record,) = [json.loads(line) for line in results.read_text().splitlines()]
    assert record["stopped_by"] == "SIGTERM" and not record["complete"] and record["greedy_eval"] == {}


def _bad_coefficients(tmp_path, monkeypatch) -> str:
    from rl.task import heading_models as hm
    from test_model_validation import _models_file
    path = _models_file(tmp_path, lambda m: m["speed"].update(coef=float("nan")))
    monkeypatch.setattr(hm, "DEFAULT_PATH", str(path))
    return f"heading models {path}: speed.coef"


def _bad_vehicle(tmp_path, monkeypatch) -> str:
    # every command builds its MuJoCo model through sim.scene.build_scene with the shipped path:
    # the same parse and checks, on a copy with an impossible mass
    from sim import scene
    from test_model_validation import model_copy
    path = model_copy(tmp_path, 'mass="147.37"', 'mass="-147.37"')
    build = scene.build_scene
    monkeypatch.setattr(scene, "build_scene", lambda names, model_path=None, *a, **k: build(names, path, *a, **k))
    return f"{path}: <inertial> of <body name=\"hull\"> mass"


def _commands():
    from rl.learn import curriculum, imitate
    from sim import demo
    from surrogate_fit import report
    return {
        "eval.gazebo_like": (gazebo_like.main, ["--config", "1v1slow", "--episodes", "1", "--steps", "2"]),
        "eval.sweep": (sweep.main, ["--vary", "current", "--config", "1v1slow", "--episodes", "1", "--steps", "2"]),
        "rl.learn.imitate": (imitate.main, ["--plot", ""]),
        "rl.learn.curriculum": (curriculum.main, ["--cpu", "--only", "1v1"]),
        "surrogate_fit.report": (report.main, []),
        "sim.demo": (demo.main, ["--seconds", "10"]),
    }


# rl.learn.train's coefficients file and surrogate_fit's vehicle model: tests/test_model_validation.py
@pytest.mark.parametrize("command, bad", [
    ("eval.gazebo_like", "coefficients"), ("eval.gazebo_like", "vehicle"),
    ("eval.sweep", "coefficients"), ("eval.sweep", "vehicle"),
    ("rl.learn.imitate", "coefficients"), ("rl.learn.curriculum", "coefficients"),
    ("surrogate_fit.report", "coefficients"), ("surrogate_fit.report", "vehicle"),
    ("sim.demo", "vehicle"),
])
def test_every_command_refuses_a_bad_model_file_in_one_line(command, bad, tmp_path, monkeypatch, capsys):
    expected = (_bad_coefficients if bad == "coefficients" else _bad_vehicle)(tmp_path, monkeypatch)
    main, argv = _commands()[command]
    out = tmp_path / "out"
    outputs = {"surrogate_fit.report": ["--out", str(out / "r.md")], "sim.demo": []}.get(command, ["--out", str(out)])
    line = refused(main, [*argv, *outputs], capsys)
    assert line.startswith(f"python -m {command}: error: {expected}"), line
    assert not out.exists() or not any(p.is_file() for p in out.rglob("*"))
