"""DOE processes: workers die with a killed parent, concurrent DOEs share a store, failures."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import physics
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace
from surrogate.evaluate import evaluate_runs
from surrogate.runner import run_doe
from surrogate.store import RunStore
from surrogate.version import physics_model_version

from .conftest import QUICK

EXE = [sys.executable, "-m", "experiments.cli"]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _doe_args(store, n=32, replicates=2, *extra):
    return [*EXE, "doe", "--config", str(QUICK), "--n", str(n), "--replicates",
            str(replicates), "--chunk", "2", "--seed", "3", "--no-progress", "--json",
            "--store", str(store), *extra]  # fmt: skip


def _wait_for_runs(path, n, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            with RunStore(path, readonly=True) as st:
                if st.counts()["ok"] >= n:
                    return
        except physics.InputError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"the DOE stored fewer than {n} runs in {timeout} s")


def _alive(pids):
    import psutil

    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.slow
def test_sigkill_of_the_doe_kills_its_workers_and_its_claims_do_not_block(tmp_path):
    import psutil

    store = tmp_path / "k.sqlite"
    p = subprocess.Popen(_doe_args(store, 64, 2, "--workers", "2"), env=ENV,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    children = []
    try:
        _wait_for_runs(store, 4, p)
        children = [c.pid for c in psutil.Process(p.pid).children(recursive=True)]
        assert len(children) >= 2  # the two workers (and the resource tracker)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        deadline = time.time() + 20
        while _alive(children) and time.time() < deadline:
            time.sleep(0.1)
        assert _alive(children) == [], "workers outlived their killed parent"
    finally:
        for pid in _alive(children):  # only the processes this test started
            os.kill(pid, signal.SIGKILL)
    with RunStore(store, readonly=True) as st:
        partial, claims = st.counts()["ok"], st.claims()
    assert 4 <= partial < 128
    assert claims and all(f":{p.pid}:" in owner for _, owner, _ in claims)  # left by the dead DOE
    t0 = time.time()
    r = subprocess.run(_doe_args(store, 64, 2), env=ENV, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # the dead DOE's claims lapse at once (its pid is gone), not after the 600 s lease
    assert out["run_now"] == 128 - partial and time.time() - t0 < 300
    with RunStore(store, readonly=True) as st:
        assert st.counts() == {"ok": 128, "failed": 0} and st.claims() == []


@pytest.mark.slow
def test_two_concurrent_does_compute_each_run_once(tmp_path):
    store, ref = tmp_path / "shared.sqlite", tmp_path / "ref.sqlite"
    procs = [
        subprocess.Popen(
            _doe_args(store), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )  # fmt: skip
        for _ in range(2)
    ]
    outs = []
    for p in procs:
        o, e = p.communicate(timeout=600)
        assert p.returncode == 0, e
        outs.append(json.loads(o))
    run_now = [o["run_now"] for o in outs]
    print("runs computed by the two DOEs:", run_now, "waited for:",
          [o["run_by_others"] for o in outs])  # fmt: skip
    assert sum(run_now) == 64  # each of the 64 runs computed once, not 2 x 64
    for o in outs:
        assert o["design_ok"] == 64
        assert o["already_stored"] + o["run_now"] + o["run_by_others"] == 64
    subprocess.run(_doe_args(ref), env=ENV, check=True, capture_output=True)
    with RunStore(store, readonly=True) as a, RunStore(ref, readonly=True) as b:
        assert a.integrity_check() == "ok" and a.claims() == []
        da, db = (s.to_frame().sort_values("key").reset_index(drop=True) for s in (a, b))
    assert len(da) == 64 and da.key.is_unique and list(da.key) == list(db.key)
    cols = ["s_re_mpa", "n_cycles", "peak_stress_mpa", "daf"]
    np.testing.assert_allclose(da[cols], db[cols], rtol=1e-12)


def _thin_out_scenario(tmp_path):
    """The quick scenario with penetrations that consume the web (every run fails)."""
    text = QUICK.read_text().replace(
        "penetration_range_um = [0.0, 5500.0]", "penetration_range_um = [20000.0, 30000.0]"
    )
    assert "20000.0" in text
    path = tmp_path / "thin.toml"
    path.write_text(text)
    return path


def test_doe_whose_every_run_failed_says_why(tmp_path):
    path = _thin_out_scenario(tmp_path)
    sc = physics.load_scenario(path)
    space = DesignSpace.from_scenario(sc, DoeConfig.from_scenario(sc))
    with RunStore(tmp_path / "f.sqlite", physics_model_version(sc)) as st:
        rep = run_doe(sc, space.design(4, 1, seed=1), st, names=space.names, progress=False)
    assert (rep.n_run, rep.n_failed, rep.n_ok) == (4, 4, 0) and rep.all_failed
    assert "corroded to" in rep.first_error and "below the minimum" in rep.first_error
    r = subprocess.run([*EXE, "doe", "--config", str(path), "--n", "4", "--replicates", "1",
                        "--json", "--no-progress", "--store", str(tmp_path / "g.sqlite")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert (
        "all 4 runs of the DOE failed; first error:" in lines[0] and "below the minimum" in lines[0]
    )
    assert json.loads(r.stdout)["failed_now"] == 4


def test_one_bad_run_fails_alone_and_the_doe_succeeds(quick, quick_space, tmp_path):
    design = quick_space.design(3, 1, seed=2)
    design["penetration_um"] = 0.0  # one corrosion state: one batched physics call
    design.loc[1, "speed_mps"] = -5.0
    with RunStore(tmp_path / "p.sqlite", physics_model_version(quick)) as st:
        rep = run_doe(quick, design, st, names=quick_space.names, progress=False)
        df = st.to_frame(include_failed=True).set_index("point_id")
    assert (rep.n_run, rep.n_failed, rep.n_ok, rep.all_failed) == (3, 1, 2, False)
    assert list(df.status.sort_index()) == ["ok", "failed", "ok"]
    assert "speed" in df.error[1]
    # the good runs of that chunk equal their runs alone
    runs = [{"inputs": {k: design.loc[i, k] for k in quick_space.names},
             "seed": int(design.seed[i])} for i in (0, 2)]  # fmt: skip
    alone = [evaluate_runs(quick, [r])[0]["outputs"]["s_re_mpa"] for r in runs]
    np.testing.assert_allclose(df.s_re_mpa[[0, 2]], alone, rtol=1e-12)
