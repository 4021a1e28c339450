"""Antithetic partner runs in the DOE: design, config, run key, store, physics, metrics."""

import hashlib

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

import physics
from physics.dynamics.summaries import SUMMARY_COLUMNS
from surrogate.config import DoeConfig
from surrogate.design import add_antithetic
from surrogate.runner import evaluate_runs, pending_runs, run_doe
from surrogate.store import RunStore, run_key
from surrogate.validation import grouped_metrics, point_metrics
from surrogate.version import physics_model_version

#: Per-run metrics (all runs); every other metric is point-level (plain runs only).
PER_RUN = ("n_runs", "nll", "coverage_50", "coverage_90")


def _thr(design) -> float:
    """A threshold with points on both sides: the median phi(n0) of the points."""
    return float(np.exp(design.drop_duplicates("point_id").log_phi_n0.median()))


# --- design -------------------------------------------------------------------------------


def test_design_without_the_option_is_unchanged(quick_space):
    # pinned from the code before the option existed: the seeds hash every point's values
    d = quick_space.design(32, 3, seed=5)
    assert "antithetic" not in d
    seeds = ",".join(map(str, d.seed.tolist()))
    assert d.seed.iloc[:3].tolist() == [2360423130238301546, 7721589115555711878, 8786847259422130726]
    assert hashlib.sha256(seeds.encode()).hexdigest() == (
        "4dabf1ecd5eef2c9392838a879f10e439b4d221654e5d3b63d0aa989d08c7b68"
    )
    assert quick_space.design(32, 3, seed=5, antithetic_below_phi_n0=None).equals(d)


def test_partner_rows_exactly_for_points_below_the_threshold(quick_space):
    plain = quick_space.design(32, 3, seed=5)
    thr = _thr(plain)
    d = quick_space.design(32, 3, seed=5, antithetic_below_phi_n0=thr)
    assert d["antithetic"].dtype.kind == "i" and set(d["antithetic"]) == {0, 1}
    # the plain rows are the design without the option, bit for bit (seeds included)
    base = d[d.antithetic == 0].drop(columns="antithetic").reset_index(drop=True)
    pd.testing.assert_frame_equal(base, plain, check_exact=True)
    smooth = np.exp(plain.log_phi_n0) < thr
    assert 0 < smooth.sum() < len(plain)
    part = d[d.antithetic == 1]
    assert len(part) == smooth.sum()  # one partner per replicate of each smooth point
    want = plain[smooth]  # the partner of replicate r: index r, r's seed
    got = part.drop(columns="antithetic").set_index(["point_id", "replicate"]).sort_index()
    want = want.set_index(["point_id", "replicate"]).sort_index()
    pd.testing.assert_frame_equal(got, want, check_exact=True)  # same values, same seeds
    # the partner of replicate r has r's index and seed; rows sorted by point, plain first
    for _, g in d[d.point_id.isin(part.point_id)].groupby("point_id"):
        assert g.replicate.tolist() == [0, 1, 2, 0, 1, 2]
        assert g.seed.tolist()[3:] == g.seed.tolist()[:3]
        assert g.antithetic.tolist() == [0, 0, 0, 1, 1, 1]
    assert d.point_id.is_monotonic_increasing
    # a threshold below every point: the column, all 0; above every point: every point
    none = quick_space.design(32, 3, seed=5, antithetic_below_phi_n0=1e-9)
    assert (none.antithetic == 0).all() and len(none) == len(plain)
    every = quick_space.design(32, 3, seed=5, antithetic_below_phi_n0=1.0)
    assert len(every) == 2 * len(plain) and every.antithetic.sum() == len(plain)


def test_more_replicates_keep_the_partners_and_their_pairing(quick_space):
    """(point, replicate, antithetic) stays unique when a store grows to more replicates
    (a partner indexed ``replicates + r`` collided with the new plain replicate r)."""
    one = quick_space.design(4, 1, seed=2, antithetic_below_phi_n0=1.0)
    two = quick_space.design(4, 2, seed=2, antithetic_below_phi_n0=1.0)
    both = pd.concat([one, two]).drop_duplicates()
    assert len(both) == len(two) == 16  # every run of the first design is in the second
    assert not both.duplicated(["point_id", "replicate", "antithetic"]).any()
    for _, g in two.groupby(["point_id", "replicate"]):
        assert g.antithetic.tolist() == [0, 1] and g.seed.nunique() == 1


def test_partners_of_a_space_without_roughness_use_the_fixed_phi(quick_space):
    plain = quick_space.design(4, 2, seed=1).drop(columns="log_phi_n0")
    assert len(add_antithetic(plain, 5e-6, 2, phi_n0=4e-6)) == 16
    assert len(add_antithetic(plain, 3e-6, 2, phi_n0=4e-6)) == 8
    with pytest.raises(physics.InputError, match="no log_phi_n0"):
        add_antithetic(plain, 5e-6, 2)
    with pytest.raises(physics.InputError, match="got -1"):
        add_antithetic(plain, -1, 2, phi_n0=4e-6)


# --- config -------------------------------------------------------------------------------


def _doe(tmp_path, value: str):
    f = tmp_path / "s.toml"
    f.write_text(f"[doe]\nn_points = 8\nantithetic_below_phi_n0 = {value}\n")
    return DoeConfig.from_scenario(physics.load_scenario(f))


def test_config_option_parses(tmp_path):
    assert DoeConfig().antithetic_below_phi_n0 is None
    assert _doe(tmp_path, "4e-6").antithetic_below_phi_n0 == 4e-6
    got = _doe(tmp_path, "1").antithetic_below_phi_n0
    assert got == 1.0 and isinstance(got, float)


@pytest.mark.parametrize(
    "value, shown", [("-1e-6", "-1e-06"), ("0", "0"), ("nan", "nan"), ("inf", "inf"),
                     ('"4e-6"', "'4e-6'"), ("true", "True")]  # fmt: skip
)
def test_bad_config_values_are_one_line_errors(tmp_path, value, shown):
    with pytest.raises(physics.ConfigError, match=r"^\[doe\] .*antithetic_below_phi_n0") as e:
        _doe(tmp_path, value)
    msg = str(e.value)
    assert "\n" not in msg and shown in msg, msg


@pytest.mark.parametrize("value", [-1e-6, 0, 0.0, float("nan"), float("inf"), "4e-6", True])
def test_the_dataclass_refuses_bad_values(value):
    with pytest.raises(physics.InputError, match="^antithetic_below_phi_n0 must be a positive"):
        DoeConfig(antithetic_below_phi_n0=value)


# --- run key, store, physics --------------------------------------------------------------


def test_partner_run_key_and_inputs(quick, quick_space, tmp_path):
    plain = quick_space.design(8, 2, seed=3)
    d = quick_space.design(8, 2, seed=3, antithetic_below_phi_n0=1.0)
    with RunStore(tmp_path / "s.sqlite", physics_model_version(quick)) as st:
        old = pending_runs(plain, quick_space.names, st)
        new = pending_runs(d, quick_space.names, st)
    assert len(new) == 2 * len(old) == 32 and len({r["key"] for r in new}) == 32
    by = {(r["point_id"], r["replicate"], r["inputs"].get("antithetic", 0)): r for r in new}
    assert len(by) == 32  # (point, replicate, antithetic) tells every run apart
    for r in old:  # plain runs: the same inputs and keys as without the option
        assert by[r["point_id"], r["replicate"], 0] == r and "antithetic" not in r["inputs"]
        p = by[r["point_id"], r["replicate"], 1]
        assert p["inputs"] == {**r["inputs"], "antithetic": 1} and p["seed"] == r["seed"]
        assert p["key"] != r["key"]
        assert p["key"] == run_key(p["inputs"], p["seed"], physics_model_version(quick))
    bad = d.assign(antithetic=d.antithetic * 2)
    with RunStore(tmp_path / "s.sqlite") as st, pytest.raises(
        physics.InputError, match="antithetic must hold 0 or 1, got 2"
    ):
        pending_runs(bad, quick_space.names, st)


def test_store_frame_has_the_antithetic_column(tmp_path):
    out = {"s_re_mpa": 10.0, "n_cycles": 3.0}
    inp = {"speed_mps": 20.0, "log_phi_n0": -12.0, "penetration_um": 0.0, "vehicle": "hs20",
           "lane": 0}  # fmt: skip
    with RunStore(tmp_path / "a.sqlite", "v") as st:
        st.put("k0", inputs=inp, seed=1, outputs=out, point_id=0, replicate=0)
        assert "antithetic" not in st.to_frame()  # no partner: the frame is as before
        st.put("k1", inputs={**inp, "antithetic": 1}, seed=1, outputs=out, point_id=0,
               replicate=1)  # fmt: skip
        df = st.to_frame()
    assert df["antithetic"].tolist() == [0, 1] and df["antithetic"].dtype.kind == "i"


def _direct(quick, inputs, seed, antithetic):
    pen = inputs["penetration_um"] * 1e-6
    bridge = physics.corroded_bridge(
        quick.build_bridge(),
        {p: pen * n for p, n in quick.deterioration.corrosion.faces.items()},
        min_thickness_m=quick.deterioration.min_thickness_m,
    )
    road = quick.road.profile(span_m=bridge.span_m, phi_n0=float(np.exp(inputs["log_phi_n0"])),
                              seed=seed, antithetic=antithetic)  # fmt: skip
    df = physics.simulate_summaries(
        bridge, quick.vehicle.build(inputs["vehicle"]), road, [inputs["speed_mps"]],
        lane=int(inputs["lane"]), options=quick.simulation.solver, cycle_options=quick.cycles,
    )  # fmt: skip
    return {c: float(df[c].iloc[0]) for c in SUMMARY_COLUMNS}


def test_a_tiny_doe_runs_partner_runs_on_the_antithetic_road(quick, quick_space, tmp_path):
    d = quick_space.design(3, 1, seed=8, antithetic_below_phi_n0=1.0)
    assert len(d) == 6
    with RunStore(tmp_path / "s.sqlite", physics_model_version(quick)) as st:
        rep = run_doe(quick, d, st, names=quick_space.names, progress=False, chunk_size=4)
        df = st.to_frame()
    assert (rep.n_run, rep.n_failed) == (6, 0)
    assert df.antithetic.tolist().count(1) == 3
    for pid, g in df.groupby("point_id"):
        g = g.set_index("antithetic")
        assert g.seed[0] == g.seed[1]
        assert g.s_re_mpa[0] != g.s_re_mpa[1] and g.peak_stress_mpa[0] != g.peak_stress_mpa[1]
        inputs = quick_space.point_values(d[d.point_id == pid].iloc[0])
        for a in (0, 1):  # each run is the physics of its own road, plain or antithetic
            want = _direct(quick, inputs, int(g.seed[a]), bool(a))
            for c in ("s_re_mpa", "n_cycles", "peak_stress_mpa", "min_tyre_force_kn"):
                assert float(g[c][a]) == pytest.approx(want[c], rel=1e-12, abs=1e-12), (a, c)
    # evaluate_runs reads the flag from the inputs (a partner is not the plain run)
    run = df[df.antithetic == 1].iloc[0]
    inp = {k: run[k] for k in ("speed_mps", "log_phi_n0", "penetration_um", "vehicle", "lane")}
    a, p = evaluate_runs(quick, [{"inputs": {**inp, "antithetic": 1}, "seed": int(run.seed)},
                                 {"inputs": inp, "seed": int(run.seed)}])  # fmt: skip
    assert a["outputs"]["s_re_mpa"] == pytest.approx(run.s_re_mpa, rel=1e-12)
    assert a["outputs"]["s_re_mpa"] != p["outputs"]["s_re_mpa"]


def _config(tmp_path, extra: str):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "experiments/configs/quick.toml").read_text()
    cfg = tmp_path / "anti.toml"
    cfg.write_text(text.replace("[doe]\n", f"[doe]\n{extra}", 1))
    return cfg


def test_cli_doe_and_the_report_stage_run_the_partners(tmp_path, capsys):
    # [doe] antithetic_below_phi_n0 reaches both places a training design is made
    from experiments.cli import main
    from experiments.report.stages_model import run_doe_stage

    cfg = _config(tmp_path, "antithetic_below_phi_n0 = 1.0\n")
    store, pq = tmp_path / "r.sqlite", tmp_path / "r.parquet"
    args = ["doe", "--config", str(cfg), "--store", str(store), "--n", "2", "--replicates", "1"]
    assert main([*args, "--json", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["doe", "export", "--store", str(store), "--parquet", str(pq)]) == 0
    df = pd.read_parquet(pq)
    assert sorted(df.antithetic) == [0, 0, 1, 1] and df.seed.nunique() == 2
    cfg.write_text(
        cfg.read_text().replace("n_points = 128\nreplicates = 4", "n_points = 2\nreplicates = 1")
    )
    info = run_doe_stage(physics.load_scenario(cfg), tmp_path / "report.sqlite")
    assert (info["n_design_runs"], info["store_ok"]) == (4, 4)
    assert (info["n_antithetic"], info["antithetic_below_phi_n0"]) == (2, 1.0)
    with RunStore(tmp_path / "report.sqlite") as st:
        assert sorted(st.to_frame().antithetic) == [0, 0, 1, 1]
    # the report's scenario table says what the training runs are
    from experiments.report.studies.summary import _rows

    row = [r for r in _rows(physics.load_scenario(cfg), info, None) if r[1] == "training runs"]
    assert "2 antithetic partners" in row[0][2] and "below 1e+06·10^-6" in row[0][2], row


# --- surrogate: fit ignores the flag; point metrics leave partners out ---------------------


def _with_partners(runs, shift: float = 0.4):
    """``runs`` plus a made-up partner for the first replicate of every other point: its
    ln D_p mirrored about the point mean and shifted by ``shift`` (N_c kept), so using it
    would change every point-level metric."""
    first = runs[(runs.replicate == 0) & (runs.point_id % 2 == 0)]
    mean = runs.groupby("point_id").s_re_mpa.transform(lambda s: np.exp(np.log(s).mean()))
    s_mirror = mean[first.index] ** 2 / first.s_re_mpa * np.exp(shift / 3.0)  # m = 3
    part = first.assign(replicate=first.replicate + 4, s_re_mpa=s_mirror, antithetic=1,
                        key=first.key + "-anti")  # fmt: skip
    return pd.concat([runs.assign(antithetic=0), part], ignore_index=True)


def test_fit_does_not_take_the_flag_as_an_input(runs):
    from surrogate import StressSurrogate

    both = _with_partners(runs)
    m = StressSurrogate(hidden=(8,), epochs=3, random_state=1).fit(both)
    assert "antithetic" not in m.input_names_
    m.predict(both[m.input_names_].head(3))  # and predicts without it


def _array_args(n_points=200, reps=8, sd=0.3, seed=0):
    rng = np.random.default_rng(seed)
    mu = rng.normal(8.0, 0.6, n_points)
    g = np.repeat(np.arange(n_points), reps)
    y = mu[g] + sd * rng.standard_normal(g.size)
    h = mu[g] + 0.05
    return y, g, h, norm.logpdf(y, h, sd), norm.cdf(y, h, sd), np.exp(h + sd**2 / 2)


def test_point_metrics_use_only_the_plain_runs():
    y, g, h, lp, pit, dh = _array_args()
    plain = point_metrics(y, g, h, lp, pit, dh)
    # a partner for every run: the mirror image about the point's true mean, plus 0.2
    # (a perfectly anticorrelated pair would make every replicate mean exact)
    rng = np.random.default_rng(1)
    yp = 2 * (h - 0.05) - y + 0.2
    lpp, pitp = norm.logpdf(yp, h, 0.3), rng.uniform(size=y.size)
    cat = lambda a, b: np.concatenate([a, b])  # noqa: E731
    args = (cat(y, yp), cat(g, g), cat(h, h), cat(lp, lpp), cat(pit, pitp), cat(dh, dh))
    flags = np.repeat([0, 1], y.size)
    got = point_metrics(*args, flags)
    used = point_metrics(*args)  # what the partners would do to the metrics
    for k in plain:
        if k in PER_RUN:
            assert got[k] == used[k], k
        else:
            assert got[k] == plain[k], k
    assert got["n_runs"] == 2 * plain["n_runs"] and got["nll"] != plain["nll"]
    assert abs(used["mean_z2"] - plain["mean_z2"]) > 1.0  # the test could fail
    assert abs(used["within_point_var"] - plain["within_point_var"]) > 0.01
    # grouped: the same within each lane
    lane = np.tile(g % 2, 2)
    per = grouped_metrics({"lane": lane}, *args, flags)
    ref = grouped_metrics({"lane": lane[: y.size]}, y, g, h, lp, pit, dh)
    for k in ("lane_0", "lane_1"):
        assert per[k]["mean_z2"] == ref[k]["mean_z2"]
        assert per[k]["r2_noise_corrected"] == ref[k]["r2_noise_corrected"]
    with pytest.raises(physics.InputError, match="one flag per run"):
        point_metrics(*args, flags[:-1])


def test_evaluate_and_residual_table_leave_partners_out(model, runs):
    from surrogate.validation import evaluate, residual_table

    both = _with_partners(runs)
    ref, got = evaluate(model, runs), evaluate(model, both)
    used = evaluate(model, both.drop(columns="antithetic"))
    for lane in ref:
        for k, v in ref[lane].items():
            if k in PER_RUN:
                assert got[lane][k] == used[lane][k], (lane, k)
            else:
                assert got[lane][k] == v, (lane, k)
        assert used[lane]["mean_z2"] != ref[lane]["mean_z2"]
        assert got[lane]["n_runs"] > ref[lane]["n_runs"]
    pd.testing.assert_frame_equal(residual_table(model, both), residual_table(model, runs))
    assert not residual_table(model, both.drop(columns="antithetic")).equals(
        residual_table(model, runs)
    )


def test_holdout_metrics_leave_partners_out(model, runs):
    from surrogate._train import _holdout_metrics, prepare_training

    both = _with_partners(runs)
    data, ref = prepare_training(model, both), prepare_training(model, runs)
    assert data.antithetic.sum() == (both.antithetic == 1).sum() and ref.antithetic is None
    held = np.isin(data.groups, np.arange(0, data.n_points, 3))
    held_ref = np.isin(ref.groups, np.arange(0, ref.n_points, 3))
    got = _holdout_metrics(model, model.net_, data, held)["by_lane"]
    want = _holdout_metrics(model, model.net_, ref, held_ref)["by_lane"]
    for lane in want:
        for k in ("mean_z2", "r2_noise_corrected", "within_point_var", "n_points"):
            assert got[lane][k] == pytest.approx(want[lane][k], rel=1e-12), (lane, k)
        assert got[lane]["n_runs"] > want[lane]["n_runs"]


# --- from the hostile test: feedback, mixed stores, bad API input --------------------------


def test_doe_run_and_status_count_the_partners_and_the_runs_outside_the_design(
    tmp_path, capsys, caplog
):
    """The outputs say how many partner runs the design and the store hold, and a store that
    keeps runs of another design (the option since turned off) says so (it was silent)."""
    import json

    from experiments.cli import main

    cfg = _config(tmp_path, "antithetic_below_phi_n0 = 1.0\n")
    store = tmp_path / "r.sqlite"
    args = ["doe", "--store", str(store), "--n", "2", "--replicates", "1", "--no-progress"]
    assert main([*args, "--config", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["design_runs"], out["design_antithetic"], out["store_antithetic"]) == (4, 2, 2)
    assert out["store_ok_not_in_design"] == 0
    assert main(["doe", "status", "--store", str(store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["antithetic"] == 2
    off = tmp_path / "off.toml"  # the same scenario without the option
    off.write_text(cfg.read_text().replace("antithetic_below_phi_n0 = 1.0\n", ""))
    with caplog.at_level("WARNING"):
        assert main([*args, "--config", str(off), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["design_runs"], out["design_antithetic"], out["store_antithetic"]) == (2, 0, 2)
    assert out["store_ok_not_in_design"] == 2
    assert "2 successful run(s) of the store are not in this design" in caplog.text


def test_a_misplaced_option_is_refused_by_every_command(tmp_path, capsys):
    """[doe] antithetic_below_phi_n0 written under [surrogate], [reliability] or [report]
    was ignored by `doe run` (exit 0, no partners); every command now checks every table."""
    from pathlib import Path

    from experiments.cli import main

    text = (Path(__file__).resolve().parents[2] / "experiments/configs/quick.toml").read_text()
    for table in ("surrogate", "reliability", "report"):
        cfg = tmp_path / f"{table}.toml"
        body = text.replace(f"[{table}]\n", f"[{table}]\nantithetic_below_phi_n0 = 8e-6\n", 1)
        if f"[{table}]\n" not in text:
            body = text + f"\n[{table}]\nantithetic_below_phi_n0 = 8e-6\n"
        cfg.write_text(body)
        store = tmp_path / f"{table}.sqlite"
        code = main(["doe", "--config", str(cfg), "--store", str(store), "--n", "2"])
        err = capsys.readouterr().err
        assert code == 2 and "antithetic_below_phi_n0" in err and table in err, (table, err)
        assert len(err.strip().splitlines()) == 1 and not store.exists()
        out = tmp_path / f"{table}.csv"
        for cmd in (
            ["deterioration", "--config", str(cfg)],
            ["simulate", "--config", str(cfg)],
            ["predict", "--config", str(cfg), "--model", str(tmp_path / "m.pt"),
             "--input", str(tmp_path / "in.csv"), "--output", str(out)],
        ):  # fmt: skip
            code = main(cmd)
            err = capsys.readouterr().err
            assert code == 2 and "antithetic_below_phi_n0" in err, (cmd[0], table, err)
        assert not out.exists()


def test_add_antithetic_refuses_bad_input_and_is_idempotent(quick_space, caplog):
    d = quick_space.design(6, 2, seed=4)
    thr = _thr(d)
    once = add_antithetic(d, np.float32(thr), 2)  # a NumPy scalar is a number
    assert once.equals(add_antithetic(d, thr, 2))
    assert add_antithetic(once, thr, 2).equals(once)  # its partners are not added twice
    for bad, match in [
        (d.assign(log_phi_n0=np.where(d.point_id == 1, np.nan, d.log_phi_n0)), "finite phi"),
        (d.assign(antithetic=np.where(d.point_id == 1, np.nan, 0)), "0 or 1"),
        (d.assign(antithetic="no"), "0 or 1"),
    ]:
        with pytest.raises(physics.InputError, match=match):
            add_antithetic(bad, thr, 2)
    for reps in (1, 0, 2.7, True):  # the design has replicates 0 and 1
        with pytest.raises(physics.InputError, match="replicates"):
            add_antithetic(d, thr, reps)
    with pytest.raises(physics.InputError, match="phi_n0 must be a number"):
        add_antithetic(d.drop(columns="log_phi_n0"), thr, 2, phi_n0="x")
    with caplog.at_level("WARNING"):
        add_antithetic(d, 1e-12, 2)
    assert "below every design point" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):
        add_antithetic(d, 1.0, 2)
    assert "above every design point" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):
        add_antithetic(d, thr, 2)
    assert caplog.text == ""


def test_point_metrics_check_the_flags_and_keep_points_with_only_partners():
    rng = np.random.default_rng(3)
    g = np.repeat(np.arange(6), 4)
    y = rng.normal(size=24) + g
    mu, lp, pit, dh = g + 0.1, np.zeros(24), rng.uniform(size=24), np.exp(g + 0.1)
    for bad in (np.full(24, 0.5), np.full(24, 2), np.array(["no"] * 24)):
        with pytest.raises(physics.InputError, match="0 or 1"):
            point_metrics(y, g, mu, lp, pit, dh, bad)
    # points 4 and 5 have partner runs only: they count (their partners are independent)
    a = np.where(g >= 4, 1, 0)
    got = point_metrics(y, g, mu, lp, pit, dh, a)
    assert got["n_points"] == 6
    assert got["mean_z2"] == pytest.approx(point_metrics(y, g, mu, lp, pit, dh)["mean_z2"])
    # with a plain run beside them, a point's partners are left out again
    a2 = a.copy()
    a2[16] = 0  # point 4: one plain run and three partners
    t = point_metrics(y, g, mu, lp, pit, dh, a2)
    assert t["n_points"] == 6 and t["n_runs"] == 24


def test_train_counts_its_partner_runs():
    from experiments.cmd_train import _n_antithetic

    df = pd.DataFrame({"status": ["ok", "ok", "failed", "ok"], "antithetic": [0, 1, 1, 1]})
    assert _n_antithetic(df) == 2 and _n_antithetic(df.drop(columns="antithetic")) == 0


# --- from the review of the follow-up ------------------------------------------------------


def test_add_antithetic_keeps_every_row_of_the_design(quick_space, caplog):
    """Two designs concatenated with the same point ids: idempotence dropped the second
    one's rows (drop_duplicates on point_id, replicate, antithetic)."""
    a, b = quick_space.design(4, 2, seed=1), quick_space.design(4, 2, seed=2)
    both = pd.concat([a, b], ignore_index=True)
    thr = _thr(both)
    out = add_antithetic(both, thr, 2)
    plain = out[out.antithetic == 0]
    assert len(plain) == len(both) and set(plain.seed) == set(both.seed)
    below = both[np.exp(both.log_phi_n0) < thr]
    assert sorted(out[out.antithetic == 1].seed) == sorted(below.seed)
    assert add_antithetic(out, thr, 2).equals(out)  # still idempotent
    # a batch of a few points (doe run --augment) may lie on one side: no warning asked
    with caplog.at_level("WARNING"):
        add_antithetic(a, 1e-12, 2, warn=False)
        add_antithetic(a, 1.0, 2, warn=False)
    assert caplog.text == ""


def test_a_later_section_that_is_not_a_table_is_one_line(tmp_path, capsys):
    """`report = 5` (or doe/surrogate) above the tables: every command ended in an internal
    TypeError once check_sections parsed them all."""
    from experiments.cli import main

    for sec in ("doe", "surrogate", "report"):
        cfg = tmp_path / f"{sec}.toml"
        cfg.write_text(f"{sec} = 5\n[bridge]\nspan_m = 24.0\n")
        with pytest.raises(physics.ConfigError, match=rf"\[{sec}\] must be a table"):
            physics.load_scenario(cfg)
        assert main(["deterioration", "--config", str(cfg), "--json"]) == 2
        err = capsys.readouterr().err
        assert "must be a table" in err and len(err.strip().splitlines()) == 1, err


def test_store_ok_not_in_design_counts_a_repeated_run_once(tmp_path, capsys):
    """A design whose rows repeat a run key (only the categorical inputs vary) made
    store_ok_not_in_design negative (-4 here): rep.n_ok counts each repeated row."""
    import json

    cfg = _config(tmp_path, "")
    text = cfg.read_text()
    for old, new in (
        ("speed_range_mps = [11.5, 28.5]", "speed_range_mps = [20.0, 20.0]\n"
                                           "phi_n0_range = [4e-6, 4e-6]"),
        ("penetration_range_um = [0.0, 5500.0]", "penetration_range_um = [0.0, 0.0]"),
    ):  # fmt: skip
        assert old in text
        text = text.replace(old, new)
    cfg.write_text(text)
    from experiments.cli import main

    args = ["doe", "--config", str(cfg), "--store", str(tmp_path / "d.sqlite"), "--json",
            "--replicates", "1", "--no-progress"]  # fmt: skip
    assert main([*args, "--n", "8"]) == 0  # 8 rows, 4 runs (2 vehicles x 2 lanes)
    out = json.loads(capsys.readouterr().out)
    assert (out["run_now"], out["store_ok"], out["store_ok_not_in_design"]) == (4, 4, 0)


def test_point_metrics_take_flags_of_an_object_column():
    """0/1 in an object column (a pandas column that held pd.NA, filled with 0) were
    refused as 'got 0'; text is still refused."""
    g = np.repeat(np.arange(4), 3)
    y = np.random.default_rng(1).normal(size=12) + g
    args = (y, g, g + 0.1, np.zeros(12), np.full(12, 0.5), np.exp(g + 0.1))
    a = np.where(np.arange(12) % 3 == 2, 1, 0)
    want = point_metrics(*args, a)
    got = point_metrics(*args, pd.Series(list(a[:-1]) + [pd.NA]).fillna(1).to_numpy())
    assert got == want
    with pytest.raises(physics.InputError, match="0 or 1"):
        point_metrics(*args, np.array(["0"] * 12, dtype=object))
