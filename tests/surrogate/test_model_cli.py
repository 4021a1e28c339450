"""``bridgelife train`` and ``bridgelife predict`` on a tiny store (few epochs)."""

import json
import shutil
import sqlite3
from pathlib import Path

import pandas as pd
import pytest
import torch

from experiments.cli import main

QUICK = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"
PAPER = QUICK.with_name("paper.toml")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    text = QUICK.read_text().split("[surrogate]")[0]
    cfg = d / "tiny.toml"
    cfg.write_text(
        text + "[surrogate]\nhidden = [8]\nepochs = 5\nvalidation_points = 4\n"
        "validation_replicates = 4\ngp_max_runs = 64\n"
    )
    store = d / "runs.sqlite"
    doe = ["doe", "--config", str(cfg), "--store", str(store), "--no-progress", "--json"]
    assert main([*doe, "--n", "24", "--replicates", "2"]) == 0
    return d, cfg, store


def test_train_json_metrics_and_plots(trained, capsys):
    d, cfg, store = trained
    capsys.readouterr()
    args = ["train", "--config", str(cfg), "--store", str(store), "--out", str(d / "m.pt")]
    assert main([*args, "--json", "--plot", str(d / "plots"), "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["train_runs"] == 48
    met = out["metrics"]
    assert met["validation"] and set(met["validation"]) <= {"lane_0", "lane_1"}
    assert set(met["baselines"]) == {"quadratic", "gp"}
    # the baselines' run counts beside their metrics: the GP is capped at gp_max_runs = 64
    assert met["baseline_fit_runs"]["quadratic"] == 48
    assert 0 < met["baseline_fit_runs"]["gp"] <= 64
    assert set(met["validation_by_lane_vehicle"]) >= {"lane_0/vehicle_hs20"}
    # where a baseline beats the network (five epochs of an 8-unit net: somewhere) it is said
    wins = {(lane, name) for name, b in met["baselines"].items() for lane, v in b.items()
            if v["mean_z2"] < met["validation"][lane]["mean_z2"]}  # fmt: skip
    assert wins and {(w["lane"], w["baseline"]) for w in out["baseline_wins"]} == wins
    from experiments.cmd_train import _print_table

    _print_table(out)
    notes = [x for x in capsys.readouterr().out.splitlines() if "beats the surrogate" in x]
    assert len(notes) == len(wins)
    assert "split network" in met["holdout_info"]["network"]
    assert {p.name for p in (d / "plots").iterdir()} == {
        "parity.png",
        "residuals.png",
        "calibration.png",
    }
    assert (d / "m.validation.sqlite").exists()
    assert main([*args, "--no-progress", "--no-validation"]) == 0
    text = capsys.readouterr().out
    assert "physics sanity" in text
    assert "holdout*" in text and "split network, whose epoch they chose" in text
    assert not list(d.glob(".m.pt.*"))  # no temporary file left


def test_predict_csv_and_bad_inputs(trained, tmp_path, capsys):
    d, cfg, store = trained
    model = d / "m2.pt"
    assert (
        main(
            [
                "train",
                "--config",
                str(cfg),
                "--store",
                str(store),
                "--out",
                str(model),
                "--no-validation",
                "--no-progress",
            ]
        )
        == 0
    )
    pts = pd.DataFrame(
        {
            "speed_mps": [15.0, 20.0],
            "log_phi_n0": [-12.0, -11.0],
            "penetration_um": [0.0, 100.0],
            "vehicle": ["hs20", "two_axle"],
            "lane": [0, 1],
        }
    )
    pts.to_csv(tmp_path / "p.csv", index=False)
    base = ["predict", "--model", str(model), "--input", str(tmp_path / "p.csv")]
    assert main([*base, "--output", str(tmp_path / "o.csv"), "--config", str(cfg)]) == 0
    o = pd.read_csv(tmp_path / "o.csv")
    assert len(o) == 2 and (o.damage_mean > 0).all() and "log_damage_std" in o
    capsys.readouterr()
    # the count of rows outside the training box, from the model, not from the text
    from surrogate import StressSurrogate

    b = StressSurrogate.load(model).bounds_
    mid = {c: 0.5 * sum(b[c]) for c in ("speed_mps", "log_phi_n0", "penetration_um")}
    far = pts.assign(**mid).assign(speed_mps=[mid["speed_mps"], 500.0])
    far.to_csv(tmp_path / "far.csv", index=False)
    far = ["predict", "--model", str(model), "--input", str(tmp_path / "far.csv"), "--json"]
    assert main([*far, "--output", str(tmp_path / "o2.csv")]) == 0
    assert json.loads(capsys.readouterr().out)["outside_training_box"] == 1

    def fails(argv, match):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, err

    pts.drop(columns="lane").to_csv(tmp_path / "bad.csv", index=False)
    bad = ["predict", "--model", str(model), "--input", str(tmp_path / "bad.csv")]
    fails([*bad, "--output", str(tmp_path / "x.csv")], "lack column(s) ['lane']")
    pts.assign(vehicle="bus").to_csv(tmp_path / "bad.csv", index=False)
    fails([*bad, "--output", str(tmp_path / "x.csv")], "unknown vehicle")
    # another physics model version (the paper bridge) is refused
    fails([*base, "--output", str(tmp_path / "x.csv"), "--config", str(PAPER)], "version")
    # ... and so is it by `life` (it loaded any model whose m matched)
    fails(["life", "--config", str(PAPER), "--model", str(model)], "physics model version")
    blob = torch.load(model, weights_only=True)
    blob["state"]["head.weight"][0, 0, 0] += 0.5
    torch.save(blob, tmp_path / "t.pt")
    fails(
        [
            "predict",
            "--model",
            str(tmp_path / "t.pt"),
            "--input",
            str(tmp_path / "p.csv"),
            "--output",
            str(tmp_path / "x.csv"),
        ],
        "modified",
    )
    assert not (tmp_path / "x.csv").exists()


def test_train_refuses_store_of_other_physics(trained, capsys):
    d, _, store = trained
    assert (
        main(["train", "--config", str(PAPER), "--store", str(store), "--out", str(d / "z.pt")])
        == 2
    )
    assert "version" in capsys.readouterr().err


def test_plot_without_validation_is_refused_and_a_one_lane_store_plots(trained, capsys):
    """--plot draws the validation DOE: with --no-validation it is refused before any work
    (it used to write nothing and say nothing); a store of one lane validates and plots
    that lane (the other lane's validation runs are left out, with a warning)."""
    from surrogate.store import RunStore

    d, cfg, store = trained
    out = d / "np.pt"
    capsys.readouterr()
    args = ["train", "--config", str(cfg), "--store", str(store), "--out", str(out)]
    assert main([*args, "--no-validation", "--plot", str(d / "np"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--plot draws the validation DOE" in err and err.count("\n") == 1
    assert not out.exists() and not (d / "np").exists()
    one = d / "one.sqlite"
    with RunStore(store, readonly=True) as st:
        df = st.to_frame()
    lane0 = set(df.loc[df["lane"].astype(int) == 0, "key"])
    shutil.copy(store, one)
    with sqlite3.connect(one) as con:
        con.executemany("DELETE FROM runs WHERE key = ?", [(k,) for k in set(df["key"]) - lane0])
    args = ["train", "--config", str(cfg), "--store", str(one), "--out", str(d / "one.pt")]
    assert main([*args, "--json", "--plot", str(d / "one"), "--no-progress"]) == 0
    met = json.loads(capsys.readouterr().out)["metrics"]
    assert met["validation_left_out"] == {"lane": ["1"]} and set(met["validation"]) == {"lane_0"}
    assert (d / "one" / "parity.png").exists()
