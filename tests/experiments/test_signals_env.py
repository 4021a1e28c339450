"""Ctrl-C at any moment, an unwritable HOME and package directory, strict JSON, atomic files."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.common import to_json
from experiments.outputs import write_atomic
from physics.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
QUICK = "experiments/configs/quick.toml"


def _start(args, env=None):
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=env or {**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _wait_for_numpy(pid: int, timeout_s: float = 30.0) -> None:
    """Until the child has begun importing numpy (its start-up imports, inside ``main``)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            if "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text():
                return
        except OSError:
            return
        time.sleep(0.005)


@pytest.mark.parametrize("delay_s", ["imports", 0.5, 1.5, 4.0])
def test_ctrl_c_at_any_moment_exits_130_with_one_line(delay_s):
    # "imports": while numpy, numba and the physics load; later: scenario, modal build,
    # integration (the interpreter's own boot, before any of our code, is out of reach)
    p = _start(["simulate", "--config", QUICK, "--batch", "5000", "--json", "--no-progress"])
    if delay_s == "imports":
        _wait_for_numpy(p.pid)
    else:
        time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err
    assert err.strip().splitlines() == ["bridgelife: interrupted"]
    assert out.strip() == "" or json.loads(out) is not None  # --json stays parseable


def test_strict_json_maps_non_finite_to_null():
    text = to_json({"daf": float("inf"), "x": [float("nan"), 1.0], "ok": 2.5})
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"daf": None, "x": [None, 1.0], "ok": 2.5}


def test_atomic_write_leaves_no_partial_or_temporary_file(tmp_path):
    target = tmp_path / "rows.csv"
    target.write_text("old")

    def full_disk(p):
        p.write_text("partial")
        raise OSError(28, "No space left on device")

    with pytest.raises(InputError, match="rows.csv.*No space left"):
        write_atomic(target, full_disk)
    assert target.read_text() == "old" and sorted(tmp_path.iterdir()) == [target]

    def interrupted(p):
        p.write_text("partial")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, interrupted)
    assert target.read_text() == "old" and sorted(tmp_path.iterdir()) == [target]


def test_csv_in_single_crossing_mode_and_plot_dir_writes_nothing_beside(tmp_path, capsys):
    csv = tmp_path / "one.csv"
    assert main(["simulate", "--config", QUICK, "--csv", str(csv), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    import pandas as pd

    row = pd.read_csv(csv)
    assert len(row) == 1 and row.s_re_mpa[0] == pytest.approx(out["s_re_mpa"], rel=1e-12)
    d = tmp_path / "figs"
    d.mkdir()
    assert main(["simulate", "--config", QUICK, "--plot", str(d)]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figs", "one.csv"]
    assert list(d.iterdir()) == []


@pytest.mark.slow
def test_kernel_works_with_unwritable_home_and_package_dir(tmp_path):
    # a copy of the package whose __pycache__ cannot be created (a file is in the way,
    # which stops root too) and a HOME that is not a directory: numba finds no cache
    # locator of its own, so physics must point it at a writable temporary directory
    pkg = tmp_path / "site"
    shutil.copytree(ROOT / "physics", pkg / "physics", ignore=shutil.ignore_patterns("__pycache__"))
    for d in [pkg / "physics", *(p for p in (pkg / "physics").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a directory")
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env.update(
        HOME="/dev/null",
        PYTHONPATH=str(pkg),
        PYTHONDONTWRITEBYTECODE="1",
        TMPDIR=str(tmp_path),
    )
    code = (
        "import physics, os\n"
        "b = physics.Beam(span=20.0, EI=1e10, mass_per_length=1e4, n_elements=8, min_modes=3)\n"
        "c = physics.simulate(b, physics.MovingForce(1e5), physics.RoadProfile.flat(), 20.0)\n"
        "print(c.peak_stress[0] > 0, os.environ['NUMBA_CACHE_DIR'])\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr[-2000:]
    ok, cache = r.stdout.split()
    assert ok == "True" and Path(cache).parent == tmp_path and any(Path(cache).rglob("*.nbi"))


def _kernel_running(pid: int, timeout_s: float = 60.0) -> None:
    """Until the child spends CPU in more than one thread (the parallel RK4 kernel runs)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            n = int(Path(f"/proc/{pid}/status").read_text().split("Threads:")[1].split()[0])
            if n > 2 and "numba" in Path(f"/proc/{pid}/maps").read_text():
                time.sleep(4.0)  # past the modal build, inside the ~10 s kernel call
                return
        except (OSError, IndexError):
            return
        time.sleep(0.05)


@pytest.mark.slow
def test_ctrl_c_inside_one_long_compiled_call_ends_within_seconds():
    # 16 crossings at 0.012 m/s: ~1.5e6 RK4 steps each in one kernel call (~17 s here); the
    # signal handler cannot run until the call returns, so the watchdog raises the kernel's
    # abort flag: it returns within a few dozen steps and the command unwinds as usual
    p = _start(
        ["simulate", "--config", QUICK, "--speed", "0.012", "--batch", "16", "--chunk", "16",
         "--no-progress", "--json"]
    )  # fmt: skip
    _kernel_running(p.pid)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    waited = time.monotonic() - t0
    assert p.returncode == 130, (p.returncode, err)
    assert err == "bridgelife: interrupted\n" and out == ""
    # unwound in ~0.02 s; without the flag the watchdog's forced exit comes after STUCK_S
    from experiments._interrupt import STUCK_S

    assert waited < min(3.0, STUCK_S - 1.0), waited


def test_a_crawling_truck_is_refused_with_an_estimate():
    rc = main(["simulate", "--config", QUICK, "--speed", "0.001"])
    assert rc == 2


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_outputs_get_the_umask_permissions_new_and_replaced(tmp_path, umask):
    old = os.umask(umask)
    try:
        p = tmp_path / "a.csv"
        write_atomic(p, lambda t: t.write_text("x\n"))
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask
        p.chmod(0o600)  # replaced: it keeps its mode, as `>` and cp do (a private file stays
        write_atomic(p, lambda t: t.write_text("y\n"))  # private; it was widened to the umask's)
        assert p.stat().st_mode & 0o777 == 0o600 and p.read_text() == "y\n"
    finally:
        os.umask(old)


def test_unreachable_dask_scheduler_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import surrogate._pools

    monkeypatch.setattr(surrogate._pools, "CONNECT_TIMEOUT_S", 1)
    args = ["doe", "--config", QUICK, "--store", str(tmp_path / "s.sqlite"), "--n", "2"]
    rc = main([*args, "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    out, err = capsys.readouterr()
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("bridgelife: error: cannot reach Dask scheduler tcp://127.0.0.1:1: ")
    assert out == ""


def test_a_forced_exit_removes_the_temporary_files(tmp_path):
    # the watchdog's os._exit skips every finally: write_atomic's temporary files go first
    tmp = tmp_path / ".a.png.x.png"
    tmp.write_text("partial")
    code = (
        "from experiments import _interrupt as i; "
        f"i.TEMPORARY_FILES.add({str(tmp)!r}); i._exit_now()"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 130 and r.stderr == "bridgelife: interrupted\n"
    assert not tmp.exists()


def test_ctrl_c_inside_a_callback_is_not_lost_nor_a_traceback(monkeypatch, capsys):
    """Python only reports ("Exception ignored in ...", a traceback) a KeyboardInterrupt
    raised in a destructor or a ctypes callback (numba's cache callback, when Ctrl-C lands
    while a kernel loads): the command then went on and could end 0. It must say the one
    line and return 130."""
    import gc

    from experiments import _interrupt, cli

    monkeypatch.setattr(_interrupt, "GRACE_S", 1e6)  # no forced exit of the test process

    class Loads:
        def __del__(self):
            signal.raise_signal(signal.SIGINT)  # the handler runs in here: raises here
            sum(range(10))

    def command(argv):
        Loads()
        gc.collect()
        return 0

    monkeypatch.setattr(cli, "_main", command)
    assert main([]) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["bridgelife: interrupted"], err


def test_watchdog_survives_a_half_imported_solver(monkeypatch):
    # Ctrl-C during start-up: physics.dynamics.solver may sit in sys.modules half-imported,
    # without interrupt_kernels yet; the watchdog thread must not die with a traceback,
    # and a loaded solver's function is called (and its failure contained)
    import types

    from experiments import _interrupt

    half = types.ModuleType("half")
    monkeypatch.setitem(sys.modules, "physics.dynamics.solver", half)
    assert _interrupt._call_solver("interrupt_kernels") is None  # no AttributeError
    calls = []
    half.interrupt_kernels = lambda: calls.append("up")
    _interrupt._call_solver("interrupt_kernels")
    assert calls == ["up"]

    def broken():
        calls.append("broken")
        raise RuntimeError("half-initialised")

    half.clear_kernel_interrupt = broken
    _interrupt._call_solver("clear_kernel_interrupt")  # contained, not raised
    assert calls == ["up", "broken"]
