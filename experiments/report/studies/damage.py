"""Study: Miner's linear rule against the Chaboche–Lesne continuum-damage model.

Both run on the same blocks, random variables and surrogate
(``[reliability] damage = "miner"`` / ``"chaboche"``, parameters from
``[reliability.chaboche]``; the calibration makes every constant-amplitude
life equal to the S-N curve in force, so the two differ only through the
sequence of block stress levels, see :mod:`reliability.damage`).
"""

from __future__ import annotations

import numpy as np

from ..document import Figure, Section, Table, fmt
from ..figures import plot_beta_curves
from ..variants import no_corrosion

__all__ = ["damage_section", "damage_runs"]


def damage_runs(ctx) -> list:
    nc = no_corrosion(ctx.raw)
    return [
        ctx.life("Miner, scenario corrosion", damage="miner"),
        ctx.life("Chaboche, scenario corrosion", damage="chaboche"),
        ctx.life("Miner, no corrosion", nc, damage="miner"),
        ctx.life("Chaboche, no corrosion", nc, damage="chaboche"),
    ]


def damage_section(ctx) -> Section:
    import pandas as pd

    runs = damage_runs(ctx)
    plot_beta_curves(runs, ctx.target_beta, ctx.figures / "beta_damage.png",
                     "β(t): Miner vs Chaboche–Lesne continuum damage")
    rows = []
    for r in runs:
        end = r.curve.iloc[-1]
        rows.append({
            "case": r.label,
            "life_years": np.inf if r.life_years is None else r.life_years,
            "mean_damage_end": float(end["mean_damage"]),
            "beta_end": float(end["beta"]),
        })
    table = pd.DataFrame(rows)
    m, c = runs[0], runs[1]
    diff = (
        "both lives lie beyond the service life"
        if m.life_years is None and c.life_years is None
        else f"Chaboche's life is {fmt(100 * (c.life_years / m.life_years - 1), '.1f')} % "
        f"against Miner's" if m.life_years and c.life_years else
        "one of the two lives lies beyond the service life"
    )
    return Section(
        "damage",
        "Miner vs continuum damage",
        (
            "With the scenario's corrosion the stress level rises and the S-N curve falls from "
            "block to block (a low-high sequence in life fraction), which the continuum model "
            f"weighs differently from Miner's sum; {diff}. The mean damage index at the end of the "
            "service life is the sample mean over the random variables.",
            Figure("figures/beta_damage.png", "β(t) with Miner's rule and with Chaboche–Lesne "
                   "damage, with and without corrosion."),
            Table(table, "Miner vs Chaboche–Lesne", "tables/lives_damage.csv",
                  columns={"case": "case", "life_years": "fatigue life, years",
                           "mean_damage_end": "mean damage index at end of service life",
                           "beta_end": "β at end of service life"},
                  formats={"life_years": ".3g", "mean_damage_end": ".3g", "beta_end": ".3f"}),
        ),
    )
