"""Our heading slopes and speed law against the fit PyLrauv made from Gazebo's LRAUV.

PyLrauv (github mttga/pylrauv, scripts/train_traj_models.py) fitted the course change per rudder
angle, per (step length, prop), on LinearController episodes in Gazebo; these are the values of that
fit the paper's models came from. Gazebo's rudder turns the other way to ours, so its slopes are
negative where ours are positive: a ratio here is ours / -Gazebo's. MAE and R^2 are given on the
fit's own samples and on held-out episodes (fitted on the even episodes, scored on the odd ones),
so a model that only fits its own samples shows.
"""
from __future__ import annotations

import numpy as np

from surrogate_fit import fit

# (dt s, prop rad/s) -> Gazebo's slope, rad of course change per rad of (Gazebo's) rudder.
HEADING = {(30.0, 5.0): -0.680, (30.0, 10.0): -1.777, (30.0, 15.0): -2.860, (30.0, 30.0): -6.052,
           (20.0, 30.0): -3.757, (60.0, 30.0): -12.86}
SPEED = {"coef": 0.032905, "intercept": -0.00081}  # v = coef*prop + intercept, m/s
RUDDER_SIGN = -1.0  # Gazebo's rudder angle for one of ours


def _score(model: dict, x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    res = y - (model["coef"] * x + model["intercept"])
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return float(np.mean(np.abs(res))), (1.0 - float(np.sum(res**2)) / ss_tot if ss_tot > 0 else 1.0)


def heading_rows(samples: dict, measures=("course", "yaw")) -> list[dict]:
    """One row per (measure, dt, prop) of HEADING that `samples` hold: our slope, Gazebo's (in our
    sign), their ratio, MAE and R^2 in sample and on held-out episodes."""
    rows = []
    for measure in measures:
        y_all = np.asarray(fit.heading_change(samples, measure), np.float64)
        for (dt, prop), gz in HEADING.items():
            m = (samples["dt"] == dt) & (samples["prop"] == prop)
            if m.sum() < 4:
                continue
            x, y = np.asarray(samples["cmd"][m], np.float64), y_all[m]
            model = fit.fit_line(x, y)
            odd = samples["episode"][m].astype(np.int64) % 2 == 1
            held = {"mae": float("nan"), "r2": float("nan")}
            if (~odd).sum() >= 2 and odd.sum() >= 1 and np.ptp(x[~odd]) > 0:
                held["mae"], held["r2"] = _score(fit.fit_line(x[~odd], y[~odd]), x[odd], y[odd])
            ref = RUDDER_SIGN * gz
            rows.append({"measure": measure, "dt": dt, "prop": prop, "coef": model["coef"], "gazebo": ref,
                         "ratio": model["coef"] / ref, "mae": model["mae"], "r2": model["r2"],
                         "mae_held": held["mae"], "r2_held": held["r2"], "n": model["n"]})
    return rows


def speed_rows(samples: dict) -> list[dict]:
    """Our speed laws against Gazebo's: v = path / dt (what the coefficients file holds) and v = the
    horizontal speed at the step's end (what PyLrauv fitted: the velocity read at each step end)."""
    out = []
    for name, v in (("path / dt", samples["path"] / samples["dt"]), ("speed at step end", samples["speed_end"])):
        law = fit.fit_line(samples["prop"], v)
        props = np.unique(samples["prop"]).astype(np.float64)
        ours = law["coef"] * props + law["intercept"]
        theirs = SPEED["coef"] * props + SPEED["intercept"]
        out.append({"name": name, "coef": law["coef"], "intercept": law["intercept"],
                    "coef_ratio": law["coef"] / SPEED["coef"],
                    "by_prop": {float(p): float(o / t) for p, o, t in zip(props, ours, theirs)}})
    return out


def markdown(samples: dict, label: str) -> list[str]:
    """The comparison tables of one collection (`label`: e.g. its protocol) as markdown lines; none
    when the samples hold none of Gazebo's (dt, prop) models."""
    rows = heading_rows(samples)
    if not rows:
        return []
    lines = ["| protocol | measure | dt (s) | prop (rad/s) | ours (rad/rad) | Gazebo (our sign) | ours / Gazebo "
             "| MAE (rad) | R² | held-out MAE | held-out R² | n |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {label} | {r['measure']} | {r['dt']:g} | {r['prop']:g} | {r['coef']:.3f} | "
                     f"{r['gazebo']:.3f} | {r['ratio']:.3f} | {r['mae']:.4f} | {r['r2']:.4f} | "
                     f"{r['mae_held']:.4f} | {r['r2_held']:.4f} | {r['n']} |")
    lines += ["", "| protocol | speed law | v = c·prop + d (m/s) | c / Gazebo's c | ours / Gazebo's v at each prop |",
              "| --- | --- | --- | --- | --- |"]
    for s in speed_rows(samples):
        per = ", ".join(f"{p:g}: {r:.3f}" for p, r in s["by_prop"].items())
        lines.append(f"| {label} | {s['name']} | {s['coef']:.5f}·prop {s['intercept']:+.5f} | "
                     f"{s['coef_ratio']:.3f} | {per} |")
    lines.append(f"(Gazebo: v = {SPEED['coef']}·prop {SPEED['intercept']:+} m/s)")
    return lines
