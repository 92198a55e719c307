"""Least-squares fits of the JaxLrauv surrogate: per (prop, dt) heading models and one speed law.

- heading: dpsi = a*rudder + a'*previous rudder + b for each (propeller speed, step length), with
  its mean absolute error (rad), R^2 and sample count; dpsi is the course change or the yaw change
  (`measure`, a sample field of surrogate_fit.collect each: FIELD_OF). The previous rudder's term
  is the turn a command leaves to the next step (the fin servo and the yaw rate lag it by seconds):
  on PyLrauv's episodes, where a turn step follows a straight one, it is what a one-step turn adds
  to the step after it; the surrogate then turns a rudder held over consecutive steps (the task's
  agents) by a + a' per step, as the MJX world does;
- speed: v = c*prop + d over every sample, v being the horizontal path length over the step / dt
  (what the surrogate's 'arc' motion travels: a chord of v*dt*sinc(dpsi/2));
- global R^2: every sample of every heading model pooled, 1 - sum(res^2) / sum((y - mean y)^2).
"""
from __future__ import annotations

import numpy as np

FIELD_OF = {"course": "dcourse", "yaw": "dpsi"}  # measure (one of MEASURES) -> sample field


def key(prefix: str, value: float) -> str:
    """Table key: 'dt_30', 'prop_7' (integers without a decimal point), 'prop_7.5'."""
    return f"{prefix}_{int(round(value))}" if abs(value - round(value)) < 1e-9 else f"{prefix}_{value:g}"


def least_squares(columns: list[np.ndarray], y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients, residuals) of y = sum(beta_i * column_i) + intercept by least squares; the
    intercept is the last coefficient."""
    design = np.stack([*columns, np.ones_like(y)], axis=1)
    beta, *_ = np.linalg.lstsq(design, y, rcond=None)
    return beta, y - design @ beta


def _scored(names: tuple, beta: np.ndarray, res: np.ndarray, y: np.ndarray) -> dict:
    """{name: coefficient ..., mae, r2, n} of a fit with residuals `res` of y."""
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(res**2)) / ss_tot if ss_tot > 0 else 1.0
    return {**{k: float(v) for k, v in zip(names, beta)}, "mae": float(np.mean(np.abs(res))), "r2": float(r2),
            "n": int(y.size)}


def fit_line(x: np.ndarray, y: np.ndarray) -> dict:
    """y = coef*x + intercept by least squares: {coef, intercept, mae, r2, n}."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.size < 2 or np.ptp(x) == 0.0:
        raise ValueError(f"a line needs at least two distinct x values, got {x.size} samples")
    return _scored(("coef", "intercept"), *least_squares([x], y), y)


def fit_heading_model(cmd: np.ndarray, prev: np.ndarray, y: np.ndarray) -> dict:
    """y = coef*cmd + coef_prev*prev + intercept by least squares: {coef, coef_prev, intercept, mae,
    r2, n}; coef_prev is 0 where the previous rudders do not vary apart from the commands (nothing
    to fit it on)."""
    cmd, prev, y = (np.asarray(a, np.float64) for a in (cmd, prev, y))
    line = fit_line(cmd, y)
    if np.linalg.matrix_rank(np.stack([cmd, prev, np.ones_like(cmd)], axis=1)) < 3:
        return {"coef": line["coef"], "coef_prev": 0.0, **{k: line[k] for k in ("intercept", "mae", "r2", "n")}}
    return _scored(("coef", "coef_prev", "intercept"), *least_squares([cmd, prev], y), y)


def heading_change(samples: dict, measure: str) -> np.ndarray:
    """The samples' heading change of `measure` ('course' or 'yaw'), rad."""
    if measure not in FIELD_OF:
        raise ValueError(f"unknown heading measure {measure!r}; choose one of {', '.join(FIELD_OF)}")
    return samples[FIELD_OF[measure]]


def fit_heading(samples: dict, measure: str = "course") -> dict:
    """{'dt_<s>': {'prop_<rad/s>': fit_heading_model(cmd, prev, change)}} over the (dt, prop) pairs in
    `samples`, the change being the course's or the yaw's (`measure`)."""
    y = heading_change(samples, measure)
    tables: dict = {}
    for dt in np.unique(samples["dt"]):
        for prop in np.unique(samples["prop"]):
            m = (samples["dt"] == dt) & (samples["prop"] == prop)
            if m.any():
                tables.setdefault(key("dt", float(dt)), {})[key("prop", float(prop))] = fit_heading_model(
                    samples["cmd"][m], samples["prev"][m], y[m])
    return tables


def fit_speed(samples: dict) -> dict:
    """v = coef*prop + intercept with v = path / dt."""
    return fit_line(samples["prop"], samples["path"] / samples["dt"])


def predict_heading(tables: dict, samples: dict) -> np.ndarray:
    """The fitted heading change of every sample from its own (dt, prop) model (NaN where there is none)."""
    pred = np.full(samples["cmd"].shape, np.nan)
    for dt in np.unique(samples["dt"]):
        for prop in np.unique(samples["prop"]):
            model = tables.get(key("dt", float(dt)), {}).get(key("prop", float(prop)))
            sel = (samples["dt"] == dt) & (samples["prop"] == prop)
            if model is not None and sel.any():
                pred[sel] = (model["coef"] * samples["cmd"][sel] + model.get("coef_prev", 0.0) * samples["prev"][sel]
                             + model["intercept"])
    return pred


def global_r2(tables: dict, samples: dict, measure: str = "course") -> float:
    y = np.asarray(heading_change(samples, measure), np.float64)
    res = y - predict_heading(tables, samples)
    return float(1.0 - np.sum(res**2) / np.sum((y - y.mean()) ** 2))
