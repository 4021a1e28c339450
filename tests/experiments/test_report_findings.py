"""The discussion's verdicts on the paper's findings, on synthetic lives both ways: the text
can only claim agreement that the numbers show (experiments/report/studies/findings.py)."""

import math

import pandas as pd
import pytest

from experiments.report.studies.discussion import design_point_switches
from experiments.report.studies.findings import (
    Reduction,
    paper_findings,
    reduction,
    road_effect,
)

ROADS = ["constant good road", "constant average road", "constant poor road"]
LEVELS = ["section loss + strength reduction", "carbon steel, rural", "carbon steel, marine"]


def _lives(none=50.0, sl=48.0, sr=15.0, both=14.0, roads=(40.0, 30.0, 20.0), rural=18.0,
           marine=12.0):
    return {
        "no corrosion": none, "section loss only": sl, "strength reduction only": sr,
        "section loss + strength reduction": both, **dict(zip(ROADS, roads, strict=True)),
        "carbon steel, rural": rural, "carbon steel, marine": marine,
    }


def _verdicts(lives, horizon=75.0):
    f = paper_findings(lives, horizon, road_labels=ROADS, level_labels=LEVELS)
    return {x.key: x for x in f}


def test_the_papers_picture_agrees_on_all_three():
    # section loss -4 %, road 50 %, strength -70 %, all levels > 60 %
    v = _verdicts(_lives())
    assert [x.verdict for x in v.values()] == ["agrees"] * 3
    assert v["section_loss_vs_road"].values["section_loss"].lo == pytest.approx(0.04)
    assert v["section_loss_vs_road"].values["road"].lo == pytest.approx(0.5)
    assert "4.0 %" in v["section_loss_vs_road"].text and "50.0 %" in v["section_loss_vs_road"].text


def test_the_pre_change_report_differs_where_it_claimed_agreement():
    # the lives of the report before the B truncation: section loss alone -78.8 %, strength
    # reduction alone -40.4 %, roads 12-16 years: the old text said "as in the paper" twice
    v = _verdicts(_lives(none=52.0, sl=11.0, sr=31.0, both=12.0, roads=(12.0, 14.0, 16.0),
                         rural=30.0, marine=12.0))
    assert v["section_loss_vs_road"].verdict == "differs"
    assert v["strength_dominates"].verdict == "differs"
    assert v["over_60"].verdict == "differs"  # rural -42.3 % does not reach 60 %
    assert "1 of 3" not in v["over_60"].text and "2 of 3 exceed" in v["over_60"].text


def test_each_finding_flips_alone():
    base = _lives()
    assert _verdicts({**base, "section loss only": 35.0})["section_loss_vs_road"].verdict == "differs"
    # 26 % section-loss effect vs road 50 %: more than half of it: not "much less"
    assert _verdicts({**base, "section loss only": 37.0})["section_loss_vs_road"].verdict == "differs"
    assert _verdicts({**base, "section loss only": 38.0})["section_loss_vs_road"].verdict == "agrees"
    assert _verdicts({**base, "strength reduction only": 49.0})["strength_dominates"].verdict == "differs"
    # equal effects: strength reduction does not dominate
    assert _verdicts({**base, "strength reduction only": 48.0})["strength_dominates"].verdict == "differs"
    assert _verdicts({**base, "carbon steel, rural": 21.0})["over_60"].verdict == "differs"
    assert _verdicts({**base, "carbon steel, rural": 19.9})["over_60"].verdict == "agrees"


def test_lives_beyond_the_horizon_give_bounds_and_undecided_verdicts():
    assert reduction(30.0, None, 75.0) == Reduction(0.6, 1.0)  # at least 60 %: not > 60 %
    assert reduction(None, 50.0, 75.0) == Reduction(-math.inf, 1.0 - 75.0 / 50.0)
    assert reduction(None, None, 75.0).text().startswith("unknown")
    assert reduction(30.0, None, 75.0).text() == "at least 60.0 %"
    # no-corrosion life beyond the horizon: strength -> life 20 (>= 73 %), section loss -> 74
    # (>= 1.3 %): the intervals overlap, so neither order is claimed
    v = _verdicts(_lives(none=None, sl=74.0, sr=20.0, both=18.0, rural=10.0, marine=10.0))
    assert v["strength_dominates"].verdict == "undecided"
    assert v["over_60"].verdict == "agrees"  # every level >= 1 - 18/75 = 76 %
    v = _verdicts(_lives(none=None, sl=None, sr=20.0, both=18.0, rural=40.0))
    assert v["over_60"].verdict == "undecided"  # rural: >= 46.7 %, may or may not pass 60 %
    assert "undecided" in v["over_60"].text
    assert road_effect([None, 30.0], 75.0) == Reduction(0.6, 1.0)
    assert road_effect([None, None], 75.0) == Reduction(0.0, 1.0)


def test_missing_cases_drop_findings_not_invent_them():
    lives = _lives()
    del lives["strength reduction only"]
    keys = [f.key for f in paper_findings(lives, 75.0, road_labels=ROADS, level_labels=LEVELS)]
    assert keys == ["section_loss_vs_road", "over_60"]
    keys = [f.key for f in paper_findings(lives, 75.0, road_labels=ROADS[:1], level_labels=[])]
    assert keys == []  # one road condition gives no road effect; no levels, no finding 3
    assert paper_findings({"x": 1.0}, 75.0, road_labels=[], level_labels=["x"]) == []


def _curve(beta, a=None, b=None):
    c = pd.DataFrame({"year": range(1, len(beta) + 1), "beta_fatigue": beta,
                      "n_outside_box": [0] * len(beta)})
    if a is not None:
        c["x_corrosion_a"], c["x_corrosion_b"] = a, b
    return c


def test_design_point_switches_find_steps_not_smooth_decrease():
    smooth = [10.0, 8.0, 6.6, 5.6, 4.9, 4.4, 4.0, 3.7]  # drops 2.0, 1.4, 1.0, ... : none
    assert design_point_switches(_curve(smooth)) == []
    # the section-loss-only curve of the fresh paper report: -0.16, -0.78, -0.22
    beta = [6.80, 6.62, 6.46, 5.68, 5.46, 5.25]
    a = [90.0, 93.4, 97.8, 649.5, 595.6, 550.0]
    b = [0.64, 0.657, 0.685, 1.0, 1.0, 1.0]
    sw = design_point_switches(_curve(beta, a, b))
    assert len(sw) == 1 and sw[0]["year"] == 4 and sw[0]["drop"] == pytest.approx(0.78)
    assert sw[0]["corrosion_a_before"] == 97.8 and sw[0]["corrosion_b_after"] == 1.0


def test_one_block_apart_is_undecided_with_yearly_blocks():
    # the fresh paper report: section loss only 29, strength reduction only 30, none 50
    lives = _lives(none=50.0, sl=29.0, sr=30.0, both=25.0, roads=(25.0, 23.0, 14.0))
    v = {f.key: f for f in paper_findings(lives, 75.0, road_labels=ROADS, level_labels=LEVELS,
                                          block=1.0)}
    assert v["strength_dominates"].verdict == "undecided"
    sl = v["strength_dominates"].values["section_loss"]
    assert (sl.lo, sl.hi) == pytest.approx((1 - 29 / 49, 1 - 28 / 50))
    assert sl.text() == "40.8–44.0 %"
    assert v["section_loss_vs_road"].verdict == "differs"  # 41-44 % vs half of 42-48 %
    road = v["section_loss_vs_road"].values["road"]
    assert (road.lo, road.hi) == pytest.approx((1 - 14 / 24, 1 - 13 / 25))
    assert v["over_60"].verdict == "differs"  # 49-52 % at most
    # without the block resolution the one year would decide it
    assert _verdicts(lives)["strength_dominates"].verdict == "differs"
    # three blocks apart is decided with yearly blocks
    lives3 = {**lives, "strength reduction only": 33.0}
    v3 = {f.key: f for f in paper_findings(lives3, 75.0, road_labels=ROADS,
                                           level_labels=LEVELS, block=1.0)}
    assert v3["strength_dominates"].verdict == "differs"
