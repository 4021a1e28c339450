"""The DOE and surrogate stages of the report, with their caches.

DOE: the scenario's ``[doe]`` design runs into ``<out>/runs.sqlite``; runs
already stored (same inputs, seed and physics model version) are not rerun.
Surrogate: ``<out>/model.pt`` is reused when its physics model version, its
training-data hash (the stored runs' keys) and its hyper-parameters all match
this run; otherwise it is retrained on the whole store and saved.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

from physics.errors import InputError

__all__ = ["run_doe_stage", "surrogate_stage", "surrogate_params", "store_data_hash",
           "validation_runs"]

log = logging.getLogger("bridgelife.report")


def run_doe_stage(sc, store_path: Path, *, progress: bool = False) -> dict:
    """Run (or complete) the scenario's DOE into ``store_path``; returns a summary dict."""
    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace
    from surrogate.runner import run_doe
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    doe = DoeConfig.from_scenario(sc)
    space = DesignSpace.from_scenario(sc, doe)
    design = space.design_of(doe)
    with RunStore(store_path, physics_model_version(sc)) as st:
        rep = run_doe(
            sc, design, st, names=space.names, chunk_size=doe.chunk_size, progress=progress
        )
        counts = st.counts()
    rep.raise_if_interrupted()
    log.info(
        "DOE: %d runs (%d stored before, %d run now, %d failed) in %.1f s",
        rep.n_total, rep.n_cached, rep.n_run, rep.n_failed, rep.wall_s,
    )
    if counts["ok"] == 0:
        raise InputError(f"the DOE produced no successful runs in {str(store_path)!r}")
    return {
        "doe": doe,
        "space": space,
        "n_design_runs": rep.n_total,
        "n_antithetic": int(design["antithetic"].sum()) if "antithetic" in design else 0,
        "antithetic_below_phi_n0": doe.antithetic_below_phi_n0,
        "n_cached": rep.n_cached,
        "n_run": rep.n_run,
        "n_failed": rep.n_failed,
        "store_ok": counts["ok"],
        "wall_s": rep.wall_s,
    }


def surrogate_params(sc) -> dict:
    """Estimator keyword arguments from the scenario's ``[surrogate]`` section."""
    from surrogate.surrogate_config import SurrogateConfig

    return SurrogateConfig.from_scenario(sc).estimator_params(sc.cycles.m)


def validation_runs(sc, path: Path, *, progress: bool = False):
    """The fresh validation DOE (as ``bridgelife train`` runs it), in its own store; None
    when it has no points (:func:`surrogate.runner.run_validation_doe`)."""
    from surrogate.runner import run_validation_doe

    return run_validation_doe(sc, path, progress=progress)


def store_data_hash(df) -> str:
    """SHA-256 of the sorted run keys: what ``StressSurrogate.data_hash_`` records."""
    return hashlib.sha256("\n".join(sorted(df["key"].astype(str))).encode()).hexdigest()


def _reusable(model_path: Path, st, df, params: dict):
    from surrogate import StressSurrogate

    if not model_path.exists():
        return None, "no saved model"
    try:
        model = StressSurrogate.load(model_path, store=st)
    except InputError as e:
        return None, str(e)
    if model.data_hash_ != store_data_hash(df):
        return None, "the run store has changed since the model was trained"
    have = model.get_params()
    diff = {k: (have.get(k), v) for k, v in params.items() if have.get(k) != v}
    if diff:
        return None, f"hyper-parameters changed: {diff}"
    return model, "metadata matches"


def surrogate_stage(
    sc, store_path: Path, model_path: Path, *, retrain: bool = False, progress: bool = False
):
    """The surrogate: reused from ``model_path`` when it still matches, else trained and
    validated as ``bridgelife train`` does (held-out points, the fresh validation DOE in
    ``<out>/validation.sqlite``, the quadratic and GP baselines); the metrics are saved in
    the model file.

    Returns ``(model, info)`` with ``info`` = ``{"reused": bool, "reason": str}``.
    """
    from surrogate import StressSurrogate
    from surrogate.store import RunStore
    from surrogate.surrogate_config import SurrogateConfig
    from surrogate.version import physics_model_version

    cfg = SurrogateConfig.from_scenario(sc)
    params = cfg.estimator_params(sc.cycles.m)  # surrogate_params(sc), without a second parse
    # opened as a writer, like the DOE stage, though only read: the last connection to
    # close then checkpoints and removes runs.sqlite-wal / -shm (a read-only one cannot)
    with RunStore(store_path, physics_model_version(sc)) as st:
        df = st.to_frame()
        model, reason = (None, "--retrain") if retrain else _reusable(model_path, st, df, params)
    if model is not None:
        log.info("surrogate: reusing %s (%s)", model_path, reason)
        if model.metrics_.get("validation_settings") != cfg.validation_settings():
            log.info("surrogate: validation settings changed: validating the reused model again")
            _validate(model, df, sc, cfg, model_path, progress)
            model.save(model_path)
            reason += "; validated again (validation settings changed)"
        return model, {"reused": True, "reason": reason}
    log.info("surrogate: training on %d runs (%s)", len(df), reason)
    model = StressSurrogate(**params).fit(df, progress=progress)
    _validate(model, df, sc, cfg, model_path, progress)
    model.save(model_path)
    return model, {"reused": False, "reason": reason}


def _validate(model, df, sc, cfg, model_path: Path, progress: bool) -> None:
    """The validation DOE's metrics (and the baselines') into ``model.metrics_``, with the
    settings they came from."""
    from surrogate.validation import VALIDATION_KEYS, validation_report

    val = validation_runs(sc, model_path.with_name("validation.sqlite"), progress=progress)
    for k in VALIDATION_KEYS:  # none survive from other settings
        model.metrics_.pop(k, None)
    model.metrics_.update(
        validation_report(
            model, df, val, baselines=cfg.baselines, gp_max_runs=cfg.gp_max_runs,
            random_state=cfg.seed,
        )
    )
    model.metrics_["validation_settings"] = cfg.validation_settings()
