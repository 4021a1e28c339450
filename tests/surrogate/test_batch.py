"""The batch inference path (surrogate._batch) and the fast input encoding, against the
autograd reference (MixtureNet.mean_damage) and the float64 formulas.

Nets with random weights (no training): every feature (1/v, the crossing-phase
harmonics, ln t(C), two categorical inputs) and several hidden layers.
"""

import math
import threading

import numpy as np
import pandas as pd
import pytest
import torch
from numpy.testing import assert_allclose

from physics.errors import InputError
from surrogate._batch import features, mean_damage_plain
from surrogate._inputs import check_tensor, encode_inputs
from surrogate._net import MixtureNet

RATIO = (-0.03, -0.004)
THICK = (10.0, 2.0)  # t_0 mm, faces: the plate is consumed at C = 5,000 µm


def _net(hidden, harmonics=0, thickness=(), seed=0):
    """speed, ln phi, penetration (µm), a level input of 2 levels, one of 3."""
    net = MixtureNet(
        [0, 0, 0, 2, 3], hidden, seed=seed, harmonics=harmonics,
        speed_col=0 if harmonics else None, pen_col=2 if harmonics or thickness else None,
        ratio=RATIO if harmonics else (), thickness=thickness,
    )  # fmt: skip
    net.x_offset.copy_(torch.tensor([0.06, -11.5, 2500.0, 0.0, 0.0]))
    net.x_scale.copy_(torch.tensor([0.03, 1.5, 1500.0, 1.0, 1.0]))
    net.y_offset.copy_(torch.tensor([9.0, 3.0]))
    net.y_scale.copy_(torch.tensor([0.8, 0.4]))
    if harmonics:
        net.phase_range.copy_(torch.tensor([1 / 32.0, 1 / 4.5]))
    if thickness:
        net.thickness_scale.copy_(torch.tensor([2.0, 0.3]))
    return net.eval()


def _inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    return torch.from_numpy(
        np.column_stack(
            [
                rng.uniform(5, 30, n),
                rng.uniform(-14, -9, n),
                rng.uniform(0, 4900, n),
                rng.integers(0, 2, n),
                rng.integers(0, 3, n),
            ]
        ).astype(np.float32)
    )


NETS = {
    "plain, one layer": dict(hidden=(16,)),
    "harmonics, two layers": dict(hidden=(24, 20), harmonics=12),
    "harmonics + thickness, three layers": dict(hidden=(12, 10, 8), harmonics=5, thickness=THICK),
}


@pytest.mark.parametrize("kw", NETS.values(), ids=NETS.keys())
def test_features_match_the_float64_formulas_and_the_network(kw):
    """The compiled features: 1/v as the network has it (float32), ln t(C) and the
    harmonics (by angle addition) within 1e-6 of their float64 values (float32 rounding of
    values up to 1, and ln t up to ln 10), the level rows exactly as the network's codes;
    and within 2e-5 of the network's own float32 features (their angle pi k u in float32 is
    off by up to pi K 6e-8 times the amplification of theta's rounding)."""
    net = _net(**kw)
    x = _inputs(3000)
    f, codes = features(net, x)
    with torch.no_grad():
        ref, _, _ = net._continuous(x)
        ref_codes = net._codes(x)
    assert torch.equal(codes, ref_codes)
    assert_allclose(f.numpy(), ref.numpy(), atol=2e-5)
    xd = x.double().numpy()
    cols = [1.0 / x[:, 0].numpy() if net.harmonics else xd[:, 0], xd[:, 1], xd[:, 2]]
    if net.thickness:
        cols.append(np.log(1e3 * THICK[0] - THICK[1] * xd[:, 2]) - math.log(1e3))
    if net.harmonics:
        c = xd[:, 2] * 1e-3
        theta = (1.0 + RATIO[0] * c + RATIO[1] * c * c) / xd[:, 0]
        lo, hi = net.phase_range.double().numpy()
        ang = np.pi * (theta - lo) / (hi - lo)
        k = np.arange(1, net.harmonics + 1)
        cols += list(np.sin(ang[:, None] * k).T) + list(np.cos(ang[:, None] * k).T)
    assert_allclose(f.numpy(), np.column_stack(cols), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("kw", NETS.values(), ids=NETS.keys())
@pytest.mark.parametrize("chunk,threads", [(1, 1), (7, 2), (100, 3), (4096, 2)])
def test_batch_path_equals_the_autograd_reference(kw, chunk, threads):
    """E[D_p] of the batch path within 1e-5 relative of one autograd pass of mean_damage
    (float32 features and sums in another order: a few 1e-7 in ln D_p, amplified by the
    harmonics), for slices that do not divide the rows and any number of worker threads;
    the caller's torch thread count is left as it was, also for threads started later
    (torch.set_num_threads in a worker sets the default of new threads)."""
    net = _net(**kw)
    x = _inputs(1001, seed=1)
    ref = net.mean_damage(x)
    assert ref.requires_grad
    before = torch.get_num_threads()
    got = mean_damage_plain(net, x, chunk, threads=threads)
    assert torch.get_num_threads() == before
    seen = []
    t = threading.Thread(target=lambda: seen.append(torch.get_num_threads()))
    t.start()
    t.join()
    assert seen == [before]
    assert got.shape == (1001,) and not got.requires_grad
    assert_allclose(got.numpy(), ref.detach().numpy(), rtol=1e-5)
    with torch.no_grad():  # the public entry point (its small-batch path at 1,001 rows)
        assert_allclose(net.mean_damage_batched(x, chunk).numpy(), ref.detach(), rtol=1e-5)


def test_batch_path_is_the_same_on_any_number_of_threads():
    """Each slice is computed by one thread in the same way: 1, 2 or 4 workers give the
    same numbers to the last bit."""
    net = _net(**NETS["harmonics, two layers"])
    x = _inputs(5000, seed=2)
    a = mean_damage_plain(net, x, 512, threads=2).numpy()
    for nt in (1, 4):
        with torch.no_grad():
            old = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                b = mean_damage_plain(net, x, 512, threads=nt).numpy()
            finally:
                torch.set_num_threads(old)
        assert_allclose(b, a, rtol=0)


def test_batch_path_sees_every_row():
    """A changed row changes only its own prediction (no slice is skipped or reused)."""
    net = _net(**NETS["plain, one layer"])
    x = _inputs(300, seed=3)
    a = mean_damage_plain(net, x, 64, threads=2).numpy()
    y = x.clone()
    y[[0, 63, 64, 299], 1] += 1.0
    b = mean_damage_plain(net, y, 64, threads=2).numpy()
    changed = np.flatnonzero(a != b)
    assert changed.tolist() == [0, 63, 64, 299]


# -- input encoding ------------------------------------------------------------------------
NAMES = ["speed_mps", "vehicle", "lane"]
LEVELS = {"vehicle": ("hs20", "two_axle", "x3"), "lane": (0, 1)}


def _frame(n=500, seed=4):
    rng = np.random.default_rng(seed)
    veh = np.array(LEVELS["vehicle"], object)[rng.integers(0, 3, n)]
    return pd.DataFrame(
        {"speed_mps": rng.uniform(5, 30, n), "vehicle": veh, "lane": rng.integers(0, 2, n)}
    )


def _reference(X):
    """Level indices by a plain dictionary lookup, values as float32."""
    veh = {v: i for i, v in enumerate(LEVELS["vehicle"])}
    return np.column_stack(
        [
            np.asarray(X["speed_mps"], np.float32),
            np.array([veh[v] for v in X["vehicle"]], np.float32),
            np.asarray(X["lane"], np.float32),
        ]
    )


def test_encoding_of_every_column_kind():
    """String (pandas' str and object), categorical (with an unused unknown category),
    numeric lane (int, float, text digits) and dict-of-list inputs encode alike."""
    X = _frame()
    ref = _reference(X)
    veh = X["vehicle"].to_numpy(object)
    cats = ["zz", "x3", "two_axle", "hs20"]  # "zz" unused: not an error
    variants = {
        "frame": X,
        "categorical": X.assign(vehicle=pd.Categorical(veh, categories=cats)),
        "categorical lane": X.assign(lane=pd.Categorical(X["lane"])),
        "dict of object arrays": {"speed_mps": X.speed_mps.to_numpy(), "vehicle": veh,
                                  "lane": X["lane"].to_numpy(float)},
        "dict of str arrays": {"speed_mps": X.speed_mps.to_numpy(), "vehicle": veh.astype(str),
                               "lane": X["lane"].to_numpy().astype(str)},
        "dict of lists": {k: list(X[k]) for k in NAMES},
    }  # fmt: skip
    for name, v in variants.items():
        x, n = encode_inputs(v, NAMES, LEVELS)
        assert n == len(X) and x.dtype == np.float32, name
        assert_allclose(x, ref, rtol=0, err_msg=name)


def test_encoding_with_many_levels_takes_the_hashing_path():
    """Beyond the per-level comparisons (more than 8 levels): the same indices."""
    levels = {"vehicle": tuple(f"v{i}" for i in range(12)), "lane": (0, 1)}
    rng = np.random.default_rng(5)
    X = pd.DataFrame(
        {
            "speed_mps": rng.uniform(5, 30, 200),
            "vehicle": [f"v{i}" for i in rng.integers(0, 12, 200)],
            "lane": rng.integers(0, 2, 200),
        }
    )
    x, _ = encode_inputs(X, NAMES, levels)
    assert_allclose(x[:, 1], [int(v[1:]) for v in X.vehicle], rtol=0)
    with pytest.raises(InputError, match=r"unknown vehicle level\(s\) \['v99'\]"):
        encode_inputs(X.assign(vehicle=X.vehicle.where(X.index != 7, "v99")), NAMES, levels)


@pytest.mark.parametrize(
    "change,message",
    [
        (lambda X: X.assign(vehicle=X.vehicle.where(X.index != 3, None)), "1 NaN/missing"),
        (lambda X: X.assign(vehicle=X.vehicle.where(X.index > 2).to_numpy(object)), "3 NaN"),
        (lambda X: X.assign(vehicle=pd.Categorical(X.vehicle.where(X.index != 0))), "1 NaN"),
        (lambda X: X.assign(vehicle=X.vehicle.where(X.index != 5, "tank")), r"\['tank'\]"),
        (lambda X: X.assign(lane=X.lane.where(X.index != 5, 3)), r"lane level\(s\) \[3.0\]"),
        (lambda X: X.assign(lane=X.lane.where(X.index != 5, np.nan)), "lane' has 1 NaN"),
        (lambda X: X.assign(lane="left"), r"must hold levels \[0, 1\], got \['left'"),
        (lambda X: X.assign(speed_mps=X.speed_mps.where(X.index != 9, np.inf)), "1 NaN/inf"),
        (lambda X: X.assign(speed_mps=X.speed_mps.where(X.index != 9, 1e39)), "beyond float32"),
        (  # a pandas string column compares to a BooleanArray holding NA where it is NA
            lambda X: X.assign(vehicle=X.vehicle.astype("string").where(X.index != 4, pd.NA)),
            "1 NaN/missing",
        ),
    ],
)
def test_encoding_refuses_bad_values(change, message):
    """A missing categorical value was mapped to some level before; now it is refused, as
    are unknown levels and non-finite numbers, with one line naming them."""
    with pytest.raises(InputError, match=message):
        encode_inputs(change(_frame()), NAMES, LEVELS)


def test_tensor_checks():
    """Level columns must hold whole indices in range; any NaN is refused; integer
    tensors are checked as numbers."""
    x = torch.tensor([[10.0, 2.0, 1.0], [12.0, 0.0, 0.0]])
    check_tensor(x, NAMES, LEVELS)
    check_tensor(x.long(), NAMES, LEVELS)
    for bad, msg in [((0, 1), 0.5), ((1, 1), 3.0), ((0, 2), -1.0)]:
        y = x.clone()
        y[bad] = msg
        with pytest.raises(InputError, match="must hold level indices"):
            check_tensor(y, NAMES, LEVELS)
    y = x.clone()
    y[1, 0] = float("nan")
    with pytest.raises(InputError, match="1 NaN"):
        check_tensor(y, NAMES, LEVELS)
    y = x.double()
    y[1, 0] = 1e39  # finite in float64, infinite in the network's float32
    with pytest.raises(InputError, match="1 value.* beyond float32's range"):
        check_tensor(y, NAMES, LEVELS)


def test_large_batches_take_the_batch_path(monkeypatch):
    """mean_damage_batched hands a Gaussian network's batch to surrogate._batch from
    BATCH_PATH_ROWS rows on (small calls skip loading its compiled loops), and both
    sides agree with the reference."""
    import surrogate._batch as batch
    import surrogate._net as netmod

    net = _net(**NETS["harmonics, two layers"])
    monkeypatch.setattr(netmod, "BATCH_PATH_ROWS", 600)
    calls = []
    real = batch.mean_damage_plain
    monkeypatch.setattr(batch, "mean_damage_plain", lambda *a: calls.append(1) or real(*a))
    x = _inputs(700, seed=6)
    ref = net.mean_damage(x).detach().numpy()
    with torch.no_grad():
        small = net.mean_damage_batched(x[:599], 128).numpy()
        assert calls == []
        large = net.mean_damage_batched(x, 128).numpy()
        assert calls == [1]
    assert_allclose(small, ref[:599], rtol=1e-6)
    assert_allclose(large, ref, rtol=1e-5)


def test_an_empty_batch_gives_an_empty_answer():
    net = _net(**NETS["plain, one layer"])
    with torch.no_grad():
        assert net.mean_damage_batched(_inputs(0)).shape == (0,)


def test_predicting_leaves_every_thread_its_torch_thread_count():
    """The batch path's workers run torch on one thread each; torch.set_num_threads writes a
    process-wide default that threads starting meanwhile inherit for good, so it must not be
    called per prediction: several callers at once, and a thread started after them, all
    keep the count they had."""
    import surrogate._batch as batch

    net = _net(**NETS["harmonics, two layers"])
    x = _inputs(6000, seed=7)
    ref = mean_damage_plain(net, x, 256, threads=2).numpy()
    own = torch.get_num_threads()
    seen, errors = [], []

    def caller():
        try:
            for _ in range(3):
                got = mean_damage_plain(net, x, 256, threads=2).numpy()
                assert np.array_equal(got, ref)
            seen.append(torch.get_num_threads())
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=caller) for _ in range(4)]
    for t in threads:
        t.start()
    late = []  # threads started while the predictions run, and one after them
    while any(t.is_alive() for t in threads) or not late:
        probe = threading.Thread(target=lambda: late.append(torch.get_num_threads()))
        probe.start()
        probe.join()
    for t in threads:
        t.join()
    assert not errors
    assert seen == [own] * 4 and set(late) == {own} and torch.get_num_threads() == own
    assert batch._POOL is not None and batch._POOL_SIZE >= 2  # made once, kept
