"""Saving and loading a StressSurrogate: state dict + JSON metadata, checksummed.

The file is a plain ``torch.save`` of a dict holding only tensors and strings, so it
loads with ``torch.load(weights_only=True)`` (no pickled code runs). The metadata
(inputs, bounds, levels, scalers, m, training-data hash, physics model version,
hyper-parameters, metrics, the keys of the design points it was trained on) is JSON.

Safety comes from ``weights_only=True``: the file holds no code, and loading runs
none. The SHA-256 over the metadata and every tensor's bytes stored beside them is
an integrity check, not authentication: it catches a truncated file or a naive or
accidental edit (a weight or a version string changed by hand), but anyone can
recompute it after a deliberate edit. Trust a model file as much as its source.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from physics.errors import InputError

from .store import temporary_beside

__all__ = ["save_model", "load_model", "prediction_digest", "FORMAT"]

FORMAT = "bridgelife-stress-surrogate/1"


def _checksum(meta_json: str, state: dict) -> str:
    h = hashlib.sha256(meta_json.encode())
    for k in sorted(state):
        t = state[k].detach().cpu().contiguous()
        h.update(k.encode() + b"\0" + str(tuple(t.shape)).encode() + b"\0")
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v) if np.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _meta(model) -> dict:
    """The JSON metadata of a fitted model, as saved."""
    net = model.net_
    return {
        "format": FORMAT,
        "params": _jsonable(model.get_params()),
        "input_names": list(model.input_names_),
        "bounds": _jsonable(model.bounds_),
        "levels": _jsonable(model.levels_),
        "n_levels": net.n_levels,
        "scalers": {
            "x_offset": net.x_offset.tolist(),
            "x_scale": net.x_scale.tolist(),
            "y_offset": net.y_offset.tolist(),
            "y_scale": net.y_scale.tolist(),
        },
        "m": model.m_,
        "model_version": model.model_version_,
        "data_hash": model.data_hash_,
        "n_train_runs": model.n_train_runs_,
        "n_train_points": model.n_train_points_,
        "trained_points": list(model.trained_points_),
        "holdout_points": list(model.holdout_points_),
        "best_epoch": model.best_epoch_,
        "fit_time_s": model.fit_time_s_,
        "metrics": _jsonable(model.metrics_),
    }


def prediction_digest(model) -> str:
    """SHA-256 of what a fitted model's predictions depend on: its metadata less the
    recorded metrics and fit time, and its network state. A model validated again (new
    metrics, same network) keeps its digest, so results cached on it stay valid."""
    meta = {k: v for k, v in _meta(model).items() if k not in ("metrics", "fit_time_s")}
    state = {k: v.detach().cpu() for k, v in model.net_.state_dict().items()}
    return _checksum(json.dumps(meta, sort_keys=True, allow_nan=False), state)


def save_model(model, path) -> None:
    """Write a fitted StressSurrogate to ``path`` (written to a temporary file, renamed).

    Parameters
    ----------
    model : a fitted :class:`surrogate.StressSurrogate`.
    path : the file to write (``.pt`` by convention).

    Raises
    ------
    ValueError
        Metadata that is not JSON-serialisable without NaN/Infinity (not expected: NaN
        metrics are stored as null).
    OSError
        The file cannot be written (the temporary file is removed).
    InputError
        The file would not load (its parameters no longer fit the network, e.g. after
        ``set_params`` on a fitted model); nothing is written.
    """
    import torch

    net = model.net_
    meta = _meta(model)
    meta_json = json.dumps(meta, sort_keys=True, allow_nan=False)
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    blob = {
        "format": FORMAT,
        "meta": meta_json,
        "state": state,
        "sha256": _checksum(meta_json, state),
    }
    path = Path(path)
    # a name of its own: a file called "<name>.tmp" beside it may be someone else's
    tmp = temporary_beside(path)
    try:
        torch.save(blob, tmp)
        try:  # what is saved must load (set_params after fit can break the match)
            load_model(type(model), tmp)
        except InputError as e:
            raise InputError(
                f"cannot save {str(path)!r}: the model's parameters no longer fit its fitted "
                f"network (set_params after fit? refit it): {e}"
            ) from None
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def is_model_file(path) -> bool:
    """Whether ``path`` holds a BridgeLife surrogate file of any version of the format (its
    format key; the checksum is not needed): what ``bridgelife train --out`` may replace."""
    import torch

    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - anything unreadable is not ours
        return False
    family = FORMAT.rsplit("/", 1)[0] + "/"
    return isinstance(blob, dict) and str(blob.get("format", "")).startswith(family)


def _read(path):
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError(f"model file {str(path)!r} does not exist")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a bad file
        raise InputError(
            f"{str(path)!r} is not a BridgeLife surrogate file ({type(e).__name__})"
        ) from None
    if (
        not isinstance(blob, dict)
        or blob.get("format") != FORMAT
        or not {"meta", "state", "sha256"} <= set(blob)
    ):
        raise InputError(f"{str(path)!r} is not a BridgeLife surrogate file ({FORMAT})")
    if _checksum(blob["meta"], blob["state"]) != blob["sha256"]:
        raise InputError(
            f"model file {str(path)!r} was modified after it was saved (checksum mismatch); "
            f"retrain it with 'bridgelife train'"
        )
    try:
        meta = json.loads(blob["meta"])
    except (TypeError, ValueError) as e:
        raise InputError(f"model file {str(path)!r}: its metadata is not JSON ({e})") from None
    if not isinstance(meta, dict):
        raise InputError(f"model file {str(path)!r}: its metadata is not a JSON object")
    return blob, meta


def _expect_version(meta, path, scenario, store) -> None:
    want = []
    if scenario is not None:
        from .version import physics_model_version

        want.append(("the scenario", physics_model_version(scenario)))
        m = float(scenario.cycles.m)
        if m != meta["m"]:
            raise InputError(
                f"model {str(path)!r} has m = {meta['m']} but the scenario's [cycles] m = {m}"
            )
    if store is not None:
        from .store import RunStore

        if isinstance(store, RunStore):
            want.append((f"run store {str(store.path)!r}", store.model_version))
        else:
            with RunStore(store, readonly=True) as st:
                want.append((f"run store {str(store)!r}", st.model_version))
    for what, v in want:
        if v != meta["model_version"]:
            raise InputError(
                f"model {str(path)!r} was trained on physics model version "
                f"{meta['model_version']}, but {what} is version {v}: retrain the surrogate"
            )


def load_model(cls, path, *, scenario=None, store=None):
    """Read a model written by :func:`save_model`.

    Parameters
    ----------
    cls : the class to build (:class:`surrogate.StressSurrogate`).
    path : the model file.
    scenario : a Scenario; if given, the file's physics model version and m must match it.
    store : a RunStore or the path of one; if given, its physics model version must match.

    Returns
    -------
    a fitted ``cls`` instance.

    Raises
    ------
    InputError
        The file does not exist, is not a BridgeLife surrogate file, fails its checksum,
        has weights that do not fit its metadata, or belongs to another physics model
        version or m than ``scenario`` / ``store``.
    """
    blob, meta = _read(path)
    try:  # a file that passes its checksum can still hold metadata of another shape
        model = _build(cls, path, blob, meta, scenario, store)
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, RuntimeError) as e:
        msg = " ".join(str(e).split())  # one line
        raise InputError(
            f"model file {str(path)!r} has malformed metadata ({type(e).__name__}: {msg})"
        ) from None
    return model


def _build(cls, path, blob, meta, scenario, store):
    """:func:`load_model` from a checked file's blob and metadata."""
    import torch

    from ._net import MixtureNet

    _expect_version(meta, path, scenario, store)
    p = dict(meta["params"])
    p["hidden"] = tuple(p["hidden"])
    p["frequency_ratio"] = tuple(p.get("frequency_ratio", ()))
    # files written before the plate-thickness feature have no key: the feature is off
    p["plate_thickness"] = tuple(p.get("plate_thickness", ()))
    model = cls(**p)
    try:  # before the network is built from them (a zero width, a huge one)
        model._check_params()
    except InputError as e:
        raise InputError(f"model file {str(path)!r}: {e}") from None
    m = meta["m"]
    if not (isinstance(m, (int, float)) and 0 < m < 100) or float(m) != float(model.m):
        raise InputError(f"model file {str(path)!r}: its S-N slope m = {m!r} is not valid")
    mm, k = model.mixture_shape()
    try:
        opts = model.net_options(list(meta["input_names"]))
    except ValueError:
        raise InputError(
            f"model file {str(path)!r}: speed or thickness features without their inputs"
        ) from None
    net = MixtureNet(meta["n_levels"], model.hidden, mm, k, **opts)
    try:
        net.load_state_dict(blob["state"])
    except RuntimeError as e:
        msg = " ".join(str(e).split())[:300]  # one line
        raise InputError(
            f"model file {str(path)!r}: weights do not fit its metadata ({msg})"
        ) from None
    model.net_ = net.eval()
    model.input_names_ = list(meta["input_names"])
    model.levels_ = {k: tuple(v) for k, v in meta["levels"].items()}
    model.bounds_ = {
        k: (tuple(v) if k in model.levels_ else (float(v[0]), float(v[1])))
        for k, v in meta["bounds"].items()
    }
    model.m_ = float(meta["m"])
    model.model_version_ = meta["model_version"]
    model.data_hash_ = meta["data_hash"]
    model.n_train_runs_ = meta["n_train_runs"]
    model.n_train_points_ = meta["n_train_points"]
    model.trained_points_ = tuple(meta.get("trained_points", ()))
    model.spread_scale_ = float(getattr(net, "sd_scale", 1.0))
    model.holdout_points_ = tuple(meta.get("holdout_points", ()))
    model.best_epoch_ = meta["best_epoch"]
    model.fit_time_s_ = meta["fit_time_s"]
    model.metrics_ = meta["metrics"]
    model.history_ = []
    bounds = [v for k, v in model.bounds_.items() if k not in model.levels_]
    if set(model.input_names_) != set(model.bounds_) or not all(
        np.isfinite(v).all() and v[0] <= v[1] for v in map(np.asarray, bounds)
    ):
        raise InputError(f"model file {str(path)!r}: its training box is malformed")
    for k, v in net.state_dict().items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise InputError(f"model file {str(path)!r}: its weights or scalers ({k}) are not finite")
    return model
