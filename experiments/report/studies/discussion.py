"""The lives overview and the discussion against Zhang & Yuan (2014), computed from our numbers.

The paper's findings (abstract): corrosion-induced area and inertia loss
change the fatigue life little, much less than the random effect of the road
surface condition; corrosion-induced fatigue-strength reduction has a large
effect, with more than 60 % reduction of fatigue life for the corrosion levels
considered. Every number in the text below comes from this run's results; the
verdicts ("agrees", "differs") are comparisons of those numbers.
"""

from __future__ import annotations

import math

import numpy as np

from ..context import BASE_LABEL
from ..document import Section, Table, fmt
from ..variants import no_corrosion

__all__ = ["lives_section", "discussion_section", "life_change", "change_phrase",
           "beta_fatigue_end"]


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


def change_phrase(life, ref, horizon: float) -> str:
    """A sentence fragment for a fatigue life against the no-corrosion one (None: beyond
    the horizon)."""
    h = fmt(horizon, "g")
    if life is not None and ref is not None:
        c = life / ref - 1.0
        if abs(c) < 1e-12:
            return f"leaves the fatigue life at {fmt(life, '.3g')} years"
        verb = "shortens" if c < 0 else "lengthens"
        return (f"{verb} the fatigue life from {fmt(ref, '.3g')} to {fmt(life, '.3g')} years "
                f"({fmt(100 * c, '+.1f')} %)")
    if life is not None:
        red = max(1.0 - life / horizon, 0.0)
        bound = (f"at least {fmt(100 * red, '.1f')} % shorter" if red >= 5e-4
                 else "shorter by an amount the horizon hides")
        last = " (the last block)" if life >= horizon else ""
        return (
            f"ends the fatigue life at {fmt(life, '.3g')} years{last}, while without corrosion "
            f"it lasts beyond the {h}-year horizon ({bound})"
        )
    if ref is None:
        return f"leaves the fatigue life beyond the {h}-year horizon, as without corrosion"
    return f"lengthens the fatigue life beyond the {h}-year horizon"


def _life_text(v) -> str:
    return "beyond the horizon" if v is None else f"{fmt(v, '.3g')} years"


def beta_fatigue_end(run) -> float:
    """beta of the fatigue mode alone at the end of the service life."""
    last = run.curve.iloc[-1]
    return float(last["beta_fatigue"] if "beta_fatigue" in last else last["beta"])


def discussion_section(ctx) -> Section:
    horizon = float(ctx.scenario.deterioration.service_life_years)
    get = {r.label: r for r in ctx.all_runs()}
    none = get["no corrosion"]
    sl = get.get("section loss only")
    sr = get.get("strength reduction only")
    both = get.get("section loss + strength reduction")
    b0 = beta_fatigue_end(none)
    paras = [
        "Zhang & Yuan (2014) find that corrosion-induced area and inertia loss change the "
        "fatigue life little, much less than the random effect of the road surface condition, "
        "and that corrosion-induced fatigue-strength reduction dominates, with more than 60 % "
        "reduction of fatigue life for the corrosion levels they consider. Our bridge, detail, "
        "traffic and deterioration parameters are this project's assumptions, not the paper's, "
        "so the comparison is of tendencies, not of numbers. Besides the lives we compare the "
        f"fatigue mode's β at the end of the {fmt(horizon, 'g')}-year service life (β_f; "
        f"{fmt(b0, '.3f')} without corrosion), which is defined even where a life lies beyond "
        "the horizon."
    ]
    if both is not None and both.governing_mode() != "fatigue":
        by = ("plate consumption" if both.governing_mode() == "plate consumption"
              else "fatigue and plate consumption together")
        paras.append(
            f"The scenario's system life ({_life_text(both.system_life_years)}) is set by {by} "
            "(plate consumption: a flange or web corroded below its minimum thickness; section-loss "
            f"life {_life_text(both.section_loss_life_years)}), a strength failure mode beside "
            "fatigue that the paper does not consider; the comparison below is of fatigue "
            f"lives (fatigue mode alone: {_life_text(both.life_years)})."
        )
    d_sl = math.nan
    if sl is not None:
        d_sl = b0 - beta_fatigue_end(sl)
        pen_end, dchange, cv = _section_loss_stress(ctx)
        text = (
            f"Section loss alone {change_phrase(sl.life_years, none.life_years, horizon)}"
            + f", and lowers β_f by {fmt(d_sl, '.3f')}. At the end-of-life mean penetration "
            f"({fmt(pen_end, '.4g')} µm per face) it raises the per-truck E[D_p] by "
            f"{fmt(100 * dchange, '.3g')} % (surrogate, mean speed, initial road, averaged over "
            f"trucks and lanes), while the road's random phase alone gives single passages a "
            f"coefficient of variation of D_p of {fmt(100 * cv, '.3g')} %."
        )
        road_runs = [r for r in ctx.all_runs() if r.label.startswith(("constant ", "deteriorating"))]
        if road_runs:
            betas = [beta_fatigue_end(r) for r in road_runs]
            spread = max(betas) - min(betas)
            lo_r = road_runs[int(np.argmin(betas))].label
            hi_r = road_runs[int(np.argmax(betas))].label
            text += (
                f" Across the road conditions β_f spans {fmt(spread, '.3f')} (from "
                f"{fmt(min(betas), '.3f')}, {lo_r}, to {fmt(max(betas), '.3f')}, {hi_r})."
            )
            text += (
                " As in the paper, section loss matters less than the road condition."
                if d_sl < spread
                else " Unlike the paper, section loss here matters as much as or more than the "
                "road condition: our plates lose a larger share of their thickness over the "
                "service life than the paper's members, or our roads deteriorate less."
            )
        sens = ctx.sensitivity
        if sens is not None:
            sob = sens["sobol"]
            road = sob[sob["input"].str.startswith(("initial road", "road deterioration"))]
            corr = sob[sob["input"].str.startswith("corrosion")]
            if len(road) and len(corr):
                text += (
                    f" In the Sobol' analysis of ln D at year {fmt(sens['year'], '.3g')}, the road "
                    f"inputs' first-order indices sum to {fmt(road['first_order'].sum(), '.3f')} "
                    f"and the corrosion rate's to {fmt(corr['first_order'].sum(), '.3f')}."
                )
        paras.append(text)
    if sr is not None and both is not None:
        d_sr = b0 - beta_fatigue_end(sr)
        text = (
            f"Fatigue-strength reduction alone {change_phrase(sr.life_years, none.life_years, horizon)}"
            f", and lowers β_f by {fmt(d_sr, '.3f')}; with section loss as well it "
            f"{change_phrase(both.life_years, none.life_years, horizon)}."
        )
        red, bound = _reduction(both.life_years, none.life_years, horizon)
        what = "on the fatigue life"
        if math.isfinite(red):
            if red > 0.6:
                text += (
                    f" The paper's more than 60 % reduction is reproduced {what}: "
                    f"{'at least ' if bound else ''}{fmt(100 * red, '.1f')} %."
                )
            elif bound:
                text += (
                    f" Whether the paper's more than 60 % reduction holds {what} cannot be told: "
                    f"the no-corrosion life lies beyond the horizon and the bound is "
                    f"{fmt(100 * red, '.1f')} %."
                )
            else:
                text += (
                    f" The paper's more than 60 % reduction is not reached {what}: "
                    f"{fmt(100 * red, '.1f')} %; our strength model "
                    f"('{ctx.scenario.deterioration.strength.model}', floor category "
                    f"{ctx.scenario.deterioration.strength.floor_category}), target β "
                    f"{fmt(ctx.target_beta, 'g')} and traffic differ from the paper's."
                )
        if math.isfinite(d_sl):
            text += (
                " Strength reduction lowers β_f more than section loss does, as in the paper."
                if d_sr > d_sl
                else " Unlike the paper, section loss lowers β_f more than strength reduction does."
            )
        paras.append(text)
    return Section("discussion", "Discussion: comparison with Zhang & Yuan (2014)", tuple(paras))


def _reduction(life, ref, horizon):
    """(relative reduction, is_lower_bound); NaN when the life lies beyond the horizon."""
    if life is None:
        return math.nan, False
    if ref is None:
        return 1.0 - life / horizon, True
    return 1.0 - life / ref, False
