"""Physics check of the surrogate at the design points of beta(t), and retraining.

At chosen years and at the fatigue life, the FORM design point gives the
corrosion penetration ``C* = A* t_e^B*`` of that block; its road roughness is
the schedule's. There the per-truck mean damage sum is estimated twice over
the same quadrature (``check.speed_nodes`` Gauss–Legendre speeds × truck mix
× lanes weighted by the block's trucks):

* physics: ``replicates`` road-phase replicates per quadrature point, run by
  :func:`surrogate.runner.run_doe` into the run store; the estimate's standard
  error is the weighted sum of the replicate variances,
  ``SE^2 = sum_j w_j^2 s_j^2 / R``;
* surrogate: ``sum_j w_j E[D_p]_j``.

They disagree when ``|d_sur - d_phys| > rel_tol d_phys + z SE`` (the physics
estimate's own sampling error widens the tolerance). Then ``runs_near``
points around each flagged location (:func:`surrogate.augment.points_near`,
each vehicle and lane) are run too, the surrogate is retrained on the whole
store with a warm start (``fit(df, warm_start=model)``) and beta(t)
recomputed; rounds stop when no checked beta moves more than ``beta_tol`` (or
nothing was flagged, or after ``max_rounds``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from physics.errors import InputError

from .config import ReliabilityConfig, reliability_config
from .life import life_curve
from .stress import speed_quadrature

__all__ = ["CheckResult", "physics_check", "check_point"]

log = logging.getLogger(__name__)

_ID0 = 10_000_000  # point ids of check runs, above any DOE's


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`physics_check`.

    Attributes
    ----------
    table : DataFrame, one row per checked year and round: ``round, year, beta_surrogate``
        (before any retraining), ``beta_checked`` (after the last round), ``penetration_um``
        (of the design point), ``penetration_checked_um`` (where the physics ran: clipped
        to the design box),
        ``ed_physics``, ``ed_physics_se``, ``ed_surrogate`` (per-truck E[D_p], MPa^m),
        ``flagged``, ``runs_added``.
    curve : the final beta(t) (DataFrame of :func:`reliability.life.life_curve`).
    model : the final (possibly retrained) surrogate.
    rounds : retrainings done; converged : the final model passed the check, or its
        retraining moved no checked beta by ``beta_tol`` or more.
    """

    table: object
    curve: object
    model: object
    rounds: int
    converged: bool


def _weights(scenario, n_nodes: int, lanes_frac):
    sp = scenario.traffic.speed
    v, wv = speed_quadrature(sp, n_nodes)
    mix = {k: p for k, p in scenario.traffic.mix.items() if p > 0}
    tot = sum(mix.values())
    pts, w = [], []
    for lane, pl in enumerate(lanes_frac):
        if pl <= 0:
            continue
        for veh, pv in sorted(mix.items()):
            for vk, wk in zip(v, wv, strict=True):
                pts.append((float(vk), veh, lane))
                w.append(pl * pv / tot * wk)
    return pts, np.array(w)


def check_point(
    scenario,
    model,
    store,
    *,
    year: float,
    penetration_um: float,
    log_phi_n0: float,
    lanes_frac,
    cfg,
    workers: int = 1,
):
    """Physics and surrogate per-truck E[D_p] at one location; runs go into ``store``.

    Returns ``(ed_physics, ed_physics_se, ed_surrogate, n_runs_new)``.
    """
    import pandas as pd

    from surrogate.design import replicate_seed
    from surrogate.runner import run_doe
    from surrogate.store import run_key

    pts, w = _weights(scenario, cfg.check.speed_nodes, lanes_frac)
    rows = []
    for j, (v, veh, lane) in enumerate(pts):
        point = {
            "speed_mps": v,
            "log_phi_n0": float(log_phi_n0),
            "penetration_um": float(penetration_um),
            "vehicle": veh,
            "lane": int(lane),
        }
        for r in range(cfg.check.replicates):
            seed = replicate_seed(point, r, cfg.check.seed)
            rows.append({"point_id": _ID0 + j, "replicate": r, **point, "seed": seed})
    design = pd.DataFrame(rows)
    names = ["speed_mps", "log_phi_n0", "penetration_um", "vehicle", "lane"]
    rep = run_doe(scenario, design, store, names=names, workers=workers, progress=False)
    rep.raise_if_interrupted()
    df = store.to_frame()
    by_key = df.set_index("key")
    m = float(scenario.cycles.m)
    means, vars_ = np.empty(len(pts)), np.empty(len(pts))
    for j in range(len(pts)):
        sub = design[design["point_id"] == _ID0 + j]
        keys = [
            run_key(
                {k: (row[k] if k != "lane" else int(row[k])) for k in names},
                int(row["seed"]),
                store.model_version,
            )
            for _, row in sub.iterrows()
        ]
        got = by_key.reindex(keys)
        if got["n_cycles"].isna().any():
            raise InputError(
                f"physics runs failed at the check point of year {year:g} "
                f"(penetration {penetration_um:.4g} um): see the run store"
            )
        dp = got["n_cycles"].to_numpy(float) * got["s_re_mpa"].to_numpy(float) ** m
        means[j], vars_[j] = dp.mean(), dp.var(ddof=1)
    ed_phys = float(w @ means)
    se = float(np.sqrt(np.sum(w**2 * vars_) / cfg.check.replicates))
    X = pd.DataFrame(
        {
            "speed_mps": [p[0] for p in pts],
            "log_phi_n0": float(log_phi_n0),
            "penetration_um": float(penetration_um),
            "vehicle": [p[1] for p in pts],
            "lane": [p[2] for p in pts],
        }
    )
    ed_sur = float(w @ np.asarray(model.predict(X), float))
    return ed_phys, se, ed_sur, rep.n_run


def _near_runs(scenario, store, space, center, cfg, rng, first_id: int, workers: int):
    """``runs_near`` points (x replicates) around ``center`` for every vehicle and lane."""
    import pandas as pd

    from surrogate.augment import points_near
    from surrogate.design import replicate_seed
    from surrogate.runner import run_doe

    frames = []
    for veh in space.variable("vehicle").levels:
        for lane in space.variable("lane").levels:
            c = {**center, "vehicle": veh, "lane": lane}
            frames.append(
                points_near(space, c, cfg.check.runs_near, radius=cfg.check.radius, rng=rng)
            )
    pts = pd.concat(frames, ignore_index=True)
    rows = []
    for i, p in enumerate(pts.to_dict("records")):
        p = space.point_values(p)
        for r in range(cfg.check.replicates):
            rows.append(
                {
                    "point_id": first_id + i,
                    "replicate": r,
                    **p,
                    "seed": replicate_seed(p, r, cfg.check.seed + 1),
                }
            )
    design = pd.DataFrame(rows)
    rep = run_doe(scenario, design, store, names=space.names, workers=workers, progress=False)
    rep.raise_if_interrupted()
    return rep.n_run, len(pts)


def _check_years(curve, cfg: ReliabilityConfig) -> list[float]:
    years = curve["year"].to_numpy(float)
    out = []
    for y in cfg.check.years:
        k = int(np.argmin(np.abs(years - y)))
        out.append(float(years[k]))
    life = curve.attrs.get("life_years")
    if cfg.check.at_life and life is not None:
        out.append(float(life))
    return sorted(set(out))


def physics_check(
    scenario,
    model,
    store,
    *,
    config: ReliabilityConfig | None = None,
    method: str = "form",
    workers: int = 1,
    progress: bool = False,
) -> CheckResult:
    """Check beta(t)'s surrogate against physics at its design points; retrain until stable.

    Parameters
    ----------
    scenario : the scenario (``[reliability.check]`` configures the check).
    model : a fitted :class:`surrogate.StressSurrogate` (not modified: retraining works on a copy).
    store : an open, writable :class:`surrogate.store.RunStore` of the scenario's physics.
    method : the beta(t) method of every round.
    workers : local processes for the physics runs.

    Returns
    -------
    CheckResult
    """
    import copy

    import pandas as pd

    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace

    cfg = config or reliability_config(scenario)
    if store.readonly:
        raise InputError(f"the run store {str(store.path)!r} is read-only: the check adds runs")
    space = DesignSpace.from_scenario(scenario, DoeConfig.from_scenario(scenario))
    rng = np.random.default_rng(cfg.check.seed)
    curve = life_curve(scenario, model, method=method, config=cfg, progress=progress)
    curve0 = curve
    years = _check_years(curve, cfg)
    if not years:
        raise InputError("no years to check: give [reliability.check] years or reach the life")
    recs, rounds, converged, next_id = [], 0, False, _ID0 + 1_000_000
    from .life import life_limit_state

    moved = np.inf
    for rnd in range(cfg.check.max_rounds + 1):
        ls = life_limit_state(scenario, model, cfg)
        sched = ls.loads.schedule
        lane_cols = sorted(c for c in sched.columns if c.startswith("trucks_lane"))
        flagged_any, added = False, 0
        for y in years:
            k = int(np.nonzero(curve["year"].to_numpy(float) == y)[0][0])
            row = curve.iloc[k]
            pen = 0.0
            if ls.loads.corrosion is not None:
                te = float(ls.loads.exposure_years(ls.loads.t_start[k]))
                a = row.get("x_corrosion_a", ls.loads.corrosion.mean_ab[0])
                b = row.get("x_corrosion_b", ls.loads.corrosion.mean_ab[1])
                pen = float(a * te**b) if te > 0 else 0.0
            # a design point beyond the design box (a plate consumed past its minimum
            # thickness: the physics cannot run there) is checked at the box's edge
            lo, hi = space.variable("penetration_um").low, space.variable("penetration_um").high
            pen_run = float(np.clip(pen, lo, hi))
            if pen_run != pen:
                log.warning(
                    "check year %g: design-point penetration %.4g um is outside the design "
                    "box [%.4g, %.4g] um; checked at %.4g um",
                    y, pen, lo, hi, pen_run,
                )  # fmt: skip
            lanes = sched.loc[k, lane_cols].to_numpy(float)
            log_phi = float(np.log(sched.loc[k, "phi_n0"]))
            ed_p, se, ed_s, n_new = check_point(
                scenario,
                model,
                store,
                year=y,
                penetration_um=pen_run,
                log_phi_n0=log_phi,
                lanes_frac=lanes / lanes.sum(),
                cfg=cfg,
                workers=workers,
            )
            flag = abs(ed_s - ed_p) > cfg.check.rel_tol * ed_p + cfg.check.z * se
            n_near = 0
            if flag and cfg.check.runs_near:
                center = {
                    "speed_mps": float(scenario.traffic.speed.frozen().mean()),
                    "log_phi_n0": log_phi,
                    "penetration_um": pen_run,
                }
                n_near, n_pts = _near_runs(
                    scenario, store, space, center, cfg, rng, next_id, workers
                )
                next_id += n_pts
            flagged_any |= flag
            added += n_new + n_near
            recs.append(
                {
                    "round": rnd,
                    "year": y,
                    "beta_surrogate": float(curve0.loc[curve0["year"] == y, "beta"].iloc[0]),
                    "beta_round": float(row["beta"]),
                    "penetration_um": pen,
                    "penetration_checked_um": pen_run,
                    "ed_physics": ed_p,
                    "ed_physics_se": se,
                    "ed_surrogate": ed_s,
                    "flagged": bool(flag),
                    "runs_added": n_new + n_near,
                }
            )
            log.info(
                "check year %g: physics %.4g +- %.2g, surrogate %.4g%s",
                y,
                ed_p,
                se,
                ed_s,
                " (flagged)" if flag else "",
            )
        # the last recorded round always checks the final model
        if not flagged_any or moved < cfg.check.beta_tol or rnd == cfg.check.max_rounds:
            converged = not flagged_any or moved < cfg.check.beta_tol
            break
        rounds = rnd + 1
        model = copy.deepcopy(model).fit(store.to_frame(), warm_start=model)
        prev = curve
        curve = life_curve(scenario, model, method=method, config=cfg, progress=progress)
        moved = max(
            abs(
                float(curve.loc[curve["year"] == y, "beta"].iloc[0])
                - float(prev.loc[prev["year"] == y, "beta"].iloc[0])
            )
            for y in years
        )
        log.info("round %d: %d runs added, beta moved %.3g", rnd, added, moved)
        years = sorted(set(years) | set(_check_years(curve, cfg)))
    table = pd.DataFrame(recs)
    final = {y: float(curve.loc[curve["year"] == y, "beta"].iloc[0]) for y in table["year"]}
    table["beta_checked"] = table["year"].map(final)
    return CheckResult(table, curve, model, rounds, converged)
