"""surrogate_fit: exact fits on synthetic data (both protocols' sample layouts), PyLrauv's rudder
schedule, course against yaw on a short MJX run, a small CPU collection against the shipped file,
schema errors that name the bad key, atomic writes, the residual analysis, the CLI (which writes
under its run folder unless --out names the shipped file, and records the protocol and measure)."""
from __future__ import annotations

import copy
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from rl.task import heading_models as hm
from surrogate_fit import analysis, collect, fit, gazebo, write
from surrogate_fit.collect import DISCRETE_RUDDER, draw_inputs
from surrogate_fit.drift import rudder_walks

ROOT = pathlib.Path(__file__).resolve().parent.parent
MODEL_XML = ROOT / "models" / "lrauv.xml"


def synthetic_samples(truth: dict, speed=(0.0337, 0.002), n=50, seed=0, prev_gain=0.0):
    """Samples whose heading change is exactly a*cmd + b (+ prev_gain*prev) per (dt, prop)."""
    rng = np.random.default_rng(seed)
    parts = []
    for (dt, prop), (a, b) in truth.items():
        cmd = rng.uniform(-0.24, 0.24, n)
        prev = rng.choice(DISCRETE_RUDDER, n)
        v = speed[0] * prop + speed[1]
        parts.append({"dt": np.full(n, dt), "prop": np.full(n, prop), "cmd": cmd, "prev": prev,
                      "dpsi": a * cmd + b + prev_gain * prev, "dcourse": a * cmd + b + prev_gain * prev,
                      "path": np.full(n, v * dt),
                      "depth": rng.uniform(0, 20, n), "speed_start": np.full(n, v), "speed_end": np.full(n, v),
                      "dz": np.zeros(n)})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


TRUTH = {(30.0, 30.0): (6.8, -0.003), (30.0, 10.0): (2.3, 0.001), (20.0, 7.0): (1.1, 0.0),
         (60.0, 30.0): (13.5, 0.02)}


def test_fit_recovers_known_coefficients_exactly():
    samples = synthetic_samples(TRUTH, prev_gain=0.3)
    tables = fit.fit_heading(samples)
    assert sorted(tables) == ["dt_20", "dt_30", "dt_60"]
    assert sorted(tables["dt_30"]) == ["prop_10", "prop_30"]
    for (dt, prop), (a, b) in TRUTH.items():
        m = tables[fit.key("dt", dt)][fit.key("prop", prop)]
        assert m["coef"] == pytest.approx(a, abs=1e-10) and m["intercept"] == pytest.approx(b, abs=1e-10)
        assert m["coef_prev"] == pytest.approx(0.3, abs=1e-10)
        assert m["mae"] < 1e-10 and m["r2"] == pytest.approx(1.0, abs=1e-12) and m["n"] == 50
    # previous rudders that never differ from the commands leave nothing to fit a' on: a' = 0
    cmd = np.linspace(-0.24, 0.24, 9)
    held = fit.fit_heading_model(cmd, cmd, 6.6 * cmd)
    assert held["coef"] == pytest.approx(6.6, abs=1e-10) and held["coef_prev"] == 0.0
    speed = fit.fit_speed(samples)
    assert speed["coef"] == pytest.approx(0.0337, abs=1e-10) and speed["intercept"] == pytest.approx(0.002, abs=1e-10)
    assert fit.global_r2(tables, samples) == pytest.approx(1.0, abs=1e-12)
    assert fit.key("prop", 7.5) == "prop_7.5"
    with pytest.raises(ValueError, match="two distinct"):
        fit.fit_line(np.zeros(5), np.ones(5))


def test_analysis_finds_a_previous_rudder_term():
    # what a file of the paper's model (no a') misses: the analysis of the former shipped file
    samples = synthetic_samples(TRUTH, prev_gain=0.4)
    heading = fit.fit_heading(samples)
    for table in heading.values():
        for model in table.values():
            del model["coef_prev"]
    models = {"heading": heading, "speed": fit.fit_speed(samples)}
    rows = analysis.per_model(samples, models, steady={p: 0.0337 * p + 0.002 for _, p in TRUTH})
    for r in rows:
        assert r["mae"] > 0.01 and r["mae_with_prev"] < 1e-10  # the missing regressor explains it all
        assert r["mae_paper"] > 0.01  # a refit of the paper's model cannot take it up either
        assert r["prev_gain"] == pytest.approx(0.4, abs=1e-9)
        assert r["speed_law_mae"] < 1e-10 and r["max_abs_dz"] == 0.0


def test_report_tables_from_synthetic_results():
    from surrogate_fit import report
    samples = synthetic_samples(TRUTH, prev_gain=0.4)
    models = _valid_object()
    rows = analysis.per_model(samples, models, steady={p: 0.0337 * p + 0.002 for _, p in TRUTH})
    steps, n = 3, 8
    result = {"prop": np.repeat([10.0, 30.0], n // 2),
              "pos_err": {"arc": np.ones((steps, n))}, "heading_err": {"arc": np.full((steps, n), 0.01)}}
    text = "\n".join(report.models_table(models) + report.dt_summary(models) + report.misses_summary(rows)
                     + report.misses_tables(rows) + report.drift_table(result) + report.findings(rows, result))
    assert "dt_30/prop_30 | 6.8000" in text and "FAIL" not in text.split("dt_30/prop_30 | 6.8000")[1].split("\n")[0]
    assert "step 3" in text and "Drift (arc)" in text
    assert "a·γ + b" in report.misses_summary(rows)[0] and "the file's model" in report.misses_tables(rows)[0]
    carried = "\n".join(report.findings(rows, result, has_prev=True))  # a file with a', as shipped
    assert "the file's models carry it" in carried and "the paper's model" in carried
    assert "Adding a'" in "\n".join(report.findings(rows, result)) and "Adding a'" not in carried


def test_inputs_follow_the_action_mask():
    rng = np.random.default_rng(0)
    d = draw_inputs(rng, 30.0, 400)
    assert np.all(np.abs(d["prev"] - d["cmd"]) <= 0.12 + 1e-6)
    assert set(np.round(d["prev"], 6)) <= set(DISCRETE_RUDDER)
    assert np.all(np.abs(d["cmd"]) <= 0.24) and 0 <= d["depth"].min() and d["depth"].max() <= 20
    for v in DISCRETE_RUDDER:  # every discrete command appears
        assert np.any(np.isclose(d["cmd"], v))
    walks = rudder_walks(rng, 100, 10)
    assert np.all(np.abs(np.diff(walks, axis=0)) <= 0.12 + 1e-6) and np.all(np.abs(walks[0]) <= 0.12 + 1e-6)


def _valid_object():
    samples = synthetic_samples(TRUTH)
    return write.build(fit.fit_heading(samples), fit.fit_speed(samples),
                       {"model_sha256": "abc", "physics_dt": 0.1, "command": "python -m surrogate_fit"})


@pytest.mark.parametrize("mutate, message", [
    (lambda m: m["heading"]["dt_30"]["prop_30"].pop("mae"), "missing key heading.dt_30.prop_30.mae"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(coef="6.8"), "heading.dt_30.prop_30.coef: expected a finite number"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(n=12.0), "heading.dt_30.prop_30.n: expected an integer"),
    (lambda m: m["speed"].pop("intercept"), "missing key speed.intercept"),
    (lambda m: m["source"].pop("model_sha256"), "missing key source.model_sha256"),
    (lambda m: m["source"].update(physics_dt="0.1"), "source.physics_dt: expected a finite number"),
    (lambda m: m.update(heading=[]), "heading: expected an object"),
    (lambda m: m["source"].update(protocol="gazebo"), "source.protocol: expected one of 'pylrauv', 'mask'"),
    (lambda m: m["source"].update(measure="heading"), "source.measure: expected one of 'course', 'yaw'"),
    (lambda m: m["source"].update(episode_steps=0), "source.episode_steps: expected a number >= 1"),
])
def test_schema_errors_name_what_is_wrong(tmp_path, mutate, message):
    bad = copy.deepcopy(_valid_object())
    mutate(bad)
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        write.build(bad["heading"], bad["speed"], bad["source"])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        hm.load(str(path))


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    path = tmp_path / "heading_models.json"
    obj = _valid_object()
    write.write_atomic(obj, path)
    assert hm.load(str(path)) == json.loads(json.dumps(obj))
    broken = copy.deepcopy(obj)
    broken["source"]["unserialisable"] = {1, 2}
    with pytest.raises(TypeError):
        write.write_atomic(broken, path)
    assert hm.load(str(path)) == json.loads(json.dumps(obj))
    assert os.listdir(tmp_path) == ["heading_models.json"]  # no temporary file left behind


def test_shipped_file_comes_from_the_shipped_model():
    shipped = hm.load()
    src = shipped["source"]
    assert src["model_sha256"] == write.sha256_of(MODEL_XML)
    assert src["command"].startswith("python -m surrogate_fit")
    for dt in ("dt_20", "dt_30", "dt_60"):
        assert sorted(shipped["heading"][dt], key=lambda k: float(k[5:])) == \
            [f"prop_{p}" for p in (*range(5, 16), 20, 25, 30)]


@pytest.mark.slow
def test_small_cpu_collection_reproduces_the_shipped_coefficient(tmp_path):
    # One compile (dt 30, batch 8 episodes), 64 samples per prop: the CLI end to end on the small
    # preset, with the defaults the shipped file was fitted with (PyLrauv's episodes, the course, the
    # state read 2.4 s before each step ends: the 2.36 s derived from PyLrauv's code).
    from surrogate_fit.__main__ import main
    out, samples_path = tmp_path / "hm.json", tmp_path / "samples.npz"
    shipped = hm.load()
    assert shipped["source"]["read_lag"] == collect.READ_LAG
    obj = main(["--preset", "small", "--out", str(out), "--samples", str(samples_path), "--no-progress"])
    loaded = hm.load(str(out))
    assert loaded == json.loads(json.dumps(obj))
    assert loaded["source"]["model_sha256"] == write.sha256_of(MODEL_XML)
    assert loaded["source"]["physics_dt"] == pytest.approx(0.1)
    assert loaded["source"]["command"] == (f"python -m surrogate_fit --preset small "
                                           f"--out {out} --samples {samples_path} --no-progress")
    for key in ("protocol", "measure", "read_lag"):
        assert loaded["source"][key] == shipped["source"][key]
    ours, theirs = loaded["heading"]["dt_30"]["prop_30"], shipped["heading"]["dt_30"]["prop_30"]
    assert ours["coef"] == pytest.approx(theirs["coef"], rel=0.03)
    assert ours["coef"] + ours["coef_prev"] == pytest.approx(theirs["coef"] + theirs["coef_prev"], rel=0.03)

    s = dict(np.load(samples_path))
    start = s["step"] == 0  # each episode starts cruising straight, its first command rudder 0
    assert start.any() and np.all(s["cmd"][start] == 0) and np.all(np.abs(s["dpsi"][start]) < 1e-3)
    v30 = s["path"][start & (s["prop"] == 30)] / 30.0
    assert v30 == pytest.approx(1.0109, rel=0.005)  # steady speed at prop 30 (Gazebo: 1.0 +- 0.06)
    hard = s["prop"] == 30
    assert np.all(np.sign(s["dpsi"][hard & (s["cmd"] > 0.1)]) > 0)  # positive rudder turns CCW


def test_cli_help():
    r = subprocess.run([sys.executable, "-m", "surrogate_fit", "--help"], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    assert r.returncode == 0 and "--preset" in r.stdout and "--out" in r.stdout and "--model" in r.stdout


def test_a_bare_run_does_not_write_the_shipped_file(tmp_path, monkeypatch, capsys):
    # Run from the repository root, where a relative models/heading_models.json is the shipped file.
    from surrogate_fit.__main__ import default_out, parse_args
    monkeypatch.chdir(ROOT)
    shipped = os.path.abspath(hm.DEFAULT_PATH)
    for argv, preset in (([], "full"), (["--preset", "small"], "small")):
        out = parse_args(argv).out
        assert out == default_out(preset) == os.path.join("runs", f"surrogate_fit_{preset}", "heading_models.json")
        assert os.path.abspath(out) != shipped
    assert os.path.abspath(parse_args(["--out", "models/heading_models.json"]).out) == shipped
    with pytest.raises(SystemExit) as e:  # a folder is not a file to write
        parse_args(["--out", str(tmp_path)])
    assert e.value.code == 2 and "is a folder" in capsys.readouterr().err


# --- the course, PyLrauv's protocol, the file's record of both ---

def test_rudders_follow_pylrauvs_linear_controller():
    rudders = collect.linear_controller_rudders(np.random.default_rng(0), 2000, 40)
    turns = [np.flatnonzero(r) for r in rudders]
    assert {int(t[0]) for t in turns} == {2, 3, 4}  # the first turn after 2-4 straight steps
    gaps = np.concatenate([np.diff(t) for t in turns])
    assert set(gaps.tolist()) == {2, 3, 4}  # numpy randint(2, 5): 5 never comes
    size = np.abs(rudders[rudders != 0])
    assert size.min() >= 0.10 and size.max() <= 0.26 and abs(size.mean() - 0.18) < 0.005
    assert abs(np.mean(rudders[rudders != 0] > 0) - 0.5) < 0.02  # both ways, evenly


def test_fit_recovers_known_coefficients_from_pylrauv_episodes():
    # The pylrauv layout (one sample per episode step, the last episode cut to n per model) from
    # records whose course and yaw changes are exact lines of different slopes.
    rng = np.random.default_rng(1)
    # prop: course a, a', b; yaw a (the previous step's rudder turns the course on: a')
    truth = {5.0: (0.68, 0.19, 0.001, 1.4), 30.0: (6.052, 0.42, -0.002, 7.1)}
    steps, n = 7, 60
    n_ep = collect.episodes_per_model(n, steps)
    parts = []
    for i, (prop, (a, a_prev, b, a_yaw)) in enumerate(truth.items()):
        inputs = collect.draw_episodes(rng, prop, n_ep, steps)
        r = inputs["rudders"]
        before = np.concatenate([np.zeros((len(r), 1)), r[:, :-1]], axis=1)
        records = {"dcourse": a * r + a_prev * before + b, "dpsi": a_yaw * r,
                   "path": np.full(r.shape, 30.0 * 0.033 * prop)}
        parts.append(collect.episode_samples(records, inputs, 30.0, i * n_ep + np.arange(n_ep), n_ep, n))
    samples = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    per_episode = np.bincount(samples["episode"].astype(int))
    assert len(samples["cmd"]) == 2 * n and list(per_episode[:n_ep]) == [steps] * (n_ep - 1) + [n - steps * (n_ep - 1)]
    first = samples["step"] == 0
    later = np.flatnonzero(~first)
    assert np.all(samples["prev"][first] == 0) and np.all(samples["prev"][later] == samples["cmd"][later - 1])
    course, yaw = fit.fit_heading(samples, "course")["dt_30"], fit.fit_heading(samples, "yaw")["dt_30"]
    for prop, (a, a_prev, b, a_yaw) in truth.items():
        m = course[fit.key("prop", prop)]
        assert m["coef"] == pytest.approx(a, abs=1e-9) and m["intercept"] == pytest.approx(b, abs=1e-9)
        assert m["coef_prev"] == pytest.approx(a_prev, abs=1e-9)
        assert m["n"] == n and m["r2"] == pytest.approx(1.0, abs=1e-12)
        assert yaw[fit.key("prop", prop)]["coef"] == pytest.approx(a_yaw, abs=1e-9)
    # Gazebo's comparison fits the paper's model (no a'), on the yaw here exactly; on the course a'
    # is left in its residuals and moves its slope a little
    rows = {(r["measure"], r["prop"]): r for r in gazebo.heading_rows(samples)}
    assert rows["yaw", 30.0]["ratio"] == pytest.approx(7.1 / 6.052, abs=1e-9)  # Gazebo's -6.052 in our sign
    assert rows["yaw", 30.0]["mae_held"] < 1e-9 and rows["yaw", 5.0]["ratio"] == pytest.approx(1.4 / 0.68)
    assert rows["course", 30.0]["ratio"] == pytest.approx(1.0, abs=0.02) and rows["course", 30.0]["mae"] > 0.01
    with pytest.raises(ValueError, match="unknown heading measure"):
        fit.fit_heading(samples, "bow")


def test_course_and_yaw_agree_straight_and_differ_by_the_sideslip_in_a_turn():
    # One MJX episode at prop 30: a straight 10 s step, then rudder 0.24 held for 60 s (a steady turn).
    from sim.world import World
    run = collect.EpisodeCollector(World(), 10.0, 1)
    r = run(np.array([30.0]), np.array([3.0]), np.array([5.0]), np.array([[0.0] + [0.24] * 6]))
    dpsi, dcourse, slip = r["dpsi"][0], r["dcourse"][0], r["slip_end"][0]
    assert abs(dpsi[0]) < 1e-4 and abs(dcourse[0] - dpsi[0]) < 1e-5 and abs(slip[0]) < 1e-4  # straight
    assert np.all(dpsi[1:] > 0.1) and dcourse[1] < dpsi[1]  # into the turn the course lags the bow
    # The two changes differ by the change of the sideslip (computed apart, from the velocity in the
    # yaw frame) at every step, and the heading sum runs past pi without wrapping.
    assert np.allclose(dcourse - dpsi, np.diff(slip, prepend=0.0), atol=2e-4)
    assert abs(slip[-1]) > 0.02 and np.sum(dpsi) > np.pi
    assert abs(dcourse[-1] - dpsi[-1]) < 0.05 * abs(slip[-1])  # steady: the slip holds, both turn alike


def test_a_read_lag_measures_each_step_from_that_long_before_its_command():
    # PyLrauv reads the state `read_lag` s before each step ends, so sample k holds that long of the
    # previous rudder, then its own. Hand-derived check: the same physics in 2 s pieces at lag 0
    # (2 s of cruising, then each 10 s rudder held for five pieces) sums, five pieces at a time, to
    # the lagged 10 s samples.
    from sim.world import World
    world = World()
    rudders = np.array([[0.24, 0.0, -0.2]])
    lagged = collect.EpisodeCollector(world, 10.0, 1, read_lag=2.0)(
        np.array([20.0]), np.array([1.0]), np.array([5.0]), rudders)
    pieces = np.concatenate([[0.0], np.repeat(rudders[0], 5)[:-1]])[None]
    fine = collect.EpisodeCollector(world, 2.0, 1)(np.array([20.0]), np.array([1.0]), np.array([5.0]), pieces)
    for field in ("dcourse", "dpsi", "path"):
        assert np.allclose(lagged[field][0], fine[field][0].reshape(3, 5).sum(axis=1), atol=2e-5), field
    at_ends = collect.EpisodeCollector(world, 10.0, 1)(np.array([20.0]), np.array([1.0]), np.array([5.0]), rudders)
    assert lagged["dcourse"][0, 0] < 0.9 * at_ends["dcourse"][0, 0]  # 2 s of the turn's 10 are not in its sample
    assert lagged["dcourse"][0, 1] > at_ends["dcourse"][0, 1] > 0  # and the next sample holds them
    for lag, words in ((10.0, "shorter than the step"), (-1.0, ">= 0"), (0.25, "whole number")):
        with pytest.raises(ValueError, match=words):
            collect.lag_substeps(world, 10.0, lag)


def test_the_default_read_lag_is_the_one_derived_from_pylrauvs_code():
    # docs/fidelity.md: the commands go out with the world paused; the world runs step - 2 s, and the
    # state read is the oldest of the newest 10 messages of that run (one per 0.04 s Gazebo step),
    # 2 s + 9 x 0.04 s before the step's end; in whole physics steps of ours (0.1 s), 2.4 s.
    assert collect.PYLRAUV_READ_LAG == pytest.approx(2.0 + 9 * 0.04)
    assert collect.READ_LAG == pytest.approx(round(collect.PYLRAUV_READ_LAG / 0.1) * 0.1)


def test_cli_takes_a_protocol_and_refuses_another_in_one_line(capsys):
    from rl.task import heading_models as hm_
    from surrogate_fit import __main__ as cli_main
    assert (cli_main.PROTOCOLS, cli_main.MEASURES) == (hm_.PROTOCOLS, hm_.MEASURES)
    assert (cli_main.EPISODE_STEPS, cli_main.READ_LAG) == (collect.EPISODE_STEPS, collect.READ_LAG)
    from surrogate_fit import ablation
    assert ablation.READ_LAG == collect.READ_LAG == ablation.make_parser().parse_args([]).read_lag
    args = cli_main.parse_args([])
    assert (args.protocol, args.measure, args.episode_steps) == ("pylrauv", "course", collect.EPISODE_STEPS)
    assert args.read_lag == collect.READ_LAG and cli_main.parse_args(["--read-lag", "0"]).read_lag == 0.0
    assert cli_main.parse_args(["--protocol", "mask", "--measure", "yaw"]).protocol == "mask"
    assert cli_main.parse_args(["--protocol", "pylrauv", "--episode-steps", "5"]).episode_steps == 5
    for argv, words in ((["--protocol", "gazebo"], ("--protocol", "invalid choice", "mask")),
                        (["--measure", "bow"], ("--measure", "invalid choice")),
                        (["--protocol", "mask", "--episode-steps", "5"],
                         ("--episode-steps", "only with --protocol pylrauv")),
                        (["--episode-steps", "4"], ("--episode-steps", ">= 5")),
                        (["--protocol", "mask", "--read-lag", "1"], ("--read-lag", "only with --protocol pylrauv")),
                        (["--read-lag", "-1"], ("--read-lag", ">= 0")),
                        (["--read-lag", "20", "--dts", "20", "30"], ("--read-lag", "shorter than every step"))):
        with pytest.raises(SystemExit) as e:
            cli_main.parse_args(argv)
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.count("\n") == 1 and all(w in err for w in words), err


def test_the_file_records_the_protocol_and_measure(tmp_path):
    # A tiny pylrauv run through the CLI (2 props x 2 episodes x 5 steps of 10 s, 6 steps kept).
    from surrogate_fit.__main__ import main
    out, samples_path = tmp_path / "hm.json", tmp_path / "s.npz"
    main(["--preset", "small", "--dts", "10", "--n", "6", "--episode-steps", "5", "--out", str(out),
          "--samples", str(samples_path), "--no-progress"])
    loaded = hm.load(str(out))
    src = loaded["source"]
    assert (src["protocol"], src["measure"], src["episode_steps"], src["read_lag"]) == ("pylrauv", "course", 5, collect.READ_LAG)
    assert (hm.protocol_of(loaded), hm.measure_of(loaded)) == ("pylrauv", "course")
    s = dict(np.load(samples_path))
    assert loaded["heading"]["dt_10"]["prop_30"]["coef"] == pytest.approx(
        fit.fit_heading(s, "course")["dt_10"]["prop_30"]["coef"], rel=1e-6)  # fitted on the course


def test_a_read_lag_off_the_physics_steps_is_refused_in_one_line(tmp_path, capsys):
    from surrogate_fit.__main__ import main
    with pytest.raises(SystemExit) as e:
        main(["--preset", "small", "--read-lag", "0.25", "--out", str(tmp_path / "hm.json"), "--no-progress"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "--read-lag" in err and "whole number" in err, err
    assert not (tmp_path / "hm.json").exists()


def test_a_file_without_the_new_keys_still_loads(tmp_path):
    # what surrogate_fit wrote before the course fit (2026-12-18): no protocol, measure, read lag or a'
    shipped = hm.load()
    assert (hm.protocol_of(shipped), hm.measure_of(shipped)) == ("pylrauv", "course")
    legacy = copy.deepcopy(shipped)
    for key in ("protocol", "measure", "read_lag", "episode_steps"):
        legacy["source"].pop(key)
    for table in legacy["heading"].values():
        for model in table.values():
            model.pop("coef_prev")
    path = tmp_path / "legacy.json"
    path.write_text(json.dumps(legacy))
    old = hm.load(str(path))
    assert (hm.protocol_of(old), hm.measure_of(old)) == ("mask", "yaw")
    table = hm.to_params(old).tables["dt_30"]
    assert table.coef.shape == (14,) and np.all(np.asarray(table.coef_prev) == 0.0)


def test_ablation_terms_change_only_what_they_name():
    import mujoco
    from lxml import etree

    from sim import scene
    from surrogate_fit import ablation

    base = etree.fromstring(ablation.ablated_model("baseline", str(scene.MODEL_PATH))[0].encode())
    for term in ablation.TERMS:
        text, step = ablation.ablated_model(term, str(scene.MODEL_PATH))
        mujoco.MjModel.from_xml_string(text)  # compiles
        root = etree.fromstring(text.encode())
        hull = float(root.find("./worldbody/body[@name='hull']/inertial").get("mass"))
        rudder = root.find("./worldbody/body/body[@name='rudder']").get("pos")
        assert (hull - 147.37 == pytest.approx(0.8)) == (term == "mass")
        assert (rudder != "-1.05 0 0") == (term == "fin_arm")
        assert (root.find("./default/position").get("kp") == "0.1") == (term == "servo")
        assert (step == ablation.GZ_PHYSICS_STEP) == (term in ("servo", "baseline_step"))
    assert etree.tostring(base) == etree.tostring(
        etree.fromstring(ablation.ablated_model("baseline", str(scene.MODEL_PATH))[0].encode()))


@pytest.mark.parametrize("argv, flag", [(["--n", "3"], "--n"), (["--props", "10"], "--props"),
                                        (["--terms", "nope"], "--terms"), (["--model", "/nonexistent.xml"], "--model")])
def test_ablation_refuses_bad_arguments(argv, flag, capsys):
    from cli_checks import refused
    from surrogate_fit import ablation

    line = refused(ablation.main, argv, capsys)
    assert line.startswith(f"python -m surrogate_fit.ablation: error: argument {flag}")
