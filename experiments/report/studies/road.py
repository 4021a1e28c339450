"""Study: the road's condition over the life, with renovations, and what it does to the life.

The road follows Paterson's roughness progression with renovation at the
scenario's IRI threshold (``physics.deterioration.road_condition``); IRI maps to
phi(n0) and so to the surrogate's per-truck E[D_p] in each year. The life is
compared for the scenario's deteriorating road renewed at its threshold and at a
later one (``[report] late_renovation_iri_m_km``; a road never renewed for
75 years leaves any roughness the DOE covers), and for roads held at constant
class-centre roughness.
"""

from __future__ import annotations

import numpy as np

from ..document import Figure, Section, Table, fmt
from ..figures import plot_beta_curves, pyplot, save
from ..variants import road_variant

__all__ = ["road_section", "road_runs", "per_truck_damage"]


def per_truck_damage(ctx, scenario=None):
    """Block loads of ``scenario`` and the per-truck E[D_p] (MPa^m) along the mean corrosion
    path, lane- and mix-weighted, per block."""
    from reliability.life import life_limit_state

    sc = scenario or ctx.scenario
    ls = life_limit_state(sc, ctx.model, ctx.rel_config(sc))
    lo = ls.loads
    if lo.corrosion is None:
        pen = np.zeros(lo.n_blocks)
    else:
        pen = lo.corrosion.penetration_um(lo.t_start)
    d, nc, _ = lo.table.evaluate(pen[None, :])
    return lo, np.asarray(d)[0], np.asarray(nc)[0], pen


def road_runs(ctx) -> list:
    late = ctx.config.late_renovation_iri_m_km
    thr = ctx.scenario.deterioration.road.renovation_iri_m_km
    runs = [
        ctx.life(
            "deteriorating road" + (f", renewed at IRI {thr:g} m/km" if thr else ", never renewed"),
            road_variant(ctx.raw, None),
        ),
        ctx.life(
            f"deteriorating road, renewed at IRI {late:g} m/km",
            road_variant(ctx.raw, None, renovation_iri_m_km=late),
        ),
    ]
    for cls in ctx.config.life_road_classes:
        runs.append(ctx.life(f"constant {cls} road", road_variant(ctx.raw, cls)))
    return runs


def _schedule_figure(ctx, lo, d, path):
    from physics.road import ROAD_CLASSES

    plt = pyplot()
    sched = lo.schedule
    t = sched["t_start_years"].to_numpy(float)
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].step(t, sched["iri_m_km"], where="post", lw=1.4, label="IRI in force")
    ren = sched["renovated"].to_numpy(bool)
    if ren.any():
        ax[0].plot(t[ren], sched["iri_m_km"][ren], "v", color="C3", label="renovation")
    thr = ctx.scenario.deterioration.road.renovation_iri_m_km
    if thr is not None:
        ax[0].axhline(thr, color="k", ls="--", lw=1, label=f"renovation threshold {thr:g} m/km")
    ax[0].set_ylabel("IRI, m/km")
    ax[0].legend(fontsize=8)
    ax[1].step(t, sched["phi_n0"] * 1e6, where="post", lw=1.4, color="C1", label="phi(n0)")
    top = float(sched["phi_n0"].max()) * 1e6
    for name, (_, hi_) in ROAD_CLASSES.items():
        if hi_ * 1e6 <= 4 * top:
            ax[1].axhline(hi_ * 1e6, color="0.6", lw=0.7, ls=":")
            ax[1].text(t[-1], hi_ * 1e6, f"{name} ≤ {hi_ * 1e6:g}", fontsize=7, va="top", ha="right")
    ax[1].set_yscale("log")
    ax[1].set_ylabel("phi(n0), 10^-6 m^3/cycle")
    ax[1].legend(fontsize=8, loc="upper left")
    ax[2].step(t, d, where="post", lw=1.4, color="C2", label="surrogate, mean corrosion path")
    ax[2].set_ylabel(f"E[D_p] per truck, MPa^{lo.m:g}")
    ax[2].set_xlabel("time in service, years")
    ax[2].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].set_title("Road condition and per-truck fatigue load over the life")
    fig.tight_layout()
    save(fig, path)


def road_section(ctx) -> Section:
    lo, d, _, _ = per_truck_damage(ctx)
    sched = lo.schedule
    _schedule_figure(ctx, lo, d, ctx.figures / "road_schedule.png")
    runs = road_runs(ctx)
    plot_beta_curves(
        runs, ctx.target_beta, ctx.figures / "beta_road.png", "β(t) for road conditions"
    )
    n_ren = int(sched["renovated"].sum())
    years = sched.loc[sched["renovated"], "t_start_years"].to_numpy(float)
    table = _life_table(runs)
    ratio = float(d.max() / d.min())
    return Section(
        "road",
        "Road condition over the life, with renovations",
        (
            f"The road starts at IRI {fmt(sched['iri_m_km'].iloc[0], '.3g')} m/km and is renewed "
            f"{_times(n_ren)} in {fmt(lo.t_end[-1], '.3g')} years"
            + (f" ({'year' if n_ren == 1 else 'years'} {', '.join(fmt(y, '.3g') for y in years)})"
               if n_ren else "")
            + f"; phi(n0) ranges {fmt(sched['phi_n0'].min() * 1e6, '.3g')}–"
            f"{fmt(sched['phi_n0'].max() * 1e6, '.3g')}·10^-6 m^3/cycle, and the per-truck "
            f"E[D_p] on the mean corrosion path varies by a factor {fmt(ratio, '.3g')} over the "
            f"life.",
            Figure("figures/road_schedule.png", "IRI with renovations, phi(n0) with the class "
                   "bounds, and the per-truck E[D_p] (surrogate, speed/mix/lane-weighted)."),
            Figure("figures/beta_road.png", "β(t) for the deteriorating road renewed at the "
                   "scenario's threshold and at a later one, and for roads held at constant "
                   "class-centre roughness."),
            Table(table, "Fatigue life by road condition", "tables/lives_road.csv",
                  columns={"case": "road", "life_years": "fatigue life, years",
                           "beta_end": "β at end of service life"},
                  formats={"life_years": ".3g", "beta_end": ".3f"}),
        ),
    )


def _times(n: int) -> str:
    return {0: "never", 1: "once", 2: "twice"}.get(n, f"{n} times")


def _life_table(runs):
    import pandas as pd

    return pd.DataFrame(
        {
            "case": [r.label for r in runs],
            "life_years": [np.inf if r.life_years is None else r.life_years for r in runs],
            "beta_end": [float(r.curve["beta"].iloc[-1]) for r in runs],
        }
    )
