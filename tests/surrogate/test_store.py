"""Run store: keys, durability, version safety, bad files, concurrent writers."""

import multiprocessing as mp
import os
import stat
from pathlib import Path

import pandas as pd
import pytest

import physics
from surrogate.store import RunStore, run_key


def _put(st, i, value=1.0):
    inputs = {"speed_mps": float(i), "vehicle": "hs20"}
    st.put(
        run_key(inputs, i, st.model_version),
        inputs=inputs,
        seed=i,
        outputs={"s_re_mpa": value},
        point_id=i,
        replicate=0,
    )


def test_put_is_idempotent_and_exports(tmp_path):
    with RunStore(tmp_path / "r.sqlite", "v1") as st:
        for i in range(5):
            _put(st, i)
        _put(st, 2, value=99.0)  # a stored successful run is never replaced
        df = st.to_frame()
        assert len(df) == 5 and df.set_index("point_id").s_re_mpa[2] == 1.0
        assert st.export_parquet(tmp_path / "r.parquet") == 5
    back = pd.read_parquet(tmp_path / "r.parquet")
    assert list(back.speed_mps) == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_failed_runs_are_retried(tmp_path):
    with RunStore(tmp_path / "r.sqlite", "v1") as st:
        inputs = {"x": 1.0}
        k = run_key(inputs, 0, "v1")
        st.put(k, inputs=inputs, seed=0, outputs=None, status="failed", error="boom")
        assert k not in st.done_keys() and st.counts() == {"ok": 0, "failed": 1}
        st.put(k, inputs=inputs, seed=0, outputs={"y": 2.0})
        assert k in st.done_keys() and st.counts() == {"ok": 1, "failed": 0}


def test_key_depends_on_inputs_seed_and_version():
    a = run_key({"s": 20.0}, 1, "v1")
    assert a == run_key({"s": 20.0 + 1e-15}, 1, "v1")
    assert (
        len(
            {
                a,
                run_key({"s": 20.1}, 1, "v1"),
                run_key({"s": 20.0}, 2, "v1"),
                run_key({"s": 20.0}, 1, "v2"),
            }
        )
        == 4
    )


def test_refuses_other_model_version(tmp_path):
    with RunStore(tmp_path / "r.sqlite", "v1") as st:
        _put(st, 1)
    with pytest.raises(physics.InputError, match="model version v1.*version v2.*must not mix"):
        RunStore(tmp_path / "r.sqlite", "v2")
    with RunStore(tmp_path / "r.sqlite", "v1") as st:
        assert st.counts()["ok"] == 1


def test_corrupted_file_is_refused_and_untouched(tmp_path):
    f = tmp_path / "junk.sqlite"
    f.write_bytes(b"this is not a database, it is a shopping list" * 50)
    before = f.read_bytes()
    with pytest.raises(physics.InputError, match="not a BridgeLife run store"):
        RunStore(f, "v1")
    assert f.read_bytes() == before


def test_read_only_store(tmp_path):
    f = tmp_path / "r.sqlite"
    with RunStore(f, "v1") as st:
        _put(st, 1)
    os.chmod(f, stat.S_IRUSR | stat.S_IRGRP)
    before = f.read_bytes()
    try:
        with RunStore(f, "v1") as st:
            assert st.readonly and st.counts()["ok"] == 1
            with pytest.raises(physics.InputError, match="read-only"):
                _put(st, 2)
        assert f.read_bytes() == before  # not even tidied by a writable connection (root)
    finally:
        os.chmod(f, stat.S_IRUSR | stat.S_IWUSR)


def _writer(path, start, n):
    with RunStore(path, "v1") as st:
        for i in range(start, start + n):
            _put(st, i)


def test_concurrent_writers_do_not_corrupt(tmp_path):
    f = tmp_path / "r.sqlite"
    RunStore(f, "v1").close()
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(f), s, 150)) for s in (0, 100)]  # overlap
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    with RunStore(f, "v1") as st:
        df = st.to_frame()
        assert len(df) == 250 and df.key.is_unique
        assert st._con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_read_only_open_leaves_no_wal_files(tmp_path):
    p = tmp_path / "s.sqlite"
    with RunStore(p, "v1"):
        pass
    with RunStore(p, readonly=True) as st:
        assert st.counts()["ok"] == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.sqlite"]
    writer = RunStore(p, "v1")  # while another connection is open, they stay (they are its)
    with RunStore(p, readonly=True) as st:
        st.counts()
    assert Path(f"{p}-wal").exists()
    writer.close()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.sqlite"]
