"""Design space of the physics runs and space-filling designs over it.

Inputs the surrogate learns S_re from: vehicle speed, ln phi(n0), the corrosion
penetration C (µm per corroding face, mapped to every plate by the scenario's
corroding faces), the vehicle type and the lane (categorical) and optionally the joint bump
height and the lateral offset in the lane. Designs are scrambled Sobol or
Latin hypercube samples (:mod:`scipy.stats.qmc`) in the unit cube, mapped to
the bounds; the categorical coordinate picks a level by equal intervals. Each
point is run ``r`` times with independent road phases whose seeds derive
deterministically from the point's values and the replicate index.

Optionally (:class:`EdgeDensity`, ``[doe] edge_weight``) a continuous coordinate is
drawn from a marginal that rises toward both ends of its range, the mixture
``(1 - w) U(0, 1) + w Beta(a, a)`` with ``a < 1`` (``a = 1/2``: the arcsine law),
applied to the space-filling sample through its inverse CDF. The inverse-CDF map
is monotone, so the design keeps the sample's stratification: a scrambled Sobol'
sample of ``2^k`` points has one point in each of the ``2^k`` equal-probability
intervals of every such marginal, as it has one in each equal interval of the
uniform one (Owen 1997, "Scrambled net variance for integrals of smooth
functions", Ann. Stat. 25, 1541; the transform: Devroye 1986, "Non-Uniform Random
Variate Generation", Sec. II.2). The box is the same; only the density of the
points inside it moves toward the edges, where a network has support on one side
only.

Optionally (``[doe] antithetic_below_phi_n0``) every point smoother than a threshold
gets, for each replicate ``r``, a partner run (replicate ``r``, ``antithetic = 1``) with
the same seed on
the antithetic road (:class:`physics.road.RoadProfile` ``antithetic``: the random
profile of that seed negated). Each run is marginally a correct draw of the road, so a
model trains on all of them; but the pair is negatively correlated where the response
is near-linear in the road, so within-point replicate variances must leave the partners
out (:mod:`surrogate.validation`).
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass

import numpy as np
from scipy.special import betainc
from scipy.stats import qmc

from physics.errors import InputError

log = logging.getLogger(__name__)

__all__ = [
    "Variable",
    "DesignSpace",
    "EdgeDensity",
    "replicate_seed",
    "add_antithetic",
    "antithetic_flags",
]


@dataclass(frozen=True)
class EdgeDensity:
    """A marginal on [0, 1] that rises toward both ends: ``(1 - w) U(0, 1) + w Beta(a, a)``.

    Attributes
    ----------
    weight : w in [0, 1], the share of the Beta(a, a) component (0: uniform).
    shape : a in (0, 1); the component's density ~ (u (1 - u))^(a - 1) is U-shaped
        (a = 1/2: the arcsine law, CDF (2 / pi) arcsin(sqrt(u))).
    """

    weight: float
    shape: float = 0.5

    def __post_init__(self) -> None:
        w, a = self.weight, self.shape
        if isinstance(w, bool) or not (np.isfinite(w) and 0.0 <= w <= 1.0):
            raise InputError(f"edge weight must be in [0, 1], got {w!r}")
        if isinstance(a, bool) or not (np.isfinite(a) and 0.0 < a < 1.0):
            raise InputError(f"edge shape must be in (0, 1) (a U-shaped Beta(a, a)), got {a!r}")

    def pdf(self, u: np.ndarray) -> np.ndarray:
        """Density at ``u`` in (0, 1) (infinite at the ends for w > 0)."""
        from scipy.special import beta

        u = np.asarray(u, float)
        a = self.shape
        with np.errstate(divide="ignore"):
            comp = (u * (1.0 - u)) ** (a - 1.0) / beta(a, a)
        return (1.0 - self.weight) + self.weight * comp

    def cdf(self, u: np.ndarray) -> np.ndarray:
        """CDF at ``u`` (clipped to [0, 1])."""
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        return (1.0 - self.weight) * u + self.weight * betainc(self.shape, self.shape, u)

    def ppf(self, q: np.ndarray) -> np.ndarray:
        """Inverse CDF at ``q`` in [0, 1], by bisection (the CDF is increasing and
        continuous): 100 halvings of [0, 1] put ``u`` within 2^-100 of the root, below the
        float64 spacing of ``u`` wherever ``u`` > 4e-15."""
        q = np.clip(np.asarray(q, float), 0.0, 1.0)
        if self.weight == 0.0:
            return q.copy()
        lo, hi = np.zeros_like(q), np.ones_like(q)
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            below = self.cdf(mid) < q
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        return np.where(q <= 0.0, 0.0, np.where(q >= 1.0, 1.0, hi))


@dataclass(frozen=True)
class Variable:
    """One design input: continuous on [low, high], or categorical over ``levels``."""

    name: str
    low: float = 0.0
    high: float = 1.0
    levels: tuple = ()  # str (vehicle) or int (lane) levels
    n_steps: int = 0  # > 1: the coordinate snaps to this many equally spaced values

    def __post_init__(self) -> None:
        if not self.levels:
            if not (np.isfinite(self.low) and np.isfinite(self.high)):
                raise InputError(
                    f"bounds of {self.name} must be finite, got {self.low}, {self.high}"
                )
            if self.low > self.high:
                raise InputError(f"bound of {self.name}: min > max ({self.low} > {self.high})")

    @property
    def categorical(self) -> bool:
        return bool(self.levels)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        if self.categorical:
            idx = np.minimum((u * len(self.levels)).astype(int), len(self.levels) - 1)
            return np.array(self.levels, dtype=object)[idx]
        if self.n_steps > 1:
            u = np.round(u * (self.n_steps - 1)) / (self.n_steps - 1)
        return self.low + u * (self.high - self.low)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        if self.categorical:
            idx = np.array([self.levels.index(v) for v in np.asarray(x, dtype=object)], float)
            return (idx + 0.5) / len(self.levels)
        span = self.high - self.low
        return np.zeros(np.shape(x)) if span == 0 else (np.asarray(x, float) - self.low) / span


@dataclass(frozen=True)
class DesignSpace:
    """The inputs of a physics DOE, in a fixed order."""

    variables: tuple[Variable, ...]

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise InputError(f"duplicate design variables in {names}")

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    def variable(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise InputError(f"unknown design variable {name!r}; expected one of {self.names}")

    @classmethod
    def from_scenario(cls, scenario, doe) -> DesignSpace:
        """Bounds from the scenario (see :class:`surrogate.config.DoeConfig`)."""
        tr = scenario.traffic
        sp = doe.speed_range_mps or (tr.speed.low, tr.speed.high)
        phi = doe.phi_n0_range
        if doe.penetration_range_um is not None:
            pen = doe.penetration_range_um
        elif scenario.deterioration.corrosion is not None:
            c_end = float(
                scenario.deterioration.corrosion.penetration_um(
                    scenario.deterioration.service_life_years
                )
            )
            pen = (0.0, 2.0 * c_end)
        else:
            pen = (0.0, 0.0)
        vs = [
            Variable("speed_mps", *sp),
            Variable("log_phi_n0", np.log(phi[0]), np.log(phi[1])),
            Variable("penetration_um", *pen, n_steps=doe.corrosion_levels),
            Variable("vehicle", levels=tuple(sorted(tr.mix))),
            Variable("lane", levels=_lanes(scenario, doe)),
        ]
        if doe.bump_range_m is not None:
            vs.append(Variable("bump_height_m", *doe.bump_range_m))
        if doe.lateral_offset_range_m is not None:
            vs.append(Variable("lateral_offset_m", *doe.lateral_offset_range_m))
        varied = {v.name for v in vs}
        unvaried = [k for k in doe.edges if k not in varied]
        if unvaried:
            raise InputError(
                f"[doe] edge_weight names {unvaried}, which this DOE does not vary "
                "(set its range in [doe])"
            )
        return cls(tuple(vs))

    def unit_sample(self, n: int, *, method: str = "sobol", seed: int = 0) -> np.ndarray:
        d = len(self.variables)
        if method == "sobol":
            eng = qmc.Sobol(d, scramble=True, seed=seed)
            m = int(np.ceil(np.log2(max(n, 2))))
            return eng.random_base2(m)[:n]
        if method == "lhs":
            return qmc.LatinHypercube(d, seed=seed).random(n)
        raise InputError(f"method must be 'sobol' or 'lhs', got {method!r}")

    def from_unit(self, u: np.ndarray):
        """Unit-cube coordinates (n, d) -> DataFrame of physical values."""
        import pandas as pd

        u = np.atleast_2d(u)
        if u.shape[1] != len(self.variables):
            raise InputError(f"expected {len(self.variables)} coordinates, got {u.shape[1]}")
        return pd.DataFrame({v.name: v.from_unit(u[:, j]) for j, v in enumerate(self.variables)})

    def to_unit(self, df) -> np.ndarray:
        missing = [n for n in self.names if n not in df]
        if missing:
            raise InputError(f"design points lack {missing}")
        return np.column_stack([v.to_unit(df[v.name].to_numpy()) for v in self.variables])

    def warp(self, u: np.ndarray, edges: dict | None) -> np.ndarray:
        """Unit-cube sample (n, d) with the columns named in ``edges`` (name ->
        :class:`EdgeDensity`) mapped through their inverse CDFs; a copy."""
        u = np.array(u, float, copy=True)
        for name, dens in (edges or {}).items():
            v = self.variable(name)
            if v.categorical:
                raise InputError(f"edge density of {name!r}: the input is categorical")
            j = self.names.index(name)
            u[:, j] = dens.ppf(u[:, j])
        return u

    def design(
        self,
        n: int,
        replicates: int,
        *,
        method: str = "sobol",
        seed: int = 0,
        edges: dict | None = None,
        antithetic_below_phi_n0: float | None = None,
        phi_n0: float | None = None,
    ):
        """``n`` points times ``replicates``: DataFrame with ``point_id, replicate, seed``.

        ``edges``: name -> :class:`EdgeDensity` of continuous inputs drawn denser toward
        the ends of their ranges (``DoeConfig.edges``; None or empty: uniform).
        ``antithetic_below_phi_n0`` (m³/cycle; None: off): antithetic partner runs for the
        points below it and a column ``antithetic`` (0/1), see :func:`add_antithetic`;
        ``phi_n0`` is the roughness of every point when the space does not vary
        ``log_phi_n0``. Without it the design (its rows and seeds) is as before.
        """
        import pandas as pd

        pts = self.from_unit(self.warp(self.unit_sample(n, method=method, seed=seed), edges))
        pts.insert(0, "point_id", np.arange(n))
        rows = []
        for r in range(int(replicates)):
            rep = pts.copy()
            rep.insert(1, "replicate", r)
            rows.append(rep)
        out = pd.concat(rows, ignore_index=True).sort_values(
            ["point_id", "replicate"], ignore_index=True
        )
        out["seed"] = [
            replicate_seed(self.point_values(row), int(row.replicate), seed)
            for row in out.itertuples(index=False)
        ]
        if antithetic_below_phi_n0 is not None:
            out = add_antithetic(out, antithetic_below_phi_n0, int(replicates), phi_n0=phi_n0)
        return out

    def design_of(self, doe):
        """The training design a :class:`surrogate.config.DoeConfig` asks for: its points,
        replicates, method, seed, edge densities and antithetic partners (``bridgelife doe``
        and the report's DOE stage make it here, so an option reaches both)."""
        return self.design(
            doe.n_points,
            doe.replicates,
            method=doe.method,
            seed=doe.seed,
            edges=doe.edges,
            antithetic_below_phi_n0=doe.antithetic_below_phi_n0,
        )

    def point_values(self, row) -> dict:
        """The design variables of a row (a namedtuple or mapping), as plain Python."""
        get = (lambda k: getattr(row, k)) if hasattr(row, "_fields") else row.__getitem__
        out = {}
        for v in self.variables:
            x = get(v.name)
            out[v.name] = _level(x) if v.categorical else float(x)
        return out


def antithetic_flags(values, what: str) -> np.ndarray:
    """``values`` (a column or array of antithetic flags) as int 0/1, or a one-line
    InputError naming ``what`` and the first bad value: NaN, a string or anything but 0
    and 1 (numbers in an object column, e.g. 0/1 beside a filled pd.NA, are taken)."""
    import numbers

    a = np.asarray(values)
    if a.dtype.kind in "biuf":
        f = a.astype(float)
    elif a.dtype.kind == "O":
        f = np.array(
            [float(x) if isinstance(x, numbers.Real) else np.nan for x in a.ravel()]
        ).reshape(a.shape)
    else:
        f = np.full(a.shape, np.nan)
    bad = ~np.isin(f, (0.0, 1.0))
    if bad.any():
        v = a[bad].ravel()[0]
        v = v.item() if isinstance(v, np.generic) else v  # 2, not np.int64(2)
        raise InputError(f"{what} must hold 0 or 1, got {v!r} ({int(bad.sum())} row(s))")
    return f.astype(np.int64)


def add_antithetic(
    design,
    below_phi_n0: float,
    replicates: int,
    *,
    phi_n0: float | None = None,
    warn: bool = True,
):
    """A design with antithetic partner runs for its smooth-road points.

    Every point whose phi(n0) (``exp(log_phi_n0)``, else ``phi_n0``) lies below
    ``below_phi_n0`` gets, for each replicate ``r < replicates``, one more row: replicate
    ``r`` again, its seed and ``antithetic = 1`` (its run is on the negated road of that
    seed; a pair is (point, replicate) told apart by ``antithetic``, whatever the number of
    replicates, so a store grown to more replicates pairs the same runs). Rows come back
    sorted by point, then the plain runs before the partners, each by replicate, with a
    column ``antithetic`` (int 0/1; the design's own rows keep theirs, else 0).

    Parameters
    ----------
    design : DataFrame with ``point_id, replicate, seed`` and ``log_phi_n0`` (or ``phi_n0``).
    below_phi_n0 : threshold, m³/cycle, > 0.
    replicates : the design's replicates per point (those below it get partners).
    phi_n0 : roughness of every point when the design has no ``log_phi_n0``, m³/cycle.
    warn : log a warning when the threshold lies below or above every point (False for a
        batch of a few points added to a design, e.g. ``doe run --augment``, where one
        side being empty says nothing about the threshold).
    """
    import numbers

    import pandas as pd

    thr = below_phi_n0
    if (
        isinstance(thr, (bool, np.bool_))
        or not isinstance(thr, numbers.Real)
        or not (np.isfinite(thr) and thr > 0)
    ):
        raise InputError(f"antithetic_below_phi_n0 must be a positive finite number, got {thr!r}")
    if isinstance(replicates, (bool, np.bool_)) or not isinstance(replicates, numbers.Integral):
        raise InputError(f"replicates must be a whole number >= 1, got {replicates!r}")
    if replicates < 1 or (len(design) and int(design["replicate"].max()) >= replicates):
        raise InputError(
            f"replicates={replicates!r} does not match the design, whose replicate indices "
            f"reach {int(design['replicate'].max()) if len(design) else None}"
        )
    if "log_phi_n0" in design:
        phi = np.exp(pd.to_numeric(design["log_phi_n0"], errors="coerce").to_numpy(float))
    elif phi_n0 is not None:
        if isinstance(phi_n0, (bool, np.bool_)) or not isinstance(phi_n0, numbers.Real):
            raise InputError(f"phi_n0 must be a number in m³/cycle, got {phi_n0!r}")
        phi = np.full(len(design), float(phi_n0))
    else:
        raise InputError(
            "antithetic partners need each point's phi(n0): the design has no log_phi_n0 "
            "and no fixed phi_n0 was given"
        )
    if not np.isfinite(phi).all():
        raise InputError(
            f"{int((~np.isfinite(phi)).sum())} design row(s) have no finite phi(n0) "
            "(log_phi_n0 NaN, infinite or not a number)"
        )
    out = design.copy()
    if "antithetic" in out:
        out["antithetic"] = antithetic_flags(out["antithetic"], "the design's antithetic column")
    else:
        out["antithetic"] = 0
    below = phi < float(thr)
    plain = out["antithetic"].to_numpy() == 0
    if warn and plain.any() and not below[plain].any():
        log.warning(
            "antithetic_below_phi_n0 = %g m³/cycle lies below every design point's phi(n0) "
            "(smallest %g): no antithetic partner runs", thr, float(phi[plain].min()),
        )  # fmt: skip
    elif (
        warn
        and plain.any()
        and below[plain].all()
        and float(phi[plain].max()) > float(phi[plain].min())
    ):
        log.warning(
            "antithetic_below_phi_n0 = %g m³/cycle lies above every design point's phi(n0) "
            "(largest %g): every point gets a partner, also on rough roads, where the "
            "pair's correlation is positive and a partner is worth less than a new point",
            thr, float(phi[plain].max()),
        )  # fmt: skip
    base = out[below & plain]
    # a design that has its partners already keeps them once (applying this twice is a
    # no-op); the design's own rows are never dropped (say two designs concatenated with
    # the same point ids: their runs differ by seed)
    pair = ["point_id", "replicate", "seed"]
    have = pd.MultiIndex.from_frame(out.loc[out["antithetic"] == 1, pair])
    base = base[~pd.MultiIndex.from_frame(base[pair]).isin(have)]
    partners = base.assign(antithetic=1)  # replicate r's index: the pair is (r, antithetic)
    both = pd.concat([out, partners], ignore_index=True)
    return both.sort_values(
        ["point_id", "antithetic", "replicate"], ignore_index=True, kind="stable"
    )


def _level(x):
    """A categorical level as plain Python: str for names, int for lane indices."""
    return str(x) if isinstance(x, str) else int(x)


def _lanes(scenario, doe) -> tuple[int, ...]:
    n = int(scenario.bridge.values.get("n_lanes", len(scenario.traffic.adtt_per_lane)))
    lanes = tuple(range(n)) if doe.lanes is None else tuple(int(x) for x in doe.lanes)
    bad = [x for x in lanes if x >= n]
    if bad:
        raise InputError(f"[doe] lanes {bad} do not exist: the bridge has {n} lanes (0..{n - 1})")
    return lanes


def replicate_seed(point: dict, replicate: int, base_seed: int) -> int:
    """A 63-bit seed from a point's values, the replicate index and the design seed."""
    text = json.dumps(
        {
            "p": {
                k: (round(v, 12) if isinstance(v, float) else v) for k, v in sorted(point.items())
            },
            "r": int(replicate),
            "s": int(base_seed),
        },
        sort_keys=True,
    )
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1
