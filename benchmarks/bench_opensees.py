"""BridgeLife vs OpenSeesPy on the moving-force beam, timed and checked in one run.

Problem (issue 3): simply supported beam, span 20 m, 40 elements, EI = 1e10 N·m²,
mass 1e4 kg/m, undamped; a 300 kN force crosses at 20 m/s; 1.5 s simulated
(1.0 s on the span, 0.5 s of free vibration). Reference: the closed-form modal
series of Frýba (1972) while the force is on the beam, continued as free
vibration after it leaves; error = max |w - w_ref| / max |w_ref| at midspan.

OpenSeesPy model: 40 elasticBeamColumn elements with consistent mass, the
moving force applied as consistent (Hermite) nodal forces and moments through
Path time series, Newmark average acceleration, dt = 1 ms (1500 steps),
``analyze(1)`` in a Python loop reading the midspan displacement — the usual
way it is driven. BridgeLife: :class:`physics.Beam` with the same mesh, modes
to 200 Hz (at least 10) with the static correction, RK4 at its automatic step,
one crossing alone and per crossing in a batch of 64.

Run: ``.venv/bin/python benchmarks/bench_opensees.py [--repeats N] [--json]``
(OpenSeesPy is the optional ``bench`` extra: ``pip install openseespy``).
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import json
import os
import time

import numpy as np

import physics
from physics.fe import hermite

L, EI, MU, P, V, T_END, N_EL = 20.0, 1.0e10, 1.0e4, 300e3, 20.0, 1.5, 40


def reference_midspan(t: np.ndarray, n_terms: int = 80) -> np.ndarray:
    """Frýba's series while the force is on the beam, free vibration afterwards (down +)."""
    t_off = L / V
    w = np.zeros_like(t)
    for k in range(1, n_terms + 1):
        om = (k * np.pi / L) ** 2 * np.sqrt(EI / MU)
        big = k * np.pi * V / L
        amp = 2 * P / (MU * L) / (om**2 - big**2)

        def q(tt, amp=amp, om=om, big=big):
            return amp * (np.sin(big * tt) - big / om * np.sin(om * tt))

        q_off = q(t_off)
        qd_off = amp * (big * np.cos(big * t_off) - big * np.cos(om * t_off))
        tau = t - t_off
        qk = np.where(t <= t_off, q(t), q_off * np.cos(om * tau) + qd_off / om * np.sin(om * tau))
        w += qk * np.sin(k * np.pi / 2)
    return w


def _load_opensees():
    import importlib.util

    spec = importlib.util.find_spec("openseespylinux")
    if spec is not None:  # the Linux wheel needs its bundled BLAS/LAPACK preloaded
        lib = os.path.join(os.path.dirname(spec.origin), "lib")
        for name in (
            "libquadmath.so.0",
            "libgfortran.so.4",
            "libblas.so.3",
            "liblapack.so.3",
            "libgomp.so.1",
        ):
            for f in glob.glob(os.path.join(lib, name)):
                ctypes.CDLL(f, mode=ctypes.RTLD_GLOBAL)
    import openseespy.opensees as ops

    return ops


def run_opensees(ops, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    n_steps = int(round(T_END / dt))
    le = L / N_EL
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for i in range(N_EL + 1):
        ops.node(i + 1, i * le, 0.0)
    ops.fix(1, 1, 1, 0)
    ops.fix(N_EL + 1, 0, 1, 0)
    ops.geomTransf("Linear", 1)
    e_mod = 2.0e11
    for i in range(N_EL):
        ops.element(
            "elasticBeamColumn",
            i + 1,
            i + 1,
            i + 2,
            1.0,
            e_mod,
            EI / e_mod,
            1,
            "-mass",
            MU,
            "-cMass",
        )
    t = np.arange(n_steps + 1) * dt
    x = V * t
    fz = np.zeros((N_EL + 1, t.size))
    mz = np.zeros((N_EL + 1, t.size))
    on = x <= L
    e = np.clip((x / le).astype(int), 0, N_EL - 1)
    xi = x / le - e
    h = hermite(xi, le)  # consistent nodal forces and moments of a point load
    for j in np.nonzero(on)[0]:
        fz[e[j], j] -= P * h[j, 0]
        mz[e[j], j] -= P * h[j, 1]
        fz[e[j] + 1, j] -= P * h[j, 2]
        mz[e[j] + 1, j] -= P * h[j, 3]
    for i in range(N_EL + 1):
        if np.any(fz[i]) or np.any(mz[i]):
            ops.timeSeries("Path", 2 * i + 10, "-dt", dt, "-values", *fz[i], "-prependZero")
            ops.timeSeries("Path", 2 * i + 11, "-dt", dt, "-values", *mz[i], "-prependZero")
            ops.pattern("Plain", 2 * i + 10, 2 * i + 10)
            ops.load(i + 1, 0.0, 1.0, 0.0)
            ops.pattern("Plain", 2 * i + 11, 2 * i + 11)
            ops.load(i + 1, 0.0, 0.0, 1.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.algorithm("Linear")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    mid = N_EL // 2 + 1
    w = np.zeros(n_steps + 1)
    t0 = time.perf_counter()
    for j in range(1, n_steps + 1):
        ops.analyze(1, dt)
        w[j] = -ops.nodeDisp(mid, 2)
    ANALYSIS_TIMES.append(time.perf_counter() - t0)
    ops.wipe()
    return t, w


ANALYSIS_TIMES: list[float] = []


def run_bridgelife(beam, n: int = 1):
    speeds = np.full(n, V)
    cs = physics.simulate_batch(
        beam,
        physics.MovingForce(P),
        physics.RoadProfile.flat(),
        speeds,
        approach_m=0.0,
        tail_s=T_END - L / V,
        keep_modal=True,
    )
    return cs


def main() -> None:
    ap = argparse.ArgumentParser(description="BridgeLife vs OpenSeesPy, moving-force beam")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    beam = physics.Beam(span=L, EI=EI, mass_per_length=MU, n_elements=N_EL)
    beam.modal  # noqa: B018 - build once (as for any number of crossings)
    run_bridgelife(beam)  # compile / load the kernel cache

    def timed(fn):
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        return float(np.median(ts)), out

    t_one, cs = timed(lambda: run_bridgelife(beam, 1))
    c = cs[0]
    t_ours = c.time
    w_ours = -c.displacement(L / 2, girder=0)
    t_batch, _ = timed(lambda: run_bridgelife(beam, 64))
    ref = reference_midspan(t_ours)
    err_ours = float(np.max(np.abs(w_ours - ref)) / np.max(np.abs(ref)))
    out = {
        "bridgelife_steps": int(t_ours.size - 1),
        "bridgelife_dt_s": float(t_ours[1]),
        "bridgelife_modes": beam.modal.n_modes,
        "bridgelife_one_crossing_s": t_one,
        "bridgelife_per_crossing_in_batch_64_s": t_batch / 64,
        "bridgelife_rel_error": err_ours,
    }
    try:
        ops = _load_opensees()
    except Exception as exc:  # optional dependency
        out["opensees"] = f"not available: {exc}"
    else:
        t_ops, (tt, w_ops) = timed(lambda: run_opensees(ops))
        ref_o = reference_midspan(tt)
        out.update(
            {
                "opensees_steps": int(tt.size - 1),
                "opensees_one_crossing_s": t_ops,
                "opensees_analysis_loop_only_s": float(np.median(ANALYSIS_TIMES)),
                "opensees_rel_error": float(np.max(np.abs(w_ops - ref_o)) / np.max(np.abs(ref_o))),
                "speedup_one": t_ops / t_one,
                "speedup_batch": t_ops / (t_batch / 64),
                "speedup_batch_vs_analysis_only": float(np.median(ANALYSIS_TIMES)) / (t_batch / 64),
            }
        )
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:40s} {v:.4g}" if isinstance(v, float) else f"{k:40s} {v}")


if __name__ == "__main__":
    main()
