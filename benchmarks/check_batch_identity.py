"""Same seeds, same numbers: a batch's results before and after a change to the solver set-up.

Run once on the old code with ``--save old.npz`` and once on the new with
``--against old.npz``; prints the largest relative difference of S_re, N_c,
D_p = N_c S_re^m, the peak and static stress, the DAF and the minimum tyre force,
and whether every number is bitwise equal. Two batches:

- ``default``: benchmarks/bench_crossing.py's 256 HS20 crossings (good roads, own
  seeds, speeds 10–30 m/s), through ``simulate_summaries``;
- ``mixed``: HS20 and two-axle trucks and a moving force, both lanes, lateral
  offsets, a bump, a flat road, coherence 0.5, three road classes, seeds and an
  explicit generator per road, through ``simulate_summaries`` and ``simulate_batch``
  (whose stress and tyre-force histories are compared too).

Run: ``.venv/bin/python benchmarks/check_batch_identity.py --save FILE | --against FILE``.
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np

import physics

COLUMNS = (*physics.DETAIL_COLUMNS, "min_tyre_force_kn", "lateral_y_m")


def default_batch(n: int = 256) -> dict:
    rng = np.random.default_rng(0)
    speeds = rng.uniform(10, 30, n)
    roads = [physics.RoadProfile.from_class("good", seed=int(s)) for s in rng.integers(0, 2**31, n)]
    return {"vehicles": physics.HS20Truck(), "roads": roads, "speeds": speeds}


def mixed_batch() -> dict:
    hs20, two, force = physics.HS20Truck(), physics.TwoAxleTruck(), physics.MovingForce(150e3)
    bump = (physics.Bump(x_m=10.0, height_m=0.02, length_m=0.6),)
    roads, vehs, lanes, offs = [], [], [], []
    for i in range(24):
        cls = ("good", "average", "very good")[i % 3]
        kw = {"seed": 100 + i}
        if i % 4 == 1:
            kw["coherence"] = 0.5
        if i % 5 == 2:
            kw["bumps"] = bump
        roads.append(
            physics.RoadProfile.flat() if i % 7 == 3 else physics.RoadProfile.from_class(cls, **kw)
        )
        vehs.append((hs20, two, hs20, force)[i % 4])
        lanes.append(i % 2)
        offs.append((0.0, 0.3, -0.25)[i % 3])
    speeds = np.linspace(9.0, 31.0, len(roads))
    rngs = [np.random.default_rng(1000 + i) for i in range(len(roads))]
    return {
        "vehicles": vehs,
        "roads": roads,
        "speeds": speeds,
        "lane": lanes,
        "lateral_offset_m": offs,
        "rng": rngs,
    }


def results() -> dict[str, np.ndarray]:
    bridge = physics.GirderBridge()
    out: dict[str, np.ndarray] = {}
    m = physics.CycleOptions().m
    for name, make in (("default", default_batch), ("mixed", mixed_batch)):
        df = physics.simulate_summaries(bridge, **make(), chunk_size=100)
        for c in COLUMNS:
            out[f"{name}/{c}"] = df[c].to_numpy(float)
        out[f"{name}/d_p"] = df["n_cycles"].to_numpy() * df["s_re_mpa"].to_numpy() ** m
    for k, c in enumerate(physics.simulate_batch(bridge, **mixed_batch())):
        out[f"mixed_batch/stress_{k}"] = c.stress
        out[f"mixed_batch/force_{k}"] = c.tyre_force
        out[f"mixed_batch/s_re_{k}"] = np.array([c.s_re, c.n_cycles, c.min_tyre_force_n])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", help="write this run's numbers to FILE (.npz)")
    g.add_argument("--against", help="compare this run's numbers with FILE (.npz)")
    args = ap.parse_args()
    got = results()
    if args.save:
        np.savez_compressed(args.save, **got)
        print(f"saved {len(got)} arrays to {args.save}")
        return 0
    ref = np.load(args.against)
    if sorted(ref.files) != sorted(got):
        print("the saved file holds other arrays", file=sys.stderr)
        return 1
    worst: dict[str, float] = {}
    bitwise = True
    for key in sorted(got):
        a, b = got[key], ref[key]
        if a.shape != b.shape:
            print(f"{key}: shape {a.shape} vs {b.shape}", file=sys.stderr)
            return 1
        bitwise &= bool(np.array_equal(a, b, equal_nan=True))
        scale = np.max(np.abs(b)) if key.split("/")[1].startswith(("stress", "force")) else None
        den = scale if scale is not None else np.abs(b)
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(a == b, 0.0, np.abs(a - b) / den)
        group = re.sub(r"_\d+$", "", key)  # the crossings of a batch together
        worst[group] = max(worst.get(group, 0.0), float(np.nanmax(rel, initial=0.0)))
    for k, v in worst.items():
        print(f"{k:40s} max rel diff {v:.3g}")
    print(f"bitwise equal: {bitwise}")
    return 0 if max(worst.values()) <= 1e-12 else 1


if __name__ == "__main__":
    sys.exit(main())
