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
one crossing alone and per crossing in a batch of 64; and, for a comparison at equal or
better accuracy, BridgeLife with ``--few-modes`` modes (default 3: its automatic step
follows the highest mode kept, and the static correction keeps the midspan response within
about 1e-4 of the closed form, still well below OpenSees's error).

Both sides are timed with set-up (model build: OpenSees nodes, elements and
load patterns; BridgeLife FE assembly and modal reduction, plus the crossing)
and without it (OpenSees: its analysis loop; BridgeLife: the crossing on the
built modal model, which still includes its per-crossing set-up). Each figure
is the median over ``--repeats`` with the range [min, max].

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
from physics.structure.fe import hermite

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
    """Build the model, run it; the analysis loop alone is appended to ``ANALYSIS_TIMES``."""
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


def build_beam(n_modes: int | None = None):
    """BridgeLife's model build: FE assembly and modal reduction (what OpenSees builds too)."""
    beam = physics.Beam(span=L, EI=EI, mass_per_length=MU, n_elements=N_EL, n_modes=n_modes)
    beam.modal  # noqa: B018 - the modal model is built lazily; build it here
    return beam


def run_bridgelife(beam, n: int = 1):
    """``n`` crossings on a built model (includes the per-crossing set-up and recovery)."""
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


def _stats(ts) -> dict:
    return {"median": float(np.median(ts)), "min": float(np.min(ts)), "max": float(np.max(ts))}


def main() -> None:
    ap = argparse.ArgumentParser(description="BridgeLife vs OpenSeesPy, moving-force beam")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--few-modes", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    run_bridgelife(build_beam())  # compile / load the kernel cache (not timed)

    def timed(fn):
        ts, out = [], None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        return ts, out

    # with set-up: model build + one crossing on both sides
    full_ts, (beam, cs) = timed(lambda: (b := build_beam(), run_bridgelife(b, 1)))
    # without set-up: the model exists; BridgeLife's time still holds its per-crossing
    # set-up (road grid, wheel-line shape functions), OpenSees's is its analysis loop alone
    solve_ts, cs = timed(lambda: run_bridgelife(beam, 1))
    batch_ts, _ = timed(lambda: run_bridgelife(beam, 64))
    c = cs[0]
    w_ours = -c.displacement(L / 2, girder=0)
    ref = reference_midspan(c.time)
    few = args.few_modes
    few_ts, (_, cs_few) = timed(lambda: (b := build_beam(few), run_bridgelife(b, 1)))
    c_few = cs_few[0]
    ref_few = reference_midspan(c_few.time)
    err_few = float(
        np.max(np.abs(-c_few.displacement(L / 2, girder=0) - ref_few)) / np.max(np.abs(ref_few))
    )
    out = {
        "bridgelife_steps": int(c.time.size - 1),
        "bridgelife_dt_s": float(c.time[1]),
        "bridgelife_modes": beam.modal.n_modes,
        "bridgelife_with_setup_s": _stats(full_ts),
        "bridgelife_without_setup_s": _stats(solve_ts),
        "bridgelife_per_crossing_in_batch_64_s": _stats(np.array(batch_ts) / 64),
        "bridgelife_rel_error": float(np.max(np.abs(w_ours - ref)) / np.max(np.abs(ref))),
        f"bridgelife_{few}_modes_steps": int(c_few.time.size - 1),
        f"bridgelife_{few}_modes_with_setup_s": _stats(few_ts),
        f"bridgelife_{few}_modes_rel_error": err_few,
    }
    try:
        ops = _load_opensees()
    except Exception as exc:  # optional dependency
        out["opensees"] = f"not available: {exc}"
    else:
        ANALYSIS_TIMES.clear()
        ops_ts, (tt, w_ops) = timed(lambda: run_opensees(ops))
        ref_o = reference_midspan(tt)
        t_ops, t_ana = float(np.median(ops_ts)), float(np.median(ANALYSIS_TIMES))
        out.update(
            {
                "opensees_steps": int(tt.size - 1),
                "opensees_with_setup_s": _stats(ops_ts),
                "opensees_without_setup_s (analysis loop)": _stats(ANALYSIS_TIMES),
                "opensees_rel_error": float(np.max(np.abs(w_ops - ref_o)) / np.max(np.abs(ref_o))),
                "speedup_with_setup": t_ops / float(np.median(full_ts)),
                "speedup_without_setup": t_ana / float(np.median(solve_ts)),
                "speedup_batch_64_without_setup": t_ana / (float(np.median(batch_ts)) / 64),
                f"speedup_with_setup_{few}_modes": t_ops / float(np.median(few_ts)),
                f"{few}_modes_at_equal_or_better_accuracy": bool(
                    err_few <= float(np.max(np.abs(w_ops - ref_o)) / np.max(np.abs(ref_o)))
                ),
            }
        )
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            if isinstance(v, dict):
                v = f"{v['median']:.4g} [{v['min']:.4g}, {v['max']:.4g}]"
            print(f"{k:44s} {v:.4g}" if isinstance(v, float) else f"{k:44s} {v}")


if __name__ == "__main__":
    main()
