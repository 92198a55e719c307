"""`python -m surrogate_fit.report`: a markdown snippet (for BENCHMARKS.md) on the fitted heading models.

It reports the dt 30 models against the paper's goal, what the linear model misses (residuals
against the previous rudder, speed transients, depth; surrogate_fit.analysis) and the surrogate's
drift from the MJX world over autoregressive steps (surrogate_fit.drift). Samples come from
`python -m surrogate_fit --samples FILE.npz` or are collected here with a preset.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from sim import atomic, cli
from surrogate_fit import presets


def _f(x: float, digits: int = 4) -> str:
    return "n/a" if x != x else f"{x:.{digits}f}"


def models_table(models: dict, dt_key: str = "dt_30") -> list[str]:
    lines = ["| model | a (rad/rad) | a' (rad/rad; the paper's model: none) | b (rad) | MAE (rad) | MAE / (a·0.24) "
             "| R² | n | goal (MAE < 0.015, R² ≥ 0.99) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    table = models["heading"].get(dt_key, {})
    for k in sorted(table, key=lambda k: float(k[5:])):
        m = table[k]
        ok = m["mae"] < 0.015 and m["r2"] >= 0.99
        prev = f"{m['coef_prev']:.4f}" if "coef_prev" in m else "none"
        lines.append(f"| {dt_key}/{k} | {m['coef']:.4f} | {prev} | {m['intercept']:.4f} | {m['mae']:.4f} | "
                     f"{100 * m['mae'] / (abs(m['coef']) * 0.24):.1f} % | "
                     f"{m['r2']:.4f} | {m['n']} | {'pass' if ok else 'FAIL'} |")
    return lines


def dt_summary(models: dict) -> list[str]:
    lines = ["| step length | models | MAE range (rad) | min R² | pass MAE < 0.015 & R² ≥ 0.99 |",
             "| --- | --- | --- | --- | --- |"]
    for dt_k in sorted(models["heading"], key=lambda k: float(k[3:])):
        ms = list(models["heading"][dt_k].values())
        maes, r2s = [m["mae"] for m in ms], [m["r2"] for m in ms]
        ok = sum(m["mae"] < 0.015 and m["r2"] >= 0.99 for m in ms)
        lines.append(f"| {dt_k} | {len(ms)} | {min(maes):.4f} – {max(maes):.4f} | {min(r2s):.4f} | {ok}/{len(ms)} |")
    return lines


def misses_summary(rows: list[dict]) -> list[str]:
    lines = ["| step length | mean MAE a·γ + b | mean MAE, the file's models | mean MAE + prev "
             "| mean MAE + prev + cubic | a' range (rad/rad) | max \\|depth slope\\| × 20 m (rad) "
             "| max \\|Δz\\| (m) | speed-law MAE range (m/s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for dt in sorted({r["dt"] for r in rows}):
        rs = [r for r in rows if r["dt"] == dt]
        mean = lambda k: float(np.mean([r[k] for r in rs]))  # noqa: E731
        gains = [r["prev_gain"] for r in rs]
        lines.append(f"| dt_{dt:g} | {mean('mae_paper'):.4f} | {mean('mae'):.4f} | {mean('mae_with_prev'):.4f} | "
                     f"{mean('mae_with_prev_cubic'):.4f} | "
                     f"{min(gains):.3f} – {max(gains):.3f} | {max(abs(r['depth_slope']) for r in rs) * 20:.4f} | "
                     f"{max(r['max_abs_dz'] for r in rs):.3f} | {min(r['speed_law_mae'] for r in rs):.4f} – "
                     f"{max(r['speed_law_mae'] for r in rs):.4f} |")
    return lines


def misses_tables(rows: list[dict]) -> list[str]:
    lines = ["Heading residuals (residual = MJX − the file's model, rad) and the MAE of least-squares refits "
             "(a·γ + b: the paper's model; + prev: Δψ = a·γ + a'·γ_prev + b; + cubic: also γ³ and "
             "γ_prev³), "
             "per (dt, prop). "
             "`prev−cmd` column: mean residual of the discrete commands whose previous rudder was 0.12 "
             "below / equal / 0.12 above the command.", "",
             "| model | MAE a·γ + b | MAE, the file's model | the same, rudder held | MAE + prev "
             "| MAE + prev + cubic | a' (rad/rad) | res @ prev−cmd −0.12 / 0 / +0.12 | start speed min / steady "
             "| res by depth 0–5/5–10/10–15/15–20 m | max \\|Δz\\| (m) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        b = r["res_by_prev_step"]
        lines.append(
            f"| dt_{r['dt']:g}/prop_{r['prop']:g} | {_f(r['mae_paper'])} | {_f(r['mae'])} | {_f(r['mae_held'])} | "
            f"{_f(r['mae_with_prev'])} | "
            f"{_f(r['mae_with_prev_cubic'])} | {_f(r['prev_gain'], 3)} | {_f(b['-0.12'], 3)} / {_f(b['0'], 3)} / {_f(b['+0.12'], 3)} | "
            f"{_f(r['speed_start_min_ratio'], 3)} | " + " / ".join(_f(x, 4) for x in r["res_by_depth_quarter"])
            + f" | {_f(r['max_abs_dz'], 3)} |")
    lines += ["", "Speed law (v = path length / dt) against the MJX distance travelled:", "",
              "| model | speed-law MAE (m/s) | straight steps: mean v / law − 1 | hard turns (\\|γ\\| > 0.2): "
              "mean v / law − 1 | hard turns: end / start speed | corr(residual, start speed deficit) |",
              "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| dt_{r['dt']:g}/prop_{r['prop']:g} | {_f(r['speed_law_mae'])} | "
                     f"{_f(100 * r['speed_law_rel_err_straight'], 1)} % | {_f(100 * r['speed_law_rel_err_hard_turn'], 1)} % | "
                     f"{_f(r['speed_end_over_start_hard_turn'], 3)} | {_f(r['res_corr_speed_deficit'], 2)} |")
    return lines


def drift_table(result: dict, steps_shown=(1, 2, 5, 10)) -> list[str]:
    n_steps = next(iter(result["pos_err"].values())).shape[0]
    steps_shown = sorted({k for k in steps_shown if k <= n_steps} | {n_steps})
    lines = ["| surrogate mode | prop | " + " | ".join(f"step {k}: pos err mean / p95 (m), heading err mean / p95 (rad)"
                                                   for k in steps_shown) + " |",
             "| --- | --- | " + " | ".join("---" for _ in steps_shown) + " |"]
    for mode in result["pos_err"]:
        for prop in np.unique(result["prop"]):
            m = result["prop"] == prop
            pe, he = result["pos_err"][mode][:, m], result["heading_err"][mode][:, m]
            cells = [f"{pe[k - 1].mean():.1f} / {np.percentile(pe[k - 1], 95):.1f}, "
                     f"{he[k - 1].mean():.3f} / {np.percentile(he[k - 1], 95):.3f}" for k in steps_shown]
            lines.append(f"| {mode} | {prop:g} | " + " | ".join(cells) + " |")
    return lines


def findings(rows: list[dict], result: dict, dt: float = 30.0, has_prev: bool = False) -> list[str]:
    """A few sentences computed from the numbers (the step length `dt` rows); `has_prev`: the file's
    models carry the previous rudder's term a'."""
    rs = [r for r in rows if r["dt"] == dt] or rows
    rng = lambda k: (min(r[k] for r in rs), max(r[k] for r in rs))  # noqa: E731
    up = [abs(r["res_by_prev_step"]["-0.12"]) for r in rs] + [abs(r["res_by_prev_step"]["+0.12"]) for r in rs]
    held = max(abs(r["res_by_prev_step"]["0"]) for r in rs)
    mae, mae_p, mae_c = rng("mae"), rng("mae_with_prev"), rng("mae_with_prev_cubic")
    st, ht = rng("speed_law_rel_err_straight"), rng("speed_law_rel_err_hard_turn")
    corr = max(abs(r["res_corr_speed_deficit"]) for r in rs)
    depth = max(max(abs(x) for x in r["res_by_depth_quarter"]) for r in rs)
    held_mae = rng("mae_held")
    cubic = (f"cubic terms for the fin's non-linearity (lift saturates towards the 0.17 rad stall) bring "
             f"it to {mae_c[0]:.4f}–{mae_c[1]:.4f} rad.")
    if has_prev:
        paper, gain = rng("mae_paper"), rng("prev_gain")
        prev = (f"- **Previous rudder**: the file's models carry it (Δψ = a·γ + a'·γ_prev + b; a' refitted on "
                f"these samples {gain[0]:.3f}–{gain[1]:.3f} rad/rad at dt {dt:g}). Without it, the paper's model "
                f"(a·γ + b, refitted) has an MAE of {paper[0]:.4f}–{paper[1]:.4f} rad; the file's models "
                f"{mae[0]:.4f}–{mae[1]:.4f} rad ({held_mae[0]:.4f}–{held_mae[1]:.4f} on held-rudder steps), "
                f"their mean residual after a 0.12 rad change of rudder at most {max(up):.3f} rad; " + cubic)
    else:
        prev = (f"- **Previous rudder** (the main miss): at dt {dt:g} a previous rudder 0.12 rad away from the "
                f"command shifts the heading change by {min(up):.3f}–{max(up):.3f} rad (the servo and the yaw "
                f"rate take seconds to follow), while with the rudder held the fit is unbiased (|mean residual| "
                f"≤ {held:.3f} rad; MAE {held_mae[0]:.4f}–{held_mae[1]:.4f} rad on held-rudder steps: "
                f"{'all' if held_mae[1] < 0.015 else 'not all'} under the 0.015 rad goal). Adding a'·γ_prev "
                f"cuts the MAE from {mae[0]:.4f}–{mae[1]:.4f} to {mae_p[0]:.4f}–{mae_p[1]:.4f} rad; " + cubic)
    out = [prev,
           f"- **Speed transients**: one speed law for all rudders leaves straight steps travelling "
           f"{100 * st[0]:+.1f} to {100 * st[1]:+.1f} % further than it predicts and hard turns "
           f"{100 * ht[0]:+.1f} to {100 * ht[1]:+.1f} %; a turn costs speed (start speed down to "
           f"{rng('speed_start_min_ratio')[0]:.2f} of steady after a hard previous turn). The start-speed "
           f"deficit itself does not explain heading residuals (|corr| ≤ {corr:.2f}).",
           f"- **Depth**: no effect: mean residuals by depth quarter within ±{depth:.4f} rad (sampling "
           f"noise) and at most {max(r['max_abs_dz'] for r in rs) * 1000:.0f} mm of depth change per step "
           "(neutral buoyancy, no free-surface physics in the model)."]
    for mode in result["pos_err"]:
        pe, he = result["pos_err"][mode][-1], result["heading_err"][mode][-1]
        out.append(f"- **Drift ({mode})** after {result['pos_err'][mode].shape[0]} steps: position error "
                   f"{pe.mean():.1f} m mean / {np.percentile(pe, 95):.1f} m p95, heading error "
                   f"{he.mean():.3f} rad mean / {np.percentile(he, 95):.3f} rad p95 (all props pooled).")
    return out


def main(argv=None) -> str:
    p = cli.ArgumentParser(prog="python -m surrogate_fit.report", description=__doc__.splitlines()[0])
    p.add_argument("--models", default=None,
                   help="coefficients file (default the shipped models/heading_models.json; a fit's own: "
                        "runs/surrogate_fit_<preset>/heading_models.json)")
    p.add_argument("--samples", default=None, help="samples .npz from `python -m surrogate_fit --samples`; "
                                                   "without it, collect with --preset by the file's own "
                                                   "protocol")
    p.add_argument("--preset", default="reduced", choices=sorted(presets.PRESETS), help="collection preset when --samples is not given")
    p.add_argument("--drift-props", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    p.add_argument("--drift-dt", type=cli.positive_float, default=30.0)
    p.add_argument("--drift-steps", type=cli.positive_int, default=10)
    p.add_argument("--drift-episodes", type=cli.positive_int, default=256, help="episodes per prop")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", required=True, help="markdown file to write")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)

    from rl.task import heading_models as hm
    from sim.scene import ModelError
    from sim.world import World
    from surrogate_fit import analysis, collect, drift

    try:  # a coefficients file or vehicle model that cannot be used: one line, exit 2
        models = hm.load(args.models)
        world = World()
    except (hm.HeadingModelsError, ModelError) as e:
        p.error(str(e))
    src = models["source"]
    if args.samples:
        samples = dict(np.load(args.samples))
    else:  # the samples the file was fitted on are of its protocol (a file without one: the mask's)
        cfg = presets.PRESETS[args.preset]
        protocol = src.get("protocol", "mask")
        samples = collect.collect(world, cfg["props"], cfg["dts"], cfg["n"], collect.default_batch(None),
                                  seed=args.seed, protocol=protocol,
                                  episode_steps=src.get("episode_steps", collect.EPISODE_STEPS),
                                  read_lag=src.get("read_lag", 0.0) if protocol == "pylrauv" else 0.0)
    steady = {float(p): float(collect.steady_speed(world, np.float64(p))) for p in np.unique(samples["prop"])}
    rows = analysis.per_model(samples, models, steady)
    t0 = time.time()
    n_batch = args.drift_episodes * len(args.drift_props)
    if n_batch > collect.default_batch(None):
        raise SystemExit(f"{n_batch} drift episodes in one batch exceed {collect.default_batch(None)}; "
                         "lower --drift-episodes")
    dres = drift.drift(world, models, args.drift_props, args.drift_dt, args.drift_steps,
                       args.drift_episodes, seed=args.seed)
    drift_s = time.time() - t0

    speed = models["speed"]
    has_prev = any("coef_prev" in m for table in models["heading"].values() for m in table.values())
    g_r2 = src.get("global_r2")
    md = ["## Surrogate heading models (surrogate_fit)", "",
          f"Fitted from the MJX world (`{src['command']}`, physics step {src['physics_dt']} s, model sha256 "
          f"`{src['model_sha256'][:12]}…`). Speed law v = {speed['coef']:.5f}·prop + {speed['intercept']:.5f} m/s. "
          + (f"Global R² (all models pooled) {g_r2:.5f}." if isinstance(g_r2, float) else ""), "",
          *models_table(models), "", *dt_summary(models), "",
          "### What the models miss", "",
          *findings(rows, dres, args.drift_dt, has_prev), "",
          f"From {samples['dpsi'].size} samples ({'file' if args.samples else 'collected with preset ' + args.preset}). "
          "All step lengths:", "", *misses_summary(rows), "", "Per model at dt 30:", "",
          *misses_tables([r for r in rows if r["dt"] == 30.0] or rows), "",
          f"### Drift of the surrogate from the MJX world ({args.drift_steps} autoregressive steps of "
          f"{args.drift_dt:g} s, {args.drift_episodes} episodes per prop, action-mask random walks, "
          f"start cruising straight; {drift_s:.0f} s)", "",
          *drift_table(dres), ""]
    text = "\n".join(md)
    atomic.write_bytes(args.out, text.encode())
    print(text)
    return text


if __name__ == "__main__":
    main()
