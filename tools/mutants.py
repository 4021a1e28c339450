"""Mutation testing: does the test suite notice when the physics is wrong?

Each mutant is one deliberate bug: a file, an exact snippet of it (which must occur
exactly once, or the script stops) and its replacement. For every mutant the
repository (tracked and untracked non-ignored files, ``git ls-files -co
--exclude-standard``; never ``__pycache__``, so numba recompiles a mutated kernel
in the copy) is copied to a temporary directory, the mutation applied, and pytest
run there with ``-x``. A failing run *kills* the mutant; a passing one means the
suite would not have noticed the bug.

By default each mutant runs the test files that exercise its module (fast);
``--full`` runs the whole suite for every mutant instead. An unmutated copy is run
first with the same selection (``--no-baseline`` skips it): a selection that fails
without a mutation would kill everything and prove nothing.

Usage::

    python tools/mutants.py                 # all mutants, per-mutant selection
    python tools/mutants.py --full -j 2     # whole suite per mutant, two at a time
    python tools/mutants.py --only kernel-damping,road-track-mixing
    python tools/mutants.py --list

Exit status: 0 when every mutant is killed, 1 when one survives, 2 on a bad list.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

KERNEL_TESTS = (
    "tests/physics/test_kernel.py",
    "tests/physics/test_independent.py",
    "tests/physics/test_dynamics.py",
)
VEHICLE_TESTS = ("tests/physics/test_vehicles.py", "tests/physics/test_independent.py")
ROAD_TESTS = ("tests/physics/test_road.py", "tests/physics/test_independent.py")
CYCLE_TESTS = ("tests/physics/test_cycles.py", "tests/physics/test_dynamics.py")
DETERIORATION_TESTS = ("tests/physics/test_deterioration.py",)
# test_runner.py's Ctrl-C and SIGKILL tests are timing-based; --full still runs them
STORE_TESTS = ("tests/surrogate/test_store.py", "tests/surrogate/test_runner_inputs.py")
SEMANTICS_TESTS = ("tests/reliability/test_semantics.py",)


@dataclass(frozen=True)
class Mutant:
    """One deliberate bug: replace ``old`` (exactly once in ``file``) by ``new``."""

    name: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str


MUTANTS: tuple[Mutant, ...] = (
    # -- the six bugs that once left the whole suite green (issue 8) -------------------
    Mutant(
        "kernel-damping",
        "physics/dynamics/_kernel.py",
        "_st(kk, o + nm + k, _sfma(-om2[k], q, _smul(-c2[k], qd)))",
        "_st(kk, o + nm + k, _smul(-om2[k], q))",
        KERNEL_TESTS,
        "bridge modal damping removed (numba kernel)",
    ),
    Mutant(
        "torch-damping",
        "physics/dynamics/_torch_kernel.py",
        "qdd = -2.0 * ze * om * qd - om * om * q",
        "qdd = -om * om * q",
        ("tests/physics/test_independent.py", "tests/physics/test_torch_backend.py"),
        "bridge modal damping removed (torch backend)",
    ),
    Mutant(
        "kernel-road-slope",
        "physics/dynamics/_kernel.py",
        "_sub(_add(wbd, _ld(vdroad, w)), ud),",
        "_sub(wbd, ud),",
        KERNEL_TESTS,
        "road-slope tyre term v dr/dx removed",
    ),
    Mutant(
        "hs20-equal-axle-loads",
        "physics/vehicles.py",
        'share = np.array(d["nominal_axle_load"]) / np.sum(d["nominal_axle_load"])',
        "share = np.full(3, 1.0 / 3.0)",
        VEHICLE_TESTS,
        "HS20 axle loads split equally",
    ),
    Mutant(
        "kernel-convective",
        "physics/dynamics/_kernel.py",
        "wbd = _fma(_ld(vdpsi, w * nm + k), q, _fma(ph, _ld(y, sb + nm + k), wbd))",
        "wbd = _fma(ph, _ld(y, sb + nm + k), wbd)",
        KERNEL_TESTS,
        "convective term v dw/dx of the deck velocity removed",
    ),
    Mutant(
        "displacement-residual",
        "physics/dynamics/crossing.py",
        "w -= self.tyre_force[:, i] * eval_line(lines, spec, xw[:, i])[:, 0]",
        "w -= 0.0 * self.tyre_force[:, i] * eval_line(lines, spec, xw[:, i])[:, 0]",
        ("tests/physics/test_dynamics.py",),
        "residual-flexibility correction of Crossing.displacement removed",
    ),
    Mutant(
        "road-track-mixing",
        "physics/road.py",
        "return c * first + np.sqrt(max(0.0, 1.0 - c * c)) * second",
        "return c * c * first + np.sqrt(max(0.0, 1.0 - c * c)) * second",
        ROAD_TESTS,
        "right track mixed with c^2 instead of c",
    ),
    # -- kernel ------------------------------------------------------------------------
    Mutant(
        "kernel-stress-residual",
        "physics/dynamics/_kernel.py",
        "_st(sig, d, _fnma(p_i, _ld(psi, w * ncol + nm + d), _ld(sig, d)))",
        "_st(sig, d, _ld(sig, d))",
        KERNEL_TESTS,
        "residual-flexibility correction of the detail stress removed",
    ),
    Mutant(
        "kernel-no-lift-off",
        "physics/dynamics/_kernel.py",
        "p_i = _clip0(p_i)",
        "p_i = p_i",
        KERNEL_TESTS,
        "tensile tyre forces allowed (no lift-off)",
    ),
    # -- vehicles ----------------------------------------------------------------------
    Mutant(
        "axle-roll-inertia",
        "physics/vehicles.py",
        "[(ma * half**2, self.e((roll_dof, 1.0)))]",
        "[(ma * half, self.e((roll_dof, 1.0)))]",
        VEHICLE_TESTS,
        "axle roll inertia m a instead of m a^2",
    ),
    Mutant(
        "trailer-pivot",
        "physics/vehicles.py",
        'return z5 + b.e((thr, -(x - geo["x_fifth_wheel"])), (phr, y))',
        'return z5 + b.e((thr, -(x - geo["x_trailer_cg"])), (phr, y))',
        VEHICLE_TESTS,
        "trailer pitches about its centre of gravity instead of the fifth wheel",
    ),
    Mutant(
        "two-axle-cg",
        "physics/vehicles.py",
        'x_cg = body_load[1] * d["wheelbase"] / np.sum(body_load)',
        'x_cg = body_load[0] * d["wheelbase"] / np.sum(body_load)',
        VEHICLE_TESTS,
        "two-axle body centre of gravity from the wrong axle's load",
    ),
    # -- road --------------------------------------------------------------------------
    Mutant(
        "road-psd-exponent",
        "physics/road.py",
        "return self.phi_n0 * (n / N0) ** -2.0",
        "return self.phi_n0 * (n / N0) ** -2.5",
        ROAD_TESTS,
        "roughness PSD exponent -2.5 instead of -2 (Eq. 4)",
    ),
    Mutant(
        "road-amplitude",
        "physics/road.py",
        "amp_of[key] = np.sqrt(2.0 * p.psd(n) * dn)",
        "amp_of[key] = np.sqrt(p.psd(n) * dn)",
        ROAD_TESTS,
        "harmonic amplitude sqrt(phi dn) instead of sqrt(2 phi dn) (Eq. 3)",
    ),
    Mutant(
        "road-antithetic-not-negated",
        "physics/road.py",
        "ph[anti] = -ph[anti]",
        "ph[anti] = ph[anti]",
        ("tests/physics/test_road_antithetic.py",),
        "an antithetic road is the plain road of its seed (spectrum rows not negated)",
    ),
    Mutant(
        "antithetic-partners-not-left-out",
        "surrogate/validation.py",
        "return None if plain.all() else plain",
        "return None",
        ("tests/surrogate/test_antithetic.py",),
        "point-level validation metrics use antithetic partner runs",
    ),
    Mutant(
        "bump-slope",
        "physics/road.py",
        "dr = np.where(inside, np.pi * self.height_m / self.length_m * np.sin(2 * np.pi * s), 0.0)",
        "dr = np.where(inside, 2 * np.pi * self.height_m / self.length_m * np.sin(2 * np.pi * s), 0.0)",
        ROAD_TESTS,
        "bump slope twice too steep",
    ),
    # -- modal -------------------------------------------------------------------------
    Mutant(
        "modal-damping-ratio",
        "physics/structure/modal.py",
        "zeta=np.full(keep, float(damping_ratio))",
        "zeta=np.full(keep, 0.5 * float(damping_ratio))",
        KERNEL_TESTS,
        "half the configured modal damping ratio",
    ),
    Mutant(
        "modal-residual-flexibility",
        "physics/structure/modal.py",
        "resid = static - full @ (stress_modal.T / lam[:, None])",
        "resid = static - full @ (stress_modal.T / (2.0 * lam[:, None]))",
        KERNEL_TESTS,
        "kept modes subtracted with half their static flexibility",
    ),
    # -- cycles ------------------------------------------------------------------------
    Mutant(
        "cycles-cutoff-fraction",
        "physics/fatigue/cycles.py",
        "cut = max(cutoff_mpa, cutoff_fraction * float(r.max()))",
        "cut = cutoff_mpa",
        CYCLE_TESTS,
        "cutoff_fraction ignored (library path)",
    ),
    Mutant(
        "rainflow-cutoff-fraction",
        "physics/fatigue/_rainflow.py",
        "cut = max(cutoff_mpa, cutoff_fraction * (x.max() - x.min()))",
        "cut = cutoff_mpa",
        CYCLE_TESTS,
        "cutoff_fraction ignored (compiled batch path)",
    ),
    Mutant(
        "cycles-full-policy",
        "physics/fatigue/cycles.py",
        "counts = np.where(half, 1.0, counts)",
        "counts = np.where(half, 0.5, counts)",
        CYCLE_TESTS,
        "half_cycles='full' counts residual half cycles as halves",
    ),
    # -- corrosion and fatigue strength --------------------------------------------------
    Mutant(
        "corrosion-coating-life",
        "physics/deterioration/corrosion.py",
        "te = np.clip(t - self.coating_life_years, 0.0, None)",
        "te = np.clip(t, 0.0, None)",
        DETERIORATION_TESTS,
        "corrosion starts at construction, ignoring the coating life",
    ),
    Mutant(
        "corrosion-ab-correlation",
        "physics/deterioration/corrosion.py",
        "z2 = rho_ln * z1 + np.sqrt(1 - rho_ln**2) * rng.standard_normal(n)",
        "z2 = rng.standard_normal(n)",
        DETERIORATION_TESTS,
        "A and B of the corrosion law drawn independently",
    ),
    Mutant(
        "sn-curve-slope",
        "physics/fatigue/strength.py",
        "return self.a_mpa3 / s**self.m",
        "return self.a_mpa3 / s ** (self.m + 1.0)",
        DETERIORATION_TESTS,
        "S-N curve N = A / S^(m+1)",
    ),
    Mutant(
        "strength-loss-time-constant",
        "physics/fatigue/strength.py",
        "return l_inf * (1 - np.exp(-t / tau))",
        "return l_inf * (1 - np.exp(-t / (2.0 * tau)))",
        DETERIORATION_TESTS,
        "continuous strength loss with twice its time constant",
    ),
    # -- run store ---------------------------------------------------------------------
    Mutant(
        "store-key-without-seed",
        "surrogate/store.py",
        '"s": int(seed),',
        '"s": 0,',
        STORE_TESTS,
        "run key ignores the seed (replicates collide)",
    ),
    Mutant(
        "store-overwrites-ok-runs",
        "surrogate/store.py",
        "WHERE runs.status != 'ok'",
        "WHERE 1",
        STORE_TESTS,
        "a stored successful run is overwritten",
    ),
    # -- reliability semantics that survived before tests/reliability/test_semantics.py --
    Mutant(
        "rel-penetration-block-end",
        "reliability/limit_state.py",
        "pen = self._penetration(x, lo.t_start[:nk])",
        "pen = self._penetration(x, lo.t_end[:nk])",
        SEMANTICS_TESTS,
        "a block's stress from the penetration at its end, not its start",
    ),
    Mutant(
        "rel-system-g-max",
        "reliability/limit_state.py",
        "return g if thick is None else torch.minimum(g, thick)",
        "return g if thick is None else torch.maximum(g, thick)",
        SEMANTICS_TESTS,
        "series system g = max(g_f, g_c) (both modes must fail)",
    ),
    Mutant(
        "rel-system-g-all-max",
        "reliability/limit_state.py",
        "return g if thick is None else np.minimum(g, thick)",
        "return g if thick is None else np.maximum(g, thick)",
        SEMANTICS_TESTS,
        "series system of every block (sampling) = max(g_f, g_c)",
    ),
    Mutant(
        "rel-mc-system-max",
        "reliability/life.py",
        "gs = gf if gc is None else np.minimum(gf, gc)",
        "gs = gf if gc is None else np.maximum(gf, gc)",
        SEMANTICS_TESTS,
        "Monte Carlo system failure when both modes fail",
    ),
    Mutant(
        "rel-mc-system-sum",
        "reliability/life.py",
        'fails["system"] = fails["system"] + (gs <= 0).sum(axis=0)',
        'fails["system"] = fails["system"] + (gf <= 0).sum(axis=0) + (gc <= 0).sum(axis=0)',
        SEMANTICS_TESTS,
        "Monte Carlo system pf = pf_f + pf_c (double-counts joint failures)",
    ),
    Mutant(
        "rel-form-system-max",
        "reliability/life.py",
        "pf = min(1.0, float(out.pf) + pf_c)",
        "pf = max(float(out.pf), pf_c)",
        SEMANTICS_TESTS,
        "FORM system pf = the larger mode, not the series bound",
    ),
    Mutant(
        "rel-chaboche-amplitude",
        "reliability/damage.py",
        "    sa = s_range_mpa / 2.0",
        "    sa = s_range_mpa",
        SEMANTICS_TESTS,
        "Chaboche alpha with sigma_a = S instead of S/2",
    ),
    Mutant(
        "kernel-one-group-lanes",
        "physics/dynamics/_kernel.py",
        "            lanes[ln] = order[min(ln, nb - 1)]",
        "            lanes[ln] = order[0]",
        ("tests/physics/test_kernel.py",),
        "a batch of one lane group integrates its first crossing in every lane",
    ),
    Mutant(
        "kernel-ignores-abort",
        "physics/dynamics/_kernel.py",
        "if n % ABORT_EVERY == 0 and abort[0] != 0:",
        "if n % ABORT_EVERY == 0 and abort[0] == 12345:",
        ("tests/physics/test_kernel.py", "tests/experiments/test_signals_env.py"),
        "the RK4 kernel never reads its abort flag (Ctrl-C waits for the call)",
    ),
    Mutant(
        "kernel-mixed-vehicles",
        "physics/dynamics/_kernel.py",
        "a = _fnma(_ld(cv, q), xd, _fnma(_ld(kv, q), x, a))",
        "a = _fnma(_ld(cv, q), xd, _fnma(_ld(cv, q), x, a))",
        ("tests/physics/test_kernel.py",),
        "a lane group of mixed vehicles applies its damping as stiffness (per-lane path)",
    ),
    Mutant(
        "kernel-schedule",
        "physics/dynamics/_kernel.py",
        "        t = np.argmin(load)",
        "        t = np.argmax(load)",
        ("tests/physics/test_kernel.py",),
        "the lane groups are dealt to the busiest thread (one thread does the batch)",
    ),
)


def _files(root: Path) -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=root,
        check=True,
        capture_output=True,
    ).stdout.decode()
    return [f for f in out.split("\0") if f and "__pycache__" not in f.split("/")]


def _copy(root: Path, dest: Path, files: list[str]) -> None:
    for f in files:
        src = root / f
        if not src.is_file():  # deleted in the working tree but still tracked
            continue
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest / f)


def _apply(dest: Path, m: Mutant) -> None:
    path = dest / m.file
    text = path.read_text()
    n = text.count(m.old)
    if n != 1:
        raise SystemExit(f"mutant {m.name}: snippet found {n} times in {m.file} (need exactly 1)")
    path.write_text(text.replace(m.old, m.new))


def check_list(root: Path = ROOT) -> None:
    """Every snippet occurs exactly once, every selected test file exists, names are unique."""
    names = [m.name for m in MUTANTS]
    if len(set(names)) != len(names):
        raise SystemExit("mutant names are not unique")
    for m in MUTANTS:
        n = (root / m.file).read_text().count(m.old)
        if n != 1:
            raise SystemExit(
                f"mutant {m.name}: snippet found {n} times in {m.file} (need exactly 1)"
            )
        missing = [t for t in m.tests if not (root / t.split("::")[0]).exists()]
        if missing:
            raise SystemExit(f"mutant {m.name}: test files {missing} do not exist")


def _run(m: Mutant | None, files: list[str], tests: list[str], timeout: float, python: str) -> dict:
    """Copy, mutate (``m`` None: the baseline), run ``tests`` with pytest -x in the copy."""
    with tempfile.TemporaryDirectory(prefix="bridgelife-mutant-") as tmp:
        dest = Path(tmp)
        _copy(ROOT, dest, files)
        if m is not None:
            _apply(dest, m)
        env = {
            **os.environ,
            "PYTHONPATH": str(dest),
            "NUMBA_CACHE_DIR": str(dest / ".numba_cache"),  # compile afresh in the copy
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        cmd = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(
                cmd, cwd=dest, env=env, capture_output=True, text=True, timeout=timeout
            )
            lines = (p.stdout + p.stderr).strip().splitlines()
            rc, tail = p.returncode, lines[-3:]
            tail += [ln.split(" - ")[0] for ln in lines if ln.startswith(("FAILED", "ERROR"))][:1]
        except subprocess.TimeoutExpired:
            rc, tail = -1, [f"timed out after {timeout:.0f} s"]
        return {"rc": rc, "tail": tail, "wall_s": time.perf_counter() - t0, "tests": tests}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="run the whole suite for every mutant")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="mutants run at the same time")
    ap.add_argument("--only", default="", help="comma-separated mutant names")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per mutant run")
    ap.add_argument("--python", default=sys.executable, help="interpreter that runs pytest")
    args = ap.parse_args(argv)
    try:
        check_list()
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    chosen = list(MUTANTS)
    if args.only:
        want = {s.strip() for s in args.only.split(",") if s.strip()}
        unknown = want - {m.name for m in MUTANTS}
        if unknown:
            print(f"unknown mutants {sorted(unknown)}", file=sys.stderr)
            return 2
        chosen = [m for m in MUTANTS if m.name in want]
    if args.list:
        for m in chosen:
            print(f"{m.name:28s} {m.file:28s} {m.what}")
        return 0
    files = _files(ROOT)
    mode = "whole suite" if args.full else "per-mutant test selection"
    print(f"{len(chosen)} mutants, {mode}, {args.jobs} at a time", flush=True)
    if not args.no_baseline:
        sel = ["tests"] if args.full else sorted({t for m in chosen for t in m.tests})
        base = _run(None, files, sel, args.timeout, args.python)
        if base["rc"] != 0:
            print("baseline (no mutation) fails; fix the suite first:", *base["tail"], sep="\n  ")
            return 1
        print(f"baseline passes ({base['wall_s']:.0f} s)", flush=True)

    def one(m):
        r = _run(m, files, ["tests"] if args.full else list(m.tests), args.timeout, args.python)
        status = "survived" if r["rc"] == 0 else "killed"
        by = next((t.split(" ", 1)[1] for t in r["tail"] if t.startswith(("FAILED", "ERROR"))), "")
        if r["rc"] == -1:
            by = r["tail"][0]
        print(f"{status:8s} {m.name:28s} {r['wall_s']:6.0f} s  {m.what}  {by}", flush=True)
        return m, status, by

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as ex:
        results = list(ex.map(one, chosen))
    killed = sum(s == "killed" for _, s, _ in results)
    print(f"\nmutation score: {killed}/{len(results)} killed")
    print("| mutant | file | bug | result | first failing test |\n|---|---|---|---|---|")
    for m, s, by in results:
        print(f"| {m.name} | {m.file} | {m.what} | {s} | {by} |")
    return 0 if killed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
