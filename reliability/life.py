"""beta(t) of a corroding fatigue detail and its fatigue life.

For every stress block (default one year) the limit state ``g = Delta - D(t)``
of :mod:`reliability.limit_state` is solved at the block's end:

``form``  FORM (improved HL-RF, autograd gradients), warm-started from the
          previous block's design point (beta(t) moves little between years);
``sorm``  FORM then SORM curvatures (Tvedt) at each block;
``is``    FORM then importance sampling at the design point, each block;
``mc``    crude Monte Carlo, one set of samples for all blocks (every sample's
          damage path is computed once), to a target c.o.v. at the last block.

Two failure modes are solved separately: fatigue (``beta_fatigue``) and the plate
reaching the minimum thickness (``beta_corrosion``: section loss, a strength criterion,
not fatigue; exact by quadrature over B, :mod:`reliability.plate`, for every method);
``beta`` is their series system (``pf_f + pf_c`` for FORM/SORM/IS, sampled
for MC). The fatigue life is the first block end where ``beta_fatigue`` falls below the target
(default 3.5 [ours]; fatigue targets in the literature span about 1.5–3.8 by
inspectability and consequence, JCSS Probabilistic Model Code and Eurocode 0
Annex B). With ``importance_at_life`` the FORM/SORM life is rechecked by
importance sampling at that block (``curve.attrs["importance_sampling"]``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

from physics.errors import ConvergenceWarning, ExtrapolationWarning, InputError

from .config import METHODS, ReliabilityConfig, reliability_config
from .form import form, form_batch
from .limit_state import LifeLimitState
from .load import block_loads
from .plate import plate_consumption
from .sampling import MIN_FAILURES, importance_sampling
from .sorm import sorm

__all__ = ["life_curve", "fatigue_life", "stress_source", "life_limit_state"]

log = logging.getLogger(__name__)

COLUMNS = [
    "year",
    "beta",
    "pf",
    "beta_fatigue",
    "pf_fatigue",
    "beta_corrosion",
    "pf_corrosion",
    "mean_damage",
    "method",
    "n_calls",
]


def stress_source(scenario, stress=None, config: ReliabilityConfig | None = None):
    """A stress source from an object, a fitted surrogate or the scenario's configuration."""
    cfg = config or reliability_config(scenario)
    if stress is None or isinstance(stress, str) or hasattr(stress, "__fspath__"):
        return cfg.stress.build(
            scenario,
            model=stress,
            speed_nodes=cfg.speed_nodes,
            penetration_nodes=cfg.penetration_nodes,
        )
    if hasattr(stress, "table"):
        return stress
    if hasattr(stress, "predict_distribution"):
        from .stress import SurrogateStress

        if abs(float(stress.m_) - float(scenario.cycles.m)) > 1e-12:
            raise InputError(
                f"the surrogate's m={stress.m_} differs from the scenario's [cycles] m="
                f"{scenario.cycles.m}"
            )
        return SurrogateStress(
            stress,
            scenario.traffic,
            speed_nodes=cfg.speed_nodes,
            penetration_nodes=cfg.penetration_nodes,
        )
    raise InputError(f"stress must be a stress source or a fitted surrogate, got {type(stress)}")


def life_limit_state(scenario, stress=None, config: ReliabilityConfig | None = None):
    """The scenario's :class:`LifeLimitState` with its stress source."""
    cfg = config or reliability_config(scenario)
    src = stress_source(scenario, stress, cfg)
    if abs(float(src.m) - float(scenario.cycles.m)) > 1e-12:
        raise InputError(f"stress source m={src.m} differs from [cycles] m={scenario.cycles.m}")
    loads = block_loads(scenario, src)
    return LifeLimitState(loads, cfg.random, damage=cfg.damage, chaboche=cfg.chaboche)


def fatigue_life(curve, target_beta: float = 3.5, column: str = "beta_fatigue") -> float | None:
    """First year of ``curve`` with ``curve[column] < target_beta`` (None: not within it).

    ``column`` defaults to the fatigue mode's ``beta_fatigue`` (``beta`` when the curve has
    no such column); ``"beta"`` gives the series system's life, ``"beta_corrosion"`` the
    section-loss life.
    """
    if not (math.isfinite(target_beta) and target_beta > 0):
        raise InputError(f"target_beta must be > 0, got target_beta={target_beta}")
    if column not in curve.columns and column == "beta_fatigue":
        column = "beta"
    if column not in curve.columns:
        raise InputError(f"curve has no column {column!r}")
    below = np.nonzero(curve[column].to_numpy(float) < target_beta)[0]
    return float(curve["year"].iloc[below[0]]) if below.size else None


@contextlib.contextmanager
def _torch_threads(n: int = 1):
    """torch's intra-op threads set to ``n`` inside, restored after.

    The life analysis runs thousands of small tensor operations (a FORM batch is ~10^4
    elements, an IS batch ~10^5): with a thread pool each one pays a fork/join, and on a
    loaded machine the pool's threads wait for cores. Measured on the 2-core machine
    under load (bench_life's scenario): ln D of 2000 samples x 22 blocks 0.49 s with 2
    threads, 3.4 ms with 1; of 20000 x 100 blocks 0.59 s and 0.29 s.
    """
    import torch

    old = torch.get_num_threads()
    if old != n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if old != n:
            torch.set_num_threads(old)


def _bar(n: int, progress: bool):
    from tqdm import tqdm

    return tqdm(
        total=n, unit="block", desc="beta(t)", disable=not (progress and sys.stderr.isatty())
    )


def _mean_damage(ls: LifeLimitState, joint, rng, n: int = 2048) -> np.ndarray:
    import torch

    x = joint.sample(n, rng)
    with torch.no_grad():
        return ls.damage(torch.as_tensor(x)).numpy().mean(axis=0)


@dataclass(frozen=True)
class _Certain:
    """A mode decided without sampling (deterministic corrosion with a consumed plate)."""

    pf: float = 1.0
    beta: float = -math.inf
    n_calls: int = 0
    converged: bool = True
    design_point_u: None = None


def _method_at(g, joint, res, method, cfg, rng):
    """The fatigue mode's result by ``method`` given its FORM result ``res``."""
    if method == "sorm":
        return sorm(g, joint, form_result=res)
    if method == "is":
        if not res.converged:
            warnings.warn(
                "importance sampling centred on an unconverged FORM design point "
                "(row flagged converged=False)",
                ConvergenceWarning,
                stacklevel=4,
            )
        return importance_sampling(
            g,
            joint,
            form_result=res,
            target_cov=cfg.target_cov,
            max_samples=cfg.max_samples,
            rng=rng,
        )
    return res


def _why(r) -> str:
    """Both FORM convergence criteria of an unconverged result."""
    gn = float(r.extra["grad_norm_u"])
    if gn == 0.0:
        return "the gradient vanished"
    a, u = r.extra["alpha"], r.design_point_u
    perp = float(np.linalg.norm(u - (a @ u) * a))
    ratio = abs(float(r.extra["g_design"])) / gn
    return f"|g|/|grad g|={ratio:.3g}, |u - (alpha.u) alpha|={perp:.3g}"


def _form_all(ls, joint, blocks, mode):
    """FORM of ``mode`` at every block of ``blocks``, in lock step from the origin (one
    batched call per iteration, :func:`form_batch`); a block that does not converge is
    solved again alone, warm-started from the previous block's design point when that one
    converged. If that fails too (or there is no such start) the batch's result stands,
    flagged converged=False: solving it again from the origin would repeat the batch's
    iteration exactly (``form_batch`` runs each problem as :func:`form` does)."""
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", ConvergenceWarning)
        res = form_batch(ls.for_blocks(blocks, mode), joint, len(blocks))
    for i, r in enumerate(res):
        if r.converged:
            continue
        if i > 0 and res[i - 1].converged:
            with warnings.catch_warnings(record=True):
                warnings.simplefilter("always", ConvergenceWarning)
                warm = form(ls.for_block(int(blocks[i]), mode), joint, u0=res[i - 1].design_point_u)
            if warm.converged:
                res[i] = warm
                continue
        warnings.warn(
            f"FORM ({mode} mode) did not converge at block {int(blocks[i])} in {r.n_iter} "
            f"iterations ({_why(r)}); row flagged converged=False",
            ConvergenceWarning,
            stacklevel=4,
        )
    return res


def _form_blocks(ls, joint, cfg, method, progress, blocks):
    """Per block: the method on the fatigue mode, FORM on the plate-consumption mode."""
    rows = []
    rng = np.random.default_rng(cfg.seed)
    fatigue = _form_all(ls, joint, blocks, "fatigue")
    corr = {}
    if ls.has_corrosion_mode:
        exposed = [k for k in blocks if ls.loads.exposure_years(ls.loads.t_end[k]) > 0]
        # the plate-consumption mode exactly, by quadrature over B (reliability.plate);
        # FORM on it is the fallback (|rho_AB| near 1)
        plate = plate_consumption(ls, joint, ls.loads.t_end[exposed]) if exposed else []
        if plate is None:
            plate = _form_all(ls, joint, exposed, "corrosion")
        corr = dict(zip(exposed, plate, strict=True))
    with _bar(len(blocks), progress) as bar:
        for k, res in zip(blocks, fatigue, strict=True):
            g = ls.for_block(k)
            before = ls.n_outside_box
            out = _method_at(g, joint, res, method, cfg, rng) if method != "form" else res
            n_out = ls.n_outside_box - before if method == "is" else 0
            calls = out.n_calls + (res.n_calls if out is not res else 0)
            c = corr.get(k)
            if not ls.has_corrosion_mode and ls.mean_consumed(k):
                c = _Certain()
            elif c is not None:
                calls += c.n_calls
            if method != "is":  # FORM/SORM: is the fatigue design point inside the box?
                n_out = int(ls.outside_box(joint.to_x(res.design_point_u[None, :]))[: k + 1].sum())
            rows.append((k, out, res, c, calls, n_out))
            bar.update(1)
    return rows


def _mc_blocks(ls, joint, cfg, blocks):
    """Crude MC of first passage: pf per block of the fatigue, corrosion and system modes."""
    rng = np.random.default_rng(cfg.seed)
    n = 0
    fails = {"fatigue": 0, "corrosion": 0, "system": 0}
    n_out = 0
    batch = 20_000
    while n < cfg.max_samples:
        x = joint.sample(min(batch, cfg.max_samples - n), rng)
        gf, gc = ls.g_modes(x)
        gf = np.minimum.accumulate(gf, axis=1)[:, blocks]
        gc = None if gc is None else np.minimum.accumulate(gc, axis=1)[:, blocks]
        gs = gf if gc is None else np.minimum(gf, gc)
        fails["fatigue"] = fails["fatigue"] + (gf <= 0).sum(axis=0)
        fails["system"] = fails["system"] + (gs <= 0).sum(axis=0)
        fails["corrosion"] = fails["corrosion"] + (0 if gc is None else (gc <= 0).sum(axis=0))
        n_out = n_out + ls.outside_box(x)[blocks]
        n += x.shape[0]
        f = fails["system"][-1]
        p = f / n
        if f >= MIN_FAILURES and math.sqrt((1 - p) / (n * p)) <= cfg.target_cov:
            break
    pf = {k: np.broadcast_to(np.asarray(v, float), (len(blocks),)) / n for k, v in fails.items()}
    fs = np.asarray(fails["system"], float)
    ps = pf["system"]
    cov = np.where(fs > 0, np.sqrt((1 - ps) / (n * np.maximum(ps, 1e-300))), np.nan)
    if not (fs[-1] >= MIN_FAILURES and cov[-1] <= cfg.target_cov):
        warnings.warn(
            f"monte carlo: c.o.v. {cov[-1]:.3g} at the last block after {n} samples "
            f"(target {cfg.target_cov})",
            ConvergenceWarning,
            stacklevel=3,
        )
    return pf, cov, n, np.asarray(n_out, int)


def _beta(pf):
    return -stats.norm.ppf(np.asarray(pf, float))


def _mc_frame(ls, joint, cfg, blocks, years, mean_d, scatter):
    import pandas as pd

    pf, cov, n, n_out = _mc_blocks(ls, joint, cfg, blocks)
    if ls.has_corrosion_mode:
        # the plate mode exactly (a sampled estimate of it rests on a handful of failures
        # when the system's c.o.v. is met); the system stays sampled
        exact = plate_consumption(ls, joint, ls.loads.t_end[list(blocks)])
        if exact is not None:
            pf["corrosion"] = np.array([r.pf for r in exact])
    return pd.DataFrame(
        {
            "year": years,
            "beta": _beta(pf["system"]),
            "pf": pf["system"],
            "beta_fatigue": _beta(pf["fatigue"]),
            "pf_fatigue": pf["fatigue"],
            "beta_corrosion": _beta(pf["corrosion"]),
            "pf_corrosion": pf["corrosion"],
            "mean_damage": mean_d,
            "method": "monte_carlo",
            "n_calls": n,
            "n_iter": 1,
            "converged": np.isfinite(cov) & (cov <= cfg.target_cov),
            "cov": cov,
            "scatter_cov": scatter,
            "n_outside_box": n_out,
        }
    )


def _form_frame(ls, joint, cfg, method, progress, blocks, years, mean_d, scatter):
    import pandas as pd

    names = list(joint.names)
    recs = []
    for k, out, res, corr, calls, n_out in _form_blocks(ls, joint, cfg, method, progress, blocks):
        pf_c = 0.0 if corr is None else float(corr.pf)
        # series system of the two modes: the simple upper bound pf_f + pf_c (they are
        # positively dependent through A and B, so the bound is tight when one dominates)
        pf = min(1.0, float(out.pf) + pf_c)
        recs.append(
            {
                "year": years[k],
                "beta": float(-stats.norm.ppf(pf)),
                "pf": pf,
                "beta_fatigue": float(out.beta),
                "pf_fatigue": float(out.pf),
                "beta_corrosion": math.inf if corr is None else float(corr.beta),
                "pf_corrosion": pf_c,
                "mean_damage": mean_d[k],
                "method": out.method,
                "n_calls": calls,
                "n_iter": res.n_iter,
                "converged": bool(out.converged)
                and bool(res.converged)
                and (corr is None or bool(corr.converged)),
                "cov": out.cov,
                "scatter_cov": scatter[k],
                "n_outside_box": int(n_out),
                **{f"x_{n}": res.design_point_x[n] for n in names},
            }
        )
    return pd.DataFrame(recs)


def _warn_outside(df) -> None:
    n = int(df["n_outside_box"].sum())
    if n:
        rows = int((df["n_outside_box"] > 0).sum())
        warnings.warn(
            f"{n} penetration value(s) in {rows} block(s) fell outside the stress table's box "
            "(the table continues linearly there; column n_outside_box)",
            ExtrapolationWarning,
            stacklevel=3,
        )


def life_curve(
    scenario,
    stress=None,
    *,
    method: str | None = None,
    config: ReliabilityConfig | None = None,
    progress: bool = False,
):
    """beta(t) at the end of every stress block, and the fatigue life.

    Parameters
    ----------
    scenario : :class:`physics.config.Scenario` (its ``[reliability]`` section configures this).
    stress : a stress source (:mod:`reliability.stress`), a fitted ``StressSurrogate``, a
        path to a saved one, or None (``[reliability.stress]``).
    method : ``"form"``, ``"sorm"``, ``"is"`` or ``"mc"`` (default ``[reliability] method``).
    config : a parsed :class:`ReliabilityConfig` (default: from the scenario).
    progress : a progress bar over blocks on stderr (when it is a terminal).

    Returns
    -------
    pandas.DataFrame
        One row per block end. Columns: ``year``; ``beta, pf`` of the **series system**
        (fatigue or plate reaching the minimum thickness); ``beta_fatigue, pf_fatigue`` of
        the fatigue mode (by ``method``); ``beta_corrosion, pf_corrosion`` of the
        section-loss mode (exact quadrature, :mod:`reliability.plate`, for every method;
        ``inf``/0 when it cannot occur);
        ``mean_damage`` (sample mean of the damage index), ``method, n_calls, n_iter,
        converged`` (every mode's solver, and for IS the FORM centre), ``cov, scatter_cov``
        (relative std of D(t) from passage-to-passage scatter), ``n_outside_box``
        (penetrations outside the stress table's box, where ln E[D_p] continues
        linearly: FORM/SORM at the fatigue
        design point, IS/MC over the samples of that row) and, FORM/SORM/IS,
        ``x_<variable>`` (fatigue design point). ``attrs``: ``life_years`` (the **fatigue**
        life, from ``beta_fatigue``; None: beyond the service life),
        ``section_loss_life_years`` (from ``beta_corrosion``: a strength/section-loss
        criterion, not fatigue), ``system_life_years`` (from ``beta``), ``governing``
        (``"fatigue"``, ``"section_loss"`` or None), ``target_beta``,
        ``importance_sampling`` (IS of the fatigue mode at the fatigue life, FORM/SORM
        only), ``n_outside_box``, ``wall_time_s``, ``names``.

    Raises
    ------
    InputError
        Unknown method, bad configuration, or a stress source that does not fit the scenario.
    """
    t0 = time.perf_counter()
    cfg = config or reliability_config(scenario)
    method = method or cfg.method
    if method not in METHODS:
        raise InputError(f"method must be one of {list(METHODS)}, got {method!r}")
    with _torch_threads(1):
        df = _life_curve(scenario, stress, cfg, method, progress)
    df.attrs["wall_time_s"] = time.perf_counter() - t0
    return df


def _life_curve(scenario, stress, cfg, method, progress):
    ls = life_limit_state(scenario, stress, cfg)
    joint = ls.joint()
    blocks = np.arange(ls.loads.n_blocks)
    years = ls.loads.t_end[blocks]
    mean_d = _mean_damage(ls, joint, np.random.default_rng(cfg.seed + 1))[blocks]
    scatter = ls.loads.scatter_cov()[blocks]
    if method == "mc":
        df = _mc_frame(ls, joint, cfg, blocks, years, mean_d, scatter)
    else:
        df = _form_frame(ls, joint, cfg, method, progress, blocks, years, mean_d, scatter)
    _warn_outside(df)
    life = fatigue_life(df, cfg.target_beta)
    df.attrs.update(
        life_years=life,
        section_loss_life_years=fatigue_life(df, cfg.target_beta, column="beta_corrosion"),
        system_life_years=fatigue_life(df, cfg.target_beta, column="beta"),
        target_beta=cfg.target_beta,
        names=list(joint.names),
        importance_sampling=None,
        n_outside_box=int(df["n_outside_box"].sum()),
    )
    df.attrs["governing"] = _governing(df.attrs)
    if life is not None and method in ("form", "sorm") and cfg.importance_at_life:
        df.attrs["importance_sampling"] = _is_at(ls, joint, cfg, df, life)
    return df


def _governing(a) -> str | None:
    f, c = a["life_years"], a["section_loss_life_years"]
    if f is None and c is None:
        return None
    if c is None or (f is not None and f <= c):
        return "fatigue"
    return "section_loss"


def _is_at(ls, joint, cfg, df, life):
    """Importance sampling of the fatigue mode at the fatigue life, centred at its FORM
    design point (flagged ``form_converged`` False when FORM did not converge there)."""
    k = int(np.nonzero(df["year"].to_numpy() == life)[0][0])
    u0 = joint.to_u(np.array([[df[f"x_{n}"].iloc[k] for n in joint.names]]))[0]
    res = form(ls.for_block(k), joint, u0=u0)
    is_ = importance_sampling(
        ls.for_block(k),
        joint,
        form_result=res,
        target_cov=cfg.target_cov,
        max_samples=min(cfg.max_samples, 200_000),
        rng=np.random.default_rng(cfg.seed + 2),
    )
    return {
        "year": life,
        "beta_form": res.beta,
        "beta": is_.beta,
        "pf": is_.pf,
        "cov": is_.cov,
        "n_calls": is_.n_calls,
        "form_converged": bool(res.converged),
        "converged": bool(is_.converged) and bool(res.converged),
    }
