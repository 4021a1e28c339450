"""Bad input to ``bridgelife report`` is refused before any work, in one line, exit 2."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.report.config import ReportConfig
from physics.errors import ConfigError

QUICK = Path(__file__).parents[2] / "experiments" / "configs" / "quick.toml"


@pytest.mark.parametrize(
    ("table", "word"),
    [
        ({"late_renovation_iri_m_km": math.inf}, "late_renovation_iri_m_km"),
        ({"late_renovation_iri_m_km": math.nan}, "late_renovation_iri_m_km"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**63}, "seed"),
        ({"sobol_n": 10**11}, "sobol_n"),
        ({"speed_classes": []}, "speed_classes"),
        ({"life_road_classes": []}, "life_road_classes"),
        ({"environments": []}, "environments"),
    ],
)
def test_bad_report_table_names_the_key(table, word):
    with pytest.raises(ConfigError, match=word):
        ReportConfig.from_table(table)


def test_largest_values_still_accepted():
    from experiments.report.config import SOBOL_N_MAX

    cfg = ReportConfig.from_table({"sobol_n": SOBOL_N_MAX, "seed": 2**63 - 1})
    assert cfg.sobol_n == SOBOL_N_MAX


def _run(out: Path, capsys) -> tuple[int, str]:
    rc = main(["report", "--config", str(QUICK), "--out", str(out), "--no-progress"])
    return rc, capsys.readouterr().err


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("mine")
    rc, err = _run(f, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and str(f) in err and "not a folder" in err
    assert f.read_text() == "mine"


@pytest.mark.parametrize("name", ["report.html", "report.md", "summary.json", "model.pt"])
def test_foreign_report_file_refused_before_work(tmp_path, capsys, name):
    foreign = tmp_path / name
    foreign.write_bytes(b"<html>my own page</html>\n")
    rc, err = _run(tmp_path, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and name in err and "untouched" in err
    assert foreign.read_bytes() == b"<html>my own page</html>\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no work done


OWN = {
    "report.html": "<p class='meta'>Scenario x; generated 2026 by bridgelife report; "
    "physics model version 1.</p>",
    "report.md": "# t\n\n*Scenario x; generated y by bridgelife report;*",
    "summary.json": '{"scenario": "x", "generated_utc": "y"}',
    "model.pt": "PK\x03\x04 archive/data.pkl format bridgelife-stress-surrogate/1 by bridgelife report",
}


@pytest.mark.parametrize("name", sorted(OWN))
def test_own_report_files_are_recognised(tmp_path, name):
    from experiments.report.pipeline import _prepare_out
    from physics.errors import InputError

    own = tmp_path / "own"
    own.mkdir()
    (own / name).write_text(OWN[name])
    assert _prepare_out(own) is None  # a rerun may replace its own report ...
    assert (own / name).read_text() == OWN[name]  # ... and preparing it touches nothing
    # the same file without bridgelife's mark is foreign: refused, named
    other = tmp_path / "other"
    other.mkdir()
    text = OWN[name].replace("by bridgelife report", "by hand").replace("generated_utc", "date")
    text = text.replace("bridgelife-stress-surrogate", "my-network")
    (other / name).write_text(text)
    with pytest.raises(InputError, match=name):
        _prepare_out(other)
    assert (other / name).read_text() == text


def test_unwritable_out(tmp_path, capsys, monkeypatch):
    import os

    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if Path(p) == tmp_path else real(p, m))
    rc, err = _run(tmp_path, capsys)
    assert rc == 2 and err.count("\n") == 1 and "not writable" in err


def test_seed_option_reaches_the_pipeline(tmp_path, monkeypatch):
    # --seed overrides [report] seed; without it the scenario's seed stands (None)
    import experiments.report.pipeline as pipeline

    seen = []

    def fake(config, out, **kw):
        seen.append(kw.get("seed"))
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "run_report", fake)
    for argv in (["report", "--out", str(tmp_path / "a"), "--seed", "7"],
                 ["report", "--out", str(tmp_path / "b")]):
        with pytest.raises(SystemExit):
            main(argv)
    assert seen == [7, None]


@pytest.mark.parametrize("name", ["model.pt", "report.html"])
def test_a_fifo_in_place_of_a_report_file_is_refused_without_blocking(tmp_path, name):
    # opening a named pipe to look for the mark waited for a writer: the report hung
    import os
    import threading

    from experiments.report.pipeline import _prepare_out
    from physics.errors import InputError

    fifo = tmp_path / name
    os.mkfifo(fifo)
    seen = []

    def prepare():
        try:
            _prepare_out(tmp_path)
        except InputError as e:
            seen.append(str(e))

    t = threading.Thread(target=prepare, daemon=True)
    t.start()
    t.join(5.0)
    if t.is_alive():  # release the reader that blocked in open()
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        t.join(5.0)
        pytest.fail("_prepare_out blocked opening a FIFO")
    assert len(seen) == 1 and name in seen[0] and "untouched" in seen[0]
    assert fifo.is_fifo() and sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.parametrize("name", ["runs.sqlite", "validation.sqlite", "points.sqlite",
                                  "checks.sqlite"])
def test_foreign_store_refused_before_work(tmp_path, capsys, name):
    import sqlite3

    foreign = tmp_path / name
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE mine (x)")
    con.commit()
    con.close()
    before = foreign.read_bytes()
    rc, err = _run(tmp_path, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and name in err and "untouched" in err
    assert foreign.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no work done
