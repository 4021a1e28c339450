"""FORM on the default life limit state at a block near the fatigue life: iterations,
limit-state calls, wall time, beside OpenTURNS' FORM on the same function.

Run: ``.venv/bin/python benchmarks/bench_form.py [--repeats N] [--model FILE.pt] [--json]``.

The problem is :func:`reliability.life.life_limit_state` of bench_life's scenario
(``experiments/configs/quick.toml``, 100 years in yearly blocks, the **surrogate** stress
source: a small StressSurrogate fitted on a 48-point x 4-replicate DOE of it, trained here
unless ``--model`` names a saved one) and its default random variables: critical damage
Delta, S-N factor, stress model error (lognormal), corrosion A and B of C(t) = A t^B
(correlated lognormals, Nataf). The block is the one where the fatigue mode's beta first
falls below 3.5 (the fatigue life). The fatigue mode is solved as the life analysis solves
it, ``g = ln Delta - ln D(t)``; for comparison also in the linear form ``Delta - D(t)`` (same
failure set and design point).

Measured, each the median of ``--repeats`` runs in this process: ours with autograd
(``TorchLimitState``) and with finite differences in u, improved HL-RF and HL-RF;
OpenTURNS' FORM (AbdoRackwitz, Cobyla) on the same joint (the same lognormal marginals, our
equivalent normal correlation in a NormalCopula) with the limit state as a vectorised
PythonFunction, its gradient by OpenTURNS' centred differences with a step relative to |x|
(BlendedStep) and, for information, its default absolute step 1e-5, which cannot resolve
ln of an S-N factor or a corrosion A of ~60 µm alike. All solvers at 1e-6. Calls count
points: each finite-difference point is one call, an autograd value+gradient is one call,
OpenTURNS' count is of points its function was asked for.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch

import reliability as rel

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_life  # noqa: E402  (the same scenario and surrogate)


def make_problem(model_path: str | None):
    """(limit state of the fatigue mode at the life block, its linear form, joint, block)."""
    from reliability.life import life_curve, life_limit_state
    from surrogate import StressSurrogate

    sc = bench_life._scenario()
    if model_path and Path(model_path).exists():
        model = StressSurrogate.load(model_path)
    else:
        model = bench_life._model(sc)
        if model_path:
            Path(model_path).parent.mkdir(parents=True, exist_ok=True)
            model.save(model_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        life = life_curve(sc, model).attrs["life_years"]
    ls = life_limit_state(sc, model)
    k = int(np.nonzero(ls.loads.t_end == life)[0][0])

    def linear(x):
        return ls._col(x, "delta") - ls.damage(x, k)[:, -1]

    return ls.for_block(k), rel.TorchLimitState(linear), ls.joint(), k, life


def _median_time(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def _ours(tls, tls_linear, joint, repeats):
    plain = tls.__call__  # same torch computation, without autograd: finite differences
    rows = {}
    cases = [("autograd", tls, "ihlrf"), ("autograd", tls, "hlrf"), ("fd", plain, "ihlrf"),
             ("fd", plain, "hlrf"), ("autograd, g = Delta - D", tls_linear, "ihlrf")]
    for label, ls, alg in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            wall, res = _median_time(lambda ls=ls, alg=alg: rel.form(ls, joint, algorithm=alg),
                                     repeats)
        rows[f"ours {alg} {label}"] = {
            "beta": res.beta, "n_iter": res.n_iter, "n_calls": res.n_calls,
            "converged": res.converged, "median_wall_s": wall,
            "design_point_x": res.design_point_x,
        }
    return rows


def _openturns(tls, joint, repeats):
    try:
        import openturns as ot
    except ImportError:
        return {"openturns": "not installed"}
    marg = []
    for name, d in zip(joint.names, joint.marginals, strict=True):
        trunc = getattr(d, "_truncation", None)  # reliability.variables.truncated
        parent = trunc[0] if trunc is not None else d
        if parent.dist.name != "lognorm" or parent.kwds.get("loc", 0.0) != 0.0:
            return {"openturns": f"{name}: only (truncated) lognormal marginals are mapped"}
        s = parent.kwds.get("s", parent.args[0] if parent.args else None)
        m = ot.LogNormal(math.log(parent.kwds.get("scale", 1.0)), s, 0.0)
        if trunc is not None:  # the same truncation: OpenTURNS' TruncatedDistribution
            lo, hi = max(trunc[1], 0.0), trunc[2]
            if math.isinf(hi):
                m = ot.TruncatedDistribution(m, lo, ot.TruncatedDistribution.LOWER)
            else:
                m = ot.TruncatedDistribution(m, lo, hi)
        marg.append(m)
    dim = joint.dim
    r0 = ot.CorrelationMatrix(dim)
    for i in range(dim):
        for j in range(dim):
            r0[i, j] = joint.normal_correlation[i, j]
    dist = ot.JointDistribution(marg, ot.NormalCopula(r0))
    rows = {}
    for step_label in ("relative step", "default step"):
        for solver_name in ("AbdoRackwitz", "Cobyla"):
            counter = [0]

            def fsample(xs, counter=counter):
                x = np.asarray(xs, dtype=float)
                counter[0] += x.shape[0]
                return tls(x)[:, None]

            def run(solver_name=solver_name, step_label=step_label, counter=counter, fsample=fsample):
                counter[0] = 0
                f = ot.PythonFunction(dim, 1, func_sample=fsample)
                if step_label == "relative step":
                    # h_i = 1e-6 (|x_i| + 1e-3): resolves A ~ 60 µm and Delta ~ 1 alike
                    step = ot.BlendedStep([1e-6] * dim, 1e-3)
                    f.setGradient(ot.CenteredFiniteDifferenceGradient(step, f.getEvaluation()))
                event = ot.ThresholdEvent(ot.CompositeRandomVector(f, ot.RandomVector(dist)), ot.Less(), 0.0)
                solver = getattr(ot, solver_name)()
                solver.setMaximumAbsoluteError(1e-6)
                solver.setMaximumRelativeError(1e-6)
                solver.setMaximumResidualError(1e-6)
                solver.setMaximumConstraintError(1e-6)
                solver.setStartingPoint(dist.getMean())
                algo = ot.FORM(solver, event)
                algo.run()
                return algo.getResult(), counter[0]

            try:
                wall, (res, calls) = _median_time(run, repeats)
            except RuntimeError as exc:  # OpenTURNS reports a failed search as an exception
                rows[f"openturns {solver_name} {step_label}"] = {"error": str(exc).splitlines()[0][:160]}
                continue
            x = np.array(res.getPhysicalSpaceDesignPoint())
            rows[f"openturns {solver_name} {step_label}"] = {
                "beta": res.getHasoferReliabilityIndex(),
                "n_calls": calls,
                "n_iter": res.getOptimizationResult().getIterationNumber(),
                "median_wall_s": wall,
                "design_point_x": dict(zip(joint.names, x.tolist(), strict=True)),
            }
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--model", default=None, help="saved surrogate (trained and saved if absent)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as life_curve runs it
    tls, tls_linear, joint, k, life = make_problem(args.model)
    rows = _ours(tls, tls_linear, joint, args.repeats) | _openturns(tls, joint, args.repeats)
    if args.json:
        print(json.dumps({"block": k, "year": life, "repeats": args.repeats, "rows": rows},
                         indent=2))
        return
    print(f"FORM on the default life limit state (quick.toml, surrogate stress), fatigue mode "
          f"at block {k} (year {life:g}, the fatigue life); median of {args.repeats} runs")
    print(f"{'method':44s} {'beta':>11s} {'iter':>5s} {'calls':>6s} {'wall ms':>9s}")
    for name, r in rows.items():
        if not isinstance(r, dict) or "error" in r:
            print(f"{name:44s} {r if not isinstance(r, dict) else r['error']}")
            continue
        beta = r["beta"]
        print(f"{name:44s} {beta:11.7f} {r['n_iter']:5d} {r['n_calls']:6d} "
              f"{1e3 * r['median_wall_s']:9.2f}" + ("" if math.isfinite(beta) else "  (not finite)"))


if __name__ == "__main__":
    main()
