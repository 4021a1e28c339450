"""Study: S_re, N_c and D_p against speed for each road class, truck type and lane.

Surrogate lines (the model's E[S_re], E[N_c] and E[D_p] over the road's random
phase, at no corrosion) with physics points on top: fresh physics runs at a
few speeds per (road class, truck, lane), several road phases each, stored in
their own run store (``points.sqlite``) so a rerun costs nothing. The same
points give an independent parity check of the surrogate's mean ln D_p.
"""

from __future__ import annotations

import logging

import numpy as np

from ..document import Figure, Section, Table, fmt
from ..figures import pyplot, save

__all__ = ["physics_points", "speed_section", "point_summary", "parity_figure", "parity_table",
           "classes_outside_box"]

log = logging.getLogger("bridgelife.report")


def _speeds(sc, n: int) -> np.ndarray:
    """``n`` speeds over the traffic's range, inset by 5 % of it at each end so that they lie
    inside the DOE's sampled speeds (whose extremes fall inside the range)."""
    sp = sc.traffic.speed
    pad = 0.05 * (sp.high - sp.low)
    return np.linspace(sp.low + pad, sp.high - pad, n)


def _design(sc, space, cfg):
    """Design rows of the physics points (pristine section, class-centre roughness)."""
    import pandas as pd

    from physics import phi_n0_of_class
    from surrogate.design import replicate_seed

    speeds = _speeds(sc, int(cfg.physics_speeds))
    vehicles = space.variable("vehicle").levels
    lanes = space.variable("lane").levels
    rows, pid = [], 0
    for cls in cfg.speed_classes:
        for veh in vehicles:
            for lane in lanes:
                for v in speeds:
                    point = {
                        "speed_mps": float(v),
                        "log_phi_n0": float(np.log(phi_n0_of_class(cls))),
                        "penetration_um": 0.0,
                        "vehicle": str(veh),
                        "lane": int(lane),
                    }
                    for name in space.names:
                        if name not in point:
                            point[name] = float(space.variable(name).low)
                    for r in range(int(cfg.physics_replicates)):
                        rows.append(
                            {
                                **point,
                                "road_class": cls,
                                "point_id": pid,
                                "replicate": r,
                                "seed": replicate_seed(point, r, cfg.seed),
                            }
                        )
                    pid += 1
    return pd.DataFrame(rows)


def physics_points(sc, space, cfg, store_path, *, progress: bool = False):
    """Run (or reuse) the physics points of the speed study; one row per run.

    Returns a DataFrame with the design inputs, ``road_class`` and the run outputs,
    plus ``damage_sum`` = N_c S_re^m (MPa^m).
    """
    from surrogate.runner import run_doe
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    design = _design(sc, space, cfg)
    with RunStore(store_path, physics_model_version(sc)) as st:
        rep = run_doe(sc, design, st, names=space.names, progress=progress)
        rep.raise_if_interrupted()
        runs = st.to_frame()
    log.info("physics points: %d runs (%d stored before)", rep.n_total, rep.n_cached)
    keep = design[["point_id", "replicate", "road_class"]]
    df = runs.merge(keep, on=["point_id", "replicate"], how="inner")
    df = df[df["seed"].isin(design["seed"])]
    m = float(sc.cycles.m)
    df["damage_sum"] = df["n_cycles"] * df["s_re_mpa"] ** m
    return df.reset_index(drop=True)


def point_summary(points, model, m: float):
    """Per physics point: replicate means with standard errors, and the surrogate's values."""
    import pandas as pd

    pts = points.assign(log_damage=np.log(points["damage_sum"]))
    keys = ["road_class", "vehicle", "lane", "speed_mps", "log_phi_n0", "penetration_um"]
    g = pts.groupby(keys, sort=False)
    out = g.agg(
        n=("damage_sum", "size"),
        s_re_mpa=("s_re_mpa", "mean"),
        s_re_se=("s_re_mpa", "sem"),
        n_cycles=("n_cycles", "mean"),
        n_cycles_se=("n_cycles", "sem"),
        damage_mean=("damage_sum", "mean"),
        damage_se=("damage_sum", "sem"),
        log_damage_mean=("log_damage", "mean"),
        log_damage_se=("log_damage", "sem"),
    ).reset_index()
    X = out[[c for c in model.input_names_ if c in out]].copy()
    for c in model.input_names_:
        if c not in X:
            X[c] = 0.0
    pred = _quiet_predict(model, X)
    for c in ("s_re_mpa", "n_cycles", "damage_mean", "log_damage_mean", "log_damage_std"):
        out[f"surrogate_{c}"] = pred[c].to_numpy(float)
    out["z"] = (out["surrogate_log_damage_mean"] - out["log_damage_mean"]) / out["log_damage_se"]
    return pd.DataFrame(out)


def _lines(model, sc, cfg, vehicle, lane, cls):
    import pandas as pd

    from physics import phi_n0_of_class

    v = _speeds(sc, int(cfg.speed_grid))
    X = pd.DataFrame(
        {
            "speed_mps": v,
            "log_phi_n0": np.log(phi_n0_of_class(cls)),
            "penetration_um": 0.0,
            "vehicle": vehicle,
            "lane": int(lane),
        }
    )
    for c in model.input_names_:
        if c not in X:
            X[c] = 0.0
    return v, _quiet_predict(model, X)


def _quiet_predict(model, X):
    """``predict_distribution`` without its per-call ExtrapolationWarning: the speed study
    says once which road classes lie outside the box (:func:`classes_outside_box`)."""
    import warnings

    from physics.errors import ExtrapolationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        return model.predict_distribution(X[list(model.input_names_)])


def classes_outside_box(model, classes) -> list[str]:
    """The road classes whose class-centre phi(n0) lies outside the surrogate's box."""
    from physics import phi_n0_of_class

    lo, hi = model.bounds_["log_phi_n0"]
    return [c for c in classes if not lo <= np.log(phi_n0_of_class(c)) <= hi]


def _figure(ctx, summary, path):
    plt = pyplot()
    sc, cfg, model = ctx.scenario, ctx.config, ctx.model
    combos = summary[["vehicle", "lane"]].drop_duplicates().itertuples(index=False)
    combos = list(combos)
    fig, axes = plt.subplots(3, len(combos), figsize=(3.6 * len(combos), 8.4), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    rows = [
        ("s_re_mpa", "s_re_se", "S_re, MPa"),
        ("n_cycles", "n_cycles_se", "N_c, cycles per passage"),
        ("damage_mean", "damage_se", f"E[D_p], MPa^{sc.cycles.m:g}"),
    ]
    for j, (veh, lane) in enumerate(combos):
        for k, cls in enumerate(cfg.speed_classes):
            v, pred = _lines(model, sc, cfg, veh, lane, cls)
            pts = summary[
                (summary.vehicle == veh) & (summary.lane == lane) & (summary.road_class == cls)
            ]
            for i, (col, se, lab) in enumerate(rows):
                ax = axes[i, j]
                c = colors[k % len(colors)]
                ax.plot(v, pred[col], color=c, lw=1.4, label=f"{cls} (surrogate)" if i == 0 else None)
                ax.errorbar(
                    pts.speed_mps,
                    pts[col],
                    yerr=2 * pts[se],
                    fmt="o",
                    color=c,
                    ms=3.5,
                    capsize=2,
                    label=f"{cls} (physics ±2 SE)" if i == 0 else None,
                )
                ax.set_ylabel(lab)
                ax.grid(alpha=0.3)
                if i == 2:
                    ax.set_xlabel("speed, m/s")
        axes[0, j].set_title(f"{veh}, lane {lane}")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Per-passage fatigue load against speed, pristine section", y=0.995)
    fig.tight_layout()
    save(fig, path)


def parity_figure(summary, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 5))
    for lane, g in summary.groupby("lane"):
        ax.errorbar(
            g["log_damage_mean"],
            g["surrogate_log_damage_mean"],
            xerr=2 * g["log_damage_se"],
            fmt="o",
            ms=3,
            capsize=1.5,
            label=f"lane {lane}",
        )
    lo = float(np.nanmin(summary[["log_damage_mean", "surrogate_log_damage_mean"]].to_numpy()))
    hi = float(np.nanmax(summary[["log_damage_mean", "surrogate_log_damage_mean"]].to_numpy()))
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="equality")
    ax.set_xlabel("physics: mean ln D_p over road phases (ln MPa^m), ±2 SE")
    ax.set_ylabel("surrogate: mean ln D_p (ln MPa^m)")
    ax.set_title("Parity on fresh physics points")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, path)


def parity_table(summary):
    """Noise-aware agreement per lane: mean z^2, and the largest relative error of E[D_p]."""
    import pandas as pd

    rows = []
    for lane, g in summary.groupby("lane"):
        rel = g["surrogate_damage_mean"] / g["damage_mean"] - 1
        rows.append(
            {
                "lane": int(lane),
                "points": len(g),
                "replicates": int(g["n"].min()),
                "mean_z2": float(np.mean(g["z"] ** 2)),
                "rmse_log_damage": float(
                    np.sqrt(np.mean((g["surrogate_log_damage_mean"] - g["log_damage_mean"]) ** 2))
                ),
                "median_abs_rel_err_damage": float(np.median(np.abs(rel))),
            }
        )
    return pd.DataFrame(rows)


def speed_section(ctx) -> Section:
    """The speed study's section (figure, physics-point table)."""
    summary = ctx.point_summary
    out = classes_outside_box(ctx.model, ctx.config.speed_classes)
    if out:
        lo, hi = np.exp(ctx.model.bounds_["log_phi_n0"]) * 1e6
        note = (f"road class(es) {', '.join(out)} lie outside the surrogate's phi(n0) box "
                f"({fmt(lo, '.3g')}–{fmt(hi, '.3g')}·10^-6 m^3/cycle): their lines and parity "
                "points extrapolate (widen [doe] phi_n0_range or drop them from "
                "[report] speed_classes)")
        log.warning("speed study: %s", note)
        ctx.extrapolation_notes.append(f"speed study: {note}")
    fig = ctx.figures / "speed.png"
    _figure(ctx, summary, fig)
    pk = summary.groupby(["vehicle", "lane"]).apply(
        lambda g: g.loc[g["damage_mean"].idxmax()], include_groups=False
    )
    lane_ratio = _lane_ratio(summary)
    n_runs = int(summary["n"].sum())
    text = (
        f"Surrogate lines against {len(summary)} fresh physics points ({n_runs} runs, "
        f"{int(summary['n'].min())} road phases each) at no corrosion. Across classes, "
        f"E[D_p] at the roughest class is {fmt(_class_ratio(summary, ctx), '.3g')} times that at "
        f"the smoothest (mean over speeds, trucks and lanes, physics points). "
        f"Lane {lane_ratio[0]} carries {fmt(lane_ratio[2], '.3g')} times the per-passage damage "
        f"sum of lane {lane_ratio[1]} (physics means, all points)."
    )
    peak = ", ".join(
        f"{v} lane {ln}: {fmt(r.speed_mps, '.3g')} m/s" for (v, ln), r in pk.iterrows()
    )
    return Section(
        "speed",
        "Fatigue load against speed, road class, truck and lane",
        (
            text,
            f"Speed of the largest physics E[D_p] per truck and lane: {peak}.",
            Figure("figures/speed.png", "S_re, N_c and E[D_p] against speed; lines: surrogate, "
                   "points: physics means with ±2 standard errors over road phases."),
            Table(
                _digest(summary),
                "Agreement per road class, truck and lane (all speeds); every point in the CSV",
                "tables/speed_points.csv",
                columns={
                    "road_class": "road class",
                    "vehicle": "truck",
                    "lane": "lane",
                    "points": "speeds",
                    "damage_mean": "physics E[D_p] (mean over speeds), MPa^m",
                    "surrogate_damage_mean": "surrogate E[D_p], MPa^m",
                    "max_abs_rel_err": "largest |rel. error| of E[D_p]",
                    "mean_z2": "mean z² of mean ln D_p",
                },
                formats={"lane": "d", "points": "d", "max_abs_rel_err": ".3f", "mean_z2": ".3g"},
                csv_frame=summary,
            ),
        ),
    )


def _digest(summary):
    keys = ["road_class", "vehicle", "lane"]
    g = summary.assign(
        abs_rel=(summary["surrogate_damage_mean"] / summary["damage_mean"] - 1).abs(),
        z2=summary["z"] ** 2,
    ).groupby(keys, sort=False)
    return g.agg(
        points=("speed_mps", "size"),
        damage_mean=("damage_mean", "mean"),
        surrogate_damage_mean=("surrogate_damage_mean", "mean"),
        max_abs_rel_err=("abs_rel", "max"),
        mean_z2=("z2", "mean"),
    ).reset_index()


def _lane_ratio(summary):
    by = summary.groupby("lane")["damage_mean"].mean()
    hi, lo = by.idxmax(), by.idxmin()
    return int(hi), int(lo), float(by[hi] / by[lo])


def _class_ratio(summary, ctx):
    by = summary.groupby("road_class")["damage_mean"].mean()
    classes = [c for c in ctx.config.speed_classes if c in by.index]
    return float(by[classes[-1]] / by[classes[0]])
