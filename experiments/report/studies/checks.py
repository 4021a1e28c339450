"""Physics check of the surrogate where the life is decided, before the studies use it.

:func:`reliability.check.physics_check` reruns the physics at the design points
of the scenario's β(t) (``[reliability.check] years`` and the life), compares the
per-truck E[D_p] with the surrogate's within ``rel_tol`` plus ``z`` standard
errors of the physics estimate, adds runs near flagged points and retrains with
a warm start until β moves less than ``beta_tol``. The check works on
``checks.sqlite``, a copy of the DOE store that also holds the check's runs, so
the DOE store (and with it the saved model's training-data hash) stays as the DOE
made it. When the check retrains, the studies use the retrained model
(``model_checked.pt``). The check's table is cached like the life curves.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import sqlite3

from ..context import write_json
from ..document import Section, Table, fmt

__all__ = ["run_checks", "checks_section"]

log = logging.getLogger("bridgelife.report")


def _copy_store(src, dst) -> None:
    """SQLite online backup of the DOE store into ``dst`` (when ``dst`` does not exist yet)."""
    if dst.exists():
        return
    from surrogate.store import temporary_beside

    tmp = temporary_beside(dst)
    try:
        a, b = sqlite3.connect(src), sqlite3.connect(tmp)
        try:
            a.backup(b)
        finally:
            a.close()
            b.close()
        tmp.replace(dst)
    finally:
        tmp.unlink(missing_ok=True)


def run_checks(ctx) -> dict:
    """Run (or reuse) the physics check on the base scenario; may replace ``ctx.model``.

    Returns ``{"table": DataFrame, "rounds": int, "converged": bool, "reused": bool}``.
    """
    import pandas as pd

    from reliability.check import physics_check
    from surrogate import StressSurrogate
    from surrogate.persist import prediction_digest
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    from ..pipeline import _json_safe

    sc, out = ctx.scenario, ctx.out_dir
    # the check needs FORM design points only, not the importance sampling at the life
    cfg = dataclasses.replace(ctx.rel_config(), importance_at_life=False)
    key = hashlib.sha256((ctx._key(sc, cfg) + ":check").encode()).hexdigest()[:32]
    cache = ctx._cache_path(key)
    checked = out / "model_checked.pt"
    if cache.exists():
        blob = json.loads(cache.read_text())
        if blob["rounds"] == 0 or checked.exists():
            if blob["rounds"]:
                ctx.model = StressSurrogate.load(checked, scenario=sc)
                ctx.model_digest = prediction_digest(ctx.model)
            log.info("physics check reused from %s", cache.name)
            return {**blob, "table": pd.DataFrame(**blob["table"]), "reused": True}
    _copy_store(out / "runs.sqlite", out / "checks.sqlite")
    with RunStore(out / "checks.sqlite", physics_model_version(sc)) as st:
        res = physics_check(sc, ctx.model, st, config=cfg, method=ctx.config.method,
                            progress=ctx.progress)
    if res.rounds:
        res.model.save(checked)
        ctx.model = res.model
        ctx.model_digest = prediction_digest(ctx.model)
    blob = {
        "table": _json_safe(res.table.to_dict(orient="split", index=False)),
        "rounds": int(res.rounds),
        "converged": bool(res.converged),
    }
    write_json(cache, blob)
    return {**blob, "table": res.table, "reused": False}


def checks_section(ctx) -> Section:
    chk = ctx.checks
    if chk.get("error"):
        return Section("checks", "Physics checks", (
            f"The physics check failed, so the studies use the surrogate unchecked: {chk['error']}",))
    df = chk["table"]
    check = ctx.rel_config().check
    n_flag = int(df["flagged"].sum())
    last = df[df["round"] == df["round"].max()]
    text = (
        f"Physics reruns at the design points of the scenario's β(t) in year(s) "
        f"{', '.join(fmt(y, '.3g') for y in sorted(set(df['year'])))} "
        f"({check.replicates} road phases × {check.speed_nodes} speeds × trucks × lanes each), "
        f"tolerance {fmt(100 * check.rel_tol, '.3g')} % plus {fmt(check.z, '.3g')} standard "
        f"errors of the physics estimate: {n_flag} of {len(df)} comparison(s) flagged, "
        f"{chk['rounds']} retraining round(s), "
        + ("β stable." if chk["converged"] else "β not yet stable (max_rounds reached).")
    )
    if chk["rounds"]:
        text += (
            " The studies use the retrained surrogate (model_checked.pt); the validation "
            "section describes the model before the check."
        )
    text += (
        f" In the final round the surrogate's per-truck E[D_p] is within "
        f"{fmt(100 * float((last['ed_surrogate'] / last['ed_physics'] - 1).abs().max()), '.3g')} % "
        "of the physics estimate."
    )
    return Section(
        "checks",
        "Physics checks",
        (
            text,
            Table(df, "Physics vs surrogate per-truck E[D_p] at the design points",
                  "tables/checks.csv",
                  columns={"round": "round", "year": "year", "beta_surrogate": "β (surrogate)",
                           "beta_checked": "β after checks", "penetration_um": "design-point penetration, µm",
                           "penetration_checked_um": "checked at, µm",
                           "ed_physics": "physics E[D_p], MPa^m",
                           "ed_physics_se": "physics SE, MPa^m",
                           "ed_surrogate": "surrogate E[D_p], MPa^m",
                           "flagged": "flagged", "runs_added": "runs added"},
                  formats={"round": "d", "year": ".3g", "beta_surrogate": ".3f",
                           "beta_checked": ".3f", "penetration_um": ".4g",
                           "penetration_checked_um": ".4g", "runs_added": "d"}),
        ),
    )
