"""Generate the LRAUV hull's visual mesh (models/meshes/lrauv_hull.stl) from a Myring profile.

The Myring profile (nose ellipse-like, cylindrical mid-body, cubic tail cone) is scaled to the
Tethys hull: 2.33 m long, 0.3048 m diameter. The tail length is solved so that the enclosed volume
times sea-water density equals the vehicle's mass (neutral buoyancy), then the mesh is shifted so
that its centre of volume sits at the centre of buoyancy given in models/lrauv.xml (the body origin
is the centre of mass). Run from the repository root:  python scripts/make_hull_mesh.py
"""
from __future__ import annotations

import math
import pathlib
import sys

import numpy as np
import trimesh

LENGTH = 2.33  # m
DIAMETER = 0.3048  # m
NOSE_LENGTH = 0.40  # m
NOSE_EXPONENT = 2.0  # Myring n
TAIL_ANGLE = math.radians(20.0)  # half-angle at the tail end
MASS = 147.57  # kg
SEA_WATER_DENSITY = 1025.0  # kg/m^3
CENTRE_OF_BUOYANCY = (0.0, 0.0, 0.007)  # m, body frame, above the centre of mass
N_PROFILE = 48
N_SECTIONS = 40
OUT = pathlib.Path(__file__).resolve().parent.parent / "models" / "meshes" / "lrauv_hull.stl"


def myring_radius(x: np.ndarray, tail_length: float) -> np.ndarray:
    """Hull radius at distance x from the nose tip, for the given tail-cone length."""
    a, c, d, n = NOSE_LENGTH, tail_length, DIAMETER, NOSE_EXPONENT
    b = LENGTH - a - c
    r = np.full_like(x, d / 2)
    nose = x < a
    r[nose] = (d / 2) * np.clip(1 - ((x[nose] - a) / a) ** 2, 0, 1) ** (1 / n)
    tail = x > a + b
    s = x[tail] - a - b
    t = math.tan(TAIL_ANGLE)
    r[tail] = d / 2 - (3 * d / (2 * c**2) - t / c) * s**2 + (d / c**3 - t / c**2) * s**3
    return np.clip(r, 0, None)


def volume(tail_length: float) -> float:
    x = np.linspace(0, LENGTH, 20001)
    r = myring_radius(x, tail_length)
    return float(np.trapezoid(math.pi * r**2, x))


def solve_tail_length(target_volume: float) -> float:
    """Bisection: a longer tail cone encloses less volume."""
    lo, hi = 0.3, LENGTH - NOSE_LENGTH - 0.05
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if volume(mid) > target_volume else (lo, mid)
    return 0.5 * (lo + hi)


def build_mesh() -> trimesh.Trimesh:
    target = MASS / SEA_WATER_DENSITY
    tail = solve_tail_length(target)
    # Cosine spacing puts more profile points near the tips, where the curvature is.
    x = LENGTH * 0.5 * (1 - np.cos(np.linspace(0, math.pi, N_PROFILE)))
    r = myring_radius(x, tail)
    r[0] = r[-1] = 0.0
    # trimesh revolves a (radius, height) polyline about its z axis.
    hull = trimesh.creation.revolve(np.column_stack([r, x]), sections=N_SECTIONS)
    # Map revolve-z (0 at the nose tip) to body -x so the nose points to +x.
    hull.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, -1, 0]))
    hull.apply_translation(-hull.center_mass + np.asarray(CENTRE_OF_BUOYANCY))
    return hull


def main() -> int:
    hull = build_mesh()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".tmp")
    tmp.write_bytes(hull.export(file_type="stl"))
    tmp.replace(OUT)
    print(f"wrote {OUT}: {len(hull.faces)} faces, volume {hull.volume:.5f} m^3, "
          f"buoyant mass {hull.volume * SEA_WATER_DENSITY:.2f} kg (vehicle {MASS} kg), "
          f"extent x {hull.bounds[0, 0]:+.3f}..{hull.bounds[1, 0]:+.3f} m, watertight {hull.is_watertight}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
