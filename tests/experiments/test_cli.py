"""The ``bridgelife`` command line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from experiments.cli import main


def test_simulate_json(capsys):
    assert (
        main(
            [
                "simulate",
                "--config",
                "experiments/configs/quick.toml",
                "--speed",
                "20",
                "--road-class",
                "good",
                "--seed",
                "1",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    for key in ("s_re_mpa", "n_cycles", "peak_stress_mpa", "daf"):
        assert key in out
    assert 0 < out["s_re_mpa"] < out["peak_stress_mpa"] * 1.5
    assert 0.9 < out["daf"] < 2.0


def test_simulate_is_reproducible_from_seed(capsys):
    def run(seed):
        main(
            [
                "simulate",
                "--config",
                "experiments/configs/quick.toml",
                "--seed",
                str(seed),
                "--json",
                "--road-class",
                "average",
            ]
        )
        return json.loads(capsys.readouterr().out)

    a, b, c = run(4), run(4), run(5)
    assert a == b and a["s_re_mpa"] != c["s_re_mpa"]


def test_simulate_plot(tmp_path, capsys):
    png = tmp_path / "c.png"
    assert (
        main(
            [
                "simulate",
                "--config",
                "experiments/configs/quick.toml",
                "--plot",
                str(png),
                "--bump-height",
                "0.02",
                "--vehicle",
                "two_axle",
            ]
        )
        == 0
    )
    assert png.stat().st_size > 10_000
    assert "S_re" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["--speed", "-3"], "speed must be > 0"),
        (["--speed", "nan"], "speed must be finite"),
        (["--road-class", "bumpy"], "unknown road class 'bumpy'"),
        (["--vehicle", "tank"], "unknown vehicle 'tank'"),
        (["--dt", "0"], "dt must be > 0"),
        (["--config", "/no/such.toml"], "cannot read scenario file"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, args, match):
    assert (
        main(
            ["simulate", "--config", "experiments/configs/quick.toml", *args]
            if "--config" not in args
            else ["simulate", *args]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bridgelife: error:") and match in err[0]


def test_console_script_help_and_error():
    exe = [sys.executable, "-m", "experiments.cli"]
    h = subprocess.run([*exe, "simulate", "--help"], capture_output=True, text=True, check=True)
    for opt in ("--speed", "m/s", "--road-class", "--json", "--plot", "--seed", "--config"):
        assert opt in h.stdout
    bad = subprocess.run(
        [*exe, "simulate", "--config", "experiments/configs/quick.toml", "--speed", "-1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_simulate_batch_rows_json_and_csv(tmp_path, capsys):
    csv = tmp_path / "rows.csv"
    assert (
        main(
            [
                "simulate",
                "--config",
                "experiments/configs/quick.toml",
                "--batch",
                "12",
                "--seed",
                "2",
                "--json",
                "--csv",
                str(csv),
                "--no-progress",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 12
    # drawn from the scenario's [traffic]: uniform 12-28 m/s, both vehicle types, both lanes
    speeds = [r["speed_mps"] for r in rows]
    assert min(speeds) >= 12.0 and max(speeds) <= 28.0 and len(set(speeds)) == 12
    assert {r["lane"] for r in rows} <= {0, 1}
    assert all(r["s_re_mpa"] > 0 for r in rows)
    import pandas as pd

    df = pd.read_csv(csv)
    assert len(df) == 12
    np.testing.assert_allclose(df.s_re_mpa, [r["s_re_mpa"] for r in rows], rtol=1e-9)


def test_simulate_batch_fixed_vehicle_and_speed(capsys):
    assert (
        main(
            [
                "simulate",
                "--config",
                "experiments/configs/quick.toml",
                "--batch",
                "3",
                "--vehicle",
                "two_axle",
                "--speed",
                "15",
                "--json",
                "--no-progress",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert {r["vehicle"] for r in rows} == {"two_axle"} and {r["speed_mps"] for r in rows} == {15.0}
    # different road phases per crossing
    assert len({r["s_re_mpa"] for r in rows}) == 3


def test_simulate_batch_bad_n(capsys):
    assert main(["simulate", "--config", "experiments/configs/quick.toml", "--batch", "0"]) == 2
    assert "--batch must be >= 1" in capsys.readouterr().err


def test_deterioration_command(tmp_path, capsys):
    csv, png = tmp_path / "s.csv", tmp_path / "s.png"
    assert (
        main(
            [
                "deterioration",
                "--config",
                "experiments/configs/quick.toml",
                "--json",
                "--csv",
                str(csv),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert [r["t_start_years"] for r in rows] == [0, 5, 10, 15, 20, 25]
    assert [r["sn_category"] for r in rows] == ["C", "C", "D", "D", "E", "E"]
    assert any(r["renovated"] for r in rows)
    assert png.stat().st_size > 10_000 and csv.read_text().count("\n") == 7
    # random corrosion constants differ by seed
    main(
        [
            "deterioration",
            "--config",
            "experiments/configs/quick.toml",
            "--json",
            "--random-corrosion",
            "--seed",
            "1",
        ]
    )
    a = json.loads(capsys.readouterr().out)
    main(
        [
            "deterioration",
            "--config",
            "experiments/configs/quick.toml",
            "--json",
            "--random-corrosion",
            "--seed",
            "2",
        ]
    )
    b = json.loads(capsys.readouterr().out)
    assert a[-1]["penetration_um"] != b[-1]["penetration_um"]


def test_doe_run_status_export(tmp_path, capsys):
    store, pq = tmp_path / "r.sqlite", tmp_path / "r.parquet"
    base = ["doe", "--config", "experiments/configs/quick.toml", "--store", str(store)]
    assert main([*base, "--n", "4", "--replicates", "2", "--json", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["run_now"] == 8 and out["store_ok"] == 8
    assert main([*base, "--n", "4", "--replicates", "2", "--json", "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["already_stored"] == 8
    assert (
        main(
            [
                "doe",
                "status",
                "--store",
                str(store),
                "--json",
                "--config",
                "experiments/configs/quick.toml",
            ]
        )
        == 0
    )
    st = json.loads(capsys.readouterr().out)
    assert st["ok"] == 8 and st["matches_config"] is True
    assert main(["doe", "export", "--store", str(store), "--parquet", str(pq)]) == 0
    import pandas as pd

    assert len(pd.read_parquet(pq)) == 8


def test_doe_refuses_other_model_version_and_bad_files(tmp_path, capsys):
    store = tmp_path / "r.sqlite"
    base = [
        "doe",
        "--config",
        "experiments/configs/quick.toml",
        "--store",
        str(store),
        "--n",
        "2",
        "--replicates",
        "1",
        "--no-progress",
    ]
    assert main(base) == 0
    capsys.readouterr()
    assert main([*base[:2], "experiments/configs/paper.toml", *base[3:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must not mix" in err[0]
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database at all" * 100)
    assert main([*base[:4], str(junk), *base[5:]]) == 2
    assert "not a BridgeLife run store" in capsys.readouterr().err
    assert junk.read_text() == "not a database at all" * 100
    assert main(["doe", "export", "--store", str(store)]) == 2
    assert "needs --parquet" in capsys.readouterr().err


def test_deterioration_table_shows_what_the_help_promises(capsys):
    # --help: "... CAFT in MPa ... the joint bump (m) and the trucks per lane"
    assert main(["deterioration", "--config", "experiments/configs/quick.toml"]) == 0
    header = capsys.readouterr().out.splitlines()[0].split()
    for col in ("caft_mpa", "bump_height_m", "trucks_lane0", "trucks_lane1", "trucks"):
        assert col in header, header


def test_an_empty_scenario_file_is_one_warning_line(tmp_path, capsys):
    p = tmp_path / "empty.toml"
    p.write_text("")
    assert main(["deterioration", "--config", str(p), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err.splitlines() == [
        f"bridgelife: warning: scenario file {str(p)!r} sets nothing: every value is the "
        "default (UserWarning)"
    ]
    json.loads(out)


def test_doe_runs_the_edge_dense_design_of_the_config(tmp_path, capsys):
    # [doe] edge_weight reaches the CLI's design: the stored speeds are the warped design's
    import pandas as pd

    import physics
    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace

    text = open("experiments/configs/quick.toml").read()
    cfg = tmp_path / "edges.toml"
    cfg.write_text(text.replace("[doe]\n", "[doe]\nedge_weight = { speed_mps = 1.0 }\n", 1))
    store, pq = tmp_path / "r.sqlite", tmp_path / "r.parquet"
    args = ["doe", "--config", str(cfg), "--store", str(store), "--n", "4", "--replicates", "1"]
    assert main([*args, "--json", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["doe", "export", "--store", str(store), "--parquet", str(pq)]) == 0
    got = np.sort(pd.read_parquet(pq).speed_mps.to_numpy())
    sc = physics.load_scenario(cfg)
    doe = DoeConfig.from_scenario(sc, n_points=4, replicates=1)
    space = DesignSpace.from_scenario(sc, doe)
    want = space.design(4, 1, seed=doe.seed, edges=doe.edges).speed_mps.to_numpy()
    uniform = space.design(4, 1, seed=doe.seed).speed_mps.to_numpy()
    np.testing.assert_allclose(got, np.sort(want), rtol=1e-12)
    assert not np.allclose(np.sort(want), np.sort(uniform))
