"""Training of :class:`surrogate.StressSurrogate`: data checks, split by design point, Adam.

The split holds out whole design points (every replicate of a point goes to the same
side), since replicates of one point share all inputs and differ only in the road's
random phase: splitting them would measure the noise, not the model.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass

import numpy as np

from physics.errors import InputError

from ._inputs import encode_inputs

__all__ = ["log_targets", "prepare_training", "train_net", "point_groups", "point_keys"]

log = logging.getLogger(__name__)


def log_targets(df, m: float) -> tuple[np.ndarray, np.ndarray]:
    """ln D_p = ln N_c + m ln S_re and ln N_c of each run (float64, shape (n,))."""
    missing = [c for c in ("n_cycles", "s_re_mpa") if c not in df]
    if missing:
        raise InputError(f"runs lack output column(s) {missing}")
    n = np.asarray(df["n_cycles"], float)
    s = np.asarray(df["s_re_mpa"], float)
    bad = ~(np.isfinite(n) & np.isfinite(s) & (n > 0) & (s > 0))
    if bad.any():
        raise InputError(
            f"{int(bad.sum())} run(s) have no positive finite n_cycles and s_re_mpa "
            f"(D_p = 0 or NaN has no logarithm); drop them before fitting"
        )
    return np.log(n) + m * np.log(s), np.log(n)


def point_keys(df, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Design point of each row and a stable key of each point.

    Returns
    -------
    groups : int ndarray of shape (n_rows,), the point of each row (rows with equal
        inputs share one), numbered in order of first appearance.
    keys : str ndarray of shape (n_points,), 16 hex digits of the SHA-256 of the
        point's input values: equal in every export of the same runs, so a warm start
        can tell which points a previous model was trained on.
    """
    import pandas as pd

    text = df[names].astype(str).agg("|".join, axis=1)
    groups, uniq = pd.factorize(text)
    keys = np.array([hashlib.sha256(u.encode()).hexdigest()[:16] for u in uniq.tolist()])
    return np.asarray(groups), keys


def point_groups(df, names: list[str]) -> np.ndarray:
    """Integer id of each row's design point (rows with equal inputs share one)."""
    return point_keys(df, names)[0]


@dataclass
class TrainData:
    names: list[str]
    levels: dict
    bounds: dict
    x: np.ndarray  # (n, d) float32
    y_d: np.ndarray
    y_n: np.ndarray
    groups: np.ndarray
    keys: np.ndarray  # (n_points,) point keys, see point_keys
    model_version: str | None
    data_hash: str
    n_runs: int
    n_points: int
    antithetic: np.ndarray | None = None  # (n,) 1 for antithetic partner runs, or None


def _ok_rows(df):
    if not hasattr(df, "columns"):
        raise InputError(f"fit needs a DataFrame of runs, got {type(df).__name__}")
    if "status" in df:
        df = df[df["status"] == "ok"]
    if len(df) < 8:
        raise InputError(f"need at least 8 successful runs to fit, got {len(df)}")
    return df


def _check_warm_start(model, warm_start, version) -> None:
    warm_start.check_fitted()
    if version != warm_start.model_version_:
        raise InputError(
            f"warm_start was trained on physics model version {warm_start.model_version_}, "
            f"these runs are version {version}"
        )
    for k in ("speed_harmonics", "frequency_ratio", "plate_thickness", "calibrate_spread"):
        if getattr(model, k) != getattr(warm_start, k):
            raise InputError(
                f"warm_start has {k} = {getattr(warm_start, k)!r}, this model "
                f"{getattr(model, k)!r}: other input features; train from scratch"
            )
    if float(model.m) != float(warm_start.m_):
        raise InputError(
            f"warm_start was trained with m = {warm_start.m_}, this model has m = {model.m}: "
            f"D_p = N_c S_re^m of another m is another target; train from scratch"
        )


def _input_names(df, warm_start) -> list[str]:
    from .model import CATEGORICAL_INPUTS, CONTINUOUS_INPUTS, OPTIONAL_INPUTS

    if warm_start is not None:
        names = list(warm_start.input_names_)
    else:
        opt = [c for c in OPTIONAL_INPUTS if c in df and df[c].notna().any()]
        names = list(CONTINUOUS_INPUTS) + opt + list(CATEGORICAL_INPUTS)
    missing = [c for c in names if c not in df]
    if missing:
        raise InputError(f"runs lack input column(s) {missing}")
    return names


def _model_version(df) -> str | None:
    if "model_version" not in df:
        return None
    vs = sorted(set(df["model_version"].dropna()))
    if len(vs) > 1:
        raise InputError(f"runs of several physics model versions {vs} must not mix")
    return vs[0] if vs else None


def _levels(df) -> dict:
    from .model import CATEGORICAL_INPUTS

    levels = {}
    for c in CATEGORICAL_INPUTS:
        if df[c].isna().any():
            raise InputError(f"input {c!r} has {int(df[c].isna().sum())} missing value(s)")
        u = df[c].unique().tolist()
        levels[c] = tuple(sorted(str(v) if isinstance(v, str) else int(v) for v in u))
    return levels


def _bounds(df, names, levels, warm_start) -> dict:
    """The training box from the float64 columns (the box only grows on a warm start)."""
    bounds = {}
    for c in names:
        if c in levels:
            bounds[c] = levels[c]
            continue
        v = np.asarray(df[c], np.float64)
        lo, hi = float(v.min()), float(v.max())
        if warm_start is not None:
            wlo, whi = warm_start.bounds_[c]
            lo, hi = min(lo, wlo), max(hi, whi)
        bounds[c] = (lo, hi)
    return bounds


def _check_speed_features(model, bounds) -> None:
    """With ``speed_harmonics``: speeds > 0 (they enter as 1/v) and a frequency ratio
    r(C) > 0 over the training box; with ``plate_thickness``, a remaining thickness > 0."""
    if int(model.speed_harmonics) and bounds["speed_mps"][0] <= 0:
        raise InputError(
            f"speed_harmonics needs speeds > 0 (the speed enters as 1/v), got a minimum of "
            f"{bounds['speed_mps'][0]} m/s"
        )
    _check_thickness_feature(model, bounds)
    if not int(model.speed_harmonics):
        return
    c = np.linspace(*bounds["penetration_um"], 101) * 1e-3
    r = 1.0 + sum(b * c ** (i + 1) for i, b in enumerate(model.frequency_ratio))
    if np.min(r) <= 0:
        raise InputError(
            f"frequency_ratio {tuple(model.frequency_ratio)} gives a frequency ratio <= 0 "
            f"inside the training box (penetration up to {bounds['penetration_um'][1]} µm)"
        )


def _check_thickness_feature(model, bounds) -> None:
    """With ``plate_thickness``: the plate is not consumed anywhere in the training box."""
    if not model.plate_thickness:
        return
    t0, faces = (float(v) for v in model.plate_thickness)
    hi = float(bounds["penetration_um"][1])
    if t0 - faces * hi * 1e-3 <= 0:
        raise InputError(
            f"plate_thickness {tuple(model.plate_thickness)}: the plate is consumed at "
            f"penetration_um {hi:g} of the training runs (limit {t0 / faces * 1e3:g} µm)"
        )


def prepare_training(model, df, warm_start=None) -> TrainData:
    """Check and encode the runs a :class:`surrogate.StressSurrogate` is fitted on.

    Parameters
    ----------
    model : the StressSurrogate being fitted (its ``m`` sets the target ln D_p).
    df : DataFrame of runs (a run-store export); only rows with status 'ok' are used.
    warm_start : a fitted StressSurrogate to continue from, or None.

    Returns
    -------
    TrainData : encoded inputs (n, d), targets ln D_p and ln N_c (n,), design point of
        each run and each point's key, levels, the training box, the physics model
        version and the SHA-256 of the runs' keys.

    Raises
    ------
    InputError
        Not a DataFrame; fewer than 8 successful runs; missing input or output columns;
        missing, NaN or unknown levels; runs of several physics model versions; a
        ``warm_start`` that is not fitted or has another physics model version or m.
    """
    df = _ok_rows(df)
    names = _input_names(df, warm_start)
    version = _model_version(df)
    if warm_start is not None:
        _check_warm_start(model, warm_start, version)
        levels = dict(warm_start.levels_)
    else:
        levels = _levels(df)
    x, n = encode_inputs(df, names, levels, strict=False)
    y_d, y_n = log_targets(df, float(model.m))
    bounds = _bounds(df, names, levels, warm_start)
    _check_speed_features(model, bounds)
    groups, keys = point_keys(df, names)
    run_keys = (
        df["key"].astype(str).tolist()
        if "key" in df
        else [repr(r) for r in zip(*(df[c].tolist() for c in names), y_d.tolist(), strict=True)]
    )
    data_hash = hashlib.sha256("\n".join(sorted(run_keys)).encode()).hexdigest()
    anti = df["antithetic"].fillna(0).to_numpy(int) if "antithetic" in df else None
    return TrainData(
        names, levels, bounds, x, y_d, y_n, groups, keys, version, data_hash, n, len(keys), anti
    )


@dataclass
class TrainResult:
    net: object
    history: list
    best_epoch: int
    holdout_metrics: dict | None
    holdout_points: tuple = ()  # keys of the held-out points
    trained_points: tuple = ()  # keys of every point the final network was trained on
    holdout_info: dict | None = None
    spread_scale: float = 1.0  # the factor c of calibrate_spread


def _new_net(model, data: TrainData, warm_start):
    import torch

    from ._net import MixtureNet

    m_members, k = model.mixture_shape()
    n_levels = [len(data.levels[c]) if c in data.levels else 0 for c in data.names]
    net = MixtureNet(
        n_levels,
        model.hidden,
        m_members,
        k,
        seed=int(model.random_state),
        **model.net_options(data.names),
    )
    if warm_start is not None:
        try:
            net.load_state_dict(warm_start.net_.state_dict())
        except RuntimeError:
            raise InputError(
                "warm_start has another architecture (form, hidden, members or components)"
            ) from None
        if net.spread_scale:  # trained with the aleatory spread; refitted after training
            net.sd_scale.fill_(1.0)
        return net
    cont = [j for j, c in enumerate(data.names) if c not in data.levels]
    with torch.no_grad():
        for j in cont:
            lo, hi = data.bounds[data.names[j]]
            if j == net.speed_col:  # the speed enters as 1/v
                lo, hi = 1.0 / hi, 1.0 / lo
            net.x_offset[j] = 0.5 * (lo + hi)
            net.x_scale[j] = 0.5 * (hi - lo) if hi > lo else 1.0
        if net.harmonics:
            theta = net.phase(torch.from_numpy(data.x))
            lo, hi = float(theta.min()), float(theta.max())
            net.phase_range.copy_(torch.tensor([lo, hi if hi > lo else lo + 1.0]))
        if net.thickness:
            t0, faces = net.thickness
            lo, hi = (float(np.log(t0 - faces * 1e-3 * c)) for c in data.bounds["penetration_um"])
            lo, hi = min(lo, hi), max(lo, hi)
            net.thickness_scale.copy_(
                torch.tensor([0.5 * (lo + hi), 0.5 * (hi - lo) if hi > lo else 1.0])
            )
        net.y_offset.copy_(torch.tensor([data.y_d.mean(), data.y_n.mean()]))
        net.y_scale.copy_(torch.tensor([max(data.y_d.std(), 1e-6), max(data.y_n.std(), 1e-6)]))
    return net


def _nll(net, z, yd, yn, per_member: bool):
    """Mean negative log-likelihood of runs whose design rows (:meth:`MixtureNet.design`)
    are ``z``."""
    from ._net import mixture_log_prob

    return -mixture_log_prob(net(z, design=True), yd, yn, per_member=per_member).mean()


def _run(model, net, x, yd, yn, epochs: int, gen, xv=None, ydv=None, ynv=None, bar=None):
    """Adam with cosine decay; returns ((best held-out NLL, best epoch, best state), history).

    With held-out runs ``xv``, the held-out NLL is evaluated every ``max(1, epochs // 50)``
    epochs and training stops once it has not improved for ``model.patience`` epochs (the
    best state is the one kept; None: run every epoch).
    """
    import torch

    per_member = model.form == "ensemble"
    opt = torch.optim.Adam(
        net.parameters(), lr=model.learning_rate, weight_decay=model.weight_decay, foreach=True
    )
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1))
    with torch.no_grad():  # the scalers are fixed while training: encode once
        z = net.design(x)
        zv = net.design(xv) if xv is not None else None
    n = z.shape[0]
    bs = min(int(model.batch_size), n)
    every = max(1, epochs // 50)
    fixed = model.patience is None or model.epoch_selection == "fixed"
    patience = math.inf if fixed else int(model.patience)
    best = (math.inf, epochs, None)
    hist = []
    for ep in range(1, epochs + 1):
        net.train()
        perm = torch.randperm(n, generator=gen)
        for i in range(0, n - bs + 1, bs):
            idx = perm[i : i + bs]
            loss = _nll(net, z[idx], yd[idx], yn[idx], per_member)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        sched.step()
        if not math.isfinite(float(loss.detach())):
            # diverged: stop here. With held-out selection the best state so far is kept (a
            # late NaN is harmless); otherwise the fit refuses the non-finite network
            # (model._check_converged)
            log.warning("training stopped at epoch %d: the loss is %s", ep, float(loss.detach()))
            break
        if bar is not None:
            bar.update(1)
        if zv is not None and (ep % every == 0 or ep == epochs):
            net.eval()
            with torch.no_grad():
                v = float(_nll(net, zv, ydv, ynv, False))
                t = float(_nll(net, z, yd, yn, False))
            hist.append((ep, t, v))
            if v < best[0]:
                best = (v, ep, {k: w.clone() for k, w in net.state_dict().items()})
            elif ep - best[1] >= patience:
                break
    return best, hist


def train_net(model, data: TrainData, warm_start, *, progress: bool = False) -> TrainResult:
    """Train with one torch thread: small mini-batches are overhead-bound, and more threads
    only contend (measured 8 ms/step with 1 thread vs 180 ms with 2 on a loaded 2-core box)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _train_net(model, data, warm_start, progress)
    finally:
        torch.set_num_threads(threads)


def _train_net(model, data: TrainData, warm_start, progress: bool) -> TrainResult:
    import torch

    rng = np.random.default_rng(int(model.random_state))
    gen = torch.Generator().manual_seed(int(model.random_state))
    x = torch.from_numpy(data.x)
    yd = torch.from_numpy(data.y_d.astype(np.float32))
    yn = torch.from_numpy(data.y_n.astype(np.float32))
    before = set(getattr(warm_start, "trained_points_", ())) if warm_start is not None else set()
    fresh = np.array([k not in before for k in data.keys])
    # hold out a share of the points the final network has not seen yet: all of them on
    # a cold start, the new ones on a warm start (the rest were trained on before)
    n_val = int(round(model.validation_fraction * int(fresh.sum())))
    epochs = int(model.epochs)
    if n_val < 1 or data.n_points - n_val < 2:
        net = _new_net(model, data, warm_start)
        _, hist = _run(model, net, x, yd, yn, epochs, gen)
        trained = tuple(sorted(before | set(data.keys.tolist())))
        return TrainResult(net, hist, epochs, None, (), trained, _holdout_info(model, 0, before))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=2 * epochs if model.refit else epochs, unit="epoch", desc="training")
    try:
        held = np.zeros(data.n_points, bool)
        held[rng.choice(np.flatnonzero(fresh), n_val, replace=False)] = True
        return _split_and_refit(model, data, warm_start, (x, yd, yn), held, before, gen, bar)
    finally:
        if bar is not None:
            bar.close()


def _holdout_info(model, n_held: int, before: set, warm_start=None) -> dict:
    """What ``metrics_["holdout"]`` describes, stored beside it."""
    warm = bool(before)
    # a warm start that does not know its training points (an old file): its points may
    # be among the held-out ones, so they are not held out from the final network
    unknown = warm_start is not None and not warm
    excluded = f"{len(before)} point(s) the warm-start model was trained on" if warm else ""
    if n_held == 0:  # validation_fraction 0, or too few (new) points to hold one out
        return {
            "held_out": False,
            "n_points": 0,
            "network": "final (no point held out)",
            "early_stopping": "none: the fixed epoch count (no point held out)",
            "excluded": excluded,
        }
    return {
        "held_out": not unknown,
        "n_points": int(n_held),
        "network": "split network (before the refit on every point)" if model.refit else "final",
        "early_stopping": "none: every network ran the fixed epoch count"
        if model.epoch_selection == "fixed"
        else "the held-out likelihood chose the epoch: optimistic; the fresh "
        "validation DOE is the reference",
        "excluded": excluded,
    }


def _split_and_refit(model, data, warm_start, tensors, held, before, gen, bar):
    """Hold out the ``held`` points (never seen by ``warm_start``), early-stop (unless
    ``epoch_selection`` is "fixed"), refit."""
    x, yd, yn = tensors
    v = held[data.groups]
    tr = ~v
    epochs = int(model.epochs)
    net = _new_net(model, data, warm_start)
    best, hist = _run(model, net, x[tr], yd[tr], yn[tr], epochs, gen, x[v], yd[v], yn[v], bar)
    if model.epoch_selection == "fixed":  # the held-out points only measure
        best_epoch = epochs
    else:
        net.load_state_dict(best[2])
        best_epoch = best[1]
    holdout = _holdout_metrics(model, net, data, v)
    scale = _fit_spread_scale(net, x[v], yd[v]) if model.calibrate_spread else 1.0
    used = data.keys if model.refit else data.keys[~held]
    if model.refit:
        net = _new_net(model, data, warm_start)
        if bar is not None:
            bar.total = bar.n + best_epoch
            bar.refresh()
        _run(model, net, x, yd, yn, best_epoch, gen, bar=bar)
    info = _holdout_info(model, int(held.sum()), before, warm_start)
    if model.calibrate_spread:
        net.sd_scale.fill_(scale)
        info["spread_scale"] = scale
        info["spread_scale_note"] = (
            "sigma of ln D_p scaled by spread_scale, fitted on these held-out points after "
            "their metrics (which are of the unscaled split network)"
        )
    return TrainResult(
        net,
        hist,
        best_epoch,
        holdout,
        tuple(sorted(data.keys[held].tolist())),
        tuple(sorted(before | set(used.tolist()))),
        info,
        scale,
    )


def _fit_spread_scale(net, x, yd) -> float:
    """The factor c on the network's sigma of ln D_p that maximises the held-out runs'
    likelihood of ln D_p (bounded to [1/4, 4]); for one Gaussian component
    c^2 = mean z^2 of the standardized residuals z = (y - mu) / sigma."""
    import torch
    from scipy.optimize import minimize_scalar

    from ._net import mixture_log_prob

    net.eval()
    with torch.no_grad():
        p = net(x)
        if p["mu_d"].shape[1:] == (1, 1):
            z = (yd.double() - p["mu_d"][:, 0, 0].double()) / p["sd_d"][:, 0, 0].double()
            return float(torch.sqrt(torch.mean(z * z)).clamp(0.25, 4.0))

        def nll(log_c: float) -> float:
            q = {**p, "sd_d": p["sd_d"] * math.exp(log_c)}
            return -float(mixture_log_prob(q, yd).double().mean())

        r = minimize_scalar(nll, bounds=(math.log(0.25), math.log(4.0)), method="bounded")
    return float(math.exp(r.x))


def _holdout_metrics(model, net, data: TrainData, mask: np.ndarray) -> dict:
    """Metrics of the split network on its held-out design points, per lane and per
    (lane, vehicle) (point-level metrics without antithetic partner runs)."""
    from .validation import evaluate_arrays

    net.eval()
    args = (
        net,
        data.x[mask],
        data.y_d[mask],
        data.y_n[mask],
        data.groups[mask],
        data.names,
        data.levels,
        float(model.m),
    )
    anti = None if data.antithetic is None else data.antithetic[mask]
    return {
        "by_lane": evaluate_arrays(*args, antithetic=anti),
        "by_lane_vehicle": evaluate_arrays(*args, by=("lane", "vehicle"), antithetic=anti),
    }
