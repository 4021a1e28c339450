"""Bad values and foreign files met by the surrogate's API and by ``train`` / ``predict``
(found by a hostile test): each is refused up front with one line naming it, and a file
that the command did not write stays byte for byte untouched."""

import json
import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from experiments.cli import main
from physics.errors import InputError
from surrogate import ExtrapolationWarning, StressSurrogate
from surrogate.persist import _checksum

QUICK = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"


def _pts(**over):
    row = {"speed_mps": 20.0, "log_phi_n0": -11.0, "penetration_um": 100.0,
           "vehicle": "hs20", "lane": 0}  # fmt: skip
    return pd.DataFrame([{**row, **over}])


def test_extrapolation_warning_is_importable_from_surrogate():
    from physics.errors import ExtrapolationWarning as E

    assert ExtrapolationWarning is E


@pytest.mark.parametrize(
    "over, match",
    [
        ({"speed_mps": -20.0}, r"speed_mps outside its physical range \(must be > 0; e.g. -20\)"),
        ({"speed_mps": 0.0}, r"speed_mps outside its physical range"),
        ({"penetration_um": -5.0}, r"penetration_um outside its physical range \(must be >= 0"),
        # finite inputs so far out that the float32 network overflows: refused, not inf
        ({"log_phi_n0": 1e4}, "give a non-finite"),
        ({"speed_mps": 1e30}, "give a non-finite"),
    ],
)
def test_meaningless_or_overflowing_inputs_are_refused(model, over, match):
    X = _pts(**over)[model.input_names_]
    for call in (model.predict, model.predict_distribution):
        with pytest.warns(ExtrapolationWarning) if "non-finite" in match else _nothing():
            with pytest.raises(InputError, match=match):
                call(X)
    # the tensor path too (FORM's gradients would be NaN there)
    t = torch.tensor(
        [[float(X[c].iloc[0]) if c not in model.levels_ else 0.0 for c in model.input_names_]]
    )
    with pytest.raises(InputError, match=match.split(" \\(")[0]):
        model.predict(t)


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def test_a_boolean_lane_and_a_misread_header_are_named(model):
    X = _pts()[model.input_names_]
    with pytest.raises(InputError, match=r"input 'lane' must hold levels \[0, 1\], got booleans"):
        model.predict(X.assign(lane=True))  # was read as lane 1
    semi = pd.DataFrame({";".join(model.input_names_): ["20;-11;100;hs20;0"]})
    with pytest.raises(InputError, match=r"got \['speed_mps;log_phi_n0;"):  # what was read
        model.predict(semi)
    for lane in (pd.array([True], dtype="boolean"), pd.Series([True], dtype=object)):
        with pytest.raises(InputError, match="got booleans"):
            model.predict(X.assign(lane=lane))


def test_the_range_checks_see_float32_as_the_network_does(model):
    row = [20.0, -11.0, 100.0, 0.0, 0.0]
    j = model.input_names_.index("speed_mps")
    for v in (1e-46, -1e-50):  # 0 and -0 in float32; positive / negative in float64
        t = torch.tensor([row], dtype=torch.float64)
        t[0, j] = v
        with pytest.raises(InputError, match="speed_mps outside its physical range"):
            model.predict(t)
        with pytest.raises(InputError, match="speed_mps outside its physical range"):
            model.predict(_pts(speed_mps=v)[model.input_names_])


def test_every_entry_point_refuses_an_overflowing_row(model, runs):
    X = _pts(log_phi_n0=1e4)[model.input_names_]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        for call in (lambda: model.sample(X, np.random.default_rng(0), 3),
                     lambda: model.predict_cdf(X, np.zeros(1)),
                     lambda: model.score(runs.head(1).assign(log_phi_n0=1e4)),
                     lambda: model.predict_distribution(
                         torch.tensor([[20.0, 1e4, 100.0, 0.0, 0.0]]))):  # fmt: skip
            with pytest.raises(InputError, match="non-finite"):
                call()


def test_api_parameters_are_checked_by_name(model, runs):
    for kw, match in [
        ({"random_state": -1}, r"random_state must be an integer in \[0, 2\*\*63 - 1\], got -1"),
        ({"random_state": None}, "random_state must be an integer"),
        ({"epochs": 2.5}, "epochs must be an integer >= 1, got 2.5"),
        ({"epochs": "3"}, "epochs must be an integer >= 1, got '3'"),
        ({"learning_rate": float("inf")}, "0 < learning_rate <= 1"),
        ({"weight_decay": 1.0}, "0 <= weight_decay < 1"),
        ({"hidden": (200_000, 200_000)}, r"hidden = \[200000, 200000\] needs about .* GiB"),
    ]:
        with pytest.raises(InputError, match=match):
            StressSurrogate(**kw).fit(runs)
    with pytest.raises(InputError, match="warm_start must be a fitted StressSurrogate, got str"):
        StressSurrogate(hidden=(16,), epochs=1).fit(runs, warm_start="x")
    with pytest.raises(InputError, match="score needs a DataFrame of runs"):
        model.score(torch.zeros(3, len(model.input_names_)))
    X = runs[model.input_names_].head(2)
    for n in (2.5, "3", True):
        with pytest.raises(InputError, match="n must be an integer >= 1"):
            model.sample(X, np.random.default_rng(0), n)


def test_a_diverging_training_is_refused(runs):
    with pytest.raises(InputError, match=r"training diverged.*lower learning_rate \(now 1.0\)"):
        StressSurrogate(hidden=(16,), epochs=30, learning_rate=1.0, random_state=3).fit(runs)


def _resign(src: Path, dst: Path, edit) -> None:
    """A model file whose metadata ``edit`` changed, with a valid checksum again (the
    checksum detects accidents, it does not authenticate)."""
    blob = torch.load(src, weights_only=True)
    meta = json.loads(blob["meta"])
    text = edit(meta)
    blob["meta"] = text if isinstance(text, str) else json.dumps(meta, sort_keys=True)
    blob["sha256"] = _checksum(blob["meta"], blob["state"])
    torch.save(blob, dst)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda m: m.pop("m"), "malformed metadata .*KeyError"),
        (lambda m: "{not json", "metadata is not JSON"),
        (lambda m: m["params"].update(bogus=1), "malformed metadata .*TypeError"),
        (lambda m: m["bounds"]["speed_mps"].__setitem__(0, float("nan")) or m, "training box"),
        (lambda m: m["params"].update(epochs=2.5), "epochs must be an integer"),
        # checked before the network is built (a zero width divided by zero, -1 a torch error)
        (lambda m: m["params"].update(hidden=[0]), r"bad.pt': hidden must be a non-empty list"),
        (lambda m: m["params"].update(hidden=[-1]), "hidden must be a non-empty list"),
        (lambda m: m.update(m=float("nan")) or m, "S-N slope m = nan is not valid"),
    ],
)
def test_resigned_malformed_metadata_is_refused_in_one_line(model, tmp_path, edit, match):
    p = tmp_path / "m.pt"
    model.save(p)
    if "nan" in match or "box" in match or "slope" in match:
        _resign(p, tmp_path / "bad.pt", lambda m: (edit(m), json.dumps(m))[1])
    else:
        _resign(p, tmp_path / "bad.pt", edit)
    with pytest.raises(InputError, match=match):
        StressSurrogate.load(tmp_path / "bad.pt")


def test_non_finite_scalers_are_refused(model, tmp_path):
    p = tmp_path / "m.pt"
    model.save(p)
    blob = torch.load(p, weights_only=True)
    k = next(k for k in blob["state"] if "scale" in k)
    blob["state"][k] = blob["state"][k].clone().fill_(float("nan"))
    blob["sha256"] = _checksum(blob["meta"], blob["state"])
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(InputError, match="not finite"):
        StressSurrogate.load(tmp_path / "bad.pt")


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    text = QUICK.read_text().split("[surrogate]")[0]
    cfg = d / "tiny.toml"
    cfg.write_text(text + "[surrogate]\nhidden = [8]\nepochs = 5\nvalidation_points = 0\n")
    store = d / "runs.sqlite"
    doe = ["doe", "--config", str(cfg), "--store", str(store), "--no-progress", "--json"]
    assert main([*doe, "--n", "24", "--replicates", "2"]) == 0
    model = d / "m.pt"
    assert main(["train", "--config", str(cfg), "--store", str(store), "--out", str(model),
                 "--no-progress", "--json"]) == 0  # fmt: skip
    _pts().to_csv(d / "p.csv", index=False)
    return d, cfg, store, model


def _one_line_error(capsys, match):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err


def test_predict_leaves_a_foreign_output_untouched_and_replaces_its_own(cli, tmp_path, capsys):
    d, _, _, model = cli
    base = ["predict", "--model", str(model), "--input", str(d / "p.csv"), "--output"]
    foreign = tmp_path / "mine.csv"
    foreign.write_text("a,b\n1,2\nmy data\n")
    before = foreign.read_bytes()
    assert main([*base, str(foreign)]) == 2
    _one_line_error(capsys, "exists and is not a predictions CSV; it was left untouched")
    assert foreign.read_bytes() == before
    out = tmp_path / "pred.csv"
    assert main([*base, str(out)]) == 0
    os.chmod(out, 0o600)
    assert main([*base, str(out)]) == 0  # its own output: replaced, its permissions kept
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    assert "damage_mean" in out.read_text().splitlines()[0]


def test_predict_csv_shape_errors_say_what_is_wrong(cli, tmp_path, capsys):
    d, _, _, model = cli
    bad = tmp_path / "extra.csv"
    bad.write_text("speed_mps,log_phi_n0,penetration_um,vehicle,lane\n20,-11,100,hs20,0,7\n")
    argv = ["predict", "--model", str(model), "--output", str(tmp_path / "o.csv"), "--input"]
    assert main([*argv, str(bad)]) == 2  # not "penetration_um must be numeric" (shifted)
    _one_line_error(capsys, "a row has more fields than the header")
    assert main([*argv, str(tmp_path)]) == 2
    _one_line_error(capsys, "is a directory, not a CSV file")
    _pts(speed_mps=-20.0).to_csv(tmp_path / "neg.csv", index=False)
    assert main([*argv, str(tmp_path / "neg.csv")]) == 2
    _one_line_error(capsys, "speed_mps outside its physical range")
    assert not (tmp_path / "o.csv").exists()


def test_train_refuses_foreign_files_before_training(cli, tmp_path, capsys):
    d, cfg, store, model = cli
    argv = ["train", "--config", str(cfg), "--store", str(store), "--no-progress", "--out"]
    foreign = tmp_path / "f.pt"
    foreign.write_bytes(os.urandom(4096))
    before = foreign.read_bytes()
    assert main([*argv, str(foreign)]) == 2
    _one_line_error(capsys, "exists and is not a BridgeLife model file; it was left untouched")
    assert foreign.read_bytes() == before
    # a validation store that is not a run store: refused before the fit (the model would
    # have been trained and thrown away)
    v = tmp_path / "v.sqlite"
    v.write_text("x\n")
    cfg2 = tmp_path / "val.toml"
    cfg2.write_text(cfg.read_text().replace("validation_points = 0", "validation_points = 4"))
    argv2 = ["train", "--config", str(cfg2), "--store", str(store), "--no-progress"]

    def no_fit(*a, **k):
        raise AssertionError("fit ran before the validation store was checked")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(StressSurrogate, "fit", no_fit)
        assert main([*argv2, "--out", str(tmp_path / "n.pt"), "--validation-store", str(v)]) == 2
    _one_line_error(capsys, "is not a BridgeLife run store")
    assert v.read_text() == "x\n" and not (tmp_path / "n.pt").exists()
    # an empty file is not foreign: the validation DOE makes it a store (as before)
    empty = tmp_path / "e.sqlite"
    empty.touch()
    assert main([*argv2, "--out", str(tmp_path / "e.pt"), "--validation-store", str(empty)]) == 0
    assert empty.stat().st_size > 0
    # its own model file is replaced by a rerun
    assert main([*argv, str(model)]) == 0


def test_a_model_whose_parameters_no_longer_fit_its_network_is_not_saved(model, tmp_path):
    import copy

    m = copy.deepcopy(model)  # the session's model stays as it is
    m.set_params(hidden=(4, 4))
    with pytest.raises(InputError, match="no longer fit its fitted network"):
        m.save(tmp_path / "m.pt")  # it would be written and then refuse to load
    assert not list(tmp_path.iterdir())
