"""Study: what drives the life — FORM importance factors and Sobol' indices of ln D.

FORM importance factors (squared direction cosines of the design point) of the
limit state g = Delta - D(t) at the fatigue life (or at the end of the service
life when beta stays above the target).

Sobol' indices of ln D(t_L), the Miner damage index at that year, on the
surrogate. Besides the limit state's random variables that enter D (S-N
scatter, stress model error, corrosion A and B — one group, as they are
correlated), the road's condition is made random here: the initial IRI and
Paterson's deterioration rate eta, uniform around the scenario's values
(spreads ``[report] road_iri_spread`` / ``road_eta_spread``, ours), so the
road's effect can be set beside corrosion's. Each sample's road history
(with renovations) comes from :meth:`physics.deterioration.road_condition.RoadDeterioration.history`;
per-truck E[D_p] is the surrogate's, tabulated over (ln phi(n0), penetration)
and interpolated bilinearly.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from ..context import BASE_LABEL
from ..document import Figure, Section, Table, fmt
from ..figures import pyplot, save
from ..sobol import sobol_indices

__all__ = ["sensitivity_section", "LnDamageModel", "form_importance"]

log = logging.getLogger("bridgelife.report")


class LnDamageModel:
    """ln D(t_k) (Miner) of a scenario on the surrogate, for the Sobol' analysis.

    Inputs (columns): ``sn_factor, stress_error, [corrosion_a, corrosion_b,] iri0_m_km, eta``.
    """

    def __init__(self, ctx, block: int, *, n_phi: int = 17):
        from reliability.joint import JointDistribution
        from reliability.life import life_limit_state, stress_source

        sc = ctx.scenario
        cfg = ctx.rel_config(sc)
        self.ls = life_limit_state(sc, ctx.model, cfg)
        lo = self.ls.loads
        self.loads, self.block, self.m = lo, int(block), lo.m
        self.road = sc.deterioration.road
        b = ctx.model.bounds_["log_phi_n0"]
        pad = 1e-9 * (float(b[1]) - float(b[0]))  # exp(log()) round-off must stay inside
        self.lphi = np.linspace(float(b[0]) + pad, float(b[1]) - pad, int(n_phi))
        import pandas as pd

        lanes = sorted(c for c in lo.schedule if c.startswith("trucks_lane"))
        share = lo.schedule[lanes].iloc[0].to_numpy(float)
        fake = pd.DataFrame({"phi_n0": np.exp(self.lphi), **{c: share[i] for i, c in enumerate(lanes)}})
        self.table = stress_source(sc, ctx.model, cfg).table(fake)
        marg = self.ls.marginals
        self.names = ["sn_factor", "stress_error"]
        self.groups = [[0], [1]]
        self.labels = ["S-N scatter (sn_factor)", "stress model error"]
        self.corr_joint = None
        if "corrosion_a" in marg:
            self.corr_joint = JointDistribution(
                {k: marg[k] for k in ("corrosion_a", "corrosion_b")},
                self.ls.correlation or None,
            )
            self.names += ["corrosion_a", "corrosion_b"]
            self.groups.append([2, 3])
            self.labels.append("corrosion rate (A, B)")
        n = len(self.names)
        self.names += ["iri0_m_km", "eta"]
        self.groups += [[n], [n + 1]]
        self.labels += ["initial road roughness (IRI)", "road deterioration rate (eta)"]
        iri, eta = self.road.initial_iri_m_km, self.road.eta
        s_i, s_e = ctx.config.road_iri_spread, ctx.config.road_eta_spread
        hi_iri = iri * (1 + s_i)
        if self.road.renovation_iri_m_km is not None:
            hi_iri = min(hi_iri, 0.999 * self.road.renovation_iri_m_km / 1.04)
        self.iri_range = (iri * (1 - s_i), hi_iri)
        self.eta_range = (eta * (1 - s_e), eta * (1 + s_e))
        self.marg = marg
        self.n_outside = 0

    def ppf(self, u: np.ndarray) -> np.ndarray:
        from scipy import stats

        x = np.empty_like(u)
        x[:, 0] = self.marg["sn_factor"].ppf(u[:, 0])
        x[:, 1] = self.marg["stress_error"].ppf(u[:, 1])
        j = 2
        if self.corr_joint is not None:
            x[:, 2:4] = self.corr_joint.to_x(stats.norm.ppf(u[:, 2:4]))
            j = 4
        x[:, j] = self.iri_range[0] + u[:, j] * (self.iri_range[1] - self.iri_range[0])
        x[:, j + 1] = self.eta_range[0] + u[:, j + 1] * (self.eta_range[1] - self.eta_range[0])
        return x

    def _phi(self, iri0: np.ndarray, eta: np.ndarray) -> np.ndarray:
        lo = self.loads
        pairs, inv = np.unique(np.column_stack([iri0, eta]), axis=0, return_inverse=True)
        out = np.empty((pairs.shape[0], lo.n_blocks))
        for i, (a, e) in enumerate(pairs):
            road = dataclasses.replace(self.road, initial_iri_m_km=float(a), eta=float(e))
            out[i] = road.history(lo.t_end, lo.trucks)["phi_n0"]
        return out[inv.ravel()]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        lo, k, m = self.loads, self.block + 1, self.m
        sn, e = x[:, 0], x[:, 1]
        if self.corr_joint is not None:
            te = lo.exposure_years(lo.t_start[:k])
            pen = x[:, 2:3] * np.where(te > 0, te, 1.0) ** x[:, 3:4] * (te > 0)
            j = 4
        else:
            pen = np.zeros((x.shape[0], k))
            j = 2
        lphi = np.log(self._phi(x[:, j], x[:, j + 1])[:, :k])
        d = self._interp(lphi, pen)
        dmg = (lo.trucks[:k] * d / lo.sn_a_mpa3[:k]).sum(axis=1) * e**m / sn
        return np.log(dmg)

    def _interp(self, lphi, pen):
        """Per-truck E[D_p] at (ln phi, penetration) arrays of one shape: the stress table's
        own interpolation in penetration at each ln phi node, linear in ln E[D_p] between
        the nodes (clamped to the surrogate's box; look-ups outside are counted)."""
        tab, lp = self.table, self.lphi
        flat_pen = pen.ravel()
        nodes = np.repeat(flat_pen[:, None], lp.size, axis=1)
        d_nodes, _, n_out = tab.evaluate(nodes)
        self.n_outside += int(n_out) // lp.size
        flat_l = lphi.ravel()
        self.n_outside += int(np.count_nonzero((flat_l < lp[0]) | (flat_l > lp[-1])))
        p = (np.clip(flat_l, lp[0], lp[-1]) - lp[0]) / (lp[1] - lp[0])
        i = np.clip(np.floor(p).astype(int), 0, lp.size - 2)
        w = p - i
        r = np.arange(flat_l.size)
        ld = np.log(np.asarray(d_nodes))
        return np.exp((1 - w) * ld[r, i] + w * ld[r, i + 1]).reshape(lphi.shape)


def form_importance(ctx, block: int) -> dict:
    """FORM at block ``block`` of the base scenario: beta and importance factors."""
    from reliability.form import form
    from reliability.life import life_limit_state

    ls = life_limit_state(ctx.scenario, ctx.model, ctx.rel_config())
    res = form(ls.for_block(int(block)), ls.joint())
    return {"beta": res.beta, "converged": res.converged, "importance": res.importance_factors,
            "design_point": res.design_point_x}


def sensitivity_section(ctx) -> Section:
    import pandas as pd

    base = ctx.life(BASE_LABEL, _base(ctx))
    years = base.curve["year"].to_numpy(float)
    bf = base.curve["beta_fatigue" if "beta_fatigue" in base.curve else "beta"].to_numpy(float)
    below = np.nonzero(bf < ctx.target_beta)[0]
    k = int(below[0]) if below.size else years.size - 1  # the fatigue mode's life
    year = float(years[k])
    fi, sob, n_runs, n_outside, ranges = _analyses(ctx, k)
    imp = pd.DataFrame({"variable": list(fi["importance"]), "importance": list(fi["importance"].values())})
    _figure(imp, sob, ctx.figures / "sensitivity.png", year)
    top = sob.sort_values("total_effect", ascending=False).iloc[0]
    road = sob[sob["input"].str.startswith(("initial road", "road deterioration"))]
    corr = sob[sob["input"].str.startswith("corrosion")]
    parts = [
        f"At year {fmt(year, '.3g')} ({'the fatigue mode’s life' if below.size else 'the end of the service life'}), "
        f"FORM (β = {fmt(fi['beta'], '.3f')}{'' if fi['converged'] else ', not converged'}) puts "
        f"{fmt(100 * imp.importance.max(), '.3g')} % of the importance on "
        f"{imp.loc[imp.importance.idxmax(), 'variable']}.",
        f"Sobol' indices of ln D at that year ({n_runs} surrogate evaluations of the damage path, "
        f"bootstrap standard errors): the largest total effect is {top['input']} "
        f"({fmt(top['total_effect'], '.3f')}).",
    ]
    if len(road) and len(corr):
        parts.append(
            f"Road condition (initial IRI and eta together, sum of first-order indices) "
            f"{fmt(road['first_order'].sum(), '.3f')} against corrosion rate "
            f"{fmt(corr['first_order'].sum(), '.3f')}."
        )
    if n_outside:
        parts.append(f"{n_outside} table look-ups fell outside the surrogate's box and were clamped.")
    ctx.sensitivity = {"year": year, "sobol": sob, "form": imp}
    return Section(
        "sensitivity",
        "Sensitivity of the life",
        (
            " ".join(parts),
            f"Road inputs of the Sobol' analysis (ours): initial IRI uniform on "
            f"{fmt(ranges[0][0], '.3g')}–{fmt(ranges[0][1], '.3g')} m/km, eta uniform on "
            f"{fmt(ranges[1][0], '.3g')}–{fmt(ranges[1][1], '.3g')} per year; corrosion A and B "
            "form one group because they are correlated.",
            Figure("figures/sensitivity.png", "FORM importance factors of g at the life, and "
                   "Sobol' first-order and total indices of ln D (±2 SE)."),
            Table(imp, "FORM importance factors", "tables/form_importance.csv",
                  columns={"variable": "random variable", "importance": "importance factor (α²)"},
                  formats={"importance": ".3f"}),
            Table(sob, "Sobol' indices of ln D at the life", "tables/sobol.csv",
                  columns={"input": "input", "first_order": "S_i", "first_order_se": "SE(S_i)",
                           "total_effect": "S_Ti", "total_effect_se": "SE(S_Ti)"},
                  formats={c: ".3f" for c in ("first_order", "first_order_se", "total_effect",
                                               "total_effect_se")}),
        ),
    )


def _analyses(ctx, k: int):
    """FORM importance and Sobol' indices at block k of the base scenario, cached beside the
    life curves (keyed by the base curve's key, the Sobol' sample size, seed and block)."""
    import hashlib
    import json

    import pandas as pd

    from ..context import write_json

    path = None
    if ctx.model_digest:
        sc = _base(ctx)
        key = repr((ctx._key(sc, ctx.rel_config(sc)), "sobol", ctx.config.sobol_n,
                    ctx.config.seed, int(k)))
        path = ctx.out_dir / "cache" / "sensitivity"
        path = path / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"
        if path.exists():
            try:
                b = json.loads(path.read_text())
                log.info("sensitivity reused from %s", path.name)
                return (b["form"], pd.DataFrame(**b["sobol"]), b["n_runs"], b["n_outside"],
                        b["ranges"])
            except (OSError, ValueError, KeyError, TypeError):
                log.warning("ignoring an unreadable cached sensitivity result %s", path)
    fi = form_importance(ctx, k)
    model = LnDamageModel(ctx, k)
    res = sobol_indices(model, model.ppf, model.labels, ctx.config.sobol_n,
                        seed=ctx.config.seed, groups=model.groups)
    sob = res.to_frame()
    ranges = [list(map(float, model.iri_range)), list(map(float, model.eta_range))]
    out = (fi, sob, int(res.n_runs), int(model.n_outside), ranges)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        blob = {"form": {kk: (dict(v) if isinstance(v, dict) else v) for kk, v in fi.items()},
                "sobol": sob.to_dict(orient="split", index=False), "n_runs": out[2],
                "n_outside": out[3], "ranges": ranges}
        write_json(path, blob)
    return out


def _base(ctx):
    from ..variants import variant

    return variant(ctx.raw, {}, name="both")


def _figure(imp, sob, path, year):
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ax[0].barh(imp["variable"], imp["importance"], color="C0")
    ax[0].set_xlabel("FORM importance factor α² (-)")
    ax[0].set_title(f"limit state g = Δ − D at year {year:g}")
    y = np.arange(len(sob))
    ax[1].barh(y - 0.2, sob["first_order"], 0.4, xerr=2 * sob["first_order_se"], label="first order S_i")
    ax[1].barh(y + 0.2, sob["total_effect"], 0.4, xerr=2 * sob["total_effect_se"], label="total effect S_Ti")
    ax[1].set_yticks(y, sob["input"])
    ax[1].set_xlabel("Sobol' index of ln D (-)")
    ax[1].set_title("variance of ln D at the same year")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    save(fig, path)
