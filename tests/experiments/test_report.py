"""``bridgelife report`` end to end on the quick preset: files, references, key relations, reuse."""

import json
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main

from .report_html import ReportPage, html_problems

QUICK = Path(str(resources.files("experiments").joinpath("configs/quick.toml")))
FIGURES = {
    "speed.png", "parity.png", "road_schedule.png", "beta_road.png", "beta_corrosion.png",
    "corrosion_penetration.png", "beta_mechanism.png", "beta_damage.png", "sensitivity.png",
}
TABLES = {
    "scenario.csv", "validation.csv", "speed_points.csv", "lives_road.csv",
    "lives_corrosion.csv", "lives_mechanism.csv", "lives_damage.csv", "form_importance.csv",
    "sobol.csv", "lives.csv", "checks.csv",
}


def _life(v):
    return float("inf") if v["life_years"] is None else v["life_years"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    rc = main(["report", "--config", str(QUICK), "--out", str(out), "--no-progress"])
    return rc, out, json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_files_and_references(report):
    rc, out, summary = report
    assert rc == 0, summary.get("failed")
    assert summary["failed"] == {}
    assert {p.name for p in (out / "figures").glob("*.png")} >= FIGURES
    assert {p.name for p in (out / "tables").glob("*.csv")} >= TABLES
    p = ReportPage()
    p.feed((out / "report.html").read_text(encoding="utf-8"))
    assert set(p.img) == {f"figures/{f}" for f in FIGURES}
    # every image and CSV the page links exists and is what it says; one table per CSV
    assert html_problems(out, min_tables=len(TABLES)) == []
    assert all((out / ref).stat().st_size > 5000 for ref in p.img)
    for sec in ("scenario", "validation", "speed", "road", "corrosion", "mechanism", "damage",
                "sensitivity", "lives", "checks", "discussion"):
        assert sec in p.sections
    md = (out / "report.md").read_text(encoding="utf-8")
    assert all(f"](figures/{f})" in md for f in FIGURES)


@pytest.mark.slow
def test_key_relations(report):
    _, out, summary = report
    lives = summary["lives"]
    for label, v in lives.items():
        assert v["beta_decreasing"], label  # damage only accumulates
        assert v["beta_fatigue_decreasing"], label
        assert v["beta_fatigue_end"] >= v["beta_end"] - 1e-9, label  # a system mode adds risk
        sys_life = float("inf") if v["system_life_years"] is None else v["system_life_years"]
        assert sys_life <= _life(v), label
    assert not any("speed" in n and " 0 speed" not in n for n in summary["extrapolation"])
    none = _life(lives["no corrosion"])
    both = _life(lives["section loss + strength reduction"])
    assert both < none  # corrosion shortens the life
    assert _life(lives["strength reduction only"]) <= none
    assert _life(lives["section loss only"]) <= none
    assert both <= min(_life(lives["strength reduction only"]), _life(lives["section loss only"]))
    # the discussion claims agreement exactly where the computed verdicts say so
    verdicts = [f["verdict"] for f in summary["findings"]]
    assert len(verdicts) == 3 and set(verdicts) <= {"agrees", "differs", "undecided"}
    md = (out / "report.md").read_text(encoding="utf-8")
    for word, v in (("We agree.", "agrees"), ("We differ.", "differs"), ("Undecided.", "undecided")):
        assert md.count(word) == verdicts.count(v), word
    assert "As in the paper" not in md
    curves = pd.read_csv(out / "tables" / "lives.csv")
    assert set(curves["case"]) == set(lives)
    checks = pd.read_csv(out / "tables" / "checks.csv")
    assert len(checks) > 0 and (checks["ed_physics"] > 0).all()
    assert (checks["ed_physics_se"] > 0).all()


@pytest.mark.slow
def test_rerun_reuses_store_model_and_curves(report):
    _, out, first = report
    cached = {p: p.stat().st_mtime_ns for p in (out / "cache").rglob("*.json")}
    assert any(p.parent.name == "life" for p in cached)
    validation_csv = (out / "tables" / "validation.csv").read_bytes()
    rc = main(["report", "--config", str(QUICK), "--out", str(out), "--no-progress"])
    assert rc == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["doe"]["n_run"] == 0 and again["doe"]["n_cached"] == again["doe"]["n_design_runs"]
    assert again["surrogate"]["reused"]
    assert again["lives"] == first["lives"]
    # the reused model's metrics (read back from its file) make the same table, columns and
    # rows in the same order, as the freshly trained one's did
    assert (out / "tables" / "validation.csv").read_bytes() == validation_csv
    # the life curves and the sensitivity study are read back, not computed and written again
    # (not a timing: a timed assertion fails on a loaded machine)
    assert {p: p.stat().st_mtime_ns for p in (out / "cache").rglob("*.json")} == cached


def test_bad_config_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(QUICK.read_text() + "\n[report.extra]\nx = 1\n")
    rc = main(["report", "--config", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "unknown key" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()  # nothing is done before the input is checked
