"""Studies: corrosion environments, and which corrosion mechanism shortens the life.

Environments: no corrosion, and carbon / weathering steel in rural, urban and
marine air (C(t) = A t^B, Albrecht & Naeemi 1984 via Kayser & Nowak 1989),
each with the scenario's fatigue-strength model. Mechanisms: section loss
only (thinner plates raise the stress: the surrogate's penetration input),
fatigue-strength reduction only (the S-N curve in force falls), both, and
neither (see :mod:`experiments.report.variants`).
"""

from __future__ import annotations

import numpy as np

from ..document import Figure, Section, Table, fmt
from ..figures import plot_beta_curves, pyplot, save
from ..variants import environment_variant, mechanism_variants, no_corrosion

__all__ = ["corrosion_section", "mechanism_section", "environment_runs", "mechanism_runs",
           "change_vs"]


def environment_runs(ctx) -> list:
    runs = [ctx.life("no corrosion", no_corrosion(ctx.raw))]
    for steel, env in ctx.config.environments:
        runs.append(ctx.life(f"{steel} steel, {env}", environment_variant(ctx.raw, steel, env)))
    return runs


def mechanism_runs(ctx) -> list:
    return [ctx.life(k, sc) for k, sc in mechanism_variants(ctx.raw).items()]


def change_vs(life, ref) -> float:
    """Relative change of ``life`` against ``ref`` (NaN when either lies beyond the horizon)."""
    if life is None or ref is None:
        return float("nan")
    return float(life / ref - 1.0)


def _table(runs, ref):
    import pandas as pd

    from .discussion import life_change

    rows = []
    for r in runs:
        sched_end = r.curve.iloc[-1]
        c, text = life_change(r.life_years, ref.life_years, r.horizon_years)
        rows.append(
            {
                "case": r.label,
                "life_years": np.inf if r.life_years is None else r.life_years,
                "change_vs_no_corrosion_pct": 100 * c,
                "change": text,
                "section_loss_life_years": (
                    np.inf if r.section_loss_life_years is None else r.section_loss_life_years
                ),
                "mode": r.governing_mode(),
                "beta_end": float(sched_end["beta"]),
                "pf_end": float(sched_end["pf"]),
                "n_outside_box": r.n_outside_box,
            }
        )
    return pd.DataFrame(rows)


_COLUMNS = {
    "case": "case",
    "life_years": "fatigue life, years",
    "change": "fatigue life vs no corrosion",
    "section_loss_life_years": "section-loss life, years",
    "mode": "governing mode (system life)",
    "beta_end": "β at end of service life",
    "pf_end": "P_f at end of service life",
    "n_outside_box": "evaluations outside the surrogate box",
}
_FORMATS = {"life_years": ".3g", "section_loss_life_years": ".3g", "beta_end": ".3f",
            "pf_end": ".3g", "n_outside_box": "d"}


def _penetration_figure(ctx, path):
    plt = pyplot()
    horizon = float(ctx.scenario.deterioration.service_life_years)
    t = np.linspace(0, horizon, 200)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for steel, env in ctx.config.environments:
        sc = environment_variant(ctx.raw, steel, env)
        c = sc.deterioration.corrosion.penetration_um(t)
        ax[0].plot(t, c, ls="-" if steel == "carbon" else "--", label=f"{steel}, {env}")
    hi = ctx.model.bounds_["penetration_um"][1]
    ax[0].axhline(hi, color="k", lw=0.8, ls=":", label=f"surrogate box {hi:.0f} µm")
    ax[0].set_xlabel("time in service, years")
    ax[0].set_ylabel("mean penetration C(t) per face, µm")
    ax[0].legend(fontsize=7)
    st = ctx.scenario.deterioration.strength
    cat = ctx.scenario.build_bridge().modal.details[0].category
    a = [st.curve(cat, float(x)).a_mpa3 for x in t]
    ax[1].plot(t, a, color="C3", label=f"{st.model} model, floor {st.floor_category}")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("time in service, years")
    ax[1].set_ylabel("S-N constant A in force, MPa^3")
    ax[1].legend(fontsize=8)
    for x in ax:
        x.grid(alpha=0.3)
    fig.suptitle("Corrosion penetration by environment, and the fatigue-strength reduction")
    fig.tight_layout()
    save(fig, path)


def corrosion_section(ctx) -> Section:
    runs = environment_runs(ctx)
    ref = runs[0]
    _penetration_figure(ctx, ctx.figures / "corrosion_penetration.png")
    plot_beta_curves(runs, ctx.target_beta, ctx.figures / "beta_corrosion.png",
                     "β(t) by corrosion environment (section loss + strength reduction)")
    table = _table(runs, ref)
    ch = table["change_vs_no_corrosion_pct"].iloc[1:].replace([np.inf, -np.inf], np.nan)
    text = (
        "Each environment's mean corrosion rate and its scatter (random A, B of C(t) = A t^B) "
        "enter the limit state; the fatigue-strength reduction follows the scenario's "
        f"'{ctx.scenario.deterioration.strength.model}' model, which depends on the years of "
        "exposure, not on the environment, so the environments differ through section loss "
        "and the scatter of the corrosion rate only."
    )
    if ch.notna().any():
        text += (
            f" Life change against no corrosion: {fmt(ch.min(), '.1f')} % to "
            f"{fmt(ch.max(), '.1f')} %."
        )
    return Section(
        "corrosion",
        "Corrosion environments",
        (
            text,
            Figure("figures/corrosion_penetration.png", "Mean corrosion penetration per face "
                   "by steel and environment, with the surrogate's training box; S-N constant "
                   "in force over the life."),
            Figure("figures/beta_corrosion.png", "β(t) by corrosion environment."),
            Table(table, "Fatigue lives by corrosion environment", "tables/lives_corrosion.csv",
                  columns=_COLUMNS, formats=_FORMATS),
        ),
    )


def mechanism_section(ctx) -> Section:
    runs = mechanism_runs(ctx)
    ref = runs[0]
    plot_beta_curves(runs, ctx.target_beta, ctx.figures / "beta_mechanism.png",
                     "β(t): section loss vs fatigue-strength reduction")
    table = _table(runs, ref)
    return Section(
        "mechanism",
        "Section loss only vs section loss + fatigue-strength reduction vs strength reduction only",
        (
            "Section loss acts through the stress (thinner flange and web: smaller section "
            "modulus, larger stress ranges, predicted by the surrogate from the penetration); "
            "strength reduction through the S-N curve in force. The scenario's own corrosion "
            f"({ctx.scenario.deterioration.corrosion.steel} steel, "
            f"{ctx.scenario.deterioration.corrosion.environment}) is used.",
            Figure("figures/beta_mechanism.png", "β(t) for each corrosion mechanism."),
            Table(table, "Fatigue lives by corrosion mechanism", "tables/lives_mechanism.csv",
                  columns=_COLUMNS, formats=_FORMATS),
        ),
    )
