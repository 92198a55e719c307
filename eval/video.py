"""A video of one evaluated episode, rendered headless with MuJoCo's renderer, as .gif or .mp4.

    from eval.video import render_episode
    render_episode("out/5v5.gif", positions, n_agents=5, step_s=30.0)   # positions [S, V, 3]

(`python -m eval.gazebo_like --config 5v5 --video out/5v5.gif` does this for episode 0.)

The scene is the PyMJCF scene of sim.scene (one attached LRAUV per vehicle) plus a seabed grid and
a water-coloured background. Each frame sets every vehicle's free joint to its position and heading
(level, fins centred: the runner records neither attitude nor fin angles) and renders offscreen.
The runner records positions at step boundaries only (30 s apart), so frames in between follow a
Catmull-Rom curve through them, and a vehicle's heading is that curve's direction unless headings
are given. The camera is oblique and tracks the fleet: it looks at the centre of every vehicle's
current position and backs off until all of them fit, smoothed over time. Vehicles are 2.4 m long
and the fleet spans hundreds of metres, so each one also gets an arrow in its colour (agents in
blues and greens, targets in reds and oranges) and a trail of its recent path; target estimates,
when given, are small spheres in the target's colour.

GL: mujoco.Renderer takes its GL context from MUJOCO_GL as read when mujoco is first imported, and
this project imports mujoco with MUJOCO_GL=disable (sim/scene.py, CI). So this module opens a
headless context itself (EGL, else OSMesa; or the one MUJOCO_GL names, if egl or osmesa) and drives
the same mjv/mjr calls that mujoco.Renderer wraps. PyOpenGL serves one platform per process, so EGL
is first tried in a short subprocess while OSMesa remains as the fallback.

The file is written atomically, of the umask's mode (sim.atomic). GIF needs
only imageio's pillow plugin; MP4 needs imageio's ffmpeg plugin (pip install imageio-ffmpeg).
"""
from __future__ import annotations

import ctypes.util
import importlib
import io
import os
import subprocess
import sys

import numpy as np

from sim import atomic
from sim import scene  # sets MUJOCO_GL=disable unless set

import mujoco  # after sim.scene, which sets MUJOCO_GL (silences GLFW); the GL context is opened below

SUFFIXES = (".gif", ".mp4")
DEFAULT_FRAMES, DEFAULT_FPS, DEFAULT_SIZE = 200, 20, (320, 240)
GL_BACKENDS = ("egl", "osmesa")
AGENT_COLOURS = [(0.15, 0.45, 1.0), (0.1, 0.85, 0.35), (0.0, 0.85, 0.9), (0.55, 0.35, 1.0), (0.6, 0.95, 0.2)]
TARGET_COLOURS = [(1.0, 0.2, 0.12), (1.0, 0.6, 0.0), (1.0, 0.25, 0.75), (0.75, 0.1, 0.1), (1.0, 0.9, 0.25)]
MIN_RADIUS = 30.0  # m: the camera never frames less than this around the fleet's centre
ELEVATION, AZIMUTH = -60.0, 90.0  # degrees: oblique, looking north
TRAIL_STEPS = 15  # task steps of path drawn behind each vehicle (2 segments a step)
FOVY = 45.0  # degrees, the camera's vertical field of view


class VideoError(RuntimeError):
    """The video cannot be made here (no GL backend, no mp4 writer, bad file name)."""


def check_path(path: str | os.PathLike) -> str:
    """The video format ('.gif' or '.mp4') of `path`; raises VideoError (before any work) on an
    unknown extension or an mp4 without the ffmpeg plugin."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in SUFFIXES:
        raise VideoError(f"{os.fspath(path)}: unknown video extension {ext or '(none)'!r}; "
                         f"use one of {', '.join(SUFFIXES)}")
    if ext == ".mp4":
        try:
            importlib.import_module("imageio_ffmpeg")
        except ImportError:
            raise VideoError(f"{os.fspath(path)}: writing .mp4 needs ffmpeg for imageio, which is not "
                             f"installed: pip install imageio-ffmpeg, or write a .gif instead") from None
    return ext


def vehicle_colours(n_agents: int, n_targets: int) -> np.ndarray:
    """RGB [V, 3] in [0, 1]: agents in blues/greens, targets in reds/oranges (cycled)."""
    return np.array([AGENT_COLOURS[i % len(AGENT_COLOURS)] for i in range(n_agents)]
                    + [TARGET_COLOURS[i % len(TARGET_COLOURS)] for i in range(n_targets)])


def interpolate(positions: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions [F, V, 3] and path headings [F, V] at fractional steps t [F] in [0, S-1] along a
    Catmull-Rom curve through positions [S, V, 3] (the heading is the curve's direction)."""
    positions = np.asarray(positions, np.float64)
    if len(positions) == 1:
        return np.repeat(positions, len(t), axis=0), np.zeros((len(t), positions.shape[1]))
    p = np.concatenate([2 * positions[:1] - positions[1:2], positions, 2 * positions[-1:] - positions[-2:-1]])
    i = np.clip(np.floor(t).astype(int), 0, len(positions) - 2)
    u = (t - i)[:, None, None]
    p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
    a, b, c = -p0 + p2, 2 * p0 - 5 * p1 + 4 * p2 - p3, -p0 + 3 * p1 - 3 * p2 + p3
    pos = p1 + 0.5 * (a * u + b * u ** 2 + c * u ** 3)
    vel = 0.5 * (a + 2 * b * u + 3 * c * u ** 2)
    return pos, np.arctan2(vel[..., 1], vel[..., 0])


def _interp_angle(headings: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Headings [S, V] (rad) linearly interpolated at fractional steps t [F], the short way round."""
    unwrapped = np.unwrap(np.asarray(headings, np.float64), axis=0)
    steps = np.arange(len(unwrapped))
    return np.stack([np.interp(t, steps, unwrapped[:, v]) for v in range(unwrapped.shape[1])], axis=1)


def camera_track(pos: np.ndarray, fovy_deg: float, aspect: float, window: int,
                 elevation: float = ELEVATION, azimuth: float = AZIMUTH) -> tuple[np.ndarray, np.ndarray]:
    """Camera look-at points [F, 3] and distances [F] that keep every vehicle of pos [F, V, 3] in view.

    The look-at point is the centre of the vehicles' bounding box averaged over `window` frames; the
    distance is the smallest at which every vehicle projects inside 80% of the (perspective, oblique)
    view, the largest over the window so the zoom changes slowly."""
    lo, hi = pos.min(axis=1), pos.max(axis=1)
    centre = 0.5 * (lo + hi)
    n, half = len(pos), max(window // 2, 0)
    look = np.stack([centre[max(0, f - half):f + half + 1].mean(axis=0) for f in range(n)])
    el, az = np.radians(elevation), np.radians(azimuth)
    fwd = np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
    right = np.array([np.sin(az), -np.cos(az), 0.0])
    up = np.cross(right, fwd)
    ty = 0.8 * np.tan(np.radians(fovy_deg) / 2)
    tx = ty * aspect
    q = pos - look[:, None]  # the camera sits at look - D * fwd; a point is in view where
    depth = q @ fwd          # |q.right| <= tx (D + q.fwd) and |q.up| <= ty (D + q.fwd)
    need = np.maximum(np.abs(q @ right) / tx, np.abs(q @ up) / ty) - depth
    need = np.maximum(need.max(axis=1), MIN_RADIUS / ty)
    distance = np.array([need[max(0, f - half):f + half + 1].max() for f in range(n)])
    return look, distance


def build_model(n_agents: int, n_targets: int, bounds: tuple[np.ndarray, np.ndarray], width: int,
                height: int, cell: float = 25.0) -> mujoco.MjModel:
    """The sim.scene scene of these vehicles, recoloured, over a seabed grid of `cell`-metre squares
    under `bounds` (min/max corners [3] of every position), with a width x height offscreen buffer."""
    names = scene.vehicle_names(n_agents, n_targets)
    root = scene.build_scene_mjcf(names)
    lo, hi = bounds
    size = 0.5 * (hi - lo)[:2] + max(1000.0, 2.0 * float(np.max(hi - lo)))  # beyond the farthest view
    centre = 0.5 * (hi + lo)
    root.asset.add("texture", name="water", type="skybox", builtin="gradient", rgb1=(0.2, 0.45, 0.6),
                   rgb2=(0.02, 0.08, 0.15), width=64, height=64)
    root.asset.add("texture", name="seabed", type="2d", builtin="checker", rgb1=(0.55, 0.55, 0.48),
                   rgb2=(0.45, 0.46, 0.42), width=64, height=64)
    root.asset.add("material", name="seabed", texture="seabed", texuniform="true",
                   texrepeat=(1 / (2 * cell), 1 / (2 * cell)), reflectance=0.0)
    root.worldbody.add("geom", name="seabed", type="plane", material="seabed", contype=0, conaffinity=0,
                       size=(size[0], size[1], cell), pos=(centre[0], centre[1], lo[2] - 15.0))
    root.visual.get_children("global").fovy = FOVY
    root.visual.get_children("global").offwidth = width
    root.visual.get_children("global").offheight = height
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    colours = vehicle_colours(n_agents, n_targets)
    for name, rgb in zip(names, colours):
        mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, f"{name}/hull_yellow")
        if mat >= 0:
            model.mat_rgba[mat, :3] = rgb
    # Near/far clip planes are fractions of the model's extent: make it the scene's.
    model.stat.extent = float(2.0 * np.max(size))
    model.vis.map.znear = 1.0 / model.stat.extent
    model.vis.map.zfar = 4.0
    return model


def _probe(name: str) -> str | None:
    """None if a `name` GL context opens in a fresh process, else why not. PyOpenGL binds one
    platform per process, so a failed EGL attempt here would rule out OSMesa: try it out there."""
    code = f"import mujoco.{name} as m; m.GLContext(8, 8).make_current()"
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"{type(e).__name__}: {e}"
    return None if done.returncode == 0 else (done.stderr.strip().splitlines() or ["failed"])[-1]


def open_gl_context(width: int, height: int):
    """(backend name, a current headless GL context): the backend MUJOCO_GL names if egl or osmesa,
    else EGL, else OSMesa (or the one PyOpenGL is already bound to in this process). Raises
    VideoError naming the MUJOCO_GL options when none works."""
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    bound = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower() if "OpenGL" in sys.modules else ""
    candidates = (wanted,) if wanted in GL_BACKENDS else GL_BACKENDS
    if bound:
        candidates = tuple(c for c in candidates if c == bound)
    errors = [] if candidates else [f"PyOpenGL is already bound to {bound!r} in this process"]
    for i, name in enumerate(candidates):
        if not bound and i < len(candidates) - 1:  # a fallback remains: keep this process unbound
            why = _probe(name)
            if why is not None:
                errors.append(f"{name}: {why}")
                continue
        if name == "osmesa" and ctypes.util.find_library("OSMesa") is None:
            errors.append("osmesa: libOSMesa not found")
            continue
        try:
            ctx = importlib.import_module(f"mujoco.{name}").GLContext(width, height)
            ctx.make_current()
            return name, ctx
        except Exception as e:  # noqa: BLE001 - any failure means this backend is unusable here
            errors.append(f"{name}: {type(e).__name__}: {e}")
    tried = ", ".join(candidates) or "none"
    if wanted in GL_BACKENDS:  # the user's pick failed: would the other one do?
        working = [other for other in GL_BACKENDS if other != wanted and _probe(other) is None]
        if working:
            raise VideoError(f"MUJOCO_GL={wanted} does not work here ({'; '.join(errors)}), but "
                             f"{working[0]} does: set MUJOCO_GL={working[0]}, or unset MUJOCO_GL to "
                             "let the renderer pick")
        tried = f"{wanted} (MUJOCO_GL), then {', '.join(o for o in GL_BACKENDS if o != wanted)}"
    raise VideoError(f"no headless GL backend works here for MuJoCo's renderer (tried {tried}: "
                     + "; ".join(errors) + "). Install EGL (libegl1 with a GPU or Mesa driver) or "
                       "OSMesa (libosmesa6), and set MUJOCO_GL=egl or MUJOCO_GL=osmesa to pick one.")


def _add_geom(scn: mujoco.MjvScene, gtype, size, pos, mat, rgba) -> None:
    """A marker geom, partly emissive so its colour reads the same from any side."""
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, gtype, np.asarray(size, np.float64), np.asarray(pos, np.float64),
                        np.asarray(mat, np.float64).reshape(9), np.asarray(rgba, np.float32))
    g.emission = 0.6
    scn.ngeom += 1


def _add_line(scn: mujoco.MjvScene, a, b, width: float, rgba) -> None:
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).reshape(9),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, np.float64), np.asarray(b, np.float64))
    scn.ngeom += 1


def _yaw_mat(heading: float) -> np.ndarray:
    c, s = np.cos(heading), np.sin(heading)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    right, bottom = draw.textbbox((3, 2), text)[2:]
    draw.rectangle((0, 0, right + 3, bottom + 2), fill=(0, 0, 0))
    draw.text((3, 2), text, fill=(255, 255, 255))
    return np.asarray(img)


def render_frames(positions: np.ndarray, n_agents: int, *, headings: np.ndarray | None = None,
                  estimates: np.ndarray | None = None, frames: int = DEFAULT_FRAMES,
                  size: tuple[int, int] = DEFAULT_SIZE, step_s: float | None = None,
                  title: str = "") -> tuple[np.ndarray, str]:
    """(RGB frames [F, H, W, 3] uint8, GL backend used) of an episode.

    positions [S, V, 3] (agents first, then targets) at the S step boundaries; headings [S, V] (rad)
    or None (the path's direction); estimates [S, T, 3] (a target estimate per target) or None;
    `step_s` labels frames with the simulated time (else the step index)."""
    positions = np.asarray(positions, np.float64)
    if positions.ndim != 3 or positions.shape[-1] != 3 or len(positions) < 1:
        raise ValueError(f"positions must be [steps, vehicles, 3], got shape {positions.shape}")
    n_vehicles = positions.shape[1]
    if not 1 <= n_agents <= n_vehicles:
        raise ValueError(f"n_agents={n_agents} but the trajectory has {n_vehicles} vehicles")
    if frames < 1:
        raise ValueError("frames must be at least 1")
    width, height = size
    n_targets = n_vehicles - n_agents
    t = np.linspace(0.0, len(positions) - 1, frames)
    pos, path_heading = interpolate(positions, t)
    heading = path_heading if headings is None else _interp_angle(headings, t)
    est = None
    if estimates is not None:
        steps = np.arange(len(positions))
        estimates = np.asarray(estimates, np.float64)
        if estimates.shape != (len(positions), n_targets, 3):
            raise ValueError(f"estimates must be [steps, targets, 3] = {(len(positions), n_targets, 3)}, "
                             f"got {estimates.shape}")
        est = np.stack([np.stack([np.interp(t, steps, estimates[:, j, k]) for k in range(3)], -1)
                        for j in range(estimates.shape[1])], axis=1)
    bounds = (positions.reshape(-1, 3).min(axis=0), positions.reshape(-1, 3).max(axis=0))
    look, distance = camera_track(pos, FOVY, width / height, max(frames // 10, 1))
    # Grid squares of 25 m times a power of 2, about 1/8 of the typical view: a finer grid far away
    # only aliases into noise (and bloats a GIF).
    view = 2 * np.median(distance) * np.tan(np.radians(FOVY) / 2)
    cell = 25.0 * 2.0 ** max(0, int(np.round(np.log2(view / 8 / 25.0))))
    model = build_model(n_agents, n_targets, bounds, width, height, cell)
    data = mujoco.MjData(model)
    colours = vehicle_colours(n_agents, n_targets)

    backend, ctx = open_gl_context(width, height)
    mjr = None
    try:
        mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, mjr)
        scn = mujoco.MjvScene(model, maxgeom=model.ngeom + n_vehicles * 48 + 64)
        opt, cam, pert = mujoco.MjvOption(), mujoco.MjvCamera(), mujoco.MjvPerturb()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.elevation, cam.azimuth = ELEVATION, AZIMUTH
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False  # shadows dominate software GL time, unseen from afar
        rect = mujoco.MjrRect(0, 0, width, height)
        out = np.empty((frames, height, width, 3), np.uint8)
        qpos = np.zeros((n_vehicles, scene.QPOS_PER_VEHICLE))
        for f in range(frames):
            qpos[:, :3] = pos[f]
            qpos[:, 3] = np.cos(0.5 * heading[f])
            qpos[:, 6] = np.sin(0.5 * heading[f])
            data.qpos[:] = qpos.reshape(-1)
            mujoco.mj_kinematics(model, data)
            cam.lookat[:] = look[f]
            cam.distance = distance[f]
            mujoco.mjv_updateScene(model, data, opt, pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
            arrow = 0.12 * distance[f] * np.tan(np.radians(FOVY) / 2)  # ~6% of the view height
            trail_t = np.linspace(max(0.0, t[f] - TRAIL_STEPS), t[f], 2 * TRAIL_STEPS + 1)
            trail = interpolate(positions, trail_t)[0] if t[f] > 0 else None
            for v in range(n_vehicles):
                rgba = (*colours[v], 1.0)
                # An arrow along the heading (MuJoCo's arrow points along its frame's z axis).
                c, s = np.cos(heading[f, v]), np.sin(heading[f, v])
                fwd = np.array([c, s, 0.0])
                mat = np.column_stack([np.array([-s, c, 0.0]), np.array([0.0, 0.0, 1.0]), fwd])
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_ARROW, (0.25 * arrow, 0.25 * arrow, arrow),
                          pos[f, v] + np.array([0.0, 0.0, 0.3 * arrow]), mat, rgba)
                if v >= n_agents:  # targets also sit on a translucent disc
                    _add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER, (0.35 * arrow, 0.02 * arrow, 0),
                              pos[f, v], np.eye(3), (*colours[v], 0.5))
                for i in range(0 if trail is None else len(trail) - 1):
                    _add_line(scn, trail[i, v], trail[i + 1, v], 2.0, (*colours[v], 0.9))
            if est is not None:
                for j in range(est.shape[1]):
                    _add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, (0.25 * arrow, 0, 0), est[f, j], np.eye(3),
                              (*colours[n_agents + j], 0.6))
            mujoco.mjr_render(rect, scn, mjr)
            mujoco.mjr_readPixels(out[f], None, rect, mjr)
            out[f] = out[f, ::-1].copy()  # OpenGL rows run bottom-up
            stamp = f"t {t[f] * step_s:6.0f} s" if step_s else f"step {t[f]:6.1f}"
            out[f] = _label(out[f], f"{title}  {stamp}" if title else stamp)
    finally:
        if mjr is not None:
            mjr.free()
        ctx.free()
    return out, backend


def write_video(path: str | os.PathLike, frames: np.ndarray, fps: float = DEFAULT_FPS) -> None:
    """Frames [F, H, W, 3] uint8 to a .gif or .mp4 (by the extension), atomically."""
    import imageio.v3 as iio
    path = os.fspath(path)
    ext = check_path(path)
    if ext == ".gif":
        buf = io.BytesIO()
        iio.imwrite(buf, frames, extension=".gif", duration=1000.0 / fps, loop=0)
        atomic.write_bytes(path, buf.getvalue())
        return
    with atomic.replacing(path, suffix=".mp4") as tmp:  # ffmpeg writes to a file name
        iio.imwrite(tmp, frames, plugin="FFMPEG", fps=fps)


def render_episode(path: str | os.PathLike, positions: np.ndarray, n_agents: int, *,
                   fps: float = DEFAULT_FPS, **render_kwargs) -> str:
    """Render an episode (see `render_frames`) and write it to `path` (.gif or .mp4). Returns the GL
    backend used. The extension is checked before rendering."""
    check_path(path)
    if fps <= 0:
        raise ValueError("fps must be positive")
    frames, backend = render_frames(positions, n_agents, **render_kwargs)
    write_video(path, frames, fps)
    return backend
