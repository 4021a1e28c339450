"""The ``bridgelife`` command line.

Each subcommand takes ``--config FILE`` (default: the packaged ``paper.toml``),
``--seed`` and ``--json``. Errors in the input end the program with exit code 2
and one line on stderr naming the bad value, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from importlib import resources
from pathlib import Path

__all__ = ["main", "build_parser"]

log = logging.getLogger("bridgelife")


def default_config() -> Path:
    return Path(str(resources.files("experiments").joinpath("configs/paper.toml")))


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario TOML file (default: the packaged paper.toml)",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the random road phases (default 1)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON on stdout")
    p.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bridgelife",
        description="Corrosion-fatigue life of steel bridges under dynamic truck loads "
        "(Zhang & Yuan 2014).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = sub.add_parser(
        "simulate",
        help="one coupled vehicle–bridge crossing",
        description="Run one coupled vehicle–bridge crossing and print the equivalent stress "
        "range S_re (MPa), cycles per passage N_c, peak stress (MPa) and the "
        "dynamic amplification DAF at the scenario's fatigue detail.",
    )
    _common(sim)
    sim.add_argument(
        "--vehicle",
        default=None,
        metavar="NAME",
        help="vehicle model: hs20 (11-DOF tractor-trailer) or two_axle (7 DOF); "
        "default from the scenario",
    )
    sim.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="M_PER_S",
        help="vehicle speed in m/s (> 0); default from the scenario",
    )
    road = sim.add_mutually_exclusive_group()
    road.add_argument(
        "--road-class",
        default=None,
        metavar="CLASS",
        help="road roughness class: 'very good', good, average, poor, 'very poor' "
        "(phi(n0) at the class centre)",
    )
    road.add_argument(
        "--phi-n0",
        type=float,
        default=None,
        metavar="M3_PER_CYCLE",
        help="road roughness coefficient phi(n0) in m^3/cycle (e.g. 4e-6)",
    )
    sim.add_argument(
        "--bump-height",
        type=float,
        default=None,
        metavar="M",
        help="height in m of the raised-cosine bump at the entrance joint",
    )
    sim.add_argument("--lane", type=int, default=None, help="lane index (0 = first lane)")
    sim.add_argument(
        "--lateral-offset",
        type=float,
        default=None,
        metavar="M",
        help="offset of the vehicle centreline from the lane centre, m",
    )
    sim.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="S",
        help="RK4 time step in s (default: 20 steps per period of the highest frequency)",
    )
    sim.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="FILE.png",
        help="save a figure of the stress history and tyre forces (one crossing) "
        "or of S_re and DAF against speed (--batch)",
    )
    sim.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="run N crossings whose vehicle types, speeds and lanes are drawn from "
        "the scenario's [traffic] (fixed where --vehicle/--speed/--lane are "
        "given) and whose roads get independent phases; one row per crossing",
    )
    sim.add_argument(
        "--chunk",
        type=int,
        default=256,
        metavar="K",
        help="crossings integrated together in one compiled call (default 256)",
    )
    sim.add_argument(
        "--csv",
        type=Path,
        default=None,
        metavar="FILE.csv",
        help="also write the rows (--batch) or the summary to a CSV file",
    )
    sim.add_argument("--no-progress", action="store_true", help="no progress bar (--batch)")
    sim.add_argument(
        "--backend",
        choices=["auto", "numba", "torch"],
        default=None,
        help="integrator: compiled CPU kernel (numba), torch (GPU when --device "
        "cuda), or auto (torch on CUDA when a GPU is present)",
    )
    sim.add_argument(
        "--device",
        default=None,
        metavar="DEV",
        help="torch device for --backend torch, e.g. cuda or cpu",
    )
    sim.set_defaults(func=cmd_simulate)

    det = sub.add_parser(
        "deterioration",
        help="per-block corrosion, S-N curve, road roughness and traffic",
        description="Print (or plot) the scenario's deterioration schedule: for every stress "
        "block the plate section loss (mm), the S-N curve in force at the detail "
        "(category, A in MPa^3, CAFT in MPa), the road IRI (m/km) and phi(n0) "
        "(m^3/cycle) with renovations, the joint bump (m) and the trucks per lane.",
    )
    _common(det)
    det.add_argument(
        "--random-corrosion",
        action="store_true",
        help="draw the corrosion constants A and B (lognormal, correlated) from "
        "--seed instead of using their means",
    )
    det.add_argument(
        "--csv",
        type=Path,
        default=None,
        metavar="FILE.csv",
        help="write the schedule to a CSV file",
    )
    det.add_argument(
        "--plot", type=Path, default=None, metavar="FILE.png", help="save a figure of the schedule"
    )
    det.set_defaults(func=cmd_deterioration)

    doe = sub.add_parser(
        "doe",
        help="design of experiments: run physics into a resumable store",
        description="Run the physics on a space-filling design over speed, ln phi(n0), "
        "corrosion penetration and vehicle type (with road-phase replicates), in "
        "parallel, into a SQLite run store that an interrupted run resumes from. "
        "'doe status' summarises a store, 'doe export' writes it to parquet/CSV.",
    )
    doe.add_argument(
        "action",
        nargs="?",
        default="run",
        choices=["run", "status", "export"],
        help="run (default), status or export",
    )
    _common(doe)
    doe.set_defaults(seed=None)
    doe.add_argument(
        "--n", type=int, default=None, metavar="N", help="design points (default [doe] n_points)"
    )
    doe.add_argument(
        "--replicates",
        type=int,
        default=None,
        metavar="R",
        help="road-phase replicates per point (default [doe] replicates)",
    )
    doe.add_argument(
        "--method",
        choices=["sobol", "lhs"],
        default=None,
        help="space-filling design (default [doe] method)",
    )
    doe.add_argument(
        "--augment",
        type=int,
        default=0,
        metavar="K",
        help="also run K D-optimal points (cvxpy) from a Sobol candidate pool, "
        "given the points already stored",
    )
    doe.add_argument(
        "--store",
        type=Path,
        default=Path("runs.sqlite"),
        metavar="FILE",
        help="run store (SQLite; default runs.sqlite)",
    )
    doe.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786 (default: local)",
    )
    doe.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="local worker processes (default 1: this process, all cores)",
    )
    doe.add_argument(
        "--chunk",
        type=int,
        default=None,
        metavar="K",
        help="runs per batched physics call (default [doe] chunk_size)",
    )
    doe.add_argument(
        "--parquet", type=Path, default=None, metavar="FILE", help="export: parquet file to write"
    )
    doe.add_argument("--csv", type=Path, default=None, metavar="FILE", help="export: CSV file")
    doe.add_argument("--no-progress", action="store_true", help="no progress bar")
    doe.set_defaults(func=cmd_doe)
    return parser


def _scenario(args):
    from physics import load_scenario

    return load_scenario(args.config or default_config())


def cmd_simulate(args) -> int:
    from physics import simulate

    if args.batch is not None:
        return _simulate_batch(args)
    sc = _scenario(args)
    bridge = sc.build_bridge()
    vehicle = sc.vehicle.build(args.vehicle)
    road = sc.road.profile(
        span_m=bridge.span_m,
        road_class=args.road_class,
        phi_n0=args.phi_n0,
        bump_height_m=args.bump_height,
        seed=args.seed,
    )
    speed = sc.simulation.speed_mps if args.speed is None else args.speed
    lane = sc.simulation.lane if args.lane is None else args.lane
    off = sc.simulation.lateral_offset_m if args.lateral_offset is None else args.lateral_offset
    log.info(
        "simulating %s at %.2f m/s on phi(n0)=%.3g m^3/cycle", vehicle.name, speed, road.phi_n0
    )
    c = simulate(
        bridge,
        vehicle,
        road,
        speed,
        lane=lane,
        lateral_offset_m=off,
        options=_solver_options(sc, args),
        cycle_options=sc.cycles,
    )
    out = c.summary() | {"road_class": road.road_class, "seed": args.seed, "config": sc.source}
    if args.plot:
        _plot_crossing(c, args.plot)
        out["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{vehicle.name} at {speed:.1f} m/s, road {road.road_class} "
            f"(phi(n0) = {road.phi_n0:.3g} m^3/cycle), detail {out['detail']}"
        )
        print(f"  S_re   = {out['s_re_mpa']:.2f} MPa   (m = {sc.cycles.m:g})")
        print(f"  N_c    = {out['n_cycles']:.1f} cycles per passage")
        print(
            f"  peak   = {out['peak_stress_mpa']:.2f} MPa (static {out['static_peak_stress_mpa']:.2f})"
        )
        print(f"  DAF    = {out['daf']:.3f}")
        print(f"  min tyre force = {out['min_tyre_force_kn']:.1f} kN")
    return 0


def _solver_options(sc, args):
    from dataclasses import replace

    over = {
        k: v
        for k, v in (("dt", args.dt), ("backend", args.backend), ("device", args.device))
        if v is not None
    }
    return replace(sc.simulation.solver, **over) if over else sc.simulation.solver


def _simulate_batch(args) -> int:
    import numpy as np

    from physics import InputError, simulate_summaries

    if args.batch < 1:
        raise InputError(f"--batch must be >= 1, got {args.batch}")
    if args.chunk < 1:
        raise InputError(f"--chunk must be >= 1, got {args.chunk}")
    sc = _scenario(args)
    bridge = sc.build_bridge()
    rng = np.random.default_rng(args.seed)
    draw = sc.traffic.sample_crossings(args.batch, rng)
    names = [args.vehicle] * args.batch if args.vehicle else list(draw["vehicle"])
    models = {n: sc.vehicle.build(n) for n in set(names)}
    speeds = np.full(args.batch, args.speed) if args.speed is not None else draw["speed_mps"]
    lanes = [args.lane] * args.batch if args.lane is not None else [int(x) for x in draw["lane"]]
    road = sc.road.profile(
        span_m=bridge.span_m,
        road_class=args.road_class,
        phi_n0=args.phi_n0,
        bump_height_m=args.bump_height,
    )
    off = sc.simulation.lateral_offset_m if args.lateral_offset is None else args.lateral_offset
    log.info("simulating %d crossings in chunks of %d", args.batch, args.chunk)
    opts = _solver_options(sc, args)
    df = simulate_summaries(
        bridge,
        [models[n] for n in names],
        road,
        speeds,
        lane=lanes,
        lateral_offset_m=off,
        rng=rng,
        options=opts,
        cycle_options=sc.cycles,
        chunk_size=args.chunk,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    if args.csv:
        df.to_csv(args.csv, index=False)
    if args.plot:
        _plot_batch(df, args.plot)
    if args.json:
        print(df.to_json(orient="records", indent=2))
    else:
        print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def _plot_batch(df, path: Path) -> None:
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


def cmd_deterioration(args) -> int:
    import numpy as np

    sc = _scenario(args)
    ab = None
    if args.random_corrosion:
        if sc.deterioration.corrosion is None:
            from physics import InputError

            raise InputError("--random-corrosion needs [deterioration.corrosion] enabled")
        a, b = sc.deterioration.corrosion.sample_ab(1, np.random.default_rng(args.seed))
        ab = (float(a[0]), float(b[0]))
        log.info("corrosion A = %.4g um, B = %.4g", *ab)
    df = sc.schedule(corrosion_ab=ab)
    if args.csv:
        df.to_csv(args.csv, index=False)
    if args.plot:
        _plot_schedule(df, args.plot)
    if args.json:
        print(df.to_json(orient="records", indent=2))
    else:
        cols = [
            "t_start_years",
            "penetration_um",
            "loss_bottom_flange_mm",
            "loss_web_mm",
            "sn_category",
            "sn_a_mpa3",
            "iri_m_km",
            "phi_n0",
            "road_class",
            "renovated",
            "trucks",
        ]
        print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def _plot_schedule(df, path: Path) -> None:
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


def cmd_doe(args) -> int:
    from physics import InputError
    from surrogate.store import RunStore

    if args.action == "status":
        if not args.store.exists():
            raise InputError(f"run store {str(args.store)!r} does not exist")
        with RunStore(args.store, readonly=True) as st:
            out = {
                "store": str(args.store),
                "model_version": st.meta("model_version"),
                **st.counts(),
                "size_bytes": args.store.stat().st_size,
            }
            if args.config is not None:
                from surrogate.version import physics_model_version

                out["matches_config"] = out["model_version"] == physics_model_version(
                    _scenario(args)
                )
        _emit(out, args.json)
        return 0
    if args.action == "export":
        if args.parquet is None and args.csv is None:
            raise InputError("doe export needs --parquet FILE and/or --csv FILE")
        if not args.store.exists():
            raise InputError(f"run store {str(args.store)!r} does not exist")
        with RunStore(args.store, readonly=True) as st:
            n = 0
            if args.parquet is not None:
                n = st.export_parquet(args.parquet)
            if args.csv is not None:
                df = st.to_frame()
                df.to_csv(args.csv, index=False)
                n = len(df)
        _emit(
            {
                "store": str(args.store),
                "rows": n,
                "parquet": str(args.parquet or ""),
                "csv": str(args.csv or ""),
            },
            args.json,
        )
        return 0
    return _doe_run(args)


def _doe_run(args) -> int:
    import pandas as pd

    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace
    from surrogate.runner import run_doe
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    sc = _scenario(args)
    doe = DoeConfig.from_scenario(
        sc,
        n_points=args.n,
        replicates=args.replicates,
        method=args.method,
        seed=args.seed,
        chunk_size=args.chunk,
    )
    space = DesignSpace.from_scenario(sc, doe)
    design = space.design(doe.n_points, doe.replicates, method=doe.method, seed=doe.seed)
    with RunStore(args.store, physics_model_version(sc)) as st:
        if args.augment:
            design = pd.concat(
                [design, _augmented(space, doe, st, design, args.augment)], ignore_index=True
            )
        rep = run_doe(
            sc,
            design,
            st,
            names=space.names,
            workers=args.workers,
            scheduler=args.scheduler,
            chunk_size=doe.chunk_size,
            lane=doe.lane,
            progress=not args.no_progress and sys.stderr.isatty(),
        )
        counts = st.counts()
    out = {
        "store": str(args.store),
        "design_runs": rep.n_total,
        "already_stored": rep.n_cached,
        "run_now": rep.n_run,
        "failed_now": rep.n_failed,
        "wall_s": rep.wall_s,
        "runs_per_s": rep.runs_per_s,
        "interrupted": rep.interrupted,
        "store_ok": counts["ok"],
        "store_failed": counts["failed"],
    }
    if rep.interrupted:
        print("interrupted: the finished runs are stored; run the same command to resume")
    _emit(out, args.json)
    return 130 if rep.interrupted else 0


def _augmented(space, doe, store, design, k: int):
    """K D-optimal new points, given the stored and designed points, with replicates."""
    from physics import InputError
    from surrogate.augment import augment_design

    if k < 0:
        raise InputError(f"--augment must be >= 0, got {k}")
    have = store.to_frame()
    return augment_design(
        space,
        design if have.empty else have,
        k,
        replicates=doe.replicates,
        seed=doe.seed,
        first_point_id=int(max(design.point_id.max(), -1 if have.empty else have.point_id.max()))
        + 1,
    )


def _emit(out: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:16s} {v:.4g}" if isinstance(v, float) else f"{k:16s} {v}")


def _plot_crossing(c, path: Path) -> None:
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


def main(argv: list[str] | None = None) -> int:
    from physics.errors import BridgeLifeError

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    logging.captureWarnings(True)
    try:
        return args.func(args)
    except BridgeLifeError as e:
        print(f"bridgelife: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
