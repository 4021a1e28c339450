"""Pieces of the report pipeline: configuration, scenario variants, the document, life changes,
and the ln D model of the Sobol' study against the reliability stage's own damage."""

import math
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import physics
from experiments.report.config import ReportConfig, load_report_inputs
from experiments.report.document import Figure, Section, Table, fmt, write_report
from experiments.report.studies.discussion import life_change
from experiments.report.variants import (
    environment_variant,
    iri_of_class,
    mechanism_variants,
    no_corrosion,
    road_variant,
)
from physics.errors import ConfigError
from surrogate.version import physics_model_version

CONFIGS = Path(str(resources.files("experiments").joinpath("configs")))


@pytest.fixture(scope="module")
def quick():
    return load_report_inputs(CONFIGS / "quick.toml")


def test_preset_files_still_load_in_every_other_command():
    # the report's settings sit in [report], which physics' parser keeps as read
    for name in ("quick.toml", "paper.toml"):
        physics.load_scenario(CONFIGS / name)
    sc, cfg, _ = load_report_inputs(CONFIGS / "quick.toml")
    assert cfg.physics_speeds != ReportConfig().physics_speeds  # the quick table was read


@pytest.mark.parametrize(
    "table, match",
    [
        ({"sobol": 3}, "unknown key"),
        ({"sobol_n": "many"}, "sobol_n must be int"),
        ({"sobol_n": 4}, r"sobol_n must be in \[16, "),
        ({"studies": ["speed", "weather"]}, "unknown studies"),
        ({"environments": [["carbon", "moon"]]}, "unknown corrosion environment"),
        ({"speed_classes": ["smooth"]}, "unknown road class"),
        ({"road_iri_spread": 1.5}, r"\[0, 1\)"),
        ({"physics_replicates": 1}, "physics_replicates"),
    ],
)
def test_bad_report_tables(table, match):
    with pytest.raises(ConfigError, match=match):
        ReportConfig.from_table(table)


def test_report_table_is_read_from_its_own_section(tmp_path):
    text = (CONFIGS / "quick.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("sobol_n = 512", "sobol = 512"))
    with pytest.raises(ConfigError, match=r"\[report\] unknown key\(s\) \['sobol'\]"):
        load_report_inputs(bad)
    bad.write_text(text.replace("[report]", "[meta.report]"))  # its former place is an error
    with pytest.raises(ConfigError, match=r"go in \[report\], not \[meta.report\]"):
        load_report_inputs(bad)
    sc = physics.load_scenario(CONFIGS / "quick.toml")
    assert sc.extra["report"]["sobol_n"] == 512  # kept as read for the report


def test_variants_share_the_physics_model_version(quick):
    sc, _, raw = quick
    v0 = physics_model_version(sc)
    variants = [no_corrosion(raw), *mechanism_variants(raw).values()]
    variants += [environment_variant(raw, "weathering", "rural"), road_variant(raw, "poor")]
    assert {physics_model_version(v) for v in variants} == {v0}


def test_no_corrosion_and_mechanisms(quick):
    sc, _, raw = quick
    det = sc.deterioration
    t = np.linspace(0, det.service_life_years, 7)
    nc = no_corrosion(raw).deterioration
    assert np.all(nc.corrosion.penetration_um(t) == 0)
    assert nc.strength.model == "none"
    mech = mechanism_variants(raw)
    only_loss = mech["section loss only"].deterioration
    assert_allclose(only_loss.corrosion.penetration_um(t), det.corrosion.penetration_um(t))
    assert only_loss.strength.model == "none"
    only_strength = mech["strength reduction only"].deterioration
    assert np.all(only_strength.corrosion.penetration_um(t) == 0)
    assert only_strength.strength == det.strength
    a_end = [v.deterioration.strength.curve("C", det.service_life_years).a_mpa3 for v in mech.values()]
    assert a_end[0] == a_end[1] == 1.44e12 and a_end[2] == a_end[3] < 1.44e12


@pytest.mark.parametrize("cls", ["good", "average", "poor"])
def test_constant_road_sits_at_the_class_centre(quick, cls):
    from physics.deterioration.road_condition import iri_to_phi_n0

    assert_allclose(iri_to_phi_n0(iri_of_class(cls)), physics.phi_n0_of_class(cls), rtol=1e-12)
    sc = road_variant(quick[2], cls)
    road = sc.deterioration.road
    h = road.history(np.arange(1.0, 31.0), np.full(30, 7e5))
    assert_allclose(h["phi_n0"], physics.phi_n0_of_class(cls), rtol=1e-12)
    assert not h["renovated"].any()


def test_fmt_and_life_change():
    assert fmt(math.inf) == "> horizon" and fmt(math.nan) == "-" and fmt(None) == "-"
    assert fmt(12.3456, ".3g") == "12.3"
    c, text = life_change(30.0, 40.0, 75.0)
    assert c == pytest.approx(-0.25) and text == "-25.0 %"
    c, text = life_change(30.0, None, 75.0)  # reference beyond the horizon: a bound
    assert c == pytest.approx(30 / 75 - 1) and "at least 60.0 % shorter" in text
    c, text = life_change(75.0, None, 75.0)  # the last block: shorter, no bound beyond 0
    assert c == 0.0 and "-0" not in text and text.startswith("shorter")
    assert math.isnan(life_change(None, None, 75.0)[0])
    assert math.isnan(life_change(None, 20.0, 75.0)[0])


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.img, self.href, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.img.append(a["src"])
        if tag == "a":
            self.href.append(a["href"])

    def handle_data(self, data):
        self.text.append(data)


def test_document_html_markdown_and_csv(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a.png").write_bytes(b"\x89PNG\r\n")
    full = pd.DataFrame({"x": [1.0, 2.0, 3.0], "name": ["<b>", "b", "c"]})
    sec = Section(
        "s1",
        "Title & more",
        (
            "A <paragraph>.",
            "- one\n- two",
            Figure("figures/a.png", "caption"),
            Table(full.head(1), "cap", "tables/t.csv", columns={"x": "x, m"}, csv_frame=full),
        ),
    )
    paths = write_report(tmp_path, "Report", "meta", [sec])
    p = _Refs()
    p.feed(paths["html"].read_text())
    assert p.img == ["figures/a.png"]
    assert "#s1" in p.href and "tables/t.csv" in p.href
    text = "".join(p.text)
    assert "A <paragraph>." in text and "<b>" not in text  # escaped, shown as text
    assert pd.read_csv(tmp_path / "tables" / "t.csv").shape == (3, 2)  # the full frame
    md = paths["markdown"].read_text()
    assert "| x, m |" in md and "![caption](figures/a.png)" in md
    assert not list(tmp_path.glob("*.tmp"))


def test_ln_damage_model_matches_the_limit_state(quick):
    """At the scenario's own road the Sobol' model's ln D equals the reliability stage's Miner
    damage of the same samples (the lnD model adds only the road's randomness)."""
    import torch

    from experiments.report.config import ReportConfig
    from experiments.report.context import ReportContext
    from experiments.report.studies.sensitivity import LnDamageModel
    from tests.reliability._fakes import AnalyticSurrogate

    sc, _, raw = quick
    ctx = ReportContext(sc, raw, ReportConfig(), AnalyticSurrogate(pen_high=2500.0), Path("."))
    k = 3
    model = LnDamageModel(ctx, k)
    rng = np.random.default_rng(4)
    x_ls = model.ls.joint().sample(64, rng)
    names = list(model.ls.joint().names)
    cols = [names.index(n) for n in ("sn_factor", "stress_error", "corrosion_a", "corrosion_b")]
    road = sc.deterioration.road
    x = np.column_stack([x_ls[:, cols], np.full(64, road.initial_iri_m_km), np.full(64, road.eta)])
    mine = model(x)
    with torch.no_grad():
        ref = np.log(model.ls.damage(torch.as_tensor(x_ls), k)[:, -1].numpy())
    # the analytic E[D_p] is exactly log-linear in ln phi, so the only differences are the
    # stress table's penetration interpolation at the phi nodes vs at the block's phi: ~1e-6
    assert_allclose(mine, ref, atol=1e-6)
    # without renovation, a rougher initial road or faster roughening can only raise ln D
    # (with renovation it need not: a rough road is renewed sooner)
    ctx2 = ReportContext(road_variant(raw, None, renovation=False), raw, ReportConfig(),
                         AnalyticSurrogate(pen_high=2500.0), Path("."))
    m2 = LnDamageModel(ctx2, k)
    base = m2(x)
    for j in (4, 5):
        x2 = x.copy()
        x2[:, j] *= 1.3
        assert np.all(m2(x2) > base)


@pytest.mark.parametrize("name", ["quick.toml", "paper.toml"])
def test_preset_doe_speeds_cover_the_speed_quadrature(name):
    # The surrogate's box is the span of its training speeds. A scrambled Sobol' (or LHS)
    # design of n points puts one point in each of the n equal slices of the speed range,
    # so the span reaches within (high - low) / n of each end; the Gauss nodes of the life
    # curves must lie inside that, or every life curve extrapolates in speed.
    from reliability.config import reliability_config
    from reliability.stress import speed_quadrature
    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace

    sc = physics.load_scenario(CONFIGS / name)
    doe = DoeConfig.from_scenario(sc)
    v = DesignSpace.from_scenario(sc, doe).variable("speed_mps")
    slack = (v.high - v.low) / doe.n_points
    rel = reliability_config(sc)
    for n in {rel.speed_nodes, rel.check.speed_nodes, 16}:
        nodes, _ = speed_quadrature(sc.traffic.speed, n)
        assert nodes.min() > v.low + slack and nodes.max() < v.high - slack, (name, n)
    # and the design's speeds do reach that far
    x = DesignSpace.from_scenario(sc, doe).from_unit(
        DesignSpace.from_scenario(sc, doe).unit_sample(doe.n_points, seed=doe.seed)
    )["speed_mps"]
    assert x.min() < v.low + slack and x.max() > v.high - slack


def test_html_check_fails_when_an_image_or_table_is_missing(tmp_path):
    from .report_html import html_problems

    (tmp_path / "figures").mkdir()
    png = tmp_path / "figures" / "a.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)
    frame = pd.DataFrame({"x": [1.0, 2.0]})
    sec = Section("s1", "T", (Figure("figures/a.png", "cap"),
                              Table(frame, "cap", "tables/t.csv")))
    write_report(tmp_path, "Report", "meta", [sec])
    assert html_problems(tmp_path, min_tables=1) == []
    assert html_problems(tmp_path, min_tables=2) == ["1 tables, expected at least 2"]
    png.unlink()
    assert html_problems(tmp_path) == ["missing figures/a.png"]
    png.write_text("not a png")
    assert html_problems(tmp_path) == ["not a PNG: figures/a.png"]
    (tmp_path / "tables" / "t.csv").unlink()
    assert "missing tables/t.csv" in html_problems(tmp_path)


def test_paper_frequency_ratio_matches_the_modal_model():
    # [surrogate] frequency_ratio of the paper preset is r(C) = f1(C) / f1(0), the first-mode
    # frequency of the corroded bridge over the pristine one, fitted to its modal model: a
    # stale fit (another bridge, faces or allowance) puts the crossing phase's harmonics off
    from physics import corroded_bridge
    from surrogate.evaluate import _base_bridge, run_settings
    from surrogate.surrogate_config import SurrogateConfig

    sc = physics.load_scenario(CONFIGS / "paper.toml")
    b1, b2 = SurrogateConfig.from_scenario(sc).frequency_ratio
    s = run_settings(sc)
    base, faces = _base_bridge(s), dict(s.corrosion_faces)
    f0 = base.modal.frequencies_hz[0]
    for c_mm in (2.75, 5.5):
        losses = {p: c_mm * 1e-3 * n for p, n in faces.items()}
        f = corroded_bridge(base, losses, min_thickness_m=s.min_thickness_m).modal.frequencies_hz[0]
        assert f / f0 == pytest.approx(1 + b1 * c_mm + b2 * c_mm**2, rel=0.005), c_mm


def test_paper_preset_can_see_the_web_thickness():
    # plate_thickness_input on the paper preset (issue 9): the network sees ln of the
    # remaining web thickness (the plate consumed first: 12 mm, two faces); the [doe]
    # penetration range stops at the web's allowance (5.5 mm per face, 1 mm left), where the
    # feature is finite, so training can start
    import tomllib

    from surrogate.config import DoeConfig
    from surrogate.surrogate_config import SurrogateConfig

    raw = tomllib.loads((CONFIGS / "paper.toml").read_text())
    assert raw["surrogate"]["plate_thickness_input"] is True
    raw["surrogate"]["plate_thickness_input"] = False
    assert SurrogateConfig.from_scenario(physics.scenario_from_mapping(raw)).plate_thickness == ()
    raw["surrogate"]["plate_thickness_input"] = True
    sc = physics.scenario_from_mapping(raw)
    cfg = SurrogateConfig.from_scenario(sc)
    assert cfg.plate_thickness == (12.0, 2.0)
    doe = DoeConfig.from_scenario(sc)
    t0, faces = cfg.plate_thickness
    left = t0 - faces * doe.penetration_range_um[1] * 1e-3
    assert left == pytest.approx(sc.deterioration.min_thickness_m * 1e3)


def test_a_reused_model_is_validated_again_when_the_validation_settings_change(tmp_path):
    """The report reuses a saved model whose runs and hyper-parameters match; its metrics
    came from the validation DOE of that time, so a change of [surrogate] validation_points
    (or replicates, seed, baselines) validates it again instead of showing stale numbers."""
    import tomllib

    from experiments.report.stages_model import run_doe_stage, surrogate_stage
    from physics.config import scenario_from_mapping
    from surrogate.persist import prediction_digest

    data = tomllib.loads((CONFIGS / "quick.toml").read_text())
    data["doe"].update(n_points=24, replicates=1)
    data["surrogate"] = {"hidden": [8], "epochs": 3, "validation_points": 4,
                         "validation_replicates": 2, "baselines": False, "patience": 0}  # fmt: skip

    def sc_with(**v):
        return scenario_from_mapping({**data, "surrogate": {**data["surrogate"], **v}})

    sc = sc_with()
    store, model_path = tmp_path / "runs.sqlite", tmp_path / "model.pt"
    run_doe_stage(sc, store)
    m1, info1 = surrogate_stage(sc, store, model_path)
    assert not info1["reused"]
    n_val = {k: v["n_points"] for k, v in m1.metrics_["validation"].items()}
    assert sum(n_val.values()) == 4
    m2, info2 = surrogate_stage(sc, store, model_path)
    assert info2["reused"] and "validated again" not in info2["reason"]
    sc2 = sc_with(validation_points=2)
    m3, info3 = surrogate_stage(sc2, store, model_path)
    assert info3["reused"] and "validated again" in info3["reason"]
    assert sum(v["n_points"] for v in m3.metrics_["validation"].values()) == 2
    assert m3.metrics_["validation_settings"]["validation_points"] == 2
    # saved: the next report with these settings reuses it as it is
    m4, info4 = surrogate_stage(sc2, store, model_path)
    assert info4["reused"] and "validated again" not in info4["reason"]
    assert sum(v["n_points"] for v in m4.metrics_["validation"].values()) == 2
    # baselines on, then off again: the second validation drops the first one's baselines
    m5, _ = surrogate_stage(sc_with(validation_points=2, baselines=True), store, model_path)
    assert set(m5.metrics_["baselines"]) == {"quadratic", "gp"}
    m6, info6 = surrogate_stage(sc2, store, model_path)
    assert "validated again" in info6["reason"] and "baselines" not in m6.metrics_
    assert "baseline_fit_runs" not in m6.metrics_
    # another validation seed: other points
    m7, info7 = surrogate_stage(sc_with(validation_points=2, validation_seed=5), store, model_path)
    assert "validated again" in info7["reason"]
    assert m7.metrics_["validation_settings"]["validation_seed"] == 5
    # settings that cannot change the metrics do not validate again
    _, info8 = surrogate_stage(
        sc_with(validation_points=2, validation_seed=5, gp_max_runs=7), store, model_path
    )
    assert "validated again" not in info8["reason"]  # no baselines: their cap is moot
    # the network is the one trained first: what caches downstream are keyed on is unchanged
    assert prediction_digest(m7) == prediction_digest(m1)
