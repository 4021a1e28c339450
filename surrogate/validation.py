"""Noise-aware validation of a surrogate of ln D_p against replicated physics runs.

The road's random phase is a large share of the variance of ln D_p, so a raw R²
against replicate means has a ceiling set by the number of replicates. The model
is judged per lane (the lane split would inflate any pooled R²) by

* the standardized error z_j = (mu_hat_j - ybar_j) / se_j of each design point's
  replicate mean ybar_j, with se_j^2 = s_j^2 / n_j (s_j^2 the replicates' sample
  variance; for points with fewer than 8 replicates the lane's pooled within-point
  variance replaces s_j^2, which is too noisy there). A model that is right to within
  the noise gives mean z^2 near 1 ((n_j - 1) / (n_j - 3) for a z that is Student t
  with n_j - 1 degrees of freedom). Its standard error over the points,
  s(z^2) / sqrt(n_points), is reported beside it (``mean_z2_se``): z^2 is chi^2-like and
  heavy-tailed (its sd is 2.3 / 3.0 per lane on the default scenario), so mean z^2 over 32
  points scatters by about +-0.4 / 0.5 from one validation DOE to another (the report's
  model: 1.44 / 2.14 on the first 32 points of each lane, 1.41 / 1.53 on all 256 of the
  DOE that contains them; the 16,384-point model before it 2.2 / 3.0 and 1.51 / 1.96). The SE is itself estimated from that heavy-tailed z^2 and runs
  low where the tail is undersampled: by about 5 % at 32 points x 32 replicates, by a
  quarter to a third at 8 x 8 or 24 x 3 (simulated with an exact model); with few points
  read it as a lower bound;
* the noise-corrected R² = 1 - (mean (ybar - mu_hat)^2 - mean se^2) / (var(ybar) -
  mean se^2): the share of the variance of the true point means that the model
  explains, after subtracting the sampling noise of the replicate means from both;
* RMSE of the point means (raw and noise-corrected), the mean relative error of
  E[D_p] (the number Miner sums) against the replicate mean Dbar_j of D_p, taken
  relative to the prediction, mean_j (Dhat_j - Dbar_j) / Dhat_j = 1 - mean_j Dbar_j /
  Dhat_j: Dbar_j enters linearly, so it is unbiased (``mean(Dhat/Dbar) - 1`` is biased
  by about +CV^2/n_j, Jensen); the mean absolute relative error |Dhat - Dbar| / Dhat
  keeps a noise floor of order CV / sqrt(n_j); the negative
  log-likelihood of single runs and the coverage of the 50 % and 90 % central
  predictive intervals of single runs (through the probability integral transform).

Every metric is computed within a lane (and, in addition, within each (lane, vehicle)
pair), never pooled across them.

Antithetic partner runs (``antithetic == 1``, ``[doe] antithetic_below_phi_n0``: the
negated road of another replicate's seed) are negatively correlated with their plain
replicate, so the within-point sample variance of a point with partners underestimates
the single-run noise and misstates the standard error of its mean. The point-level
metrics (ybar_j, s_j^2, se_j and everything built on them: z, mean z^2, the R²s, the
RMSEs, bias, the variances, the relative errors of E[D_p]; :func:`residual_table`) use
only the plain runs (the partners of a point without plain runs, e.g. a store filtered
to partners, stand for it: they have their own seeds); the per-run metrics (NLL,
coverage) and ``n_runs`` use every run, each being marginally a correct draw of the road.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "point_metrics",
    "grouped_metrics",
    "point_standard_errors",
    "pit_values",
    "evaluate",
    "evaluate_arrays",
    "residual_table",
    "physics_sanity",
    "residual_trends",
    "validation_report",
    "runs_at_known_levels",
    "VALIDATION_KEYS",
    "damage_error_sources",
]

_MIN_REPS_OWN_SE = 8


def _finite(v):
    v = float(v)
    return v if math.isfinite(v) else None


def point_standard_errors(n: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, float]:
    """Squared standard errors of replicate means, and the pooled within-point variance.

    Parameters
    ----------
    n : replicates of each point, shape (n_points,).
    s2 : each point's sample variance (ddof 1; NaN for one replicate), shape (n_points,).

    Returns
    -------
    se2 : s_j^2 / n_j, with the pooled variance in place of s_j^2 for points with fewer
        than 8 replicates, shape (n_points,).
    pooled : the pooled within-point variance sum (n_j - 1) s_j^2 / sum (n_j - 1); NaN
        when no point has two replicates (a DOE of one run per point: the noise is unknown,
        so z and the noise-corrected metrics are undefined rather than noise-free).
    """
    n = np.asarray(n, float)
    multi = n > 1
    s2 = np.asarray(s2, float)
    dof = np.sum(n[multi] - 1)
    pooled = float(np.sum((n[multi] - 1) * s2[multi]) / dof) if dof > 0 else float("nan")
    return np.where((n >= _MIN_REPS_OWN_SE) & multi, s2, pooled) / n, pooled


def _point_table(y, groups, mu_hat, damage_hat, plain=None):
    """Per design point: replicate count, mean and variance of the runs where ``plain``
    (all runs when None), the prediction, the mean D_p and the predicted E[D_p]."""
    import pandas as pd

    f = pd.DataFrame({"g": groups, "y": y, "mu": mu_hat, "d": np.exp(y), "dh": damage_hat})
    if plain is not None:
        f = f[np.asarray(plain, bool)]
    g = f.groupby("g")
    return {
        "n": g.y.count().to_numpy().astype(float),
        "ybar": g.y.mean().to_numpy(),
        "mu": g.mu.first().to_numpy(),
        "s2": g.y.var(ddof=1).to_numpy(),
        "dbar": g.d.mean().to_numpy(),
        "dhat": g.dh.first().to_numpy(),
    }


def _mean_metrics(t: dict) -> dict:
    se2, pooled = point_standard_errors(t["n"], t["s2"])
    err = t["mu"] - t["ybar"]
    mse = float(np.mean(err**2))
    var_y = float(np.var(t["ybar"], ddof=1)) if len(err) > 1 else float("nan")
    noise = float(np.mean(se2))
    z2 = err**2 / se2
    return {
        "mean_z2": float(np.mean(z2)),
        # its own standard error over the points (see the module docstring)
        "mean_z2_se": float(np.std(z2, ddof=1) / math.sqrt(len(z2))) if len(z2) > 1 else None,
        "r2_raw": 1.0 - mse / var_y if var_y > 0 else float("nan"),
        "r2_noise_corrected": 1.0 - (mse - noise) / (var_y - noise)
        if var_y > noise
        else float("nan"),
        "rmse": math.sqrt(mse),
        "rmse_noise_corrected": math.sqrt(max(mse - noise, 0.0)),
        "bias": float(np.mean(err)),
        "within_point_var": pooled,
        "between_point_var": var_y,
    }


def _plain(antithetic, n: int, groups=None):
    """Mask of the runs the point-level metrics use, or None when that is every run: the
    plain (non-antithetic) runs, and the partners of a point that has no plain run (a
    store filtered to partners: those of one point have their own seeds, independent)."""
    if antithetic is None:
        return None
    from physics.errors import InputError

    a = np.asarray(antithetic)
    if a.shape != (n,):
        raise InputError(f"antithetic must have one flag per run, shape ({n},), got {a.shape}")
    from .design import antithetic_flags

    plain = antithetic_flags(a, "antithetic flags") == 0
    if plain.all():
        return None
    if groups is not None:
        import pandas as pd

        has_plain = pd.Series(plain).groupby(pd.factorize(np.asarray(groups))[0]).transform("any")
        plain = plain | ~has_plain.to_numpy()
    return None if plain.all() else plain


def point_metrics(y, groups, mu_hat, logpdf, pit, damage_hat, antithetic=None) -> dict:
    """Metrics of one lane's runs (see the module docstring for each).

    Parameters
    ----------
    y : observed ln D_p of each run, shape (n,).
    groups : design point of each run, shape (n,).
    mu_hat : predicted mean of ln D_p at each run's point, shape (n,).
    logpdf : predictive log density of each run's ln D_p, shape (n,).
    pit : predictive CDF at each run's ln D_p, shape (n,).
    damage_hat : predicted E[D_p] (MPa^m) at each run's point, shape (n,).
    antithetic : 1 for an antithetic partner run, 0 otherwise, shape (n,), or None (all
        plain): the point-level metrics (everything but n_runs, nll and the coverages)
        use only the plain runs.

    Returns
    -------
    dict of floats (None where undefined): n_points, n_runs, median_replicates, mean_z2,
    mean_z2_se (the standard error of mean_z2 over the points, s(z^2) / sqrt(n_points)),
    r2_raw, r2_noise_corrected, rmse, rmse_noise_corrected, bias, within_point_var,
    between_point_var, damage_mean_rel_error (1 - mean Dbar/Dhat, unbiased),
    damage_mean_abs_rel_error, nll, coverage_50, coverage_90.
    """
    t = _point_table(y, groups, mu_hat, damage_hat, _plain(antithetic, len(y), groups))
    out = {
        "n_points": int(len(t["n"])),
        "n_runs": int(len(y)),
        "median_replicates": float(np.median(t["n"])),
        **_mean_metrics(t),
        "damage_mean_rel_error": float(1.0 - np.mean(t["dbar"] / t["dhat"])),
        "damage_mean_abs_rel_error": float(np.mean(np.abs(t["dhat"] - t["dbar"]) / t["dhat"])),
        "nll": float(-np.mean(logpdf)),
        "coverage_50": float(np.mean(np.abs(pit - 0.5) <= 0.25)),
        "coverage_90": float(np.mean(np.abs(pit - 0.5) <= 0.45)),
    }
    return {k: _finite(v) if isinstance(v, float) else v for k, v in out.items()}


def grouped_metrics(labels: dict, y, groups, mu, logpdf, pit, dhat, antithetic=None) -> dict:
    """:func:`point_metrics` within each combination of the label columns.

    Parameters
    ----------
    labels : name -> label of each run, shape (n,) each, e.g. ``{"lane": lanes}`` or
        ``{"lane": lanes, "vehicle": vehicles}``.
    y, groups, mu, logpdf, pit, dhat : as in :func:`point_metrics`, shape (n,) each.
    antithetic : as in :func:`point_metrics`, shape (n,), or None.

    Returns
    -------
    dict: ``"lane_0"`` (one label) or ``"lane_0/vehicle_hs20"`` -> metrics of those runs.
    """
    import pandas as pd

    lab = pd.DataFrame({k: np.asarray(v) for k, v in labels.items()})
    arrays = [np.asarray(a) for a in (y, groups, mu, logpdf, pit, dhat)]
    anti = None if antithetic is None else np.asarray(antithetic)
    out = {}
    for key, idx in lab.groupby(list(lab.columns), sort=True).indices.items():
        key = key if isinstance(key, tuple) else (key,)
        name = "/".join(f"{c}_{v}" for c, v in zip(lab.columns, key, strict=True))
        out[name] = point_metrics(*(a[idx] for a in arrays), None if anti is None else anti[idx])
    return out


def _labels(by, x, names, levels) -> dict:
    x = np.asarray(x)
    return {c: np.asarray(levels[c])[x[:, names.index(c)].round().astype(int)] for c in by}


def evaluate_arrays(
    net, x, y_d, y_n, groups, names, levels, m: float, *, by=("lane",), antithetic=None
) -> dict:
    """Metrics of a network (:class:`surrogate._net.MixtureNet`) on encoded runs.

    Parameters
    ----------
    net : the network; x : encoded inputs (n, d); y_d : observed ln D_p (n,);
    y_n : unused (kept for the call sites); groups : design point of each run (n,);
    names, levels : the model's input names and levels; m : S-N slope.
    by : categorical inputs whose combinations the metrics are computed within.
    antithetic : antithetic-partner flag of each run (n,), or None (see :func:`point_metrics`).
    """
    import torch

    from ._net import mixture_cdf, mixture_log_prob, mixture_moments

    with torch.no_grad():
        xt = torch.from_numpy(np.asarray(x, np.float32))
        p = net(xt)
        yt = torch.from_numpy(np.asarray(y_d, np.float64)).float()
        lp = mixture_log_prob(p, yt).double().numpy()
        pit = mixture_cdf(p, yt).double().numpy()
        mom = mixture_moments(p, m)
    mu = mom["log_damage_mean"].double().numpy()
    dh = mom["damage_mean"].double().numpy()
    lab = _labels(by, x, names, levels)
    return grouped_metrics(
        lab, np.asarray(y_d, float), np.asarray(groups), mu, lp, pit, dh, antithetic
    )


def _ok(df):
    return df[df["status"] == "ok"] if "status" in df else df


def evaluate(model, df, *, by=("lane",)) -> dict:
    """Metrics of a fitted StressSurrogate (or a baseline) on a run-store export.

    Parameters
    ----------
    model : a fitted StressSurrogate, or a baseline with ``predict_log``.
    df : runs (only status 'ok' rows are used); with an ``antithetic`` column, the
        point-level metrics leave its partner runs out (see the module docstring).
    by : categorical inputs whose combinations the metrics are computed within:
        ``("lane",)`` (keys ``lane_0``...) or ``("lane", "vehicle")``
        (keys ``lane_0/vehicle_hs20``...).
    """
    from ._train import log_targets, point_groups

    df = _ok(df)
    y, _ = log_targets(df, model.m_)
    groups = point_groups(df, model.input_names_)
    anti = df["antithetic"].fillna(0).to_numpy() if "antithetic" in df else None
    X = df[model.input_names_]
    if hasattr(model, "net_"):
        from ._inputs import encode_inputs

        x, _ = encode_inputs(X, model.input_names_, model.levels_)
        return evaluate_arrays(
            model.net_, x, y, None, groups, model.input_names_, model.levels_, model.m_,
            by=by, antithetic=anti,
        )  # fmt: skip
    mu, sd = model.predict_log(X)
    from scipy.stats import norm

    lp = norm.logpdf(y, mu, sd)
    pit = norm.cdf(y, mu, sd)
    dh = np.exp(mu + 0.5 * sd**2)
    lab = {c: df[c].to_numpy() for c in by}
    return grouped_metrics(lab, y, groups, mu, lp, pit, dh, anti)


def pit_values(model, df) -> np.ndarray:
    """Predictive CDF of ln D_p at each successful run's observed ln D_p, shape (n_ok,).

    Uniform on [0, 1] for a calibrated model (the probability integral transform).
    """
    from ._train import log_targets

    df = _ok(df)
    y, _ = log_targets(df, model.m_)
    return model.predict_cdf(df[model.input_names_], y)


def residual_table(model, df):
    """One row per design point: inputs, replicate mean and predicted mean of ln D_p, z.

    ``z`` uses the standard error of :func:`point_metrics` (own variance with 8 or more
    replicates, else the lane's pooled within-point variance), so its mean square per
    lane equals that lane's ``mean_z2``; like it, the table leaves antithetic partner runs
    (``antithetic == 1``) out.
    """
    import pandas as pd

    from ._train import log_targets

    df = _ok(df)
    if "antithetic" in df:
        keys = df[model.input_names_].astype(str).agg("|".join, axis=1).to_numpy()
        keep = _plain(df["antithetic"].fillna(0).to_numpy(), len(df), keys)
        df = df if keep is None else df[keep]
    y, _ = log_targets(df, model.m_)
    f = df[model.input_names_].copy()
    f["y"] = y
    g = f.groupby(model.input_names_, sort=False)
    t = g.y.agg(["mean", "var", "count"]).reset_index()
    t = t.rename(columns={"mean": "log_damage_obs", "var": "var_obs", "count": "n_rep"})
    pred = model.predict_distribution(t[model.input_names_])
    t["log_damage_pred"] = pred["log_damage_mean"].to_numpy()
    t["log_damage_std_pred"] = pred["log_damage_std"].to_numpy()
    se = np.full(len(t), np.nan)
    for _, idx in t.groupby("lane").indices.items():
        se2, _ = point_standard_errors(t["n_rep"].to_numpy()[idx], t["var_obs"].to_numpy()[idx])
        se[idx] = np.sqrt(se2)
    t["se_obs"] = se
    t["residual"] = t["log_damage_pred"] - t["log_damage_obs"]
    t["z"] = np.where(se > 0, t["residual"] / np.where(se > 0, se, 1), np.nan)
    return pd.DataFrame(t)


def residual_trends(model, df) -> dict:
    """Per lane, the Spearman correlation of the point residuals with each continuous input.

    A trend (|rho| well above 2/sqrt(n_points)) shows a region the model misses.
    """
    from scipy.stats import spearmanr

    t = residual_table(model, df)
    out = {}
    for lane, g in t.groupby("lane"):
        out[f"lane_{lane}"] = {
            c: _finite(spearmanr(g[c], g["residual"]).statistic) if g[c].nunique() > 1 else None
            for c in model.input_names_
            if c not in model.levels_
        }
    return out


def damage_error_sources(d: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> dict:
    """Where the surrogate's speed-averaged E[D_p] departs from the physics.

    Parameters
    ----------
    d : (n_speeds, r) physics D_p (MPa^m), r >= 2 replicates at each speed.
    mu, sd : (n_speeds,) the surrogate's mean and std of ln D_p at those speeds.

    Returns
    -------
    dict: ``log_mean_error`` (mean over speeds of mu - ybar, with its standard error
    ``log_mean_error_se`` from the replicates), ``log_var_error`` (mean of sd^2 - s^2),
    ``mean_only_rel`` / ``spread_only_rel`` (the relative change of the lognormal mean
    of the physics log moments when only mu, or only sd, is the surrogate's), and
    ``shape_rel``: the lognormal mean of the physics log moments averaged over the
    speeds against the physics mean of D_p, about 0 when ln D_p is close to Gaussian.
    It uses exp(ybar + s^2 (r - 1) / (2 r)): E[exp(ybar)] = exp(mu + sigma^2 / (2 r)) for
    Gaussian ln D_p, so the plain exp(ybar + s^2 / 2) reads high by about sigma^2 / (2 r)
    (3 % at sigma 0.5 with 4 replicates).
    """
    from physics.errors import InputError

    d = np.asarray(d, float)
    if d.ndim != 2 or d.shape[1] < 2 or d.shape[0] != np.size(mu) or np.size(mu) != np.size(sd):
        raise InputError(f"need d (n_speeds, r >= 2) and mu, sd (n_speeds,); got {d.shape}")
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        raise InputError("d must be finite and > 0 (D_p of ok runs)")
    y = np.log(d)
    n, r = y.shape
    yb, s2 = y.mean(1), y.var(1, ddof=1)
    ln_phys = float(np.mean(np.exp(yb + s2 / 2)))
    return {
        "log_mean_error": float(np.mean(mu - yb)),
        "log_mean_error_se": float(np.sqrt(np.mean(s2 / r) / n)),
        "log_var_error": float(np.mean(sd**2 - s2)),
        "mean_only_rel": float(np.mean(np.exp(mu + s2 / 2))) / ln_phys - 1,
        "spread_only_rel": float(np.mean(np.exp(yb + sd**2 / 2))) / ln_phys - 1,
        "shape_rel": float(np.mean(np.exp(yb + s2 * (r - 1) / (2 * r)))) / float(d.mean()) - 1,
    }


def physics_sanity(model) -> dict:
    """Trends the physics must show, read off the model at the centre of the box.

    For each vehicle: E[D_p] at the rough end of ln phi(n0) over the smooth end, at the
    deepest corrosion penetration over none (section loss raises the stress), and lane 0
    over lane 1 (the default detail sits under lane 0), each > 1 to pass.
    """
    import pandas as pd

    names = model.input_names_
    centre = {
        c: (0.5 * (model.bounds_[c][0] + model.bounds_[c][1]))
        for c in names
        if c not in model.levels_
    }
    out = {}
    for veh in model.levels_["vehicle"]:
        base = {**centre, "vehicle": veh, "lane": model.levels_["lane"][0]}

        def ratio(col, hi, lo, base=base):
            rows = pd.DataFrame([{**base, col: hi}, {**base, col: lo}])[names]
            d = model.predict(rows)
            return float(d[0] / d[1])

        checks = {
            "roughness": ratio("log_phi_n0", *model.bounds_["log_phi_n0"][::-1]),
            "penetration": ratio("penetration_um", *model.bounds_["penetration_um"][::-1]),
        }
        if len(model.levels_["lane"]) > 1:
            checks["lane0_over_lane1"] = ratio("lane", *model.levels_["lane"][:2])
        out[veh] = {k: {"ratio": v, "ok": bool(v > 1.0)} for k, v in checks.items()}
    return out


#: The keys of :func:`validation_report` that depend on the validation DOE and the
#: baselines: what validating a model again replaces (none may survive from other settings).
VALIDATION_KEYS = (
    "validation",
    "validation_by_lane_vehicle",
    "residual_trends",
    "validation_left_out",
    "baselines",
    "baselines_by_lane_vehicle",
    "baseline_fit_runs",
)


def validation_report(
    model,
    train_df,
    val_df=None,
    *,
    baselines: bool = True,
    gp_max_runs: int = 1500,
    random_state: int = 0,
) -> dict:
    """Everything ``bridgelife train`` reports: held-out points, validation DOE, baselines.

    Parameters
    ----------
    model : a fitted StressSurrogate (its ``metrics_["holdout"]`` comes from ``fit``: the
        split network on its held-out points, which also chose its early-stopping epoch;
        see ``metrics_["holdout_info"]``). The fresh validation DOE is the reference.
    train_df : the training runs (the baselines are fitted on them).
    val_df : runs of a validation DOE of fresh points with many replicates, or None.
    gp_max_runs : runs the GP baseline uses at most (``baseline_fit_runs`` reports it).
    random_state : seed of the GP's choice of runs and of its optimiser restarts.

    Returns
    -------
    dict: ``holdout``, ``sanity`` and, with ``val_df``, ``validation`` (per lane),
    ``validation_by_lane_vehicle``, ``residual_trends`` and, with ``baselines``,
    ``baselines``, ``baselines_by_lane_vehicle`` and ``baseline_fit_runs``; and
    ``validation_left_out`` (categorical input -> levels) when ``val_df`` has runs of
    levels the model was not trained on: they are left out, with a warning.
    """
    rep = {"holdout": model.metrics_.get("holdout"), "sanity": physics_sanity(model)}
    if val_df is not None and len(val_df):
        val_df, left = runs_at_known_levels(model, val_df)
        if left:
            rep["validation_left_out"] = left
    if val_df is not None and len(val_df):
        rep["validation"] = evaluate(model, val_df)
        rep["validation_by_lane_vehicle"] = evaluate(model, val_df, by=("lane", "vehicle"))
        rep["residual_trends"] = residual_trends(model, val_df)
        if baselines:
            rep.update(_baselines(model, train_df, val_df, gp_max_runs, random_state))
    return rep


def runs_at_known_levels(model, val_df, *, warn: bool = True):
    """``val_df`` without the runs of a vehicle or lane the model was not trained on (a store
    of one lane validated on a DOE of both: the model cannot predict them, and the error
    used to come only after the validation DOE had run), and what was left out
    (categorical input -> levels), logged when ``warn``."""
    import logging

    keep = np.ones(len(val_df), bool)
    left = {}
    for name, levels in model.levels_.items():
        if name not in val_df:
            continue
        known = val_df[name].isin(list(levels)).to_numpy()
        if not known.all():
            left[name] = sorted({str(v) for v in val_df[name][~known]})
        keep &= known
    if left and warn:
        logging.getLogger("bridgelife").warning(
            "validation DOE: %d of %d runs left out, at levels the model was not trained on "
            "(%s)", int((~keep).sum()), len(keep),
            "; ".join(f"{k} {', '.join(v)}" for k, v in left.items()),
        )  # fmt: skip
    if left:
        val_df = val_df[keep]
    return val_df, left


def _baselines(model, train_df, val_df, gp_max_runs: int, random_state: int) -> dict:
    """Both baselines fitted on ``train_df`` and scored on ``val_df``, with their run counts
    (the GP uses at most ``gp_max_runs`` of them)."""
    from .baselines import GPBaseline, QuadraticSurface

    fitted = {
        "quadratic": QuadraticSurface().fit(train_df, model.m_),
        "gp": GPBaseline(max_runs=gp_max_runs, random_state=random_state).fit(train_df, model.m_),
    }
    return {
        "baselines": {k: evaluate(b, val_df) for k, b in fitted.items()},
        "baselines_by_lane_vehicle": {
            k: evaluate(b, val_df, by=("lane", "vehicle")) for k, b in fitted.items()
        },
        "baseline_fit_runs": {k: int(b.n_fit_runs_) for k, b in fitted.items()},
    }
