"""Figures of the command line (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_crossing", "plot_batch", "plot_schedule"]


def plot_crossing(c, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(c.time, c.stress[:, 0], lw=0.8)
    ax[0].axhline(c.static_peak_stress[0], ls="--", c="k", lw=0.6, label="static peak")
    ax[0].set_ylabel("stress at detail, MPa")
    ax[0].legend(loc="upper right")
    ax[0].set_title(
        f"{c.vehicle_name} at {c.speed_mps:.1f} m/s: S_re = {c.s_re:.2f} MPa, DAF = {c.daf[0]:.3f}"
    )
    ax[1].plot(c.time, c.tyre_force / 1e3, lw=0.6)
    ax[1].set_ylabel("tyre forces, kN")
    ax[1].set_xlabel("time, s")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_batch(df, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for name, g in df.groupby("vehicle"):
        ax[0].scatter(g.speed_mps, g.s_re_mpa, s=10, label=name)
        ax[1].scatter(g.speed_mps, g.daf, s=10, label=name)
    ax[0].set_xlabel("speed, m/s")
    ax[0].set_ylabel("S_re, MPa")
    ax[1].set_xlabel("speed, m/s")
    ax[1].set_ylabel("DAF")
    ax[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_schedule(df, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = df.t_start_years
    fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for plate in ("top_flange", "web", "bottom_flange"):
        ax[0, 0].plot(
            t,
            df[f"loss_{plate}_mm"],
            ls="--" if plate == "web" else "-",
            label=plate.replace("_", " "),
        )
    ax[0, 0].set_ylabel("thickness loss, mm")
    ax[0, 0].legend()
    ax[0, 1].step(t, df.sn_a_mpa3, where="post")
    ax[0, 1].set_yscale("log")
    ax[0, 1].set_ylabel("S-N constant A, MPa^3")
    ax[1, 0].step(t, df.iri_m_km, where="post")
    ren = df[df.renovated]
    ax[1, 0].plot(ren.t_start_years, ren.iri_m_km, "v", label="renovation")
    ax[1, 0].set_ylabel("IRI, m/km")
    ax[1, 0].legend()
    ax[1, 1].step(t, df.trucks / 1e6, where="post")
    ax[1, 1].set_ylabel("trucks per block, millions")
    for a in ax[1]:
        a.set_xlabel("years")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
