"""Model files are checked as they load: a vehicle model (models/lrauv.xml) or coefficients file
(models/heading_models.json) with a number that is not finite or cannot be physical, or that is
malformed, is refused with one line naming the file, the entry, the value and its valid range; the
commands that load them print that line and exit with status 2. The shipped files pass."""
from __future__ import annotations

import json
import pathlib

import pytest

from cli_checks import refused
from rl.task import heading_models as hm
from sim import scene
from sim.vehicle import REQUIRED_NUMERICS, vehicle_params

ROOT = pathlib.Path(__file__).resolve().parent.parent
SHIPPED_XML = (ROOT / "models" / "lrauv.xml").read_text()


def model_copy(tmp_path, old: str, new: str) -> pathlib.Path:
    """A copy of the shipped model with `old` replaced by `new`; its meshes are the shipped ones."""
    assert old in SHIPPED_XML, old
    text = SHIPPED_XML.replace(old, new).replace('meshdir="meshes"', f'meshdir="{ROOT / "models" / "meshes"}"')
    path = tmp_path / "lrauv_bad.xml"
    path.write_text(text)
    return path


def load(path) -> None:
    """What sim.world.World reads of a model file, without building the MJX model."""
    vehicle_params(scene.build_scene(["v"], path), "v/", source=str(path))


def test_the_shipped_files_load():
    load(scene.MODEL_PATH)
    assert hm.load()["heading"]["dt_30"]["prop_30"]["coef"] > 0


@pytest.mark.parametrize("old, new, expected", [
    # non-finite numbers, which MuJoCo itself accepts
    ('name="fin_area" data="0.0244"', 'name="fin_area" data="nan"',
     '<numeric name="fin_area"> data: value is nan; valid: a finite number'),
    ('name="fluid_density" data="1025"', 'name="fluid_density" data="inf"',
     '<numeric name="fluid_density"> data: value is inf; valid: a finite number'),
    ('timestep="0.1"', 'timestep="nan"', "<option> timestep: value is nan; valid: a finite number > 0"),
    ('name="thruster" pos="-1.20 0 0"', 'name="thruster" pos="nan 0 0"',
     '<site name="thruster"> pos: value 1 of 3 is nan; valid: a finite number'),
    # impossible magnitudes of the coefficients
    ('name="fin_area" data="0.0244"', 'name="fin_area" data="-0.0244"',
     'numeric "fin_area" (fin pair area, m^2): value is -0.0244; valid: a finite number > 0'),
    ('name="fluid_density" data="1025"', 'name="fluid_density" data="-1025"',
     'numeric "fluid_density" (sea-water density, kg/m^3): value is -1025; valid: a finite number > 0'),
    ('name="propeller_diameter" data="0.2"', 'name="propeller_diameter" data="0"',
     'numeric "propeller_diameter" (propeller diameter, m): value is 0; valid: a finite number > 0'),
    ('data="-4.876161 -126.324739', 'data="-4.876161 126.324739',
     'numeric "added_mass" (added mass X_udot Y_vdot Z_wdot K_pdot M_qdot N_rdot, Gazebo\'s sign): '
     'value 2 of 6 is 126.325; valid: a finite number <= 0'),
    # ... and of the rigid body
    ('mass="147.37"', 'mass="-147.37"',
     '<inertial> of <body name="hull"> mass: value is -147.37; valid: a finite number > 0'),
    ('diaginertia="3.2 56.28 56.28"', 'diaginertia="3.2 -56.28 56.28"',
     '<inertial> of <body name="hull"> diaginertia: value 2 of 3 is -56.28; valid: a finite number > 0'),
    ('damping="0.3"', 'damping="-0.3"', "<default><joint> damping: value is -0.3; valid: a finite number >= 0"),
])
def test_an_impossible_number_is_refused_naming_it(tmp_path, old, new, expected):
    path = model_copy(tmp_path, old, new)
    with pytest.raises(scene.ModelError) as e:
        load(path)
    message = str(e.value)
    assert message.startswith(f"{path}: ") and expected in message and "\n" not in message, message


def test_negative_hydrodynamic_derivatives_are_taken():
    # Gazebo writes added mass and damping negated: the shipped ones are <= 0, the post-stall lift
    # slope negative; they load (the shipped file) and the rules say so.
    assert REQUIRED_NUMERICS["added_mass"][2] == "<= 0" and REQUIRED_NUMERICS["damping_quadratic"][2] == "<= 0"
    assert REQUIRED_NUMERICS["fin_lift_slope_stall"][2] is None
    assert 'name="fin_lift_slope_stall" data="-1.1"' in SHIPPED_XML


def test_the_world_refuses_a_bad_model(tmp_path):
    from sim.world import World
    path = model_copy(tmp_path, 'name="fin_area" data="0.0244"', 'name="fin_area" data="nan"')
    with pytest.raises(ValueError, match="fin_area"):  # ModelError is a ValueError
        World(model_path=path)


@pytest.mark.parametrize("old, new, expected", [
    ("</worldbody>", "", "malformed XML: Opening and ending tag mismatch"),
    ('name="fin_area" data="0.0244"', 'name="fin_area" data="abc"', "not a valid MJCF model: Line 41: "),
    ("<numeric name=\"fin_area\"", "<numerix name=\"fin_area\"", "not a valid MJCF model: Line 41: "),
    ("lrauv_hull.stl", "nope.stl", "cannot read the model: "),
])
def test_a_malformed_model_names_the_file_and_the_parse_error(tmp_path, old, new, expected):
    path = model_copy(tmp_path, old, new)
    with pytest.raises(scene.ModelError) as e:
        load(path)
    message = str(e.value)
    assert message.startswith(f"{path}: {expected}") and "\n" not in message, message


def test_a_missing_model_names_the_file(tmp_path):
    with pytest.raises(scene.ModelError, match=f"{tmp_path / 'nope.xml'}: cannot read the model: "):
        load(tmp_path / "nope.xml")


def _models_file(tmp_path, mutate) -> pathlib.Path:
    obj = json.loads(pathlib.Path(hm.DEFAULT_PATH).read_text())
    mutate(obj)
    path = tmp_path / "heading_models.json"
    path.write_text(json.dumps(obj))  # json writes nan as NaN, which json.load reads back
    return path


@pytest.mark.parametrize("mutate, expected", [
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(coef=float("nan")),
     "heading.dt_30.prop_30.coef: expected a finite number, got float nan"),
    (lambda m: m["speed"].update(intercept=float("inf")), "speed.intercept: expected a finite number, got float inf"),
    (lambda m: m["speed"].update(coef=-0.03), "speed.coef: expected a number > 0 (speed must grow with prop)"),
    (lambda m: m["heading"]["dt_30"]["prop_30"].update(mae=-0.1), "heading.dt_30.prop_30.mae: expected a number >= 0"),
    (lambda m: m["heading"].update(dt_nan=m["heading"].pop("dt_30")), "heading.dt_nan: expected a finite number"),
    (lambda m: m["heading"].update({"dt_-30": m["heading"].pop("dt_30")}), "heading.dt_-30: expected a number > 0"),
    (lambda m: m["source"].update(physics_dt=0), "source.physics_dt: expected a number > 0"),
])
def test_a_bad_coefficient_file_is_refused_naming_it(tmp_path, mutate, expected):
    path = _models_file(tmp_path, mutate)
    with pytest.raises(hm.HeadingModelsError) as e:
        hm.load(str(path))
    assert str(e.value).startswith(f"heading models {path}: {expected}"), str(e.value)


def test_an_unreadable_coefficient_file_names_it(tmp_path):
    with pytest.raises(hm.HeadingModelsError, match="cannot read"):
        hm.load(str(tmp_path / "nope.json"))
    (tmp_path / "broken.json").write_text('{"speed": ')
    with pytest.raises(hm.HeadingModelsError, match=f"heading models {tmp_path / 'broken.json'}: not valid JSON"):
        hm.load(str(tmp_path / "broken.json"))


def test_surrogate_fit_refuses_a_bad_model_in_one_line(tmp_path, capsys):
    from surrogate_fit.__main__ import main
    path = model_copy(tmp_path, 'mass="147.37"', 'mass="-147.37"')
    out = tmp_path / "hm.json"
    line = refused(main, ["--preset", "small", "--model", str(path), "--out", str(out), "--no-progress"], capsys)
    assert line.startswith(f"python -m surrogate_fit: error: {path}: <inertial> of <body name=\"hull\"> mass")
    assert not out.exists()


def test_eval_refuses_a_bad_coefficient_file_in_one_line(tmp_path, monkeypatch, capsys):
    from eval import gazebo_like
    path = _models_file(tmp_path, lambda m: m["speed"].update(coef=float("nan")))
    monkeypatch.setattr(hm, "DEFAULT_PATH", str(path))
    line = refused(gazebo_like.main, ["--config", "1v1slow", "--world", "surrogate", "--out", str(tmp_path / "o")],
                   capsys)
    assert line.startswith(f"python -m eval.gazebo_like: error: heading models {path}: speed.coef")
    assert not (tmp_path / "o" / "results.json").exists()


def test_train_refuses_a_bad_coefficient_file_in_one_line(tmp_path, monkeypatch, capsys):
    from rl.learn import train
    path = _models_file(tmp_path, lambda m: m["heading"]["dt_30"]["prop_30"].update(n=0))
    monkeypatch.setattr(hm, "DEFAULT_PATH", str(path))
    # one update at most, should the file be taken: the test then fails instead of training on
    line = refused(train.main, ["--preset", "1v1slow", "--cpu", "--steps", "1024", "--eval-envs", "0",
                                "--out", str(tmp_path / "run"), "--results", str(tmp_path / "r.jsonl")], capsys)
    assert line.startswith(f"python -m rl.learn.train: error: heading models {path}: heading.dt_30.prop_30.n")
