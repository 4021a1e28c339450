"""The lives overview and the discussion against Zhang & Yuan (2014), computed from our numbers.

The paper's findings (abstract): corrosion-induced area and inertia loss
change the fatigue life little, much less than the random effect of the road
surface condition; corrosion-induced fatigue-strength reduction has a large
effect, with more than 60 % reduction of fatigue life for the corrosion levels
considered. Every number in the text below comes from this run's results; the
verdicts ("agrees", "differs", "undecided") are comparisons of those numbers on one
measure, the relative reduction of the fatigue life (:mod:`.findings`), and where we
differ the text gives our model's reasons, computed from the same run (the
fatigue design point's corrosion rate, the mean-path stress change, the S-N
constant in force, the environments' A, B scatter).
"""

from __future__ import annotations

import math

import numpy as np

from ..context import BASE_LABEL
from ..document import Section, Table, fmt
from ..variants import no_corrosion

__all__ = ["lives_section", "discussion_section", "life_change", "beta_fatigue_end",
           "design_point_switches"]


def life_change(life, ref, horizon: float) -> tuple[float, str]:
    """Relative life change against ``ref`` and its text; bounds where a life lies beyond
    the horizon (``None``)."""
    if life is not None and ref is not None:
        c = life / ref - 1.0
        return c, f"{fmt(100 * c, '+.1f')} %"
    if life is None and ref is None:
        return math.nan, f"none visible (both beyond the {fmt(horizon, 'g')}-year horizon)"
    if life is not None:  # ref beyond the horizon: the change is at least this reduction
        c = min(life / horizon - 1.0, 0.0)
        if -100 * c < 0.05:
            return c, f"shorter (no-corrosion life beyond the {fmt(horizon, 'g')}-year horizon)"
        return c, f"at least {fmt(-100 * c, '.1f')} % shorter"
    return math.nan, f"longer (beyond the {fmt(horizon, 'g')}-year horizon)"


def _years(v):
    return np.inf if v is None else v


def lives_section(ctx) -> Section:
    import pandas as pd

    ref = ctx.life("no corrosion", no_corrosion(ctx.raw))
    rows = []
    for run in ctx.all_runs():
        c, text = life_change(run.life_years, ref.life_years, run.horizon_years)
        rows.append({
            "case": run.label,
            "life_years": _years(run.life_years),
            "change_pct": 100 * c,
            "change": text,
            "section_loss_life_years": _years(run.section_loss_life_years),
            "system_life_years": _years(run.system_life_years),
            "mode": run.governing_mode(),
            "beta_fatigue_end": beta_fatigue_end(run),
            "beta_end": float(run.curve["beta"].iloc[-1]),
        })
    df = pd.DataFrame(rows)
    extra = []
    base = next((r for r in ctx.all_runs() if r.label == BASE_LABEL), None)
    is_ = base.curve.attrs.get("importance_sampling") if base is not None else None
    if is_:
        extra.append(
            f"Importance sampling at the scenario's life (year {fmt(is_['year'], '.3g')}) around "
            f"the FORM design point: β = {fmt(is_['beta'], '.3f')} (c.o.v. of P_f "
            f"{fmt(is_.get('cov'), '.3g')}, {is_.get('n_calls')} limit-state calls"
            f"{'' if is_.get('converged') else ', target c.o.v. not reached'}) against FORM's "
            f"{fmt(is_['beta_form'], '.3f')}."
        )
    return Section(
        "lives",
        "Fatigue lives",
        (
            f"Fatigue life: the first block end with the fatigue mode's β (g = Δ − D) below the "
            f"target {fmt(ctx.target_beta, 'g')} ({ctx.config.method.upper()} each year on the "
            "surrogate); its change is against the no-corrosion case. Section-loss life: the "
            "same for the plate-consumption mode (a flange or web corroded below its minimum "
            "thickness: a strength criterion, not fatigue). System life: the same for the "
            "series system of both modes; the governing mode is the one that sets it. "
            f"'> horizon' means β stays above the target for the whole "
            f"{fmt(ref.horizon_years, 'g')}-year service life.",
            Table(df, "Fatigue, section-loss and system lives of every case",
                  "tables/lives.csv",
                  columns={"case": "case", "life_years": "fatigue life, years",
                           "change": "fatigue life vs no corrosion",
                           "section_loss_life_years": "section-loss life, years",
                           "system_life_years": "system life, years",
                           "mode": "governing mode",
                           "beta_fatigue_end": "β_f (fatigue mode) at end of service life",
                           "beta_end": "β (system) at end of service life"},
                  formats={"life_years": ".3g", "section_loss_life_years": ".3g",
                           "system_life_years": ".3g", "beta_end": ".3f",
                           "beta_fatigue_end": ".3f"}),
            *extra,
        ),
    )


def _section_loss_stress(ctx):
    """Relative change of E[D_p] from section loss at the end-of-life mean penetration, and the
    road-phase CV of D_p, at the traffic's mean speed on the scenario's initial road."""
    import pandas as pd

    sc, model = ctx.scenario, ctx.model
    corr = sc.deterioration.corrosion
    pen_end = float(corr.penetration_um(sc.deterioration.service_life_years)) if corr else 0.0
    pen_end = min(pen_end, model.bounds_["penetration_um"][1])
    sched_phi = float(sc.deterioration.road.history(np.array([1.0]), np.array([0.0]))["phi_n0"][0])
    lphi = float(np.clip(np.log(sched_phi), *model.bounds_["log_phi_n0"]))
    v = float(np.clip(sc.traffic.speed.frozen().mean(), *model.bounds_["speed_mps"]))
    rows = []
    for veh in model.bounds_["vehicle"]:
        for lane in model.bounds_["lane"]:
            for pen in (0.0, pen_end):
                rows.append({"speed_mps": v, "log_phi_n0": lphi, "penetration_um": pen,
                             "vehicle": veh, "lane": lane})
    X = pd.DataFrame(rows)
    for c in model.input_names_:
        if c not in X:
            X[c] = 0.0
    p = model.predict_distribution(X[list(model.input_names_)])
    d = p["damage_mean"].to_numpy().reshape(-1, 2)
    s = p["log_damage_std"].to_numpy().reshape(-1, 2)[:, 0]
    change = float(np.mean(d[:, 1] / d[:, 0] - 1))
    cv = float(np.mean(np.sqrt(np.expm1(s**2))))
    return pen_end, change, cv


def _life_text(v) -> str:
    return "beyond the horizon" if v is None else f"{fmt(v, '.3g')} years"


def beta_fatigue_end(run) -> float:
    """beta of the fatigue mode alone at the end of the service life."""
    last = run.curve.iloc[-1]
    return float(last["beta_fatigue"] if "beta_fatigue" in last else last["beta"])


def design_point_switches(curve, *, min_drop: float = 0.2, factor: float = 2.0) -> list[dict]:
    """Blocks where the fatigue mode's beta drops by more than ``factor`` times the drop of
    either neighbouring block (and by more than ``min_drop``): FORM's design point has
    moved to another failure region, not a smooth decrease.

    Returns one dict per such block: ``year``, ``drop`` (of beta_fatigue), and where the
    curve has them the design point's corrosion A, B before and after and the block's
    evaluations outside the surrogate's box.
    """
    col = "beta_fatigue" if "beta_fatigue" in curve else "beta"
    b = curve[col].to_numpy(float)
    if b.size < 3:
        return []
    drop = -np.diff(b)
    before = np.r_[0.0, drop[:-1]]
    after = np.r_[drop[1:], 0.0]
    out = []
    for i in np.nonzero((drop > min_drop) & (drop > factor * np.maximum(before, after)))[0]:
        row = {"year": float(curve["year"].iloc[i + 1]), "drop": float(drop[i])}
        for c in ("x_corrosion_a", "x_corrosion_b"):
            if c in curve:
                row[c[2:] + "_before"] = float(curve[c].iloc[i])
                row[c[2:] + "_after"] = float(curve[c].iloc[i + 1])
        if "n_outside_box" in curve:
            row["n_outside_box"] = int(curve["n_outside_box"].iloc[i + 1])
        out.append(row)
    return out


def _switch_text(ctx) -> str | None:
    """A paragraph on the beta_f curves whose FORM design point jumps, or None."""
    parts = []
    for run in ctx.all_runs():
        for sw in design_point_switches(run.curve):
            t = f"{run.label}: −{fmt(sw['drop'], '.2f')} in year {fmt(sw['year'], '.3g')}"
            if "corrosion_b_after" in sw:
                t += (f" (design point A {fmt(sw['corrosion_a_before'], '.3g')} → "
                      f"{fmt(sw['corrosion_a_after'], '.3g')} µm/year^B, B "
                      f"{fmt(sw['corrosion_b_before'], '.3f')} → "
                      f"{fmt(sw['corrosion_b_after'], '.3f')}"
                      + (f"; {sw['n_outside_box']} evaluations outside the surrogate's box"
                         if sw.get("n_outside_box") else "") + ")")
            parts.append(t)
    if not parts:
        return None
    b_max = ctx.rel_config().random.corrosion_b_max
    return (
        "Steps in β_f(t): " + "; ".join(parts) + ". These are not numerical noise: the fatigue "
        "limit state has two failure regions, one near the mean corrosion rate (large S-N "
        "scatter) and one in the upper tail of the corrosion rate"
        + (f" (B at its bound {fmt(b_max, 'g')}, large A)" if b_max else "")
        + ", where the plates are corroded through and the surrogate's stress table continues "
        "linearly beyond its box. FORM follows the nearer region; when the tail region becomes "
        "the nearer one, β_f steps down. The β_f there rests on extrapolated stresses in states "
        "that the plate-consumption mode already counts as failed; the system β accounts for "
        "both."
    )


def _design_point(ctx, run):
    """(penetration at the life's design point, mean penetration then, A*, B*) in µm per face
    of the block ending at the fatigue life, or None where the curve has no design point."""
    corr = ctx.scenario.deterioration.corrosion
    c = run.curve
    if corr is None or run.life_years is None or "x_corrosion_a" not in c:
        return None
    row = c[c["year"] == run.life_years].iloc[0]
    t0 = float(run.life_years) - float(ctx.scenario.deterioration.block_years)
    a, b = float(row["x_corrosion_a"]), float(row["x_corrosion_b"])
    return (float(corr.penetration_um(t0, a, b)), float(corr.penetration_um(t0)), a, b)


def _why_section_loss(ctx, sl) -> str:
    """Our model's reasons for the section-loss effect (numbers of this run)."""
    pen_end, dchange, cv = _section_loss_stress(ctx)
    text = (
        f"Why, in our model: along the mean corrosion path section loss raises the per-truck "
        f"E[D_p] by {fmt(100 * dchange, '.3g')} % at the end-of-life mean penetration "
        f"({fmt(pen_end, '.4g')} µm per face; surrogate, mean speed, initial road, averaged "
        f"over trucks and lanes), against a coefficient of variation of D_p of "
        f"{fmt(100 * cv, '.3g')} % from the road's random phase alone."
    )
    dp = _design_point(ctx, sl)
    if dp is not None:
        pen, mean, a, b = dp
        a0, b0 = ctx.scenario.deterioration.corrosion.mean_ab
        hi = float(ctx.model.bounds_["penetration_um"][1])
        text += (
            f" But the fatigue life is not set on the mean path: at the section-loss-only life "
            f"(year {fmt(sl.life_years, '.3g')}) the FORM design point has A = {fmt(a, '.3g')} "
            f"(mean {fmt(a0, '.3g')}) and B = {fmt(b, '.3f')} (mean {fmt(b0, '.3f')}), a "
            f"penetration of {fmt(pen, '.4g')} µm per face, {fmt(pen / mean, '.3g')} times the "
            f"mean path's {fmt(mean, '.4g')} µm"
            + (f" and beyond the surrogate's box ({fmt(hi, '.4g')} µm, the web's plate "
               "allowance)" if pen > hi else "")
            + ". The random corrosion rate's upper tail (A, B lognormal with the "
            "environment's COVs and correlation), not the mean section loss, shortens the life."
        )
    return text


def _why_strength(ctx, sr) -> str:
    st = ctx.scenario.deterioration.strength
    if sr.life_years is None or st.model == "none":
        return ""
    cat = ctx.scenario.build_bridge().modal.details[0].category
    q = st.curve(cat, float(sr.life_years)).a_mpa3 / st.curve(cat, 0.0).a_mpa3
    m = float(ctx.scenario.cycles.m)
    return (
        f" Why, in our model: the '{st.model}' strength model (floor category "
        f"{st.floor_category}) lowers the S-N constant in force to {fmt(q, '.3g')} of its "
        f"initial value by year {fmt(sr.life_years, '.3g')} (as a stress factor "
        f"{fmt(q ** (-1 / m), '.3g')} at m = {fmt(m, 'g')}); it depends on the exposure time "
        "only, not on the corrosion rate's scatter."
    )


def _why_levels(ctx, none) -> str:
    text = ""
    if none.life_years is not None:
        text += (
            f" Our no-corrosion fatigue life is {fmt(none.life_years, '.3g')} years at target β "
            f"{fmt(ctx.target_beta, 'g')}; a 60 % reduction needs a life of "
            f"{fmt(0.4 * none.life_years, '.3g')} years or less."
        )
    inv = _inverted_environments(ctx)
    if inv:
        text += " " + inv
    return text


def _inverted_environments(ctx) -> str:
    """Pairs of environments where the larger mean penetration has the longer fatigue life."""
    from ..variants import environment_variant

    horizon = float(ctx.scenario.deterioration.service_life_years)
    get = {r.label: r for r in ctx.all_runs()}
    rows = []
    for steel, env in ctx.config.environments:
        run = get.get(f"{steel} steel, {env}")
        if run is None or run.life_years is None:
            continue
        corr = environment_variant(ctx.raw, steel, env).deterioration.corrosion
        rows.append((f"{steel} steel, {env}", float(corr.penetration_um(horizon)),
                     run.life_years, corr.params))
    pairs = [(x, y) for x in rows for y in rows if x[1] > y[1] and x[2] > y[2]]
    if not pairs:
        return ""
    x, y = max(pairs, key=lambda p: p[0][2] - p[1][2])

    def desc(r):
        p = r[3]
        return (f"{r[0]} (mean {fmt(r[1], '.4g')} µm at {fmt(horizon, 'g')} years, COV of A "
                f"{fmt(p['cov_a'], 'g')}, of B {fmt(p['cov_b'], 'g')}, correlation "
                f"{fmt(p['rho_ab'], 'g')})")

    return (
        f"The corrosion level is not the mean penetration alone: {desc(x)} has a longer "
        f"fatigue life ({fmt(x[2], '.3g')} years) than {desc(y)} ({fmt(y[2], '.3g')} years); "
        "the life follows the upper tail of A t^B, which the scatter and correlation of A and B "
        "set."
    )


def discussion_section(ctx) -> Section:
    from .findings import paper_findings

    horizon = float(ctx.scenario.deterioration.service_life_years)
    get = {r.label: r for r in ctx.all_runs()}
    none = get.get("no corrosion")
    both = get.get(BASE_LABEL)
    lives = {k: r.life_years for k, r in get.items()}
    road = [r.label for r in ctx.all_runs()
            if r.label.startswith(("constant ", "deteriorating"))]
    corr = ctx.scenario.deterioration.corrosion
    own = (getattr(corr, "steel", None), getattr(corr, "environment", None))
    levels = [BASE_LABEL] + [f"{s} steel, {e}" for s, e in ctx.config.environments
                             if (s, e) != own]  # the scenario's own environment is BASE_LABEL
    block = float(ctx.scenario.deterioration.block_years)
    findings = paper_findings(lives, horizon, road_labels=road, level_labels=levels,
                              block=block)
    paras = [
        "Zhang & Yuan (2014) find (1) that corrosion-induced area and inertia loss change the "
        "fatigue life little, much less than the random effect of the road surface condition, "
        "(2) that corrosion-induced fatigue-strength reduction dominates, and (3) more than "
        "60 % reduction of fatigue life for the corrosion levels they consider. Our bridge, "
        "detail, traffic and deterioration parameters are this project's assumptions, not the "
        "paper's, so the comparison is of tendencies, not of numbers. One measure throughout: "
        "the relative reduction of the fatigue life (the fatigue mode alone, first year with "
        f"β_f below {fmt(ctx.target_beta, 'g')}) against a reference case; a life beyond the "
        f"{fmt(horizon, 'g')}-year horizon gives a bound, a life from "
        f"{fmt(block, 'g')}-year blocks is known to within a block (so each reduction is a "
        "range), and ranges that cannot decide a finding leave it undecided."
    ]
    if both is not None and both.governing_mode() != "fatigue":
        by = ("plate consumption" if both.governing_mode() == "plate consumption"
              else "fatigue and plate consumption together")
        paras.append(
            f"The scenario's system life ({_life_text(both.system_life_years)}) is set by {by} "
            "(a flange or web corroded below its minimum thickness; section-loss life "
            f"{_life_text(both.section_loss_life_years)}), a strength failure mode beside "
            "fatigue that the paper does not consider; the comparison below is of fatigue "
            f"lives (fatigue mode alone: {_life_text(both.life_years)})."
        )
    why = {
        "section_loss_vs_road": lambda: " " + _why_section_loss(ctx, get["section loss only"]),
        "strength_dominates": lambda: _why_strength(ctx, get["strength reduction only"]),
        "over_60": lambda: _why_levels(ctx, none),
    }
    for i, f in enumerate(findings, 1):
        verdict = {"agrees": "We agree", "differs": "We differ",
                   "undecided": "Undecided"}[f.verdict]
        text = f"Finding {i}, {f.claim}: {verdict}. {f.text}"
        if f.verdict == "differs":
            text += why[f.key]()
        paras.append(text)
    sw = _switch_text(ctx)
    if sw:
        paras.append(sw)
    ctx.findings = findings
    return Section("discussion", "Discussion: comparison with Zhang & Yuan (2014)", tuple(paras))
