"""The fatigue limit state of a corroding detail, ``Delta - D(t) <= 0``, and its random inputs.

Random variables (all configurable in ``[reliability.random]``):

``delta``        critical damage, LN(mean 1.0, COV 0.3) (Wirsching 1984) [lit];
``sn_factor``    the S-N constant's scatter about the curve in force: ``A = sn_factor A_design(t)``,
                 lognormal with COV 0.45 (Keating & Fisher 1986) and median ``exp(k zeta)``
                 above the design curve, ``k = 2`` (AASHTO curves are the mean minus two
                 standard deviations of log N) [lit];
``stress_error`` stress model error multiplying S_re, LN(1.0, COV 0.10) (JCSS global stress
                 analysis) [lit];
``corrosion_a``, ``corrosion_b``  C(t) = A t^B: lognormal with the means, COVs and
                 correlation of Albrecht & Naeemi's table (Kayser & Nowak 1989), present when the
                 scenario corrodes; B truncated to (0, ``corrosion_b_max``] (1 in the shipped scenarios; none
                 when the key is absent):
                 atmospheric corrosion decelerates (ISO 9224:2012 models it with b <= 1) and
                 "there is no physical sense in b > 1" (de la Fuente et al., Corros. Sci. 53
                 (2011) 604). Untruncated, the lognormal tail of B (P(B > 1) of several per
                 cent with Kayser & Nowak's COV) makes corrosion accelerate as t^2 at the
                 design point, an artefact that consumed the plate in a few years.

Damage after block k: Miner ``D = sum_{b<=k} N_b e^m d_b(C_b) / (sn_factor A_b)``, or the
Chaboche–Lesne life fraction ``y^(1 - alpha_k)`` carried by the transfer rule
(:mod:`reliability.damage`), with each block's equivalent range
``S_b = e (d_b / N_c,b)^(1/m)``. A plate corroded below the minimum thickness at the
block's end is a failure: a second mode ``g_c = ln(allowed loss / C)`` (the plate that
reaches the minimum thickness first),
in series with the fatigue mode (``g = min(g_f, g_c)`` for sampling; FORM solves each
mode and :mod:`reliability.life` combines them); no sample raises. The limit state is
written in torch, so FORM gets exact gradients by autograd in one call per iteration.
Penetrations outside the stress table's box continue the table linearly and are counted
(``n_outside_box``; :meth:`LifeLimitState.outside_box` per block).

The S-N reduction ``A_b`` of corrosion fatigue (``sn_a_mpa3`` of
:mod:`reliability.load`) depends on the block's time only, through the scenario's
deterministic corrosion model; the sampled A, B of C(t) enter only through the penetration
of the stress table (and the plate-consumption mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from physics.errors import InputError
from physics.validation import non_negative, positive

from .damage import ChabocheParameters, chaboche_alpha, chaboche_log_blocks
from .load import BlockLoads
from .variables import truncated

__all__ = ["RandomInputs", "LifeLimitState"]


def _lognormal(mean: float, cov: float):
    z = float(np.sqrt(np.log1p(cov**2)))
    return stats.lognorm(s=z, scale=mean * np.exp(-(z**2) / 2))


@dataclass(frozen=True)
class RandomInputs:
    """Distributions of the limit state's random variables (``[reliability.random]``)."""

    delta_mean: float = 1.0
    delta_cov: float = 0.3
    sn_cov: float = 0.45
    sn_design_sigmas: float = 2.0
    stress_error_mean: float = 1.0
    stress_error_cov: float = 0.10
    corrosion: bool = True
    corrosion_b_max: float | None = None

    #: largest COV accepted: beyond it a lognormal is numerically degenerate (median ->0)
    MAX_COV = 5.0

    def __post_init__(self) -> None:
        positive("delta_mean", self.delta_mean)
        positive("delta_cov", self.delta_cov)
        positive("sn_cov", self.sn_cov)
        non_negative("sn_design_sigmas", self.sn_design_sigmas)
        positive("stress_error_mean", self.stress_error_mean)
        positive("stress_error_cov", self.stress_error_cov)
        if self.corrosion_b_max is not None:
            positive("corrosion_b_max", self.corrosion_b_max)
        for k in ("delta_cov", "sn_cov", "stress_error_cov"):
            v = getattr(self, k)
            if not v <= self.MAX_COV:
                raise InputError(f"{k} must be <= {self.MAX_COV}, got {k}={v}")
        if not self.sn_design_sigmas <= 10:
            raise InputError(
                f"sn_design_sigmas must be <= 10, got sn_design_sigmas={self.sn_design_sigmas}"
            )

    def marginals(self, corrosion=None) -> tuple[dict, dict]:
        """``({name: frozen dist}, {(name, name): rho})`` for a scenario's corrosion model."""
        z_a = float(np.sqrt(np.log1p(self.sn_cov**2)))
        out = {
            "delta": _lognormal(self.delta_mean, self.delta_cov),
            "sn_factor": stats.lognorm(s=z_a, scale=float(np.exp(self.sn_design_sigmas * z_a))),
            "stress_error": _lognormal(self.stress_error_mean, self.stress_error_cov),
        }
        corr = {}
        if self.corrosion and corrosion is not None:
            p = corrosion.params
            out["corrosion_a"] = _lognormal(float(p["a"]), float(p["cov_a"]))
            b = _lognormal(float(p["b"]), float(p["cov_b"]))
            if self.corrosion_b_max is not None:
                if float(b.cdf(self.corrosion_b_max)) <= 1e-9:
                    raise InputError(
                        f"[reliability.random] corrosion_b_max={self.corrosion_b_max} leaves no "
                        "probability of B "
                        f"(mean {p['b']}, cov {p['cov_b']})"
                    )
                b = truncated(b, 0.0, self.corrosion_b_max)
            out["corrosion_b"] = b
            if float(p.get("rho_ab", 0.0)):
                corr[("corrosion_a", "corrosion_b")] = float(p["rho_ab"])
        return out, corr


class LifeLimitState:
    """Failure ``Delta <= D(t_k)`` for every block end ``t_k``, as ``g_k = ln Delta - ln D(t_k)``.

    Parameters
    ----------
    loads : :class:`reliability.load.BlockLoads`.
    random : :class:`RandomInputs`.
    damage : ``"miner"`` or ``"chaboche"``.
    chaboche : parameters of alpha (Chaboche only).
    """

    def __init__(
        self,
        loads: BlockLoads,
        random: RandomInputs | None = None,
        *,
        damage: str = "miner",
        chaboche: ChabocheParameters | None = None,
    ) -> None:
        if damage not in ("miner", "chaboche"):
            raise InputError(f"damage model must be 'miner' or 'chaboche', got {damage!r}")
        random = random or RandomInputs()
        self.loads = loads
        self.random = random
        self.damage_model = damage
        self.chaboche = chaboche or ChabocheParameters()
        marg, corr = random.marginals(loads.corrosion)
        self.marginals, self.correlation = marg, corr
        self.names = tuple(marg)
        self.n_outside_box = 0
        self.n_evaluations = 0
        if damage == "chaboche":
            self._check_mean_point()

    def _check_mean_point(self) -> None:
        """Chaboche: the maximum stress at the variables' means must stay below sigma_u.

        Far-out points that reach sigma_u are failures (:meth:`log_damage`); at the mean
        point it is bad input (a detail that fails statically under the mean truck).
        """
        import torch

        x = torch.tensor([[float(d.mean()) for d in self.marginals.values()]])
        lo = self.loads
        pen = self._penetration(x, lo.t_start)
        pen = torch.zeros((1, lo.n_blocks), dtype=x.dtype) if pen is None else pen
        d, nc, _ = lo.table.evaluate(pen)
        s_eq = (self._col(x, "stress_error")[:, None] * (d / nc) ** (1.0 / lo.m))[0].numpy()
        p = self.chaboche
        smax = p.mean_stress_mpa + s_eq / 2.0
        if np.any(smax >= p.sigma_u_mpa):
            k = int(np.argmax(smax >= p.sigma_u_mpa))
            raise InputError(
                f"chaboche: at the mean point the equivalent stress range is {s_eq[k]:.4g} MPa "
                f"(block ending year {lo.t_end[k]:g}), a maximum stress of {smax[k]:.4g} MPa at "
                f"or above sigma_u = {p.sigma_u_mpa:g} MPa: static failure, not fatigue"
            )

    def joint(self):
        """The :class:`reliability.joint.JointDistribution` of the random inputs (cached)."""
        from .joint import JointDistribution

        if getattr(self, "_joint", None) is None:
            self._joint = JointDistribution(self.marginals, self.correlation or None)
        return self._joint

    def _col(self, x, name):
        return x[:, self.names.index(name)]

    def _penetration(self, x, t):
        """C (µm) per sample (n, k) at times t (k,), or None without random corrosion."""
        import torch

        lo = self.loads
        if lo.corrosion is None:
            return None
        te = torch.as_tensor(lo.exposure_years(t), dtype=x.dtype)
        a, b = self._corrosion_ab(x)
        # te^B with te = 0 -> 0 (and a finite gradient): exp(B ln te) on te > 0 only;
        # A and the exponent are capped (1 m of penetration) so far-out FORM trial points
        # stay finite, where the plate is long consumed anyway
        pos = te > 0
        lt = torch.log(torch.where(pos, te, torch.ones_like(te)))
        c = a.clamp(max=1e6) * torch.exp((b.clamp(max=20.0) * lt).clamp(max=14.0))
        return torch.where(pos, c.clamp(max=1e6), torch.zeros_like(c))

    def damage(self, x, k: int | None = None):
        """Damage index after blocks ``0..k`` (all blocks: k None) -> (n, k + 1) torch tensor."""
        import torch

        return torch.exp(self.log_damage(x, k))

    def log_damage(self, x, k: int | None = None):
        """``ln`` of the damage index after blocks ``0..k`` -> (n, k + 1) torch tensor.

        Summed in logs (``logcumsumexp`` of the blocks' ``ln N_b + ln d_b + m ln e -
        ln(sn_factor A_b)``; Chaboche: the transfer rule in ``ln y``), so it stays finite
        and smooth at far-out FORM trial points.
        """
        import torch

        nk = self.loads.n_blocks if k is None else int(k) + 1
        terms = self._log_terms(x, nk)
        return torch.logcumsumexp(terms, dim=1) if self.damage_model == "miner" else terms

    def log_damage_at(self, x, k):
        """``ln D(t_k)`` per row, k an int or an int array (n,) of each row's block -> (n,).

        Miner: a ``logsumexp`` over each row's blocks ``0..k`` (the later ones masked), a
        seventh of the cost of the cumulative sum that :meth:`log_damage` returns.
        """
        import torch

        k = torch.as_tensor(np.broadcast_to(np.asarray(k, dtype=int), (x.shape[0],)))
        terms = self._log_terms(x, int(k.max()) + 1)
        if self.damage_model != "miner":
            return terms.gather(1, k[:, None])[:, 0]
        late = torch.arange(terms.shape[1])[None, :] > k[:, None]
        if late.any():
            terms = torch.where(late, torch.full_like(terms, -torch.inf), terms)
        return torch.logsumexp(terms, dim=1)

    def _log_terms(self, x, nk: int):
        """Miner: each block's ``ln`` damage (n, nk); Chaboche: ``ln`` of the index after
        each block (the transfer rule is sequential)."""
        import torch

        lo = self.loads
        m = lo.m
        pen = self._penetration(x, lo.t_start[:nk])
        if pen is None:
            pen = torch.zeros((x.shape[0], nk), dtype=x.dtype)
        d, nc, n_out = lo.table.evaluate(pen, cycles=self.damage_model == "chaboche")
        self.n_outside_box += n_out
        self.n_evaluations += int(pen.numel())
        e = self._col(x, "stress_error")[:, None]
        sn = self._col(x, "sn_factor")[:, None]
        trucks = torch.tensor(lo.trucks[:nk], dtype=x.dtype)
        a_sn = torch.tensor(lo.sn_a_mpa3[:nk], dtype=x.dtype)
        if self.damage_model == "miner":
            return torch.log(trucks / a_sn) + torch.log(d) + m * torch.log(e) - torch.log(sn)
        s_eq = e * (d / nc) ** (1.0 / m)  # the block's equivalent range, MPa
        n_cyc = trucks * nc
        n_f = sn * a_sn / s_eq**m
        # A maximum stress at sigma_u is static fracture, a failed point, not bad input:
        # FORM and sampling visit such points far out in u (huge stress error, or the
        # table's linear continuation at long-consumed plates). alpha is taken just
        # below that stress there; N_F = A / S^m, not alpha, carries the failure.
        cap = 2.0 * (self.chaboche.sigma_u_mpa - self.chaboche.mean_stress_mpa) * (1.0 - 1e-6)
        alpha = chaboche_alpha(s_eq.clamp(max=cap), self.chaboche)
        return chaboche_log_blocks(n_cyc, n_f, alpha)[1]

    def thickness_margin(self, x, t_end, *, per_row: bool = False):
        """Plate-consumption margin at times t_end (k,) -> (n, k); None without corrosion.

        ``per_row``: t_end (n,) holds one time per row of x -> (n,).

        ``min over plates ln[(t_0 - t_min) / (faces C)]`` with ``ln C = ln A + B ln t_e``:
        negative once a plate is thinner than the minimum, and linear in ln A and B, so
        FORM solves it in a few steps (the linear margin has a vanishing gradient in B at
        t_e = 1 year). Before exposure (t_e = 0) the margin is a large constant (ln 1e6).
        """
        import torch

        lo = self.loads
        allow = self.plate_allowance_um()
        if allow is None:
            return None
        if allow <= 0:
            shape = (x.shape[0],) if per_row else (x.shape[0], len(np.atleast_1d(t_end)))
            return torch.full(shape, -1.0, dtype=x.dtype)
        te = torch.as_tensor(lo.exposure_years(np.atleast_1d(t_end)), dtype=x.dtype)
        a, b = self._corrosion_ab(x)
        if per_row:
            te = te[:, None]  # (n, 1) against A, B of shape (n, 1)
        pos = te > 0
        lt = torch.log(torch.where(pos, te, torch.ones_like(te)))
        ln_c = torch.log(a.clamp(min=1e-300, max=1e300)) + b.clamp(max=1e3) * lt
        margin = float(np.log(allow)) - ln_c
        margin = torch.where(pos, margin, torch.full_like(margin, float(np.log(1e6))))
        return margin[:, 0] if per_row else margin

    def plate_allowance_um(self) -> float | None:
        """Penetration per face (µm) at which the first plate reaches the minimum thickness
        (None when nothing corrodes): ``min over plates (t_0 - t_min) / faces``."""
        lo = self.loads
        if lo.corrosion is None or not any(lo.faces().values()):
            return None
        return min(
            (lo.thickness_m[p] - lo.min_thickness_m) * 1e6 / nf
            for p, nf in lo.faces().items()
            if nf
        )

    def _corrosion_ab(self, x):
        """Corrosion A (µm) and B as (n, 1) columns: sampled, or their means when not random."""
        import torch

        if "corrosion_a" in self.names:
            return self._col(x, "corrosion_a")[:, None], self._col(x, "corrosion_b")[:, None]
        a0, b0 = self.loads.corrosion.mean_ab
        full = (x.shape[0], 1)
        return torch.full(full, a0, dtype=x.dtype), torch.full(full, b0, dtype=x.dtype)

    def g_fatigue(self, x, k: int):
        """Fatigue mode after block k, ``ln Delta - ln D(t_k)``, for x (n, d) torch -> (n,).

        The failure set of ``Delta - D <= 0`` (both are positive), written in logs: with
        lognormal Delta, S-N factor and stress error and a constant stress it is linear in
        u, and FORM needs one step; ``Delta - D`` is exponential in u, where HL-RF's
        linearisation at the medians under-predicts D by orders of magnitude at large beta
        (12 iterations from the origin at beta = 10 instead of 1).
        """
        import torch

        return torch.log(self._col(x, "delta")) - self.log_damage_at(x, k)

    def g_corrosion(self, x, k: int):
        """Plate-consumption mode at the end of block k (n,); None without corrosion."""
        thick = self.thickness_margin(x, self.loads.t_end[k : k + 1])
        return None if thick is None else thick[:, 0]

    def g_block(self, x, k: int):
        """Series system of both modes, ``min(g_fatigue, g_corrosion)`` (n,)."""
        import torch

        g = self.g_fatigue(x, k)
        thick = self.g_corrosion(x, k)
        return g if thick is None else torch.minimum(g, thick)

    @property
    def has_corrosion_mode(self) -> bool:
        """True when a plate can be consumed and A, B are random (a FORM mode of its own)."""
        return (
            self.loads.corrosion is not None
            and any(self.loads.faces().values())
            and "corrosion_a" in self.names
        )

    def mean_consumed(self, k: int) -> bool:
        """With deterministic corrosion (A, B at their means): is a plate consumed by block k's
        end?"""
        import torch

        x = torch.as_tensor(self.joint().to_x(np.zeros((1, len(self.names)))))
        g = self.g_corrosion(x, k)
        return g is not None and bool(g[0] <= 0)

    def for_block(self, k: int, mode: str = "fatigue"):
        """Block k's limit state (``"fatigue"``, ``"corrosion"`` or ``"system"``) as a
        :class:`reliability.evaluation.TorchLimitState`."""
        from .evaluation import TorchLimitState

        if not 0 <= int(k) < self.loads.n_blocks:
            raise InputError(f"block must be in [0, {self.loads.n_blocks - 1}], got {k}")
        fn = {"fatigue": self.g_fatigue, "corrosion": self.g_corrosion, "system": self.g_block}
        if mode not in fn:
            raise InputError(f"mode must be one of {sorted(fn)}, got {mode!r}")
        if mode == "corrosion" and not self.has_corrosion_mode:
            raise InputError("the scenario has no corrosion: no plate-consumption mode")
        return TorchLimitState(lambda x: fn[mode](x, int(k)))

    def for_blocks(self, blocks, mode: str = "fatigue"):
        """Several blocks' limit states as one batch for :func:`reliability.form.form_batch`:
        a :class:`~reliability.evaluation.TorchLimitState` ``g(x, problems)`` whose row i
        is block ``blocks[problems[i]]`` (``"fatigue"`` or ``"corrosion"``).

        One call evaluates the damage path of every row up to the latest block asked for
        (an (n, k + 1) tensor): the per-call overhead of torch is paid once for all blocks.
        """
        import torch

        from .evaluation import TorchLimitState

        blocks = np.asarray(blocks, dtype=int).reshape(-1)
        if blocks.size == 0 or blocks.min() < 0 or blocks.max() >= self.loads.n_blocks:
            raise InputError(
                f"blocks must be in [0, {self.loads.n_blocks - 1}], got {blocks.tolist()}"
            )
        if mode not in ("fatigue", "corrosion"):
            raise InputError(f"mode must be 'fatigue' or 'corrosion', got {mode!r}")
        if mode == "corrosion" and not self.has_corrosion_mode:
            raise InputError("the scenario has no corrosion: no plate-consumption mode")

        def fatigue(x, problems):
            return torch.log(self._col(x, "delta")) - self.log_damage_at(x, blocks[problems])

        def corrosion(x, problems):
            return self.thickness_margin(x, self.loads.t_end[blocks[problems]], per_row=True)

        return TorchLimitState(fatigue if mode == "fatigue" else corrosion)

    def g_modes(self, x: np.ndarray):
        """Both modes of every block for samples x (n, d) numpy (sampling).

        Returns ``(g_fatigue, g_corrosion)``: (n, n_blocks) numpy arrays, ``g_corrosion``
        None when no plate can be consumed.
        """
        import torch

        with torch.no_grad():
            xt = torch.as_tensor(np.asarray(x, float))
            g = torch.log(self._col(xt, "delta"))[:, None] - self.log_damage(xt)
            thick = self.thickness_margin(xt, self.loads.t_end)
        return g.numpy(), None if thick is None else thick.numpy()

    def g_all(self, x: np.ndarray) -> np.ndarray:
        """g of the series system of every block for samples x (n, d) -> (n, n_blocks)."""
        g, thick = self.g_modes(x)
        return g if thick is None else np.minimum(g, thick)

    def outside_box(self, x: np.ndarray) -> np.ndarray:
        """Per block, how many of the samples x (n, d) have a penetration outside the stress
        table's box during that block (extrapolated there) -> (n_blocks,) int."""
        import torch

        lo = self.loads
        grid = lo.table.pen_grid_um
        if lo.corrosion is None or grid.size == 1:
            return np.zeros(lo.n_blocks, dtype=int)
        with torch.no_grad():
            pen = self._penetration(torch.as_tensor(np.asarray(x, float)), lo.t_start).numpy()
        return ((pen < grid[0]) | (pen > grid[-1])).sum(axis=0)
