"""One-term ablations of the vehicle model against Gazebo's heading fit (docs/fidelity.md).

Each term turns one modelling choice of models/lrauv.xml into how osrf/lrauv's Gazebo vehicle has
it, all else kept, then collects by PyLrauv's protocol (surrogate_fit.collect) and prints the
course slopes beside Gazebo's (surrogate_fit.gazebo). The same seed serves every term, so the
differences between rows are the term's, not sampling noise.

    python -m surrogate_fit.ablation --terms baseline mass fin_arm --n 512

A bad argument is one line on stderr, exit 2.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time

from lxml import etree

from sim import cli, scene

# Gazebo's vehicle (osrf/lrauv tethys model and its generator): the base link, battery and drop weight
# make 147.5671 kg balanced about the model origin; the fins (0.2 kg each at 1.05 m aft), propeller
# (0.09 kg at 1.43 m), buoyancy engine (0.3 kg at 0.137 m) and transponder (0.01 kg) are each made
# neutrally buoyant by their own volume and add 0.8 kg, which puts the centre of mass 4.0 mm aft of
# the origin, where the hydrodynamics plugin takes the velocity and applies its wrench.
GZ_EXTRA_MASS = 0.8  # kg
GZ_FIN_ARM = 1.05 - 0.00397  # m, fin hinge aft of the whole vehicle's centre of mass
GZ_FIN_INERTIA = 0.000263  # kg m^2, vertical fin link about its hinge (izz)
GZ_SERVO = {"kp": 0.1, "kd": 0.01}  # JointPositionController p_gain (SDF) and d_gain (its default)
GZ_PHYSICS_STEP = 0.04  # s, PyLrauv's world
READ_LAG = 2.4  # s, surrogate_fit.collect.READ_LAG (a test checks they agree; no JAX import for --help)

TERMS = ("baseline", "baseline_step", "mass", "fin_arm", "servo")


def _numeric(root, name: str):
    return root.find(f"./custom/numeric[@name='{name}']")


def ablated_model(term: str, src: str) -> tuple[str, float | None]:
    """The MJCF text of `src` with `term` changed to Gazebo's way, and the physics step to use."""
    root = etree.parse(src).getroot()
    root.find("compiler").set("meshdir", str(scene.MODELS_DIR / "meshes"))
    step = None
    if term in ("baseline", "baseline_step"):
        step = GZ_PHYSICS_STEP if term == "baseline_step" else None
    elif term == "mass":
        hull = root.find("./worldbody/body[@name='hull']/inertial")
        hull.set("mass", repr(float(hull.get("mass")) + GZ_EXTRA_MASS))
        vol = _numeric(root, "displaced_volume")
        rho = float(_numeric(root, "fluid_density").get("data"))
        vol.set("data", repr(float(vol.get("data")) + GZ_EXTRA_MASS / rho))
    elif term == "fin_arm":
        for fin in ("rudder", "elevator"):
            root.find(f"./worldbody/body/body[@name='{fin}']").set("pos", f"{-GZ_FIN_ARM!r} 0 0")
    elif term == "servo":
        # Gazebo's PD on the fin's own inertia (its integral term, 0.1, left out), at Gazebo's step:
        # the PD is too stiff for our 0.1 s step (natural frequency 19.5 rad/s).
        joint = root.find("./default/joint")
        joint.set("armature", repr(GZ_FIN_INERTIA))
        joint.set("damping", repr(GZ_SERVO["kd"]))
        root.find("./default/position").set("kp", repr(GZ_SERVO["kp"]))
        step = GZ_PHYSICS_STEP
    else:
        raise ValueError(f"unknown term {term!r}; choose from {', '.join(TERMS)}")
    return etree.tostring(root, encoding="unicode"), step


def make_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m surrogate_fit.ablation", description=__doc__.split("\n\n")[0])
    p.add_argument("--terms", nargs="+", choices=TERMS, default=["baseline"])
    p.add_argument("--n", type=cli.int_at_least(20), default=512, help="samples per (dt, prop) model (default 512)")
    p.add_argument("--props", type=float, nargs="+", default=[5.0, 10.0, 15.0, 30.0])
    p.add_argument("--dts", type=cli.positive_float, nargs="+", default=[20.0, 30.0, 60.0])
    p.add_argument("--read-lag", type=cli.nonnegative_float, default=READ_LAG,
                   help=f"seconds before each step's end that its state is read (default {READ_LAG:g}: "
                        f"PyLrauv's 2.36 s in whole 0.1 s steps, surrogate_fit.collect.READ_LAG)")
    p.add_argument("--model", default=str(scene.MODEL_PATH))
    p.add_argument("--seed", type=int, default=0)
    return p


def main(argv=None) -> list[dict]:
    parser = make_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if len(set(args.props)) < 2:
        parser.error("argument --props: give at least two distinct speeds (the speed law is a line over them)")
    from sim.world import World
    from surrogate_fit import collect, gazebo

    rows = []
    for term in args.terms:
        try:
            text, step = ablated_model(term, args.model)
        except (OSError, etree.XMLSyntaxError) as e:
            parser.error(f"argument --model: cannot read {args.model}: {e}")
        with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False) as f:
            f.write(text)
        try:
            world = World(model_path=f.name, timestep=step)
        except scene.ModelError as e:
            parser.error(f"term {term}: {e}")
        finally:
            os.unlink(f.name)
        t0 = time.time()
        samples = collect.collect(world, args.props, args.dts, args.n, collect.default_batch(None), seed=args.seed,
                                  protocol="pylrauv", read_lag=args.read_lag)
        speed = gazebo.speed_rows(samples)[0]
        for r in gazebo.heading_rows(samples, measures=("course",)):
            rows.append({"term": term, **r})
            print(f"{term:<15} dt {r['dt']:>4g} prop {r['prop']:>4g}: slope {r['coef']:.4f}  Gazebo {r['gazebo']:.3f}"
                  f"  ratio {r['ratio']:.4f}", flush=True)
        print(f"{term:<15} speed law {speed['coef']:.5f}·prop {speed['intercept']:+.5f} "
              f"(/ Gazebo's coef {speed['coef_ratio']:.4f}); physics step {world.dt:g} s; "
              f"{time.time() - t0:.0f} s", flush=True)
    return rows


if __name__ == "__main__":
    main()
