"""Write the stored reference of the RK4 kernel: ``tests/physics/data/kernel_reference.npz``.

The crossings of :data:`CASES` (HS20 and two-axle trucks, a moving force, both lanes,
lateral offsets, a bump that lifts tyres off) are integrated through the solver with the
pre-issue-12 kernel (``benchmarks/_baseline_kernel.py``, one crossing per ``prange``
iteration) swapped in, and their stress, tyre-force and modal histories and minimum tyre
forces saved. ``tests/physics/test_kernel.py`` checks the product kernel against them.
Regenerate (only when the physics, the road or the set-up changes on purpose) with::

    python tools/kernel_reference.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "physics" / "data" / "kernel_reference.npz"
RECORD_EVERY = 8


def cases():
    """(vehicles, roads, speeds, lanes, offsets) of the reference batch."""
    import physics

    hs20, two = physics.HS20Truck(), physics.TwoAxleTruck()
    bump = physics.RoadProfile(phi_n0=0.0, bumps=(physics.Bump(0.0, 0.08, 0.4),))
    rows = [
        (hs20, physics.RoadProfile.from_class("good", seed=1), 20.0, 0, 0.0),
        (hs20, bump, 25.0, 0, 0.0),  # lift-off
        (two, physics.RoadProfile.from_class("average", seed=2), 15.0, 1, 0.0),
        (hs20, physics.RoadProfile.from_class("poor", seed=3), 28.0, 1, 0.4),
        (hs20, physics.RoadProfile.from_class("good", seed=4), 11.0, 0, -0.3),
        (two, physics.RoadProfile.from_class("good", seed=5), 24.0, 0, 0.25),
        (physics.MovingForce(300e3), physics.RoadProfile.flat(), 20.0, 1, 0.0),
    ]
    return tuple(list(c) for c in zip(*rows, strict=True))


def run(integrate=None):
    """The reference batch's crossings, through ``integrate`` (default: the product kernel)."""
    import physics
    from physics.dynamics import solver

    vehs, roads, speeds, lanes, offs = cases()
    orig = solver._integrator
    if integrate is not None:
        solver._integrator = lambda opts: integrate
    try:
        return physics.simulate_batch(
            physics.GirderBridge(), vehs, roads, speeds, lane=lanes, lateral_offset_m=offs,
            keep_modal=True, keep_forces=True, record_every=RECORD_EVERY,
        )  # fmt: skip
    finally:
        solver._integrator = orig


def main() -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import _baseline_kernel as base

    cs = run(base.call)  # the product's arguments in the old kernel's form
    arrays = {}
    for k, c in enumerate(cs):
        arrays[f"stress_{k}"] = c.stress
        arrays[f"force_{k}"] = c.tyre_force
        arrays[f"modal_{k}"] = c.modal
        arrays[f"min_force_{k}"] = np.array(c.min_tyre_force_n)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, n=np.array(len(cs)), **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB, {len(cs)} crossings)")


if __name__ == "__main__":
    main()
