"""Figures of the report (matplotlib, Agg backend): labelled axes with units, legends."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["pyplot", "save", "plot_beta_curves", "beta_axes"]


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path) -> None:
    """Save at 110 dpi through a temporary file, then close the figure."""
    from ..outputs import write_atomic

    try:
        write_atomic(Path(path), lambda p: fig.savefig(p, dpi=110))
    finally:
        pyplot().close(fig)


def beta_axes(ax, target_beta: float, horizon: float) -> None:
    ax.axhline(target_beta, color="k", ls="--", lw=1.0, label=f"target β = {target_beta:g}")
    ax.set_xlabel("time in service, years")
    ax.set_ylabel("reliability index β")
    ax.set_xlim(0, horizon)
    ax.grid(alpha=0.3)


def plot_beta_curves(runs, target_beta: float, path: Path, title: str) -> None:
    """β(t) of the fatigue mode of several :class:`~experiments.report.context.LifeRun` with
    the target line and each fatigue life marked; the system's β dotted where it differs."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.8))
    horizon = max(r.horizon_years for r in runs)
    system_drawn = False
    for r in runs:
        c = r.curve
        bf = c["beta_fatigue" if "beta_fatigue" in c else "beta"].to_numpy(float)
        (line,) = ax.plot(c["year"], bf, lw=1.6, label=_life_label(r))
        if r.life_years is not None:
            ax.plot([r.life_years], [target_beta], "o", color=line.get_color(), ms=5)
        bs = c["beta"].to_numpy(float)
        if not np.allclose(bs, bf, rtol=1e-9, atol=1e-9, equal_nan=True):
            ax.plot(c["year"], bs, ":", lw=1.2, color=line.get_color(),
                    label=None if system_drawn else "dotted: system β (fatigue + plate consumption)")
            system_drawn = True
    beta_axes(ax, target_beta, horizon)
    ax.set_ylabel("reliability index β of the fatigue mode")
    ymax = np.nanmax([np.nanmax(r.curve["beta"].to_numpy(float)[:3]) for r in runs])
    if np.isfinite(ymax):
        ax.set_ylim(min(0.0, target_beta - 1.0), ymax + 0.3)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    save(fig, path)


def _life_label(r) -> str:
    life = f"> {r.horizon_years:g} years" if r.life_years is None else f"{r.life_years:g} years"
    return f"{r.label} (fatigue life {life})"
