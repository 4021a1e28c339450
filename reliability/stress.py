"""Stress sources: the fatigue load one truck passage puts on the detail.

Each source answers, for every stress block, the mean per-passage damage sum
``d = E[D_p] = E[sum_i n_i S_i^m]`` (MPa^m) and the mean cycles per passage
``N_c``, as a function of the corrosion penetration (µm per corroding face),
given the block's road roughness and lane use. Three sources:

``surrogate``
    A trained :class:`surrogate.StressSurrogate`: E[D_p] integrated over the
    speed distribution by Gauss–Legendre quadrature (weights: the speed
    density at the nodes, normalised on its truncation interval), over the
    truck-type mix and over the lanes (weights: the block's trucks in each
    lane). Tabulated per road state on a grid of penetrations spanning the
    surrogate's box; between grid points ``ln d`` (and N_c) by a C1 cubic Hermite, beyond the box
    linearly (and counted).
``lognormal``
    S_re per truck lognormal (median, COV) with ``N_c`` cycles per truck, as in
    published fatigue-reliability studies that fit a lognormal to measured
    S_re (e.g. Zhang & Cai 2012; Kwon & Frangopol, Int. J. Fatigue 32, 2010):
    ``d = N_c E[S^m] = N_c median^m exp(m^2 zeta^2 / 2)``.
``histogram``
    A measured stress-range histogram (ranges, cycle counts, duration in
    days): ``d = sum n_i S_i^m / (days * ADTT_0)`` per truck, ``N_c = sum n_i /
    (days * ADTT_0)``, ADTT_0 the scenario's total year-0 truck traffic.

How the per-passage scatter enters: D(t) sums ``N(t)`` ~ 10^6–10^8 passages
whose D_p are independent given the block's state, so by the law of large
numbers the sum is ``N(t) E[D_p]`` with a relative standard deviation
``CV(D_p) / sqrt(N(t))`` (below 1e-3 after one year of the default traffic,
against 0.3 for the critical damage). The scatter therefore enters through
the mean only (``E[D_p] = exp(mu + s^2/2)`` contains the road-phase variance)
and not as a random variable; :func:`reliability.load.block_loads` reports
that relative standard deviation so the claim can be checked per scenario.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field

import numpy as np

from physics.errors import ExtrapolationWarning, InputError
from physics.validation import non_negative, positive

__all__ = [
    "PerTruckTable",
    "LognormalStress",
    "HistogramStress",
    "SurrogateStress",
    "speed_quadrature",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PerTruckTable:
    """Per-truck mean damage sum and cycles per block, tabulated over penetration.

    Attributes
    ----------
    pen_grid_um : (g,) penetrations (g = 1: independent of corrosion).
    log_d : (n_blocks, g) ``ln E[D_p]`` per truck (MPa^m), lane- and mix-weighted.
    n_cycles : (n_blocks, g) mean cycles per truck.
    cv_passage : (n_blocks,) coefficient of variation of D_p between passages.
    """

    pen_grid_um: np.ndarray
    log_d: np.ndarray
    n_cycles: np.ndarray
    cv_passage: np.ndarray

    def evaluate(self, pen_um, *, cycles: bool = True):
        """Interpolate at penetrations ``pen_um`` (n, k) for the first k blocks (numpy or torch).

        Returns ``(d, n_cycles, n_outside)``: (n, n_blocks) arrays and the number of
        entries outside the grid. Outside the grid ``ln d`` continues linearly with the end
        slope (C1; clamping it stalled FORM on the flat part) and so does ``ln N_c`` (C1
        and positive; :func:`_log_linear_beyond`); such entries are counted so that the
        caller reports them.
        """
        g = self.pen_grid_um
        nb = pen_um.shape[-1]
        try:
            import torch

            is_t = isinstance(pen_um, torch.Tensor)
        except ImportError:  # pragma: no cover
            is_t = False
        if g.size == 1:
            ones = pen_um * 0.0 + 1.0
            d0, n0 = np.exp(self.log_d[:nb, 0]), self.n_cycles[:nb, 0]
            if is_t:
                d0, n0 = torch.as_tensor(d0), torch.as_tensor(n0)
            return ones * d0, ones * n0, 0
        lo, hi = g[0], g[-1]
        step = (hi - lo) / (g.size - 1)
        if is_t:
            out = int(((pen_um < lo) | (pen_um > hi)).sum())
            pos = (pen_um - lo) / step
            k = pos.detach().floor().clamp(0, g.size - 2).long()
            r = torch.as_tensor(np.arange(nb)).expand_as(k)
            ld, ncs = self._splines(torch)
        else:
            pen_um = np.asarray(pen_um, float)
            out = int(np.count_nonzero((pen_um < lo) | (pen_um > hi)))
            pos = (pen_um - lo) / step
            k = np.clip(np.floor(pos).astype(int), 0, g.size - 2)
            r = np.broadcast_to(np.arange(nb), k.shape)
            ld, ncs = self._splines(np)
        log_d = _hermite_eval(ld, r, k, pos - k)
        ncy = None
        if cycles:
            ncy = _log_linear_beyond(ncs, r, k, pos, g.size, is_t)
        return (torch.exp(log_d) if is_t else np.exp(log_d)), ncy, out

    def _splines(self, xp):
        """Cached (values, slopes per grid step) of ln d and N_c as numpy or torch arrays."""
        cache = self.__dict__.setdefault("_spl", {})
        if xp.__name__ not in cache:
            ys = [_hermite(self.log_d), _hermite(self.n_cycles)]
            if xp is not np:
                ys = [xp.as_tensor(y) for y in ys]
            cache[xp.__name__] = ys
        return cache[xp.__name__]


def _hermite(y):
    """Per interval k the cubic ``c0 + c1 t + c2 t^2 + c3 t^3`` (t in [0, 1]) of the C1
    Hermite interpolant, and the end slopes: array (n_blocks, g-1, 6) holding
    ``(c0, c1, c2, c3, s_k, s_k+1)``.

    Slopes (per grid step) are central differences, one-sided at the ends: a C1 cubic, so
    FORM does not cycle at grid nodes as it does on a piecewise-linear table.
    """
    y = np.asarray(y, float)
    slope = np.empty_like(y)
    slope[:, 1:-1] = (y[:, 2:] - y[:, :-2]) / 2.0
    slope[:, 0] = y[:, 1] - y[:, 0]
    slope[:, -1] = y[:, -1] - y[:, -2]
    y0, y1, s0, s1 = y[:, :-1], y[:, 1:], slope[:, :-1], slope[:, 1:]
    c2 = 3.0 * (y1 - y0) - 2.0 * s0 - s1
    c3 = 2.0 * (y0 - y1) + s0 + s1
    return np.stack([y0, s0, c2, c3, s0, s1], axis=-1)


def _hermite_eval(coef, r, k, t):
    """The Hermite cubic of interval k at local coordinate t (one gather of ``coef``);
    outside [0, 1] (only the end intervals reach there) it continues linearly with the
    end slope: ``cubic(t_c) + s (t - t_c)``, t_c = t clipped to [0, 1]."""
    flat, i = coef.reshape(-1, coef.shape[-1]), r * coef.shape[1] + k
    if isinstance(t, np.ndarray):
        c, xp_where = flat[i], np.where
    else:  # index_select of the flat rows: 2x faster than advanced indexing in torch
        c, xp_where = flat.index_select(0, i.reshape(-1)).reshape(*i.shape, -1), _torch_where()
    tc = t.clip(0, 1)
    cubic = c[..., 0] + tc * (c[..., 1] + tc * (c[..., 2] + tc * c[..., 3]))
    return cubic + (t - tc) * xp_where(t < 0, c[..., 4], c[..., 5])


def _log_linear_beyond(coef, r, k, pos, n_grid: int, is_t: bool):
    """N_c: the Hermite cubic inside the grid, ``ln N_c`` continued linearly beyond it.

    The continuation ``N_e exp(s_e (t - t_e) / N_e)`` (``N_e, s_e`` the end value and
    slope) matches value and slope at the end node, so g stays C1 there (holding N_c at
    its end value put a kink into the Chaboche limit state, whose alpha depends on
    S_eq = e (d / N_c)^(1/m): FORM's design point sat on the kink at the grid's end and
    alternated between its two sides for max_iter iterations), and it stays positive
    (a linear continuation can turn negative).
    """
    xp = _torch_module() if is_t else np
    pc = pos.clamp(0, n_grid - 1) if is_t else np.clip(pos, 0, n_grid - 1)
    inside = _hermite_eval(coef, r, k, pc - k)
    flat, i = coef.reshape(-1, coef.shape[-1]), r * coef.shape[1] + k
    c = flat[i] if not is_t else flat.index_select(0, i.reshape(-1)).reshape(*i.shape, -1)
    slope = xp.where(pos < 0, c[..., 4], c[..., 5])
    rate = slope / xp.where(inside > 0, inside, xp.ones_like(inside))
    return inside * xp.exp(rate * (pos - pc))


def _torch_module():
    import torch

    return torch


def _torch_where():
    import torch

    return torch.where


def _constant_table(n_blocks: int, d: float, nc: float, cv: float) -> PerTruckTable:
    return PerTruckTable(
        np.zeros(1),
        np.full((n_blocks, 1), np.log(d)),
        np.full((n_blocks, 1), nc),
        np.full(n_blocks, cv),
    )


@dataclass(frozen=True)
class LognormalStress:
    """Lognormal S_re per truck: ``median_mpa``, ``cov``, ``cycles_per_truck``, slope ``m``."""

    median_mpa: float
    cov: float
    cycles_per_truck: float = 1.0
    m: float = 3.0
    name: str = field(default="lognormal", init=False)

    def __post_init__(self) -> None:
        positive("stress median_mpa", self.median_mpa, "MPa")
        non_negative("stress cov", self.cov)
        positive("cycles_per_truck", self.cycles_per_truck)
        positive("m", self.m)

    @property
    def equivalent_mpa(self) -> float:
        """``(E[S^m])^(1/m) = median exp(m zeta^2 / 2)``."""
        z2 = np.log1p(self.cov**2)
        return float(self.median_mpa * np.exp(self.m * z2 / 2.0))

    def table(self, blocks) -> PerTruckTable:
        z2 = np.log1p(self.cov**2)
        d = self.cycles_per_truck * self.equivalent_mpa**self.m
        cv = float(np.sqrt(np.expm1(self.m**2 * z2)))
        return _constant_table(len(blocks), d, self.cycles_per_truck, cv)


@dataclass(frozen=True)
class HistogramStress:
    """A measured stress-range histogram over ``duration_days`` under ``adtt0`` trucks/day."""

    ranges_mpa: tuple
    counts: tuple
    duration_days: float
    adtt0: float
    m: float = 3.0
    name: str = field(default="histogram", init=False)

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges_mpa, float)
        c = np.asarray(self.counts, float)
        if r.ndim != 1 or r.size == 0 or r.shape != c.shape:
            raise InputError(
                f"histogram ranges_mpa and counts must be equal-length lists, got "
                f"{len(self.ranges_mpa)} and {len(self.counts)}"
            )
        if not (np.all(np.isfinite(r)) and np.all(r > 0)):
            raise InputError(f"histogram ranges_mpa must be > 0, got {list(self.ranges_mpa)}")
        if not (np.all(np.isfinite(c)) and np.all(c >= 0) and c.sum() > 0):
            raise InputError(f"histogram counts must be >= 0, not all 0, got {list(self.counts)}")
        positive("histogram duration_days", self.duration_days, "days")
        positive("adtt0", self.adtt0, "trucks/day")

    def table(self, blocks) -> PerTruckTable:
        r = np.asarray(self.ranges_mpa, float)
        c = np.asarray(self.counts, float)
        trucks = self.duration_days * self.adtt0
        d = float(np.sum(c * r**self.m)) / trucks
        nc = float(c.sum()) / trucks
        return _constant_table(len(blocks), d, nc, np.nan)


def speed_quadrature(speed, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes (m/s) and weights (sum 1) for the speed distribution.

    ``speed`` is a :class:`physics.traffic.SpeedDistribution`; the weights are the
    density at the nodes times the Legendre weights, normalised on [low, high]
    (so truncated densities need no normalising constant).
    """
    if int(n_nodes) < 1:
        raise InputError(f"speed_nodes must be >= 1, got {n_nodes}")
    x, w = np.polynomial.legendre.leggauss(int(n_nodes))
    lo, hi = speed.low, speed.high
    v = lo + (x + 1.0) * (hi - lo) / 2.0
    fr = speed.frozen()
    pdf = fr.base.pdf(v) if hasattr(fr, "base") else fr.pdf(v)
    ww = w * pdf
    return v, ww / ww.sum()


@dataclass
class SurrogateStress:
    """E[D_p] of a trained surrogate, integrated over speed, truck mix and lanes.

    Parameters
    ----------
    model : a fitted :class:`surrogate.StressSurrogate` (``predict_distribution``,
        ``bounds_``, ``m_``).
    traffic : the scenario's :class:`physics.traffic.Traffic` (mix and speeds).
    speed_nodes : Gauss–Legendre nodes over the speed distribution.
    penetration_nodes : grid points over the surrogate's penetration range.
    """

    model: object
    traffic: object
    speed_nodes: int = 16
    penetration_nodes: int = 17
    name: str = field(default="surrogate", init=False)
    n_outside_box: int = field(default=0, init=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        if int(self.penetration_nodes) < 2:
            raise InputError(f"penetration_nodes must be >= 2, got {self.penetration_nodes}")
        b = getattr(self.model, "bounds_", None)
        if not b or "penetration_um" not in b:
            raise InputError("the stress surrogate is not fitted (no bounds_ with penetration_um)")
        for v in self.traffic.mix:
            if self.traffic.mix[v] > 0 and v not in b.get("vehicle", ()):
                raise InputError(
                    f"vehicle {v!r} of [traffic] mix is not among the surrogate's vehicles "
                    f"{b.get('vehicle')}"
                )

    @property
    def m(self) -> float:
        return float(self.model.m_)

    def nodes(self) -> dict[str, np.ndarray]:
        """The quadrature in the surrogate's inputs: speeds, vehicles, their weights."""
        v, w = speed_quadrature(self.traffic.speed, self.speed_nodes)
        veh = [k for k in sorted(self.traffic.mix) if self.traffic.mix[k] > 0]
        pm = np.array([self.traffic.mix[k] for k in veh], float)
        return {"speed": v, "w_speed": w, "vehicle": np.array(veh), "w_vehicle": pm / pm.sum()}

    def table(self, blocks) -> PerTruckTable:
        """Tabulate over penetration for each block's road state and lane use (cached)."""
        log_phi = np.log(np.asarray(blocks["phi_n0"], float))
        lanes = np.column_stack(
            [blocks[c] for c in sorted(c for c in blocks if c.startswith("trucks_lane"))]
        )
        lw = lanes / lanes.sum(axis=1, keepdims=True)
        key = (np.round(log_phi, 9).tobytes(), np.round(lw, 12).tobytes())
        if key not in self._cache:
            self._cache.clear()
            self._cache[key] = self._build(log_phi, lw)
        return self._cache[key]

    def _build(self, log_phi: np.ndarray, lw: np.ndarray) -> PerTruckTable:
        import pandas as pd

        b = self.model.bounds_
        p_lo, p_hi = (float(x) for x in b["penetration_um"])
        grid = np.linspace(p_lo, p_hi, int(self.penetration_nodes))
        q = self.nodes()
        model_lanes = tuple(int(x) for x in b.get("lane", (0,)))
        lanes = [j for j in range(lw.shape[1]) if np.any(lw[:, j] > 0)]
        missing = [j for j in lanes if j not in model_lanes]
        if missing:
            raise InputError(
                f"lanes {missing} carry trucks but the surrogate was trained on lanes {model_lanes}"
            )
        # unique road states only: blocks between renovations repeat
        states, inv = np.unique(np.round(log_phi, 9), return_inverse=True)
        nb, g, ns, nv, nl = states.size, grid.size, q["speed"].size, q["vehicle"].size, len(lanes)
        shape = (nb, g, ns, nv, nl)
        idx = np.indices(shape).reshape(5, -1)
        X = pd.DataFrame(
            {
                "speed_mps": q["speed"][idx[2]],
                "log_phi_n0": states[idx[0]],
                "penetration_um": grid[idx[1]],
                "vehicle": q["vehicle"][idx[3]],
                "lane": np.array(lanes)[idx[4]],
            }
        )
        lo_phi, hi_phi = b["log_phi_n0"]
        n_phi_out = int(np.count_nonzero((states < lo_phi) | (states > hi_phi)))
        s_lo, s_hi = b["speed_mps"]
        n_v_out = int(np.count_nonzero((q["speed"] < s_lo) | (q["speed"] > s_hi)))
        if n_phi_out or n_v_out:
            warnings.warn(
                f"stress table outside the surrogate's box: {n_phi_out} road states, "
                f"{n_v_out} speed nodes",
                ExtrapolationWarning,
                stacklevel=3,
            )
        self.n_outside_box += n_phi_out + n_v_out
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            pdist = self.model.predict_distribution(X)
        dm = pdist["damage_mean"].to_numpy(float).reshape(shape)
        nc = pdist["n_cycles"].to_numpy(float).reshape(shape)
        # the trained (road-phase) spread: a calibrate_spread factor c widens the predictive
        # intervals of single runs by the network's own mean error, which is not a scatter
        # between passages (E[D_p] keeps the trained spread too; surrogate/model.py)
        c = float(getattr(self.model, "spread_scale_", 1.0))
        s2 = (pdist["log_damage_std"].to_numpy(float).reshape(shape) / c) ** 2
        # E[D^2] of a lognormal D_p: E[D]^2 exp(s^2)
        d2 = dm**2 * np.exp(s2)
        wq = q["w_speed"][:, None] * q["w_vehicle"][None, :]  # (ns, nv)
        d_lane = np.einsum("bgsvl,sv->bgl", dm, wq)
        n_lane = np.einsum("bgsvl,sv->bgl", nc, wq)
        d2_lane = np.einsum("bgsvl,sv->bgl", d2, wq)
        w_l = lw[:, lanes]  # (n_blocks, nl)
        d = np.einsum("bgl,Bl->Bbg", d_lane, w_l)[np.arange(lw.shape[0]), inv]
        n = np.einsum("bgl,Bl->Bbg", n_lane, w_l)[np.arange(lw.shape[0]), inv]
        e2 = np.einsum("bgl,Bl->Bbg", d2_lane, w_l)[np.arange(lw.shape[0]), inv]
        mid = g // 2
        cv = np.sqrt(np.maximum(e2[:, mid] / d[:, mid] ** 2 - 1.0, 0.0))
        if np.any(d <= 0) or not np.all(np.isfinite(d)):
            raise InputError("the surrogate predicts non-positive or non-finite E[D_p]")
        return PerTruckTable(grid, np.log(d), n, cv)
