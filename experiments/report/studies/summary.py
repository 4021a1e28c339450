"""Report sections that describe rather than study: the scenario and the surrogate's validation."""

from __future__ import annotations

import numpy as np

from ..document import Figure, Section, Table, fmt

__all__ = ["scenario_section", "validation_section"]


def _rows(sc, doe_info, model) -> list[tuple[str, str, str]]:
    from physics.structure.bridge import DetailSpec

    b = sc.bridge.values
    bridge = sc.build_bridge()
    g = bridge.girder
    det = (b.get("details") or (DetailSpec(),))[0]
    d = sc.deterioration
    tr = sc.traffic
    rows = [
        ("bridge", "span", f"{fmt(bridge.span_m, '.4g')} m"),
        ("bridge", "girders", f"{bridge.n_girders} at {fmt(bridge.girder_spacing_m, '.3g')} m"),
    ]
    for plate in ("top_flange", "web", "bottom_flange"):
        p = getattr(g, plate)
        rows.append(("bridge", plate.replace("_", " "),
                     f"{fmt(p.width_m * 1e3, '.4g')} × {fmt(p.thickness_m * 1e3, '.3g')} mm"))
    rows += [
        ("bridge", "deck", f"{fmt(b.get('deck_thickness_m', 0.2) * 1e3, '.3g')} mm concrete"),
        ("bridge", "lanes", f"{bridge.n_lanes}"),
        ("detail", "location", f"{det.name} ({det.girder} girder, {det.fibre} fibre)"),
        ("detail", "category", f"AASHTO {det.category}, m = {fmt(sc.cycles.m, 'g')}"),
        ("trucks", "mix", ", ".join(f"{k} {fmt(100 * v, '.3g')} %" for k, v in sorted(tr.mix.items()))),
        ("traffic", "ADTT per lane", " / ".join(f"{fmt(a, '.4g')}" for a in tr.adtt_per_lane) + " trucks/day"),
        ("traffic", "growth", f"{fmt(100 * tr.growth_rate, '.3g')} %/year"),
        ("traffic", "speed", f"{tr.speed.kind}, {fmt(tr.speed.low, '.3g')}–{fmt(tr.speed.high, '.3g')} m/s"
         + ("" if tr.speed.kind == "uniform" else f", mean {fmt(tr.speed.mean, '.3g')} m/s, SD {fmt(tr.speed.std, '.3g')} m/s")),
        ("deterioration", "service life", f"{fmt(d.service_life_years, '.4g')} years in {fmt(d.block_years, '.3g')}-year blocks"),
    ]
    if d.corrosion is not None:
        a, bb = d.corrosion.mean_ab
        rows.append(("deterioration", "corrosion",
                     f"{d.corrosion.steel} steel, {d.corrosion.environment}: C(t) = {fmt(a, '.3g')} t^{fmt(bb, '.3g')} µm"))
        rows.append(("deterioration", "corroding faces",
                     ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in d.corrosion.faces.items())))
    else:
        rows.append(("deterioration", "corrosion", "none"))
    st = d.strength
    rows.append(("deterioration", "fatigue-strength reduction",
                 f"{st.model}" + ("" if st.model == "none" else f", floor category {st.floor_category}")))
    r = d.road
    rows.append(("deterioration", "road",
                 f"Paterson, IRI0 {fmt(r.initial_iri_m_km, '.3g')} m/km, eta {fmt(r.eta, '.3g')}/year, "
                 + (f"renovation at {fmt(r.renovation_iri_m_km, '.3g')} m/km" if r.renovation_iri_m_km else "no renovation")))
    if doe_info:
        rows.append(("surrogate", "training runs",
                     f"{doe_info['store_ok']} physics runs ({doe_info['doe'].n_points} points × "
                     f"{doe_info['doe'].replicates} road phases, {doe_info['doe'].method}"
                     + (f"; {doe_info['n_antithetic']} antithetic partners: the negated road of "
                        f"the same phases for the points with phi(n0) below "
                        f"{fmt(doe_info['doe'].antithetic_below_phi_n0 * 1e6, '.3g')}·10^-6 m^3/cycle"
                        if doe_info.get("n_antithetic") else "")
                     + ")"))
    if model is not None:
        bnd = model.bounds_
        rows.append(("surrogate", "box",
                     f"speed {fmt(bnd['speed_mps'][0], '.3g')}–{fmt(bnd['speed_mps'][1], '.3g')} m/s, "
                     f"phi(n0) {fmt(np.exp(bnd['log_phi_n0'][0]) * 1e6, '.3g')}–{fmt(np.exp(bnd['log_phi_n0'][1]) * 1e6, '.3g')}·10^-6 m^3/cycle, "
                     f"penetration {fmt(bnd['penetration_um'][0], '.3g')}–{fmt(bnd['penetration_um'][1], '.4g')} µm"))
    return rows


def scenario_section(ctx, doe_info) -> Section:
    import pandas as pd

    rows = _rows(ctx.scenario, doe_info, ctx.model)
    df = pd.DataFrame(rows, columns=["group", "item", "value"])
    return Section(
        "scenario",
        "Scenario",
        (
            f"Scenario file {ctx.scenario.source}. The bridge and its parameters are this "
            "project's documented assumptions, not the structure of Zhang & Yuan (2014), which "
            "the paper's excerpt does not give.",
            Table(df, "Bridge, detail, trucks, traffic and deterioration", "tables/scenario.csv"),
        ),
    )


def _metrics_frame(metrics: dict, source: str):
    import pandas as pd

    rows = []
    # keys sorted: a saved model's metrics come back sorted (persist.save), so a cold and a
    # warm report write the same columns in the same order
    for lane, m in sorted(metrics.items()):
        if not isinstance(m, dict) or "mean_z2" not in m:
            continue
        rows.append({"model": source, "lane": lane.replace("lane_", ""), **dict(sorted(m.items()))})
    return pd.DataFrame(rows)


def validation_section(ctx) -> Section:
    """Parity on the fresh physics points; the metrics recorded at training (held-out design
    points, the fresh validation DOE, the quadratic and GP baselines on it) and on the
    report's own physics points; the physics sanity checks."""
    import pandas as pd

    from surrogate.validation import evaluate

    from .speed import parity_figure

    parity_figure(ctx.point_summary, ctx.figures / "parity.png")
    met = ctx.model.metrics_
    frames = [
        _metrics_frame(met.get("holdout") or {}, "surrogate, held-out DOE points"),
        _metrics_frame(met.get("validation") or {}, "surrogate, validation DOE"),
    ]
    for name, m in sorted((met.get("baselines") or {}).items()):
        frames.append(_metrics_frame(m, f"{name} baseline, validation DOE"))
    frames.append(
        _metrics_frame(evaluate(ctx.model, ctx.physics_points), "surrogate, fresh report points")
    )
    table = pd.concat([f for f in frames if len(f)], ignore_index=True)
    baselines = met.get("baselines")
    cols = {
        "model": "model / data",
        "lane": "lane",
        "n_points": "points",
        "mean_z2": "mean z²",
        "mean_z2_se": "± SE of mean z²",
        "r2_noise_corrected": "noise-corrected R²",
        "rmse": "RMSE of mean ln D_p",
        "damage_mean_rel_error": "mean rel. error of E[D_p]",
        "coverage_50": "50 % coverage",
        "coverage_90": "90 % coverage",
    }
    cols = {k: v for k, v in cols.items() if k in table}
    fresh = table[table["model"] == "surrogate, fresh report points"]
    worst = fresh["mean_z2"].max() if len(fresh) else float("nan")
    text = (
        f"The surrogate ({ctx.model.form}, hidden {list(ctx.model.hidden)}) was trained on "
        f"{ctx.model.n_train_runs_} runs at {ctx.model.n_train_points_} design points. "
        "Metrics are per lane and noise-aware: z is the error of the predicted mean ln D_p in "
        "standard errors of the replicate mean (≈ 1 when the model is right to within the noise); "
        "mean z² is itself an average over points and its standard error is shown beside it "
        "(a lower bound where a lane has few points: z² is heavy-tailed). "
        f"On the report's own fresh physics points the largest per-lane mean z² is {fmt(worst, '.3g')}."
    )
    if baselines:
        text += " " + _versus_baselines(table)
    else:
        text += " No baselines were fitted ([surrogate] baselines = false or no validation DOE)."
    sanity = met.get("sanity") or {}
    sanity = {veh: dict(sorted(ch.items())) for veh, ch in sorted(sanity.items())}
    bad = [f"{veh}: {k}" for veh, ch in sanity.items() for k, c in ch.items() if not c["ok"]]
    checks = [f"{veh} {k} ×{fmt(c['ratio'], '.3g')}" for veh, ch in sanity.items()
              for k, c in ch.items()]
    if checks:
        text += (" Physics sanity (ratios of E[D_p]): " + ", ".join(checks) + "; "
                 + ("all as expected." if not bad else f"failed: {', '.join(bad)}."))
    return Section(
        "validation",
        "Surrogate validation",
        (
            text,
            Figure("figures/parity.png", "Surrogate mean ln D_p against the physics replicate "
                   "means (±2 SE) at the speed study's points."),
            Table(table, "Validation metrics per lane", "tables/validation.csv", columns=cols,
                  formats={"n_points": "d", "mean_z2": ".3g", "mean_z2_se": ".2g",
                           "r2_noise_corrected": ".3f",
                           "rmse": ".3f", "damage_mean_rel_error": ".3f",
                           "coverage_50": ".2f", "coverage_90": ".2f"}),
        ),
    )


def _versus_baselines(table) -> str:
    """Which model has the smallest mean z² on the validation DOE, per lane."""
    v = table[table["model"].str.endswith("validation DOE")]
    parts = []
    for lane, g in v.groupby("lane"):
        best = g.loc[g["mean_z2"].idxmin()]
        sur = g[g["model"] == "surrogate, validation DOE"]
        if len(sur) and best["model"] != "surrogate, validation DOE":
            parts.append(f"in lane {lane} the {best['model'].split(',')[0]} beats the surrogate "
                         f"(mean z² {fmt(best['mean_z2'], '.3g')} vs {fmt(sur['mean_z2'].iloc[0], '.3g')})")
        elif len(sur):
            parts.append(f"in lane {lane} the surrogate has the smallest mean z² "
                         f"({fmt(sur['mean_z2'].iloc[0], '.3g')})")
    return ("On the validation DOE " + "; ".join(parts) + ".") if parts else ""
