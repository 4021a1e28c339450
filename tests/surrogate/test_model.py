"""StressSurrogate on a tiny DOE of the quick preset: interface, inputs, persistence."""

import warnings

import numpy as np
import pandas as pd
import pytest
import torch
from numpy.testing import assert_allclose

from physics.errors import ExtrapolationWarning, InputError
from surrogate import StressSurrogate
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace
from surrogate.runner import run_doe
from surrogate.store import RunStore
from surrogate.version import physics_model_version

from ._checks import assert_first_layer_is_the_design


def test_learned_state(model, runs):
    assert model.input_names_ == ["speed_mps", "log_phi_n0", "penetration_um", "vehicle", "lane"]
    assert model.bounds_["vehicle"] == ("hs20", "two_axle")
    assert model.bounds_["lane"] == (0, 1)
    lo, hi = model.bounds_["speed_mps"]
    assert lo == pytest.approx(runs.speed_mps.min(), rel=1e-6)
    assert hi == pytest.approx(runs.speed_mps.max(), rel=1e-6)
    assert model.m_ == 3.0
    assert model.model_version_ == runs.model_version.iloc[0]
    assert model.metrics_["holdout"]["lane_0"]["n_points"] > 0


def test_distribution_consistent(model, runs):
    X = runs[model.input_names_].head(20)
    d = model.predict_distribution(X)
    for c in ("log_damage_mean", "log_damage_std", "damage_mean", "s_re_mpa", "n_cycles"):
        assert c in d and np.isfinite(d[c]).all()
    # E[D_p] of a one-component lognormal is exp(mu + sigma^2/2); S_re^m N_c = E[D_p]
    assert_allclose(d.damage_mean, np.exp(d.log_damage_mean + 0.5 * d.log_damage_std**2), rtol=1e-5)
    assert_allclose(d.s_re_mpa**3 * d.n_cycles, d.damage_mean, rtol=1e-5)
    assert_allclose(model.predict(X), d.damage_mean, rtol=1e-6)
    # ln S_re = (ln D_p - ln N_c) / m, so its mean follows from the two others
    assert_allclose(d.log_s_re_mean, (d.log_damage_mean - d.log_n_cycles_mean) / 3, atol=1e-5)
    for c in ("corr_log_damage_log_n_cycles", "corr_log_damage_log_s_re"):
        assert (d[c].abs() <= 1 + 1e-5).all()


def test_input_forms_agree_and_tensor_gradients(model, runs):
    X = runs[model.input_names_].head(7)
    a = model.predict(X)
    b = model.predict({k: X[k].to_numpy() for k in X})
    assert_allclose(a, b, rtol=0)
    t = torch.tensor(
        np.column_stack(
            [
                X.speed_mps,
                X.log_phi_n0,
                X.penetration_um,
                (X.vehicle == "two_axle").astype(float),
                X.lane.astype(float),
            ]
        ),
        dtype=torch.float32,
        requires_grad=True,
    )
    out = model.predict(t)
    assert isinstance(out, torch.Tensor)
    assert_allclose(out.detach().numpy(), a, rtol=1e-6)
    out.sum().backward()
    assert torch.isfinite(t.grad).all() and (t.grad[:, :3].abs() > 0).any()


def test_save_load_roundtrip_and_tamper(model, runs, tmp_path, quick):
    p = tmp_path / "m.pt"
    model.save(p)
    back = StressSurrogate.load(p, scenario=quick)
    X = runs[model.input_names_].head(9)
    assert_allclose(back.predict(X), model.predict(X), rtol=0)
    assert back.bounds_ == model.bounds_ and back.data_hash_ == model.data_hash_
    blob = torch.load(p, weights_only=True)
    blob["state"]["head.bias"] += 1e-3
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(InputError, match="checksum"):
        StressSurrogate.load(tmp_path / "bad.pt")
    blob = torch.load(p, weights_only=True)
    blob["meta"] = blob["meta"].replace(model.model_version_, "0" * 16)
    torch.save(blob, tmp_path / "bad2.pt")
    with pytest.raises(InputError, match="checksum"):
        StressSurrogate.load(tmp_path / "bad2.pt")


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda X: X.drop(columns="lane"), "lack"),
        (lambda X: X.assign(extra=1.0), "unexpected"),
        (lambda X: X.assign(speed_mps=np.nan), "NaN"),
        (lambda X: X.assign(vehicle="tank"), "unknown vehicle"),
        (lambda X: X.assign(lane=3), "unknown lane"),
    ],
)
def test_bad_inputs(model, runs, mutate, match):
    X = runs[model.input_names_].head(5).reset_index(drop=True)
    with pytest.raises(InputError, match=match):
        model.predict(mutate(X))


def test_bad_tensor_shape(model):
    with pytest.raises(InputError, match="shape"):
        model.predict(torch.zeros(3, 4))


def test_extrapolation_warning_counts(model, runs):
    X = runs[model.input_names_].head(6).reset_index(drop=True).copy()
    X.loc[:1, "speed_mps"] = 100.0
    with pytest.warns(ExtrapolationWarning, match="2 of 6"):
        model.predict(X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model.predict(runs[model.input_names_].head(6))


def test_sample_matches_distribution(model, runs):
    X = runs[model.input_names_].head(3)
    s = model.sample(X, np.random.default_rng(0), 20000)
    assert s.shape == (3, 20000)
    d = model.predict_distribution(X)
    # 20,000 draws: the standard error of the mean of ln D is std/141, test at 4 SE
    assert_allclose(np.log(s).mean(1), d.log_damage_mean, atol=4 * d.log_damage_std.max() / 141)


def test_warm_start_and_score(model, runs):
    more = StressSurrogate(hidden=(16,), epochs=10, random_state=3).fit(runs, warm_start=model)
    assert np.isfinite(more.score(runs))
    assert more.score(runs) > StressSurrogate(hidden=(16,), epochs=1).fit(runs).score(runs)


def test_unfitted_and_bad_params(runs):
    with pytest.raises(InputError, match="not fitted"):
        StressSurrogate().predict(runs)
    with pytest.raises(InputError, match="form"):
        StressSurrogate(form="tree").fit(runs)
    with pytest.raises(InputError, match="model versions"):
        StressSurrogate(epochs=1).fit(runs.assign(model_version=["a", "b"] * (len(runs) // 2)))
    _ = pd


def test_scikit_learn_clone_and_set_params():
    from sklearn.base import clone

    est = StressSurrogate(hidden=(16, 8), epochs=7, random_state=3)
    c = clone(est)
    assert c is not est and c.get_params() == est.get_params()
    assert c.set_params(epochs=9) is c and c.epochs == 9 and est.epochs == 7
    with pytest.raises(InputError, match="unknown parameter 'epoch'"):
        c.set_params(epoch=3)


def test_folded_first_layer_equals_one_hot_product(model, runs):
    """The gather of level rows equals the explicit [scaled x, one-hot] @ W + b."""
    from surrogate._inputs import encode_inputs

    net = model.net_
    x, _ = encode_inputs(runs[model.input_names_].head(50), model.input_names_, model.levels_)
    xt = torch.from_numpy(x)
    cont = [j for j, c in enumerate(model.input_names_) if c not in model.levels_]
    parts = [(xt[:, cont] - net.x_offset[cont]) / net.x_scale[cont]]
    for j, c in enumerate(model.input_names_):
        if c in model.levels_:
            parts.append(torch.nn.functional.one_hot(xt[:, j].long(), len(model.levels_[c])))
    f = torch.cat([p.float() for p in parts], 1)
    w, b = net.hidden[0].weight[0], net.hidden[0].bias[0, 0]
    with torch.no_grad():
        assert_allclose(net._first_layer(xt)[0].numpy(), (f @ w + b).numpy(), atol=1e-5)
        mom = model.predict_distribution(runs[model.input_names_].head(50))
        assert_allclose(net.mean_damage(xt).numpy(), mom.damage_mean, rtol=1e-5)


def test_training_design_path_equals_the_folded_path(model, runs):
    """Training's precomputed [scaled x, one-hot] rows give the same outputs as the
    folded first layer of prediction (and the same explicit product as above)."""
    from surrogate._inputs import encode_inputs

    net = model.net_
    x, _ = encode_inputs(runs[model.input_names_].head(50), model.input_names_, model.levels_)
    xt = torch.from_numpy(x)
    z = net.design(xt)
    assert z.shape == (50, 3 + 2 + 2)
    assert_allclose(z[:, 3:].sum(1).numpy(), 2.0)  # one level of each categorical per row
    with torch.no_grad():
        a, b = net(xt), net(z, design=True)
    for k in a:
        assert_allclose(a[k].numpy(), b[k].numpy(), rtol=1e-5, atol=1e-5)


def _one_pass_and_batched(model, runs):
    """On the runs three times over (576 rows): the inputs X, their encoded tensor, one
    pass of mean_damage (the reference), the batch path in slices of 100 rows and the
    DataFrame path's predictions."""
    from surrogate._inputs import encode_inputs

    X = pd.concat([runs[model.input_names_]] * 3, ignore_index=True)
    x, _ = encode_inputs(X, model.input_names_, model.levels_)
    xt = torch.from_numpy(x)
    with torch.no_grad():
        ref = model.net_.mean_damage(xt).numpy()
        batched = model.net_.mean_damage_batched(xt, chunk=100).numpy()
    return X, xt, ref, batched, model.predict(X)


def test_batched_prediction_equals_one_pass(model, runs):
    """Slices of the batch path, the DataFrame and the no-grad tensor path agree with
    one pass of mean_damage; with grad mode on a tensor keeps its gradients."""
    X, xt, ref, batched, frame = _one_pass_and_batched(model, runs)
    assert_allclose(batched, ref, rtol=1e-6)
    assert_allclose(frame, ref, rtol=1e-6)
    with torch.no_grad():
        t = model.predict(xt)
    assert not t.requires_grad and not t.is_inference()
    assert_allclose(t.numpy(), ref, rtol=1e-6)
    xg = xt[:5].clone().requires_grad_(True)
    model.predict(xg).sum().backward()
    assert torch.isfinite(xg.grad).all() and (xg.grad[:, 0] != 0).any()


def test_patience_stops_the_split_run(runs):
    """With patience the run on the split stops that many epochs after its best one;
    without it every epoch runs; the refit runs the selected count either way."""
    kw = dict(hidden=(16,), epochs=200, learning_rate=3e-2, random_state=3)
    full = StressSurrogate(**kw, patience=None).fit(runs)
    short = StressSurrogate(**kw, patience=10).fit(runs)
    assert full.history_[-1][0] == 200
    assert full.best_epoch_ < 190  # the held-out optimum lies well before the end here
    last = short.history_[-1][0]
    assert last < 200 and short.best_epoch_ <= last <= short.best_epoch_ + 10 + 4
    # same seed: the stopped run is the full run's beginning, its best epoch that prefix's
    k = len(short.history_)
    assert_allclose(np.array(short.history_), np.array(full.history_[:k]), rtol=1e-6)
    assert short.best_epoch_ == min(full.history_[:k], key=lambda h: h[2])[0]
    with pytest.raises(InputError, match="patience"):
        StressSurrogate(patience=0).fit(runs)


@pytest.mark.slow
def test_quick_preset_learns_the_physics(quick, tmp_path):
    """1,024 runs of the quick preset: physics trends and a per-lane R^2 on fresh points."""
    from surrogate.validation import evaluate, physics_sanity

    space = DesignSpace.from_scenario(quick, DoeConfig.from_scenario(quick))
    with RunStore(tmp_path / "r.sqlite", physics_model_version(quick)) as st:
        run_doe(quick, space.design(256, 4, seed=1), st, names=space.names, progress=False)
        train = st.to_frame()
    with RunStore(tmp_path / "v.sqlite", physics_model_version(quick)) as st:
        run_doe(quick, space.design(16, 16, seed=99), st, names=space.names, progress=False)
        val = st.to_frame()
    model = StressSurrogate(hidden=(64, 64), epochs=120, random_state=0).fit(train)
    for veh, checks in physics_sanity(model).items():
        assert all(c["ok"] for c in checks.values()), (veh, checks)
        assert checks["lane0_over_lane1"]["ratio"] > 3  # 16 vs 7 MPa: (16/7)^3 ~ 12
    for lane, m in evaluate(model, val).items():
        # a broken model (e.g. lanes swapped, inputs unscaled) falls far below 0.9
        assert m["r2_noise_corrected"] > 0.9, (lane, m)
        assert abs(m["coverage_90"] - 0.9) < 0.06, (lane, m)


def test_saved_file_carries_the_mark_the_report_recognises(model, tmp_path):
    # bridgelife report replaces a model.pt in its folder only when it holds this mark
    from experiments.report.pipeline import _OWN_FILES

    p = tmp_path / "model.pt"
    model.save(p)
    assert _OWN_FILES["model.pt"] in p.read_bytes()[: 1 << 16]


def test_save_leaves_a_file_named_like_its_temporary_alone(model, tmp_path):
    p = tmp_path / "model.pt"
    (tmp_path / "model.pt.tmp").write_bytes(b"someone else's")
    model.save(p)
    assert (tmp_path / "model.pt.tmp").read_bytes() == b"someone else's"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["model.pt", "model.pt.tmp"]


@pytest.fixture(scope="module")
def harmonic_model(runs):
    """A small surrogate with four harmonics of the crossing phase r(C) / v."""
    kw = dict(hidden=(16,), epochs=30, random_state=3)
    return StressSurrogate(**kw, speed_harmonics=4, frequency_ratio=(-0.03, -0.004)).fit(runs)


def test_speed_harmonics_features(harmonic_model, runs):
    """The speed enters as 1/v beside sin/cos(pi k u) of the crossing phase
    u = (r(C)/v - lo) / (hi - lo), u spanning [0, 1] on the training runs; the folded
    first layer, the training design rows and the explicit product agree."""
    from surrogate._inputs import encode_inputs

    m = harmonic_model
    net = m.net_
    x, _ = encode_inputs(runs[m.input_names_], m.input_names_, m.levels_)
    xt = torch.from_numpy(x)
    v, c = runs.speed_mps.to_numpy(), runs.penetration_um.to_numpy() * 1e-3
    theta = (1 - 0.03 * c - 0.004 * c**2) / v
    assert_allclose(net.phase(xt).numpy(), theta, rtol=1e-5)
    assert_allclose(net.phase_range.numpy(), [theta.min(), theta.max()], rtol=1e-5)
    u = (theta - theta.min()) / (theta.max() - theta.min())
    k = np.arange(1, 5)
    inv = 1 / v
    lo, hi = 1 / m.bounds_["speed_mps"][1], 1 / m.bounds_["speed_mps"][0]
    cont = [
        (inv - 0.5 * (lo + hi)) / (0.5 * (hi - lo)),
        *[(x[:, j] - net.x_offset[j].item()) / net.x_scale[j].item() for j in (1, 2)],
    ]
    f = np.column_stack(
        [*cont, np.sin(np.pi * k * u[:, None]), np.cos(np.pi * k * u[:, None]),
         np.eye(2)[x[:, 3].astype(int)], np.eye(2)[x[:, 4].astype(int)]]
    )  # fmt: skip
    z = net.design(xt)
    assert z.shape == (len(runs), 3 + 8 + 4)
    assert_first_layer_is_the_design(net, xt, z, f)


def test_speed_harmonics_roundtrip_and_checks(harmonic_model, model, runs, tmp_path):
    m = harmonic_model
    assert m.get_params()["speed_harmonics"] == 4
    p = tmp_path / "h.pt"
    m.save(p)
    back = StressSurrogate.load(p)
    X = runs[m.input_names_].head(9)
    assert_allclose(back.predict(X), m.predict(X), rtol=0)
    assert back.frequency_ratio == (-0.03, -0.004) and back.net_.harmonics == 4
    # a warm start keeps the features: another count or ratio is refused
    with pytest.raises(InputError, match="speed_harmonics"):
        StressSurrogate(hidden=(16,), epochs=1).fit(runs, warm_start=m)
    with pytest.raises(InputError, match="frequency_ratio"):
        StressSurrogate(hidden=(16,), epochs=1, speed_harmonics=4).fit(runs, warm_start=m)
    StressSurrogate(hidden=(16,), epochs=1, **{k: m.get_params()[k] for k in (
        "speed_harmonics", "frequency_ratio")}).fit(runs, warm_start=m)  # fmt: skip
    with pytest.raises(InputError, match="speed_harmonics must be >= 0"):
        StressSurrogate(speed_harmonics=-1).fit(runs)
    with pytest.raises(InputError, match="needs speed_harmonics"):
        StressSurrogate(frequency_ratio=(-0.03,)).fit(runs)
    with pytest.raises(InputError, match="ratio <= 0"):
        StressSurrogate(epochs=1, speed_harmonics=2, frequency_ratio=(-1.0,)).fit(runs)
    with pytest.raises(InputError, match="speeds > 0"):
        StressSurrogate(epochs=1, speed_harmonics=2).fit(
            runs.assign(speed_mps=runs.speed_mps - 100)
        )
    assert model.net_.harmonics == 0 and "phase_range" not in model.net_.state_dict()


def test_speed_harmonics_refuse_speeds_at_or_below_zero(harmonic_model, model, runs):
    """The speed enters as 1/v: at v = 0 every output was NaN (written as empty cells by
    bridgelife predict, exit 0), at v < 0 a number from meaningless features; each entry
    point refuses such rows; so does the plain-speed model now (a speed <= 0 is no crossing),
    which still extrapolates at small positive speeds."""
    X = runs[harmonic_model.input_names_].head(4).copy()
    t = torch.tensor(
        np.column_stack(
            [X.speed_mps, X.log_phi_n0, X.penetration_um,
             (X.vehicle == "two_axle").astype(float), X.lane.astype(float)]
        ),
        dtype=torch.float32,
    )  # fmt: skip
    for v in (0.0, -5.0, 1e-46, 1e-39):  # 1e-46 is 0 in float32; 1 / 1e-39 overflows it
        bad = X.assign(speed_mps=[20.0, v, 20.0, 20.0])
        calls = [
            lambda b=bad: harmonic_model.predict(b),
            lambda b=bad: harmonic_model.predict_distribution(b),
            lambda b=bad: harmonic_model.sample(b, np.random.default_rng(0)),
            lambda b=bad: harmonic_model.predict_cdf(b, np.zeros(4)),
            lambda b=bad: harmonic_model.score(runs.head(4).assign(speed_mps=b.speed_mps.values)),
            lambda v=v: harmonic_model.predict(_tensor_at(t, v).requires_grad_(True)),
        ]
        for call in calls:
            with pytest.raises(InputError, match="speed_mps (<= 0|outside its physical range)"):
                call()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        with pytest.raises(InputError, match="speed_mps outside its physical range"):
            model.predict(X.assign(speed_mps=0.0))
        assert np.isfinite(model.predict(X.assign(speed_mps=1e-3))).all()
        assert np.isfinite(harmonic_model.predict(X.assign(speed_mps=1e-3))).all()


def _tensor_at(t, v):
    t = t.clone()
    t[1, 0] = v
    return t


def test_tensor_dtypes(harmonic_model, runs):
    """Half-precision and integer tensors are numbers the float32 network takes (bfloat16
    raised NumPy's TypeError in the speed check, which has no bfloat16), with gradients;
    bool and complex tensors are refused with one line (they were taken silently: the
    imaginary part dropped, True read as 1)."""
    b = harmonic_model.bounds_
    pen = 2.0 ** np.floor(np.log2(b["penetration_um"][1]))  # a power of two in the box
    phi = float(np.ceil(b["log_phi_n0"][0]))
    # small integers and powers of two: exact in bfloat16 (8-bit mantissa) and float16
    t = torch.tensor([[16.0, phi, 0.0, 0, 0], [20.0, phi, pen, 1, 1], [24.0, phi, pen, 0, 1]],
                     dtype=torch.float64)  # fmt: skip
    ref = harmonic_model.predict(t.to(torch.float32)).detach().numpy()
    for dt in (torch.float16, torch.bfloat16, torch.int64):
        x = t.to(dt)
        assert torch.equal(x.to(torch.float64), t), dt  # the same numbers in every dtype
        got = harmonic_model.predict(x)
        assert_allclose(got.detach().numpy(), ref, rtol=1e-6, err_msg=str(dt))
        if dt.is_floating_point:
            xg = x.clone().requires_grad_(True)
            harmonic_model.predict(xg).sum().backward()
            assert xg.grad is not None and xg.grad.dtype == dt and bool(xg.grad[:, 0].ne(0).all())
    for dt in (torch.bool, torch.complex64):
        with pytest.raises(InputError, match=f"real numbers.*{dt}"):
            harmonic_model.predict(t.to(dt))


def test_batched_prediction_with_harmonics_equals_one_pass(harmonic_model, runs):
    """The fast batch path applies the same speed features as mean_damage."""
    _, _, ref, batched, frame = _one_pass_and_batched(harmonic_model, runs)
    assert_allclose(batched, ref, rtol=1e-5)
    assert_allclose(frame, ref, rtol=1e-5)
