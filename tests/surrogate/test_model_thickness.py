"""The remaining-plate-thickness input (``plate_thickness``) and the epoch schedule
(``epoch_selection``) of StressSurrogate, and their ``[surrogate]`` keys."""

import json
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from physics.config import scenario_from_mapping
from physics.errors import ConfigError, ExtrapolationWarning, InputError
from surrogate import StressSurrogate
from surrogate.surrogate_config import SurrogateConfig, first_consumed_plate

from ._checks import assert_first_layer_is_the_design

QUICK = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"
WEB = (12.0, 2.0)  # the quick bridge's web: 12 mm, two corroding faces


@pytest.fixture(scope="module")
def thick_model(runs):
    """A small surrogate that also sees ln of the web's remaining thickness."""
    return StressSurrogate(hidden=(16,), epochs=30, random_state=3, plate_thickness=WEB).fit(runs)


def _encoded(m, runs):
    from surrogate._inputs import encode_inputs

    x, _ = encode_inputs(runs[m.input_names_], m.input_names_, m.levels_)
    return x, torch.from_numpy(x)


def test_thickness_feature_is_ln_of_the_remaining_web(thick_model, runs):
    """The first layer sees (ln(12 - 2 C) - offset) / scale, the offset and scale spanning
    [-1, 1] over the training box, after the continuous inputs and before the levels; the
    folded first layer (prediction), the design rows (training) and the explicit product
    agree."""
    m, net = thick_model, thick_model.net_
    x, xt = _encoded(m, runs)
    lt = np.log(12.0 - 2.0 * runs.penetration_um.to_numpy() * 1e-3)
    assert_allclose(net.log_thickness(xt).numpy(), lt, rtol=1e-6, atol=1e-7)
    lo, hi = (np.log(12.0 - 2.0 * c * 1e-3) for c in m.bounds_["penetration_um"][::-1])
    assert_allclose(net.thickness_scale.numpy(), [0.5 * (lo + hi), 0.5 * (hi - lo)], rtol=1e-6)
    cont = [(x[:, j] - net.x_offset[j].item()) / net.x_scale[j].item() for j in range(3)]
    f = np.column_stack(
        [*cont, (lt - 0.5 * (lo + hi)) / (0.5 * (hi - lo)),
         np.eye(2)[x[:, 3].astype(int)], np.eye(2)[x[:, 4].astype(int)]]
    )  # fmt: skip
    z = net.design(xt)
    assert z.shape == (len(runs), 3 + 1 + 4)
    assert z[:, 3].min() == pytest.approx(-1, abs=1e-5) and z[:, 3].max() <= 1 + 1e-5
    assert_first_layer_is_the_design(net, xt, z, f)


def test_thickness_feature_in_every_prediction_path(thick_model, runs):
    """The batch path (surrogate._batch.mean_damage_plain), the DataFrame path, the moments
    and the tensor path agree; the tensor path's gradient in C carries d ln t / dC."""
    m = thick_model
    _, xt = _encoded(m, runs)
    with torch.no_grad():
        ref = m.net_.mean_damage(xt).numpy()
    assert_allclose(m.net_.mean_damage_batched(xt, chunk=50).numpy(), ref, rtol=1e-5)
    X = runs[m.input_names_]
    assert_allclose(m.predict(X), ref, rtol=1e-5)
    assert_allclose(m.predict_distribution(X).damage_mean, ref, rtol=1e-5)
    xg = xt[:6].clone().requires_grad_(True)
    m.predict(xg).sum().backward()
    # the same gradient without the thickness term differs: remove it by detaching ln t
    g_full = xg.grad[:, 2].clone()
    net = m.net_
    orig = net.log_thickness
    try:
        net.log_thickness = lambda x: orig(x.detach())
        xh = xt[:6].clone().requires_grad_(True)
        m.net_.mean_damage(xh).sum().backward()
    finally:
        del net.log_thickness
    assert torch.isfinite(g_full).all()
    assert not torch.allclose(g_full, xh.grad[:, 2], rtol=1e-3)


def test_thickness_roundtrip_and_old_files(thick_model, model, runs, tmp_path):
    """Saved with the feature, a model loads and predicts the same; a file written before
    the feature existed (no ``plate_thickness`` key) loads with it off."""
    from surrogate.persist import FORMAT, _checksum

    p = tmp_path / "t.pt"
    thick_model.save(p)
    back = StressSurrogate.load(p)
    X = runs[thick_model.input_names_].head(9)
    assert back.plate_thickness == WEB and back.net_.thickness == WEB
    assert_allclose(back.predict(X), thick_model.predict(X), rtol=0)
    model.save(p)
    blob = torch.load(p, weights_only=True)
    meta = json.loads(blob["meta"])
    del meta["params"]["plate_thickness"], meta["params"]["epoch_selection"]
    mj = json.dumps(meta, sort_keys=True)
    torch.save({"format": FORMAT, "meta": mj, "state": blob["state"],
                "sha256": _checksum(mj, blob["state"])}, p)  # fmt: skip
    old = StressSurrogate.load(p)
    assert old.plate_thickness == () and old.net_.thickness == ()
    assert old.epoch_selection == "held_out"
    assert_allclose(old.predict(X), model.predict(X), rtol=0)
    assert "thickness_scale" not in model.net_.state_dict()


def test_consumed_plate_is_refused_everywhere(thick_model, model, runs):
    """At C >= 6 mm the 12 mm web with two faces is gone (ln t undefined): every entry
    point refuses with one line naming the input; the model without the feature still
    extrapolates there. Just below, the model extrapolates (with a warning)."""
    X = runs[thick_model.input_names_].head(4).copy()
    _, t = _encoded(thick_model, runs.head(4))
    for c in (6000.0, 7000.0):
        bad = X.assign(penetration_um=[0.0, c, 100.0, 100.0])
        tb = t.clone()
        tb[1, 2] = c
        calls = [
            lambda b=bad: thick_model.predict(b),
            lambda b=bad: thick_model.predict_distribution(b),
            lambda b=bad: thick_model.sample(b, np.random.default_rng(0)),
            lambda b=bad: thick_model.predict_cdf(b, np.zeros(4)),
            lambda b=bad: thick_model.score(
                runs.head(4).assign(penetration_um=b.penetration_um.values)
            ),
            lambda tb=tb: thick_model.predict(tb.requires_grad_(True)),
        ]
        for call in calls:
            with pytest.raises(InputError, match="penetration_um .* consumed") as e:
                call()
            assert "\n" not in str(e.value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        assert np.isfinite(model.predict(X.assign(penetration_um=7000.0))).all()
        assert np.isfinite(thick_model.predict(X.assign(penetration_um=5990.0))).all()


def test_thickness_checks_at_fit(thick_model, runs):
    with pytest.raises(InputError, match="consumed at penetration_um 5500"):
        StressSurrogate(epochs=1, plate_thickness=(11.0, 2.0)).fit(runs)
    for bad in ((12.0,), (12.0, 0.0), (-1.0, 2.0), (float("nan"), 2.0)):
        with pytest.raises(InputError, match="plate_thickness must be"):
            StressSurrogate(epochs=1, plate_thickness=bad).fit(runs)
    with pytest.raises(InputError, match="plate_thickness"):
        StressSurrogate(hidden=(16,), epochs=1).fit(runs, warm_start=thick_model)
    StressSurrogate(hidden=(16,), epochs=1, plate_thickness=WEB).fit(runs, warm_start=thick_model)


def _scenario(surrogate=None, **edit):
    data = tomllib.loads(QUICK.read_text())
    if surrogate is not None:
        data["surrogate"] = surrogate
    for path, v in edit.items():
        node = data
        *head, last = path.split("__")
        for k in head:
            node = node[k]
        node[last] = v
    return scenario_from_mapping(data)


def test_config_plate_thickness_input():
    """``plate_thickness_input = true`` takes the first consumed plate of the bridge: the
    web (12 mm, 2 faces, 5.5 mm allowance per face) on the quick preset; with the web not
    corroding, the bottom flange (25 mm, 2 faces: 12 mm) before the top flange (20 mm,
    1 face: 19 mm); parsed strictly."""
    assert SurrogateConfig.from_scenario(_scenario({})).plate_thickness == ()
    cfg = SurrogateConfig.from_scenario(_scenario({"plate_thickness_input": True}))
    assert cfg.plate_thickness == WEB
    assert cfg.estimator_params(3.0)["plate_thickness"] == WEB
    sc = _scenario({"plate_thickness_input": False})
    assert SurrogateConfig.from_scenario(sc).plate_thickness == ()
    faces = {"top_flange": 1, "web": 0, "bottom_flange": 2}
    sc = _scenario({"plate_thickness_input": True}, deterioration__corrosion__faces=faces)
    assert first_consumed_plate(sc) == ("bottom_flange", 25.0, 2)
    assert SurrogateConfig.from_scenario(sc).plate_thickness == (25.0, 2.0)
    faces = {"top_flange": 1, "web": 0, "bottom_flange": 0}
    sc = _scenario({"plate_thickness_input": True}, deterioration__corrosion__faces=faces)
    assert first_consumed_plate(sc) == ("top_flange", 20.0, 1)
    with pytest.raises(ConfigError, match="plate_thickness_input must be bool"):
        SurrogateConfig.from_scenario(_scenario({"plate_thickness_input": "yes"}))
    faces = {"top_flange": 0, "web": 0, "bottom_flange": 0}
    sc = _scenario({"plate_thickness_input": True}, deterioration__corrosion__faces=faces)
    with pytest.raises(ConfigError, match="plate_thickness_input = true: no plate corrodes"):
        SurrogateConfig.from_scenario(sc)


def test_epoch_selection_fixed_runs_every_epoch(runs):
    """ "fixed": the split network runs all ``epochs`` (no early stopping, whatever the
    patience) and the refit runs ``epochs``; "held_out" keeps the best held-out epoch,
    well before the end on this setting (see test_patience_stops_the_split_run)."""
    kw = dict(hidden=(16,), epochs=200, learning_rate=3e-2, random_state=3, patience=10)
    held = StressSurrogate(**kw).fit(runs)
    fixed = StressSurrogate(**kw, epoch_selection="fixed").fit(runs)
    assert held.best_epoch_ < 190 and held.history_[-1][0] < 200
    assert fixed.best_epoch_ == 200 and fixed.history_[-1][0] == 200
    assert fixed.metrics_["holdout_info"]["early_stopping"].startswith("none")
    # same seed: the held-out run (stopped early) is the fixed run's beginning
    k = len(held.history_)
    assert_allclose(np.array(fixed.history_[:k]), np.array(held.history_), rtol=1e-6)
    with pytest.raises(InputError, match="epoch_selection must be"):
        StressSurrogate(epoch_selection="best").fit(runs)


def test_config_epoch_selection():
    cfg = SurrogateConfig.from_scenario(_scenario({"epoch_selection": "fixed"}))
    assert cfg.estimator_params(3.0)["epoch_selection"] == "fixed"
    assert SurrogateConfig.from_scenario(_scenario({})).epoch_selection == "held_out"
    with pytest.raises(ConfigError, match="epoch_selection must be"):
        SurrogateConfig.from_scenario(_scenario({"epoch_selection": "last"}))
    with pytest.raises(ConfigError, match="epoch_selection must be str"):
        SurrogateConfig.from_scenario(_scenario({"epoch_selection": 1}))


@pytest.fixture(scope="module")
def cal_model(runs):
    return StressSurrogate(hidden=(16,), epochs=30, random_state=3, calibrate_spread=True).fit(runs)


def _unscaled(m):
    u = m.copy()
    u.net_.sd_scale.fill_(1.0)
    return u


def test_spread_scale_is_the_held_out_rms_z(cal_model, runs):
    """Gaussian form: c^2 is the mean z^2 of the held-out runs' standardized residuals
    under the split network, i.e. the c that maximises their likelihood; a mixture's c
    (found numerically) is the likelihood's optimum too."""
    from surrogate._inputs import encode_inputs
    from surrogate._net import mixture_log_prob
    from surrogate._train import _fit_spread_scale, log_targets

    m = _unscaled(cal_model)
    x, _ = encode_inputs(runs[m.input_names_], m.input_names_, m.levels_)
    yd = torch.from_numpy(log_targets(runs, 3.0)[0]).float()
    with torch.no_grad():
        p = m.net_(torch.from_numpy(x))
    z = (yd - p["mu_d"][:, 0, 0]) / p["sd_d"][:, 0, 0]
    c = _fit_spread_scale(m.net_, torch.from_numpy(x), yd)
    assert c == pytest.approx(float(torch.sqrt(torch.mean(z.double() ** 2))), rel=1e-6)
    assert cal_model.spread_scale_ == cal_model.metrics_["holdout_info"]["spread_scale"]
    assert cal_model.spread_scale_ != 1.0
    mix = StressSurrogate(hidden=(16,), epochs=20, form="mixture", calibrate_spread=True)
    mix = _unscaled(mix.fit(runs))
    xm = torch.from_numpy(x)
    cm = _fit_spread_scale(mix.net_, xm, yd)
    assert cm != pytest.approx(1.0, abs=0.03)
    with torch.no_grad():
        q = mix.net_(xm)

        def nll(c):
            return -float(mixture_log_prob({**q, "sd_d": q["sd_d"] * c}, yd).mean())

    assert nll(cm) <= min(nll(cm * 1.03), nll(cm / 1.03))


def test_spread_scale_widens_intervals_not_the_mean(cal_model, runs):
    """c multiplies the spread of ln D_p in log_damage_std, sample and predict_cdf;
    E[D_p] (predict, damage_mean) stays that of the trained spread."""
    m, u = cal_model, _unscaled(cal_model)
    c = m.spread_scale_
    X = runs[m.input_names_].head(40)
    a, b = m.predict_distribution(X), u.predict_distribution(X)
    assert_allclose(a.log_damage_std, c * b.log_damage_std, rtol=1e-5)
    assert_allclose(a.damage_mean, b.damage_mean, rtol=1e-6)
    assert_allclose(a.damage_mean, m.predict(X), rtol=1e-5)
    assert_allclose(a.log_damage_mean, b.log_damage_mean, rtol=1e-6)
    y = a.log_damage_mean.to_numpy() + a.log_damage_std.to_numpy()
    assert_allclose(m.predict_cdf(X, y), 0.8413, atol=1e-3)  # mu + 1 calibrated sigma
    s = np.log(m.sample(X.head(2), np.random.default_rng(1), 20000))
    assert_allclose(s.std(1), a.log_damage_std.head(2), rtol=0.02)  # 20,000 draws: 0.5 %


def test_spread_scale_persists_and_defaults(cal_model, model, runs, tmp_path):
    p = tmp_path / "c.pt"
    cal_model.save(p)
    back = StressSurrogate.load(p)
    X = runs[cal_model.input_names_].head(9)
    assert back.spread_scale_ == pytest.approx(cal_model.spread_scale_, rel=1e-7)
    assert_allclose(
        back.predict_distribution(X).log_damage_std,
        cal_model.predict_distribution(X).log_damage_std,
        rtol=0,
    )
    assert model.spread_scale_ == 1.0 and "sd_scale" not in model.net_.state_dict()
    model.save(p)
    assert StressSurrogate.load(p).spread_scale_ == 1.0
    # no held-out points: nothing to fit c on
    none = StressSurrogate(hidden=(16,), epochs=2, validation_fraction=0.0, calibrate_spread=True)
    assert none.fit(runs).spread_scale_ == 1.0
    # a warm start trains with the trained spread (c reset to 1) and fits c anew
    warm = StressSurrogate(hidden=(16,), epochs=2, random_state=3, calibrate_spread=True)
    warm.fit(runs, warm_start=cal_model)
    assert cal_model.net_.sd_scale.item() == pytest.approx(cal_model.spread_scale_)
    with pytest.raises(InputError, match="calibrate_spread"):
        StressSurrogate(hidden=(16,), epochs=1).fit(runs, warm_start=cal_model)


def test_config_calibrate_spread():
    cfg = SurrogateConfig.from_scenario(_scenario({"calibrate_spread": True}))
    assert cfg.estimator_params(3.0)["calibrate_spread"] is True
    assert SurrogateConfig.from_scenario(_scenario({})).calibrate_spread is False
    with pytest.raises(ConfigError, match="calibrate_spread must be bool"):
        SurrogateConfig.from_scenario(_scenario({"calibrate_spread": 1}))


def test_spread_scale_is_fitted_on_the_held_out_points_and_used_everywhere(runs):
    """With refit=False the saved network is the split network: c^2 is the mean z^2 of the
    held-out design points' runs (not of the training rows); score and the tensor path use
    the calibrated spread, the tensor path's E[D_p] the trained one, as the DataFrame's."""
    from surrogate._train import log_targets, point_keys

    m = StressSurrogate(
        hidden=(16,), epochs=30, random_state=3, calibrate_spread=True, refit=False
    ).fit(runs)
    ok = runs[runs["status"] == "ok"] if "status" in runs else runs
    groups, keys = point_keys(ok, m.input_names_)
    held = np.isin(keys[groups], list(m.holdout_points_))
    assert 0 < held.sum() < len(ok)
    u = _unscaled(m)
    d = u.predict_distribution(ok[m.input_names_])
    yd = log_targets(ok, m.m_)[0]
    z = (yd - d["log_damage_mean"].to_numpy()) / d["log_damage_std"].to_numpy()
    assert m.spread_scale_ == pytest.approx(np.sqrt(np.mean(z[held] ** 2)), rel=1e-4)
    assert m.spread_scale_ != pytest.approx(np.sqrt(np.mean(z[~held] ** 2)), rel=1e-2)
    # score: the Gaussian log density of ln D_p with sigma c
    a = m.predict_distribution(ok[m.input_names_])
    mu, sd = a["log_damage_mean"].to_numpy(), a["log_damage_std"].to_numpy()
    lp = -0.5 * ((yd - mu) / sd) ** 2 - np.log(sd) - 0.5 * np.log(2 * np.pi)
    assert m.score(ok) == pytest.approx(lp.mean(), rel=1e-5)
    assert m.score(ok) != pytest.approx(u.score(ok), rel=1e-4)
    # the tensor path (with gradients) gives the DataFrame path's E[D_p], of the trained spread
    X = ok[m.input_names_].head(20)
    _, xt = _encoded(m, X)
    xg = xt.clone().requires_grad_(True)
    assert_allclose(m.predict(xg).detach().numpy(), m.predict(X), rtol=1e-5)
    assert_allclose(m.predict(X), u.predict(X), rtol=1e-6)


def test_calibrate_spread_must_be_a_bool(runs):
    with pytest.raises(InputError, match="calibrate_spread must be True or False"):
        StressSurrogate(calibrate_spread="yes").fit(runs)


def test_epoch_selection_fixed_keeps_the_last_state_not_the_best(runs):
    # same seed, every epoch run by both: "held_out" then loads its best epoch's state,
    # "fixed" keeps the last one, so the two networks differ when the best came earlier
    kw = dict(hidden=(16,), epochs=200, learning_rate=3e-2, random_state=3, refit=False)
    held = StressSurrogate(**kw, patience=None).fit(runs)
    fixed = StressSurrogate(**kw, epoch_selection="fixed").fit(runs)
    assert held.best_epoch_ < 190
    X = runs[held.input_names_].head(30)
    assert not np.allclose(fixed.predict(X), held.predict(X), rtol=1e-4)
