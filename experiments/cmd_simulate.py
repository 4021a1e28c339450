"""``bridgelife simulate``: one crossing, or a batch drawn from the scenario's traffic."""

from __future__ import annotations

import json
import logging
import sys

from .common import scenario

log = logging.getLogger("bridgelife")

__all__ = ["cmd_simulate"]


def cmd_simulate(args) -> int:
    from physics import simulate

    if args.batch is not None:
        return _simulate_batch(args)
    sc = scenario(args)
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
        from .plots import plot_crossing

        plot_crossing(c, args.plot)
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
    sc = scenario(args)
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
        from .plots import plot_batch

        plot_batch(df, args.plot)
    if args.json:
        print(df.to_json(orient="records", indent=2))
    else:
        print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0
