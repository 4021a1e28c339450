"""Random road roughness (Eq. 3–4 of Zhang & Yuan 2014) plus discrete irregularities.

The profile is the spectral sum of Shinozuka's method,
``r(x) = sum_k sqrt(2 phi(n_k) dn) cos(2 pi n_k x + theta_k)``, with the PSD
``phi(n) = phi(n0) (n / n0)^-2`` of Dodds & Robson as simplified by Wang &
Huang (1992), ``n0 = 1 / (2 pi)`` cycle/m, and uniform random phases. Class
bounds for phi(n0) follow the Cai-group classification (very good 0–2, good
2–8, average 8–32, poor 32–128, very poor 128–512, in 1e-6 m³/cycle). A
class's representative value is its geometric centre (half its upper bound).

Harmonics lie on a uniform wave-number grid over the band (default 0.01–3
cycle/m) whose spacing is fine enough that the profile does not repeat over
the bridge and its approach; the sum is evaluated by inverse FFT on a grid.
:func:`realise_batch` draws many roads on one grid with one inverse FFT per block of
roads (blocks on threads), the same numbers as drawing them one by one.
Two wheel tracks are identical (coherence 1) or mixed with an independent
profile of the same PSD: ``r_R = c r_L + sqrt(1 - c^2) r_indep``.

Bumps are raised-cosine humps ``h (1 - cos(2 pi s / l)) / 2`` over a length l
(an expansion-joint bump or a pothole with negative height), added on top.

An *antithetic* profile (``RoadProfile(antithetic=True)``) is the random profile of its
seed negated, both tracks, elevations and slopes (every phase shifted by pi), with the
bumps added unchanged afterwards. Its spectrum rows are negated before the inverse FFT,
which is exact in floating point: its random part is bit for bit the negated plain one
(with a bump, ``bumps - (plain - bumps)`` to the round-off of adding the bump, ~1e-19 m).
The pair (plain, antithetic) of one seed is the classic antithetic-variates
variance reduction (Hammersley & Morton 1956, "A new Monte Carlo technique: antithetic
variates", Proc. Camb. Phil. Soc. 52, 449): where the response is close to linear in the
road (smooth roads, no lift-off) the two responses' deviations from their mean are
strongly negatively correlated, so the pair's mean is far less noisy than two
independent runs' mean.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.fft as sp_fft

from .errors import InputError
from .validation import finite, fraction, non_negative, positive, seed

__all__ = [
    "ROAD_CLASSES",
    "normalise_road_class",
    "N0",
    "RoadProfile",
    "RoadRealisation",
    "realise_batch",
    "Bump",
    "phi_n0_of_class",
    "road_class_of",
]

#: Discontinuity frequency n0 of Eq. (4), cycle/m.
N0 = 1.0 / (2.0 * np.pi)

#: Largest phi(n0) accepted, m³/cycle: two classes (a factor 16) beyond the roughest class's
#: upper bound. Rougher "roads" throw the truck off the deck; the model is not meant for them.
MAX_PHI_N0 = 16 * 512e-6

#: Steepest bump accepted: the raised cosine's largest slope pi h / l (1 = 45 degrees).
MAX_BUMP_SLOPE = 1.0

#: phi(n0) bounds per class, m³/cycle (Adv. Civ. Eng. 2022, art. 9946957, Table 7).
ROAD_CLASSES: dict[str, tuple[float, float]] = {
    "very good": (0.0, 2e-6),
    "good": (2e-6, 8e-6),
    "average": (8e-6, 32e-6),
    "poor": (32e-6, 128e-6),
    "very poor": (128e-6, 512e-6),
}


def normalise_road_class(name: str) -> str:
    """The key of ``ROAD_CLASSES`` that ``name`` means (case, ``_`` and ``-`` ignored), or an InputError."""
    key = str(name).strip().lower().replace("_", " ").replace("-", " ")
    if key not in ROAD_CLASSES:
        raise InputError(f"unknown road class {name!r}; expected one of {list(ROAD_CLASSES)}")
    return key


def phi_n0_of_class(name: str) -> float:
    """Representative roughness coefficient of a class: half its upper bound (m³/cycle)."""
    return ROAD_CLASSES[normalise_road_class(name)][1] / 2.0


def road_class_of(phi_n0: float) -> str:
    """Class whose interval contains ``phi_n0`` (m³/cycle); above 512e-6 is 'very poor'."""
    non_negative("phi_n0", phi_n0, "m³/cycle")
    for name, (lo, hi) in ROAD_CLASSES.items():
        if lo <= phi_n0 < hi:
            return name
    return "very poor"


@dataclass(frozen=True)
class Bump:
    """Raised-cosine irregularity starting at ``x_m`` (bridge coordinates), length ``length_m``."""

    x_m: float
    height_m: float
    length_m: float = 0.5

    def __post_init__(self) -> None:
        finite("bump x_m", self.x_m)
        finite("bump height_m", self.height_m)
        positive("bump length_m", self.length_m, "m")
        if np.pi * abs(self.height_m) / self.length_m > MAX_BUMP_SLOPE:
            raise InputError(
                f"bump height_m={self.height_m!r} over length_m={self.length_m!r} is a wall, not "
                f"a road bump (slope pi h / l > {MAX_BUMP_SLOPE:g}); |height| must be <= "
                f"{MAX_BUMP_SLOPE * self.length_m / np.pi:.3g} m"
            )

    def elevation(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = (x - self.x_m) / self.length_m
        inside = (s >= 0) & (s <= 1)
        r = np.where(inside, 0.5 * self.height_m * (1 - np.cos(2 * np.pi * s)), 0.0)
        dr = np.where(inside, np.pi * self.height_m / self.length_m * np.sin(2 * np.pi * s), 0.0)
        return r, dr


@dataclass(frozen=True)
class RoadProfile:
    """Road surface over the approach, the bridge and beyond.

    Parameters
    ----------
    phi_n0 : roughness coefficient phi(n0), m³/cycle (0 gives a smooth road).
    n_min, n_max : wave-number band, cycle/m.
    coherence : correlation between the two wheel tracks in [0, 1].
    bumps : discrete irregularities, bridge coordinates (x = 0 at the entrance joint).
    seed : seed of the random phases (``None`` draws from fresh entropy).
    antithetic : draw the antithetic road of the seed: exactly the negated random profile
        of ``antithetic=False`` (both tracks, elevation and slope; every phase + pi),
        bumps added unchanged. Marginally it is a draw of the same random road; paired
        with the plain road of the same seed it reduces the variance of a mean response
        (antithetic variates), most where the response is near-linear in the road.
    """

    phi_n0: float = 0.0
    n_min: float = 0.01
    n_max: float = 3.0
    coherence: float = 1.0
    bumps: tuple[Bump, ...] = field(default_factory=tuple)
    seed: int | None = None
    antithetic: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.antithetic, bool):
            raise InputError(f"antithetic must be True or False, got {self.antithetic!r}")
        non_negative("phi_n0", self.phi_n0, "m³/cycle")
        if self.phi_n0 > MAX_PHI_N0:
            raise InputError(
                f"phi_n0={self.phi_n0!r} m³/cycle is far beyond the roughest class 'very poor' "
                f"(128e-6 to 512e-6); at most {MAX_PHI_N0:.4g} is accepted"
            )
        positive("n_min", self.n_min, "cycle/m")
        positive("n_max", self.n_max, "cycle/m")
        if self.n_max <= self.n_min:
            raise InputError(f"n_max must exceed n_min, got n_min={self.n_min}, n_max={self.n_max}")
        fraction("coherence", self.coherence)
        if self.seed is not None:
            seed("seed", self.seed)
        if not isinstance(self.bumps, (tuple, list)) or not all(
            isinstance(b, Bump) for b in self.bumps
        ):
            raise InputError(f"bumps must be a sequence of Bump, got {self.bumps!r}")
        object.__setattr__(self, "bumps", tuple(self.bumps))

    @classmethod
    def flat(cls) -> RoadProfile:
        """A perfectly smooth road."""
        return cls(phi_n0=0.0)

    @classmethod
    def from_class(
        cls,
        road_class: str,
        *,
        sample: Literal["centre", "uniform-log"] = "centre",
        rng: np.random.Generator | None = None,
        **kw,
    ) -> RoadProfile:
        """Profile of a named class; ``sample='uniform-log'`` draws phi(n0) log-uniformly in it."""
        key = normalise_road_class(road_class)
        if sample == "centre":
            phi = phi_n0_of_class(key)
        elif sample == "uniform-log":
            lo, hi = ROAD_CLASSES[key]
            lo = max(lo, hi / 4)
            phi = float(np.exp((rng or np.random.default_rng()).uniform(np.log(lo), np.log(hi))))
        else:
            raise InputError(f"sample must be 'centre' or 'uniform-log', got {sample!r}")
        return cls(phi_n0=phi, **kw)

    def _tracks(self, x: np.ndarray, own: np.ndarray, d_own: np.ndarray):
        """Both wheel tracks from the independent draws ``own`` (1 or 2 rows) and their
        slopes: left = draw 0, right = c draw 0 + sqrt(1 - c^2) draw 1 (both negated when
        ``antithetic``); then the bumps."""
        if self.antithetic:
            own, d_own = -own, -d_own
        c = self.coherence
        r = np.stack([own[0], _right_track(c, own[0], own[-1])])
        dr = np.stack([d_own[0], _right_track(c, d_own[0], d_own[-1])])
        _add_bumps(self.bumps, x, r, dr)
        return r, dr

    @property
    def road_class(self) -> str:
        return road_class_of(self.phi_n0)

    def psd(self, n: np.ndarray) -> np.ndarray:
        """One-sided PSD phi(n), m³/cycle, Eq. (4)."""
        n = np.asarray(n, float)
        return self.phi_n0 * (n / N0) ** -2.0

    def realise(
        self,
        x_start_m: float,
        length_m: float,
        *,
        dx_m: float = 0.02,
        rng: np.random.Generator | None = None,
    ) -> RoadRealisation:
        """Draw one realisation of the profile on a grid covering ``[x_start, x_start + length]``.

        The harmonics of Eq. (3) are taken at ``n_k = k dn`` with ``dn = 1 / (N dx)``
        and ``N`` the smallest power of two with ``N dx >= length``, so the
        profile never repeats over the grid, and the sum is evaluated exactly by
        a real inverse FFT (the same numbers as the direct sum, at ``O(N log N)``).

        Parameters
        ----------
        x_start_m, length_m : grid start (bridge coordinates) and length, m.
        dx_m : grid spacing, m; must resolve the shortest wavelength (dx <= 1 / (4 n_max)).
        rng : source of the phases; defaults to ``default_rng(self.seed)``.
        """
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise InputError(f"rng must be a numpy Generator or None, got {type(rng).__name__}")
        rng = rng if rng is not None else np.random.default_rng(self.seed)
        x, r, dr, (n, amp, theta) = _realise(
            [self], [rng], x_start_m, length_m, dx_m, None, None, keep=True
        )
        return RoadRealisation(self, x, r[0], dr[0], n, amp[0], theta[0])


def realise_batch(
    profiles: Sequence[RoadProfile],
    rngs: Sequence[np.random.Generator],
    x_start_m: float,
    length_m: float,
    *,
    dx_m: float = 0.02,
    out_r: np.ndarray | None = None,
    out_dr: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw many roads on one grid, all inverse FFTs in one call.

    Row ``i`` holds the same numbers as ``profiles[i].realise(x_start_m, length_m,
    dx_m=dx_m, rng=rngs[i]).r`` (and ``.dr``): each road draws its phases from its own
    generator, whatever the other roads in the batch or its place among them.

    Parameters
    ----------
    profiles, rngs : one profile and one generator per road (n,); a ``None`` generator is
        ``default_rng(profile.seed)``, made when that road is drawn.
    x_start_m, length_m, dx_m : the grid, m (see :meth:`RoadProfile.realise`).
    out_r, out_dr : optional arrays (n, 2, >= n_points) to fill (columns beyond the
        grid are left as they are), e.g. a solver's own arrays, so nothing is copied twice.

    Returns
    -------
    x : (n_points,) grid, m; r, dr : (n, 2, n_points) elevation (m) and slope of the
    left and right track of every road (views of ``out_r`` / ``out_dr`` when given).
    """
    if not isinstance(profiles, Sequence) or not isinstance(rngs, Sequence):
        raise InputError(
            "profiles and rngs must be sequences (one per road), got "
            f"{type(profiles).__name__} and {type(rngs).__name__}"
        )
    if len(profiles) != len(rngs):
        raise InputError(f"{len(profiles)} profiles but {len(rngs)} generators")
    if not profiles:
        raise InputError("realise_batch needs at least one road, got none")
    for i, (p, g) in enumerate(zip(profiles, rngs, strict=True)):
        if not isinstance(p, RoadProfile):
            raise InputError(f"profiles[{i}] must be a RoadProfile, got {type(p).__name__}")
        if g is not None and not isinstance(g, np.random.Generator):
            raise InputError(
                f"rngs[{i}] must be a numpy Generator or None, got {type(g).__name__}"
            )
    for name, a in (("out_r", out_r), ("out_dr", out_dr)):
        if a is not None and not (
            isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous
        ):
            raise InputError(f"{name} must be a C-contiguous float64 array")
    if out_r is not None and out_dr is not None and np.may_share_memory(out_r, out_dr):
        raise InputError("out_r and out_dr must not share memory")
    x, r, dr, _ = _realise(profiles, rngs, x_start_m, length_m, dx_m, out_r, out_dr)
    return x, r, dr


#: Grid points of one drawn road at most (2^27, about 2.7 km at 0.02 m: a crossing's road is
#: some 7 000; its spectrum and profiles then take about 8 GiB).
MAX_ROAD_POINTS = float(1 << 27)

#: Roads whose spectra go through one inverse-FFT call (bounds the temporary arrays:
#: 32 roads of 2 tracks and 8192 points are ~8 MB of spectra and ~8 MB of profiles; 32
#: measured a little faster than 64 for 256 roads on 2 threads).
_FFT_BLOCK = 32


def _realise(profiles, rngs, x_start_m, length_m, dx_m, out_r, out_dr, keep=False):
    """The road grid, each profile's tracks on it and (``keep``) its harmonics; see
    :func:`realise_batch`. The phases are drawn road by road, in order, each from its own
    generator; the inverse FFTs of roads sharing a wave-number band run together."""
    finite("x_start_m", x_start_m)
    positive("length_m", length_m, "m")
    positive("dx_m", dx_m, "m")
    if length_m / dx_m > MAX_ROAD_POINTS:
        raise InputError(
            f"a road of length_m={length_m:g} m at dx_m={dx_m:g} m has "
            f"{length_m / dx_m:.3g} points, more than {MAX_ROAD_POINTS:.3g}"
        )
    for p in profiles:
        if dx_m > 1.0 / (4.0 * p.n_max):
            raise InputError(
                f"dx_m={dx_m} m does not resolve n_max={p.n_max} cycle/m; use dx_m <= "
                f"{1 / (4 * p.n_max):.4g} m"
            )
    nr = len(profiles)
    n_pts = int(np.ceil(length_m / dx_m)) + 2
    n_fft = 1 << int(np.ceil(np.log2(n_pts)))
    dn = 1.0 / (n_fft * dx_m)
    x = x_start_m + dx_m * np.arange(n_pts)
    for name, a in (("out_r", out_r), ("out_dr", out_dr)):
        if a is not None and (a.ndim != 3 or a.shape[:2] != (nr, 2) or a.shape[2] < n_pts):
            raise InputError(f"{name} must have shape ({nr}, 2, >= {n_pts}), got {a.shape}")
    r = (np.empty((nr, 2, n_pts)) if out_r is None else out_r)[:, :, :n_pts]
    dr = (np.empty((nr, 2, n_pts)) if out_dr is None else out_dr)[:, :, :n_pts]
    amps, thetas = [None] * nr, [None] * nr
    waves: dict[tuple[float, float], tuple] = {}
    amp_of: dict[tuple, np.ndarray] = {}
    pending: dict[tuple[float, float], list[int]] = {}
    # up to 4 threads when there are several blocks: numpy and pocketfft release the GIL, so
    # the blocks run at once, and beside the drawing of the next roads' phases
    threads = min(-(-nr // _FFT_BLOCK), os.cpu_count() or 1, 4)
    with ThreadPoolExecutor(threads) if threads > 1 else contextlib.nullcontext() as pool:
        futures = []

        def submit(band) -> None:
            k, n = waves[band]
            job = (profiles, pending.pop(band), k, n, 2 * np.pi * n * x_start_m)
            job += (amps, thetas, n_fft, r, dr)
            if pool is None:
                _fill(*job, workers=-1)
            else:  # each block writes its own roads' rows, computed as they would be alone
                futures.append(pool.submit(_fill, *job, workers=1))

        for i, p in enumerate(profiles):
            band = (p.n_min, p.n_max)
            if band not in waves:
                k = np.arange(int(np.ceil(p.n_min / dn)), int(np.floor(p.n_max / dn)) + 1)
                waves[band] = (k, k * dn)
            k, n = waves[band]
            key = (band, p.phi_n0)  # roads of one roughness share their amplitudes
            if key not in amp_of:
                amp_of[key] = np.sqrt(2.0 * p.psd(n) * dn) if p.phi_n0 > 0 else np.zeros(n.size)
            amps[i] = amp_of[key]
            rng = rngs[i] if rngs[i] is not None else np.random.default_rng(p.seed)
            thetas[i] = rng.uniform(0.0, 2.0 * np.pi, (2, n.size))
            if p.phi_n0 > 0 and n.size:
                pending.setdefault(band, []).append(i)
                if len(pending[band]) == _FFT_BLOCK:
                    submit(band)
            else:
                r[i] = 0.0
                dr[i] = 0.0
        for band in list(pending):
            submit(band)
        for f in futures:
            f.result()
    for i, p in enumerate(profiles):
        _add_bumps(p.bumps, x, r[i], dr[i])
    band0 = (profiles[0].n_min, profiles[0].n_max)
    harmonics = (waves[band0][1], amps, thetas) if keep else None
    return x, r, dr, harmonics


def _fill(profiles, rows, k, n, shift, amps, thetas, n_fft, r, dr, *, workers: int) -> None:
    """Tracks of the roads ``rows`` (one band) into ``r``, ``dr`` by one inverse FFT.

    x_j = sum_k a_k cos(2 pi k j / N + phase_k) is irfft of X_k = (N / 2) a_k e^(i phase_k);
    a road draws a second profile only when it is mixed in (coherence < 1). An antithetic
    road's rows are negated (phases + pi): negation is exact in floating point and every
    step of the inverse FFT commutes with it, so its tracks are exactly the plain ones
    negated.
    """
    second = [i for i in rows if profiles[i].coherence != 1.0]
    n_own = len(rows) + len(second)  # elevation rows: every road's first draw, then seconds
    spec = np.zeros((2 * n_own, n_fft // 2 + 1), complex)
    amp = np.array([amps[i] for i in rows + second])
    theta = np.array([thetas[i][0] for i in rows] + [thetas[i][1] for i in second])
    ph = amp * np.exp(1j * (theta + shift)) * (n_fft / 2)
    anti = [j for j, i in enumerate(rows + second) if profiles[i].antithetic]
    ph[anti] = -ph[anti]
    cols = slice(int(k[0]), int(k[-1]) + 1)  # k is a run of whole numbers
    spec[:n_own, cols] = ph
    spec[n_own : 2 * n_own, cols] = ph * (2j * np.pi * n)
    z = sp_fft.irfft(spec, n=n_fft, axis=-1, workers=workers, overwrite_x=True)
    n_pts = r.shape[-1]
    own, d_own = z[:n_own, :n_pts], z[n_own : 2 * n_own, :n_pts]
    first = rows if rows == list(range(rows[0], rows[0] + len(rows))) else None
    at = slice(first[0], first[-1] + 1) if first is not None else rows
    r[at, 0], dr[at, 0] = own[: len(rows)], d_own[: len(rows)]
    # c = 1, s2 = 0 (a single draw): c x + s2 x is x, bit for bit
    r[at, 1], dr[at, 1] = own[: len(rows)], d_own[: len(rows)]
    for m, i in enumerate(second):
        c, o = profiles[i].coherence, rows.index(i)
        r[i, 1] = _right_track(c, own[o], own[len(rows) + m])
        dr[i, 1] = _right_track(c, d_own[o], d_own[len(rows) + m])


def _right_track(c: float, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The right track of coherence ``c`` with the left one: ``c first + sqrt(1 - c^2)
    second`` (``second`` an independent draw of the same PSD)."""
    return c * first + np.sqrt(max(0.0, 1.0 - c * c)) * second


def _add_bumps(bumps, x: np.ndarray, r: np.ndarray, dr: np.ndarray) -> None:
    """Add the bumps' elevation and slope at ``x`` to both tracks ``r``, ``dr`` (2, n)."""
    for b in bumps:
        rb, db = b.elevation(x)
        r += rb
        dr += db


@dataclass(frozen=True, eq=False)
class RoadRealisation:
    """One drawn road: grid values plus the harmonics that produced them.

    ``r`` and ``dr`` have shape (2, n_points) (left, right track); ``elevation``
    evaluates the same profile at arbitrary points by the direct sum of Eq. (3).
    ``phases`` are the seed's drawn phases; for an antithetic ``profile`` the profile is
    the negated sum (phases + pi), which ``elevation`` evaluates.
    """

    profile: RoadProfile
    x_m: np.ndarray
    r: np.ndarray
    dr: np.ndarray
    wave_numbers: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray

    @property
    def dx_m(self) -> float:
        return float(self.x_m[1] - self.x_m[0])

    def elevation(self, x_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elevation and slope of both tracks at ``x_m`` (direct sum), arrays (2, n)."""
        x = np.atleast_1d(np.asarray(x_m, float))
        n, a = self.wave_numbers, self.amplitudes
        args = [2 * np.pi * np.outer(x, n) + ph for ph in self.phases]  # one track at a time
        return self.profile._tracks(
            x,
            np.array([np.cos(g) @ a for g in args]),
            np.array([-np.sin(g) @ (2 * np.pi * n * a) for g in args]),
        )
