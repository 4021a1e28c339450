"""Where the RK4 kernel's time goes per step: a cycle-counter profile of an instrumented copy.

Run: ``.venv/bin/python benchmarks/profile_kernel.py [--batch N] [--kernel new|baseline|both]
[--json]``.

The kernel sources (``physics/dynamics/_kernel.py`` and, for the pre-issue-12 kernel,
``benchmarks/_baseline_kernel.py``) carry ``# phase: NAME`` comment lines. This script
copies a source to a temporary module, replaces each marker by a read of the CPU's
time-stamp counter (``llvm.readcyclecounter``) that charges the ticks since the previous
marker to the phase then running, threads a counter array through the instrumented
functions (an ``ast`` rewrite), compiles it (no cache) and integrates a batch of default
HS20 crossings (good road, speeds 10–30 m/s) on one thread. The counter reads' own cost is
measured (an empty marker pair) and subtracted per hit, so the phase shares are those of
the uninstrumented code to within the counter's jitter; the instrumented copy is slower and
its total is not a throughput figure (``bench_crossing.py`` gives those).

Phases: ``road`` (road elevation and slope under the wheels), ``shape`` (the deck line
functions and their slopes under the wheels), ``contact`` (deck and tyre-point motion under
each wheel, tyre force, lift-off clip), ``scatter`` (tyre forces into the modal equations and
the detail stress), ``modal`` (modal damping and stiffness), ``vehicle`` (the vehicle's
equations of motion), ``stage`` (forming the RK4 stage state), ``record`` (minimum force and
histories), ``update`` (the RK4 combination), ``other`` (set-up, loop overhead).
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import physics
from physics.dynamics import solver

ROOT = Path(__file__).resolve().parents[1]
PHASES = (
    "other",
    "road",
    "shape",
    "contact",
    "scatter",
    "modal",
    "vehicle",
    "stage",
    "record",
    "update",
)
SOURCES = {
    "new": (ROOT / "physics/dynamics/_kernel.py", ("integrate", "_integrate", "_integrate_group")),
    "baseline": (ROOT / "benchmarks/_baseline_kernel.py", ("integrate",)),
}
_MARK = re.compile(r"^(\s*)# phase: (\w+)\s*$")

PRELUDE = """
from numba import types as _types
from numba.core import cgutils as _cgutils
from numba.extending import intrinsic as _intrinsic
from llvmlite import ir as _ir


@_intrinsic
def _rdtsc(typingctx):
    def codegen(context, builder, signature, args):
        fnty = _ir.FunctionType(_ir.IntType(64), [])
        fn = _cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return _types.uint64(), codegen
"""


def _marker(indent: str, pid: int) -> str:
    # cyc[:NP] ticks per phase, cyc[NP:2NP] hits, cyc[-2] running phase, cyc[-1] last stamp
    n = len(PHASES)
    return (
        f"{indent}_tp = _rdtsc(); _ph = int(cyc[-2]); cyc[_ph] += _tp - cyc[-1]; "
        f"cyc[{n} + {pid}] += 1.0; cyc[-1] = _tp; cyc[-2] = {pid}.0"
    )


def instrumented_source(path: Path, funcs: tuple[str, ...]) -> str:
    """The kernel source with counter reads at its markers and ``cyc`` threaded through."""
    lines = []
    for line in path.read_text().splitlines():
        m = _MARK.match(line)
        if m:
            if m.group(2) not in PHASES:
                raise SystemExit(f"{path}: unknown phase {m.group(2)!r}")
            line = _marker(m.group(1), PHASES.index(m.group(2)))
        lines.append(line)
    tree = ast.parse("\n".join(lines))

    class Thread(ast.NodeTransformer):
        def visit_FunctionDef(self, node):
            self.generic_visit(node)
            if node.name in funcs:
                node.args.args.append(ast.arg("cyc"))
            return node

        def visit_Call(self, node):
            self.generic_visit(node)
            if isinstance(node.func, ast.Name) and node.func.id in funcs:
                node.args.append(ast.Name("cyc", ast.Load()))
            return node

    src = ast.unparse(ast.fix_missing_locations(Thread().visit(tree)))
    src = src.replace("cache=True", "cache=False").replace("from __future__ import annotations", "")
    return PRELUDE + "\n" + src


def load(name: str):
    path, funcs = SOURCES[name]
    d = Path(tempfile.mkdtemp(prefix="bridgelife-prof-"))
    f = d / f"_prof_{name}.py"
    f.write_text(instrumented_source(path, funcs))
    spec = importlib.util.spec_from_file_location(f"_prof_{name}", f)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def profile(name: str, bridge, prep, idx: list[int]) -> dict:
    """Phase shares and ticks per crossing-step of kernel ``name`` on crossings ``idx``."""
    mod = load(name)
    n = len(PHASES)
    cyc = np.zeros(2 * n + 2)

    def call(*a):
        cyc[:] = 0.0
        cyc[-1] = float(_stamp(mod))
        if name == "baseline":  # per-crossing line blocks, and no trailing abort flag
            sys.path.insert(0, str(ROOT / "benchmarks"))
            import _baseline_kernel

            a = list(a[:-1])
            a[5], a[6] = _baseline_kernel.legacy_blocks(a[5], a[6])
        t0 = time.perf_counter()
        mod.integrate(*a, cyc)
        call.wall = time.perf_counter() - t0
        cyc[int(cyc[-2])] += float(_stamp(mod)) - cyc[-1]  # close the last phase

    orig = solver._integrator
    solver._integrator = lambda opts: call
    try:
        solver.run_group(bridge, prep, idx[:1], keep_modal=False, keep_forces=False)  # compile
        solver.run_group(bridge, prep, idx, keep_modal=False, keep_forces=False)
    finally:
        solver._integrator = orig
    over = _marker_cost(mod)
    ticks = cyc[:n].copy()
    hits = cyc[n : 2 * n]
    ticks -= hits * over  # each hit's own counter read, charged to the phase it closed
    steps = float(np.sum(prep.n_steps[idx]))
    total = max(ticks.sum(), 1.0)
    return {
        "kernel": name,
        "crossings": len(idx),
        "steps": int(steps),
        "instrumented_wall_s": call.wall,
        "marker_cost_ticks": over,
        "ticks_per_crossing_step": {p: float(ticks[k] / steps) for k, p in enumerate(PHASES)},
        "share": {p: float(ticks[k] / total) for k, p in enumerate(PHASES)},
    }


def _stamp(mod) -> int:
    return int(_stamp_fn(mod)())


_STAMPERS: dict = {}


def _stamp_fn(mod):
    if mod not in _STAMPERS:
        from numba import njit

        rd = mod._rdtsc
        _STAMPERS[mod] = njit(lambda: rd())
    return _STAMPERS[mod]


def _marker_cost(mod, reps: int = 200_000) -> float:
    """Ticks of one marker (counter read and bookkeeping), from a loop of empty markers."""
    from numba import njit

    rd = mod._rdtsc
    n = len(PHASES)

    @njit
    def loop(cyc, reps):
        for _ in range(reps):
            _tp = rd()
            _ph = int(cyc[-2])
            cyc[_ph] += _tp - cyc[-1]
            cyc[n + 1] += 1.0
            cyc[-1] = _tp
            cyc[-2] = 1.0

    cyc = np.zeros(2 * n + 2)
    loop(cyc, 10)
    best = np.inf
    for _ in range(5):
        cyc[:] = 0.0
        t0 = rd_now = _stamp(mod)
        cyc[-1] = float(t0)
        loop(cyc, reps)
        rd_now = _stamp(mod)
        best = min(best, (rd_now - t0) / reps)
    return float(best)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--kernel", choices=("new", "baseline", "both"), default="both")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    import numba

    numba.set_num_threads(1)  # one counter array: no races, and per-core figures
    bridge, truck = physics.GirderBridge(), physics.HS20Truck()
    rng = np.random.default_rng(0)
    speeds = rng.uniform(10, 30, args.batch)
    roads = [
        physics.RoadProfile.from_class("good", seed=int(s))
        for s in rng.integers(0, 2**31, args.batch)
    ]
    prep = solver.prepare_batch(bridge, truck, roads, speeds, 0, 0.0, None, None, {})
    idx = list(range(args.batch))
    names = ("baseline", "new") if args.kernel == "both" else (args.kernel,)
    out = [profile(k, bridge, prep, idx) for k in names]
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(
        f"{'phase':10s}" + "".join(f"{r['kernel'] + ' ticks/step':>22s}{'share':>8s}" for r in out)
    )
    for p in PHASES:
        print(
            f"{p:10s}"
            + "".join(f"{r['ticks_per_crossing_step'][p]:22.0f}{r['share'][p]:8.1%}" for r in out)
        )
    print(
        f"{'total':10s}"
        + "".join(f"{sum(r['ticks_per_crossing_step'].values()):22.0f}{'':8s}" for r in out)
    )
    for r in out:
        print(f"{r['kernel']}: marker cost {r['marker_cost_ticks']:.1f} ticks (subtracted)")


if __name__ == "__main__":
    main()
