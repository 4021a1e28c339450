"""StressSurrogate: warm start, the split by design point, the box, sampling, score.

Each test is aimed at one way the code could be wrong (named in its docstring) and
fails when the code is broken that way.
"""

import warnings

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from physics.errors import ExtrapolationWarning, InputError
from surrogate import StressSurrogate
from surrogate._train import point_keys
from surrogate.validation import evaluate, residual_table


def test_warm_start_continues_from_the_weights(model, runs):
    """Kills: warm_start ignored (a fresh network trained instead)."""
    X = runs[model.input_names_].head(30)
    kw = dict(hidden=(16,), epochs=1, learning_rate=1e-12, random_state=3)
    warm = StressSurrogate(**kw).fit(runs, warm_start=model)
    # Adam moves each weight by about lr per step: 1e-12 x a few steps changes nothing
    assert_allclose(warm.predict(X), model.predict(X), rtol=1e-6)
    cold = StressSurrogate(**kw).fit(runs)
    assert not np.allclose(cold.predict(X), model.predict(X), rtol=0.1)


def test_warm_start_keeps_the_scalers(model, runs):
    """Kills: the warm start recomputing the input/output scalers from the new runs."""
    low = runs[runs.speed_mps < runs.speed_mps.median()]
    warm = StressSurrogate(hidden=(16,), epochs=1, random_state=3).fit(low, warm_start=model)
    for b in ("x_offset", "x_scale", "y_offset", "y_scale"):
        assert torch.equal(getattr(warm.net_, b), getattr(model.net_, b)), b
    # the box only grows
    assert warm.bounds_["speed_mps"] == model.bounds_["speed_mps"]


def test_warm_start_refuses_another_m(model, runs):
    """Kills: a warm start from a model of another S-N slope m accepted silently."""
    with pytest.raises(InputError, match="m = 3.0"):
        StressSurrogate(hidden=(16,), epochs=1, m=5.0).fit(runs, warm_start=model)


def test_holdout_is_whole_design_points(model, runs):
    """Kills: a split by rows (replicates of a point on both sides) and "holdout" metrics
    computed on the training points."""
    names = model.input_names_
    hold = model.metrics_["holdout"]
    n_points = sum(m["n_points"] for m in hold.values())
    n_runs = sum(m["n_runs"] for m in hold.values())
    g, keys = point_keys(runs, names)
    assert n_points == round(0.2 * len(keys)) == len(model.holdout_points_)
    # every run of every held-out point is in the holdout, so no point is on both sides
    per_point = np.bincount(g)
    held = np.isin(keys, model.holdout_points_)
    assert n_runs == per_point[held].sum() == 4 * n_points
    assert model.metrics_["holdout_info"]["held_out"]


def test_warm_start_holds_out_only_unseen_points(runs):
    """Kills: a warm start drawing its hold-out among points the previous model was
    trained on (it was refit on all of them, so they are not held out)."""
    names = ["speed_mps", "log_phi_n0", "penetration_um", "vehicle", "lane"]
    g, keys = point_keys(runs, names)
    first = runs[g < 32]
    old = StressSurrogate(hidden=(16,), epochs=5, random_state=1).fit(first)
    assert set(old.trained_points_) == set(keys[:32])  # refit: every point
    new = StressSurrogate(hidden=(16,), epochs=5, random_state=1).fit(runs, warm_start=old)
    assert len(new.holdout_points_) == round(0.2 * 16)  # a share of the new points
    assert set(new.holdout_points_) <= set(keys[32:])
    assert set(new.trained_points_) == set(keys)
    # nothing new: nothing can be held out, and no metrics pretend otherwise
    again = StressSurrogate(hidden=(16,), epochs=1, random_state=1).fit(runs, warm_start=new)
    assert again.metrics_["holdout"] is None and again.holdout_points_ == ()


def test_trained_points_survive_save_load(runs, tmp_path):
    m = StressSurrogate(hidden=(8,), epochs=2, refit=False, random_state=2).fit(runs)
    m.save(tmp_path / "m.pt")
    back = StressSurrogate.load(tmp_path / "m.pt")
    assert back.trained_points_ == m.trained_points_
    # without refit the held-out points were never trained on
    assert not set(m.holdout_points_) & set(m.trained_points_)


def test_extrapolation_counts_rows_not_cells(model, runs):
    """Kills: the count summing outside cells over columns (one row, two columns: 2)."""
    X = runs[model.input_names_].head(6).reset_index(drop=True).copy()
    X.loc[0, "speed_mps"] = 100.0
    X.loc[0, "penetration_um"] = 1e4
    with pytest.warns(ExtrapolationWarning, match="1 of 6") as rec:
        model.predict(X)
    assert model.n_extrapolated_ == 1
    assert [w.message.n_outside for w in rec if w.category is ExtrapolationWarning] == [1]
    model.predict(runs[model.input_names_].head(6))
    assert model.n_extrapolated_ == 0


def test_no_warning_at_the_box_edge(model, runs):
    """Kills: bounds rounded to float32 (a float64 tensor at the edge warns) and a tolerance
    below float32's rounding (a DataFrame at the edge, encoded in float32, warns)."""
    names = model.input_names_
    base = runs[names].head(1).reset_index(drop=True)
    for c in names:
        if c in model.levels_:
            continue
        # the box is the float64 range of the runs, not its float32 rounding
        assert model.bounds_[c] == (float(runs[c].min()), float(runs[c].max()))
        for edge in (runs[c].min(), runs[c].max()):
            X = base.assign(**{c: float(edge)})
            t = torch.tensor(
                [
                    [
                        float(X[n].iloc[0])
                        if n not in model.levels_
                        else model.levels_[n].index(X[n].iloc[0])
                        for n in names
                    ]
                ],
                dtype=torch.float64,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("error", ExtrapolationWarning)
                model.predict(X)
                model.predict(t)


def test_sample_spread_matches_log_damage_std(model, runs):
    """Kills: sample() drawing with a wrong sigma (e.g. doubled)."""
    X = runs[model.input_names_].head(4)
    n = 20000
    s = np.log(model.sample(X, np.random.default_rng(1), n))
    sd = model.predict_distribution(X).log_damage_std.to_numpy()
    # the SE of a Gaussian sample's std is sd / sqrt(2 n): 0.5 % at n = 20,000; 4 SE
    assert_allclose(s.std(1, ddof=1), sd, rtol=4 / np.sqrt(2 * n))


def test_score_uses_only_successful_runs(model, runs):
    """Kills: score() not filtering status like fit() (a failed run has no D_p)."""
    failed = runs.head(1).assign(status="failed", n_cycles=np.nan, s_re_mpa=np.nan)
    import pandas as pd

    both = pd.concat([runs, failed], ignore_index=True)
    assert model.score(both) == pytest.approx(model.score(runs), rel=1e-12)


def test_residual_table_z_uses_the_metrics_standard_error(model, runs):
    """Kills: residual_table using each point's own 4-replicate variance while
    point_metrics uses the lane's pooled variance (its z^2 would not match mean_z2)."""
    t = residual_table(model, runs)
    met = evaluate(model, runs)
    for lane, g in t.groupby("lane"):
        assert_allclose(np.mean(g.z**2), met[f"lane_{lane}"]["mean_z2"], rtol=1e-6)


def test_metrics_per_lane_and_vehicle(model, runs):
    met = evaluate(model, runs, by=("lane", "vehicle"))
    assert set(met) == {f"lane_{a}/vehicle_{v}" for a in (0, 1) for v in ("hs20", "two_axle")}
    assert sum(m["n_runs"] for m in met.values()) == len(runs)
    assert set(model.metrics_["holdout_by_lane_vehicle"]) <= set(met)


def test_predict_cdf_is_the_pit(model, runs):
    from surrogate.validation import pit_values

    X = runs[model.input_names_].head(5)
    d = model.predict_distribution(X)
    from scipy.stats import norm

    y = d.log_damage_mean.to_numpy() + d.log_damage_std.to_numpy()  # one sd above the mean
    assert_allclose(model.predict_cdf(X, y), norm.cdf(1.0), rtol=1e-5)
    assert pit_values(model, runs).shape == (len(runs),)


def test_warm_start_of_unknown_points_is_labelled_not_held_out(model, runs):
    """A warm start that does not know its training points (e.g. a file written before
    they were stored) cannot hold anything out for sure: its hold-out says so."""
    old = model.copy()
    old.trained_points_ = ()
    new = StressSurrogate(hidden=(16,), epochs=2, random_state=3).fit(runs, warm_start=old)
    assert new.metrics_["holdout_info"]["held_out"] is False
    assert model.metrics_["holdout_info"]["held_out"] is True


def test_no_hold_out_is_said_so_in_the_metadata(runs):
    """validation_fraction 0 (or too few points for one): the metadata must not claim a
    held-out split network and early stopping that did not happen."""
    m = StressSurrogate(hidden=(8,), epochs=2, validation_fraction=0.0, random_state=1).fit(runs)
    info = m.metrics_["holdout_info"]
    assert info["held_out"] is False and info["n_points"] == 0
    assert "no point held out" in info["network"] and info["early_stopping"].startswith("none")


def test_prediction_digest_follows_the_network_not_the_metrics(model, tmp_path):
    """What the report keys its life and check caches on: stable through save and load and
    a change of the recorded metrics; changed by any change of the network."""
    import copy

    from surrogate.persist import prediction_digest

    d = prediction_digest(model)
    model.save(tmp_path / "m.pt")
    back = StressSurrogate.load(tmp_path / "m.pt")
    assert prediction_digest(back) == d
    back.metrics_["validation"] = {"lane_0": {"mean_z2": 1.0}}
    back.fit_time_s_ = 123.0
    assert prediction_digest(back) == d
    other = copy.deepcopy(back)
    with torch.no_grad():
        next(other.net_.parameters()).view(-1)[0] += 1e-6
    assert prediction_digest(other) != d
