"""The DOE runner: results, resume after SIGKILL, local pool and Dask give the same table."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from surrogate.runner import run_doe
from surrogate.store import RunStore
from surrogate.version import physics_model_version

from .conftest import QUICK

OUT = ["s_re_mpa", "n_cycles", "peak_stress_mpa", "daf"]


def _table(path):
    with RunStore(path, readonly=True) as st:
        df = st.to_frame()
    return df.sort_values("key").reset_index(drop=True)


def _run(quick, space, path, design, **kw):
    with RunStore(path, physics_model_version(quick)) as st:
        return run_doe(quick, design, st, names=space.names, progress=False, **kw)


def test_runs_match_direct_physics_and_cost_nothing_again(quick, quick_space, tmp_path):
    import physics
    from physics.deterioration.schedule import corroded_bridge

    design = quick_space.design(6, 2, seed=1)
    rep = _run(quick, quick_space, tmp_path / "a.sqlite", design, chunk_size=5)
    assert (rep.n_run, rep.n_failed) == (12, 0)
    again = _run(quick, quick_space, tmp_path / "a.sqlite", design, chunk_size=5)
    assert (again.n_cached, again.n_run) == (12, 0)
    df = _table(tmp_path / "a.sqlite").set_index(["point_id", "replicate"])
    row = design.iloc[3]
    pen = row.penetration_um * 1e-6
    faces = quick.deterioration.corrosion.faces
    bridge = corroded_bridge(quick.build_bridge(), {p: pen * n for p, n in faces.items()})
    c = physics.simulate(
        bridge,
        quick.vehicle.build(row.vehicle),
        physics.RoadProfile(phi_n0=float(np.exp(row.log_phi_n0)), seed=int(row.seed)),
        row.speed_mps,
        options=quick.simulation.solver,
        cycle_options=quick.cycles,
    )
    got = df.loc[(row.point_id, row.replicate)]
    np.testing.assert_allclose(
        [got.s_re_mpa, got.n_cycles, got.daf], [c.s_re, c.n_cycles, c.daf[0]], rtol=1e-12
    )


def test_two_workers_equal_one(quick, quick_space, tmp_path):
    design = quick_space.design(8, 2, seed=2)
    _run(quick, quick_space, tmp_path / "one.sqlite", design, workers=1, chunk_size=4)
    _run(quick, quick_space, tmp_path / "two.sqlite", design, workers=2, chunk_size=4)
    a, b = _table(tmp_path / "one.sqlite"), _table(tmp_path / "two.sqlite")
    assert list(a.key) == list(b.key)
    np.testing.assert_allclose(a[OUT], b[OUT], rtol=1e-12)


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_uninterrupted_table(quick, quick_space, tmp_path):
    args = [
        "doe",
        "--config",
        str(QUICK),
        "--n",
        "64",
        "--replicates",
        "2",
        "--chunk",
        "2",
        "--seed",
        "9",
        "--no-progress",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    exe = [sys.executable, "-m", "experiments.cli"]
    full = tmp_path / "full.sqlite"
    subprocess.run([*exe, *args, "--store", str(full)], check=True, env=env, capture_output=True)
    killed = tmp_path / "killed.sqlite"
    p = subprocess.Popen(
        [*exe, *args, "--store", str(killed)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    n = 0
    while time.time() < deadline and p.poll() is None:
        if killed.exists():
            try:
                with RunStore(killed, readonly=True) as st:
                    n = st.counts()["ok"]
            except Exception:
                n = 0
            if n >= 6:
                break
        time.sleep(0.02)
    assert p.poll() is None, "the DOE finished before it could be killed"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    with RunStore(killed, readonly=True) as st:
        partial = st.counts()["ok"]
    assert 6 <= partial < 128
    subprocess.run([*exe, *args, "--store", str(killed)], check=True, env=env, capture_output=True)
    a, b = _table(full), _table(killed)
    assert len(a) == len(b) == 128 and a.key.is_unique and b.key.is_unique
    assert list(a.key) == list(b.key)
    pd.testing.assert_frame_equal(a[["key", "seed", *OUT]], b[["key", "seed", *OUT]])


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_results(quick, quick_space, tmp_path):
    from distributed import LocalCluster

    design = quick_space.design(6, 2, seed=4)
    _run(quick, quick_space, tmp_path / "local.sqlite", design, chunk_size=3)
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        protocol="tcp",
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        rep = _run(
            quick,
            quick_space,
            tmp_path / "dask.sqlite",
            design,
            chunk_size=3,
            scheduler=cluster.scheduler_address,
        )
    assert rep.n_run == 12
    a, b = _table(tmp_path / "local.sqlite"), _table(tmp_path / "dask.sqlite")
    assert list(a.key) == list(b.key)
    np.testing.assert_allclose(a[OUT], b[OUT], rtol=1e-12)


def test_bad_runner_inputs(quick, quick_space, tmp_path):
    import physics

    design = quick_space.design(2, 1, seed=1)
    with pytest.raises(physics.InputError, match="workers must be >= 1"):
        _run(quick, quick_space, tmp_path / "x.sqlite", design, workers=0)


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_what_finished(tmp_path):
    store = tmp_path / "c.sqlite"
    args = [
        sys.executable,
        "-m",
        "experiments.cli",
        "doe",
        "--config",
        str(QUICK),
        "--n",
        "64",
        "--json",
        "--replicates",
        "2",
        "--chunk",
        "2",
        "--no-progress",
        "--store",
        str(store),
    ]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and p.poll() is None:
        try:
            with RunStore(store, readonly=True) as st:
                if st.counts()["ok"] >= 4:
                    break
        except Exception:
            pass
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    # one line on stderr (no second log line), nothing on stdout (--json stays parseable)
    assert out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("bridgelife: interrupted")
    # Normally the DOE unwinds and says what it kept ("interrupted: N finished runs ...")
    # and releases its claims. Twice on CI's loaded 2-core machine (never here in 30 tries)
    # the process was ended by the watchdog or the clean-up deadline instead (the plain
    # line); then the claims stay, held by a dead process, and lapse at once for the rerun.
    clean = err.startswith("bridgelife: interrupted: ")
    with RunStore(store, readonly=True) as st:
        kept = st.counts()["ok"]
        assert 4 <= kept < 128  # kept what finished, and did stop
        assert st.integrity_check() == "ok"
        if clean:
            assert st.claims() == []  # an interrupted DOE releases what it had claimed
    if not clean:  # the rerun takes over the dead process's claims and completes
        rc = subprocess.run(args, capture_output=True, text=True, timeout=120).returncode
        assert rc == 0
        with RunStore(store, readonly=True) as st:
            assert st.counts()["ok"] == 128 and st.claims() == []


def test_an_interrupted_validation_doe_raises_instead_of_returning_part(quick, tmp_path):
    """Ctrl-C in the validation DOE (``train``, ``report``) must not hand on the runs that
    happened to finish: run_doe reports it, and whoever uses the store then re-raises."""
    import physics.dynamics
    from surrogate.runner import run_validation_doe

    physics.dynamics.interrupt_kernels()  # as the SIGINT watchdog does: the kernel stops
    try:
        with pytest.raises(KeyboardInterrupt):
            run_validation_doe(quick, tmp_path / "v.sqlite")
    finally:
        physics.dynamics.clear_kernel_interrupt()


def test_an_interrupted_doe_report_re_raises(quick, quick_space, tmp_path):
    import physics.dynamics

    physics.dynamics.interrupt_kernels()
    try:
        rep = _run(quick, quick_space, tmp_path / "a.sqlite", quick_space.design(2, 1, seed=1))
    finally:
        physics.dynamics.clear_kernel_interrupt()
    assert rep.interrupted and rep.n_run == 0
    with pytest.raises(KeyboardInterrupt):
        rep.raise_if_interrupted()
    _run(quick, quick_space, tmp_path / "b.sqlite", quick_space.design(2, 1, seed=1)) \
        .raise_if_interrupted()  # not interrupted: nothing


def test_validation_doe_returns_only_its_own_runs(quick, tmp_path):
    """A validation store kept from a larger DOE (or another seed) holds more runs than the
    design asks for: only the design's are handed on, the rest stay stored."""
    import dataclasses

    from surrogate.runner import run_validation_doe
    from surrogate.surrogate_config import SurrogateConfig

    cfg = dataclasses.replace(
        SurrogateConfig.from_scenario(quick), validation_points=4, validation_replicates=2
    )
    path = tmp_path / "v.sqlite"
    big = run_validation_doe(quick, path, config=cfg)
    small = run_validation_doe(quick, path, config=dataclasses.replace(cfg, validation_points=2))
    other = run_validation_doe(
        quick, path, config=dataclasses.replace(cfg, validation_points=2, validation_seed=77)
    )
    assert len(big) == 8 and len(small) == 4 and len(other) == 4
    # Sobol' prefixes: the 2-point DOE is the first 2 points of the 4-point one
    assert set(small["key"]) < set(big["key"])
    assert not set(other["key"]) & set(big["key"])
    with RunStore(path, readonly=True) as st:
        assert st.counts()["ok"] == 12
