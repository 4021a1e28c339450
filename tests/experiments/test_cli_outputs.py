"""CLI leftovers: per-action help of ``doe``, validation before the store exists, and
atomic ``doe export`` / ``life`` outputs (a failed write leaves the old file and no
temporary file)."""

import errno

import pandas as pd
import pytest

from experiments.cli import main

QUICK = "experiments/configs/quick.toml"


@pytest.mark.parametrize(
    "action, has, lacks",
    [
        ("status", ["--store", "--config", "--json"], ["--workers", "--n", "--parquet", "--csv"]),
        ("export", ["--store", "--parquet", "--csv", "--json"], ["--workers", "--n", "--config"]),
        ("run", ["--workers", "--n", "--store", "--seed"], ["--parquet", "--csv"]),
    ],
)
def test_each_doe_action_has_its_own_help(capsys, action, has, lacks):
    assert main(["doe", action, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: bridgelife doe {action} ")
    for opt in has:
        assert opt in out, (opt, out)
    for opt in lacks:
        assert opt not in out, (opt, out)


def test_doe_help_without_action_is_the_whole_help(capsys):
    assert main(["doe", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: bridgelife doe [")
    for opt in ("--workers", "--parquet", "--csv", "--store", "{run,status,export}"):
        assert opt in out


@pytest.mark.parametrize(
    "opts, msg",
    [
        (["--workers", "0"], "--workers must be >= 1, got 0"),
        (["--workers", "-2"], "--workers must be >= 1, got -2"),
        (["--n", "0"], "--n must be >= 1, got 0"),
        (["--replicates", "0"], "--replicates must be >= 1, got 0"),
        (["--chunk", "0"], "--chunk must be >= 1, got 0"),
        (["--augment", "-1"], "--augment must be >= 0, got -1"),
    ],
)
def test_doe_run_refuses_bad_counts_before_creating_the_store(tmp_path, capsys, opts, msg):
    store = tmp_path / "r.sqlite"
    assert main(["doe", "--config", QUICK, "--store", str(store), *opts]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err
    assert not store.exists() and list(tmp_path.iterdir()) == []


def _failing(method_name, monkeypatch):
    """Make DataFrame.<method_name> write a partial file, then fail as a full disk would."""

    def broken(self, path, *a, **k):
        with open(path, "w") as f:
            f.write("partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, method_name, broken)


def _only(tmp_path, *names):
    """No file in ``tmp_path`` beside ``names`` (and SQLite's -wal/-shm files)."""
    left = sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(("-wal", "-shm")))
    return left == sorted(names)


@pytest.fixture
def store(tmp_path):
    s = tmp_path / "r.sqlite"
    assert main(["doe", "--config", QUICK, "--store", str(s), "--n", "2", "--replicates", "1",
                 "--no-progress"]) == 0
    return s


@pytest.mark.parametrize("opt, suffix, method", [("--csv", ".csv", "to_csv"),
                                                 ("--parquet", ".parquet", "to_parquet")])
def test_doe_export_writes_atomically(tmp_path, capsys, monkeypatch, store, opt, suffix, method):
    out = tmp_path / f"runs{suffix}"
    assert main(["doe", "export", "--store", str(store), opt, str(out)]) == 0
    assert len(getattr(pd, "read_" + method[3:])(out)) == 2
    out.write_text("old")
    capsys.readouterr()
    _failing(method, monkeypatch)
    assert main(["doe", "export", "--store", str(store), opt, str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert out.read_text() == "old"
    assert _only(tmp_path, "r.sqlite", out.name)


def _fake_curve():
    curve = pd.DataFrame({
        "year": [10.0, 20.0], "beta": [4.0, 3.0], "pf": [3e-5, 1e-3],
        "beta_fatigue": [4.0, 3.0], "beta_corrosion": [9.0, 8.0], "converged": [True, True],
        "n_outside_box": [0, 0], "mean_damage": [0.1, 0.2], "n_calls": [5, 5],
        "method": ["form", "form"],
    })
    curve.attrs.update(life_years=20.0, section_loss_life_years=None, system_life_years=20.0,
                       governing="fatigue", n_outside_box=0, target_beta=3.5, wall_time_s=0.1)
    return curve


@pytest.mark.parametrize("opt, name", [("--csv", "beta.csv"), ("--plot", "beta.png")])
def test_life_outputs_are_written_atomically(tmp_path, capsys, monkeypatch, opt, name):
    import matplotlib.figure

    import reliability.life

    monkeypatch.setattr(reliability.life, "life_curve", lambda *a, **k: _fake_curve())
    out = tmp_path / name
    assert main(["life", "--config", QUICK, opt, str(out)]) == 0
    assert out.stat().st_size > 50
    if opt == "--csv":
        assert list(pd.read_csv(out)["beta"]) == [4.0, 3.0]
    out.write_text("old")
    capsys.readouterr()
    if opt == "--csv":
        _failing("to_csv", monkeypatch)
    else:
        def broken(self, path, *a, **k):
            with open(path, "w") as f:
                f.write("partial")
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    assert main(["life", "--config", QUICK, opt, str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert out.read_text() == "old"
    assert _only(tmp_path, name)
