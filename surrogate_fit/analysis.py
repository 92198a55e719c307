"""What the linear heading models miss: residuals of collected samples against the fitted file.

Pure numpy over a sample record (surrogate_fit.collect.FIELDS) and a coefficients object:
- previous rudder: residual by (previous - command), and the MAE that refits reach: the paper's
  model (the command alone), the previous rudder as a second regressor (what the shipped file
  carries), and a cubic rudder term for the fin's non-linearity;
- speed transients: the speed a turn leaves the vehicle with at the step start, the speed law's error
  on the distance travelled, and the speed lost over turning steps;
- depth: residual against the starting depth, and how far the vehicle leaves its depth in a step.
The heading change is the one the file was fitted on (its source.measure: course or yaw).
"""
from __future__ import annotations

import numpy as np

from rl.task.heading_models import measure_of
from surrogate_fit import fit
from surrogate_fit.collect import DISCRETE_RUDDER


def _lstsq(columns: list[np.ndarray], y: np.ndarray) -> tuple[np.ndarray, float]:
    """(coefficients, MAE) of y = sum(beta_i * column_i) + intercept by least squares."""
    beta, res = fit.least_squares(columns, y)
    return beta, float(np.mean(np.abs(res)))


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else float("nan")


def _select(samples: dict, mask: np.ndarray) -> dict:
    return {k: v[mask] for k, v in samples.items()}


def per_model(samples: dict, models: dict, steady: dict[float, float]) -> list[dict]:
    """One row per (dt, prop): residual statistics and the MAE of richer models.

    steady: prop -> straight-line steady speed (m/s)."""
    pred = fit.predict_heading(models["heading"], samples)
    change = fit.heading_change(samples, measure_of(models))
    rows = []
    for dt in np.unique(samples["dt"]):
        for prop in np.unique(samples["prop"]):
            m = (samples["dt"] == dt) & (samples["prop"] == prop)
            if not m.any():
                continue
            s = _select(samples, m)
            s = {k: v.astype(np.float64) for k, v in s.items()}
            y = change[m].astype(np.float64)
            res = y - pred[m]
            cmd, prev = s["cmd"], s["prev"]
            step = prev - cmd
            disc = np.min(np.abs(cmd[:, None] - np.asarray(DISCRETE_RUDDER)[None]), axis=1) < 1e-5
            by_step = {}
            for label, k in (("-0.12", -1), ("0", 0), ("+0.12", 1)):
                sel = disc & np.isclose(step, 0.12 * k, atol=1e-4)
                by_step[label] = float(res[sel].mean()) if sel.any() else float("nan")
            with_prev, with_prev_mae = _lstsq([cmd, prev], y)
            v_law = models["speed"]["coef"] * prop + models["speed"]["intercept"]
            v_step = s["path"] / dt
            straight = np.isclose(cmd, 0, atol=1e-6) & np.isclose(prev, 0, atol=1e-6)
            hard = np.abs(cmd) > 0.2
            depth_bins = np.digitize(s["depth"], [5.0, 10.0, 15.0])
            depth_means = [float(res[depth_bins == b].mean()) if (depth_bins == b).any() else float("nan")
                           for b in range(4)]
            rows.append({
                "dt": float(dt), "prop": float(prop), "n": int(m.sum()),
                "mae": float(np.mean(np.abs(res))),
                "mae_held": _mean(np.abs(res[disc & np.isclose(step, 0.0, atol=1e-6)])),  # rudder held
                "mae_paper": _lstsq([cmd], y)[1],  # the paper's model, a·γ + b, refitted here
                "mae_with_prev": with_prev_mae,
                "prev_gain": float(with_prev[1]),  # rad of dpsi per rad of previous rudder, command held
                "mae_with_prev_cubic": _lstsq([cmd, prev, cmd**3, prev**3], y)[1],
                "res_by_prev_step": by_step,  # mean residual at prev - cmd = -0.12, 0, +0.12
                "speed_start_min_ratio": float(s["speed_start"].min() / steady[float(prop)]),
                "speed_law_mae": float(np.mean(np.abs(v_step - v_law))),
                "speed_law_rel_err_straight": _mean(v_step[straight]) / v_law - 1,
                "speed_law_rel_err_hard_turn": _mean(v_step[hard]) / v_law - 1,
                "speed_end_over_start_hard_turn": _mean(s["speed_end"][hard] / s["speed_start"][hard]),
                "res_corr_speed_deficit": float(np.corrcoef(steady[float(prop)] - s["speed_start"], res)[0, 1])
                if np.ptp(s["speed_start"]) > 0 else float("nan"),
                "res_by_depth_quarter": depth_means,  # 0-5, 5-10, 10-15, 15-20 m
                "depth_slope": float(np.polyfit(s["depth"], res, 1)[0]),  # rad per m
                "max_abs_dz": float(np.max(np.abs(s["dz"]))),
            })
    return rows
