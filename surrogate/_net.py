"""Torch modules of the surrogate: input transform, batched MLP members, mixture head.

Every output form is a mixture of bivariate Gaussians over y = (ln D_p, ln N_c):

* ``gaussian`` — one network, one component (heteroscedastic Gaussian on the logs);
* ``mixture`` — one network, ``K`` components (a mixture density network, Bishop 1994);
* ``ensemble`` — ``M`` independently initialised Gaussian networks trained side by side,
  predicting their equal-weight mixture (deep ensemble, Lakshminarayanan et al. 2017).

So the moments, the likelihood, the predictive CDF and sampling share one code path.

Optional speed features (``harmonics`` K > 0): the speed enters as 1/v, and the
network also sees sin(pi k u), cos(pi k u), k = 1..K, of the crossing phase
u = (theta - theta_lo) / (theta_hi - theta_lo), theta = r(C) / v, where
r(C) = 1 + sum_i b_i (C / 1 mm)^i is the fundamental frequency of the corroded bridge over
the pristine one (``ratio`` = (b_1, b_2, ...)) and theta_lo, theta_hi span the training
runs. theta is proportional to the number of periods of the bridge's first mode during a
crossing, in which the dynamic amplification oscillates (about six periods over 10-30 m/s
on the paper bridge): an MLP on the plain speed learns those wiggles slowly (spectral bias)
and smooths them away.
Optional remaining-thickness feature (``thickness`` = (t_0, f)): the network also sees
ln t(C), t(C) = t_0 - f C (mm), the remaining thickness of the plate the corrosion consumes
first (initial thickness t_0 mm, f corroding faces; C the penetration per face), scaled by
its range over the training runs. D_p accelerates as that plate nears its minimum
thickness (the section's modulus falls faster than linearly in C there), which a network
on C alone smooths; ln t(C) steepens without bound as t -> 0, as the physics does.

The members' weights are stacked in ``(M, fan_in, fan_out)`` tensors and evaluated
with one batched matrix product, so an ensemble costs one pass, not ``M``.

The module owns its transforms (BoTorch's convention): continuous inputs are
mapped affinely by stored offsets and scales, categorical inputs (level indices)
one-hot encoded, and the heads' outputs de-standardised to ln D_p and ln N_c.

References
----------
Bishop, C. M. (1994). Mixture density networks. Aston University NCRG/94/004.
Lakshminarayanan, B., Pritzel, A., Blundell, C. (2017). Simple and scalable predictive
uncertainty estimation using deep ensembles. NeurIPS 30.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["MixtureNet", "mixture_log_prob", "mixture_moments", "mixture_cdf"]

#: Floors on the component standard deviations of ln D_p and ln N_c; N_c is a count of
#: (half) cycles, so without a floor ln N_c's spread could collapse where N_c is constant.
SIGMA_FLOOR = (1e-3, 0.05)
#: Rows per slice of a batch prediction (see :meth:`MixtureNet.mean_damage_batched` and
#: :mod:`surrogate._batch`).
PREDICT_CHUNK = 8192
#: From this many rows on, one Gaussian network takes the batch path of
#: :mod:`surrogate._batch`; its compiled loops cost about 1 s to load in a new process
#: (4 s to compile on a cold cache), which small calls (the reliability stage's) skip.
BATCH_PATH_ROWS = 32768
_N_PAR = 6  # logit w, mu_D, mu_N, raw sigma_D, raw sigma_N, raw rho


class _Linear(nn.Module):
    """``M`` stacked linear layers: (M, n, fan_in) -> (M, n, fan_out)."""

    def __init__(self, m: int, fan_in: int, fan_out: int, gen: torch.Generator):
        super().__init__()
        bound = 1.0 / math.sqrt(fan_in)
        w = (torch.rand(m, fan_in, fan_out, generator=gen, dtype=torch.float64) * 2 - 1) * bound
        b = (torch.rand(m, 1, fan_out, generator=gen, dtype=torch.float64) * 2 - 1) * bound
        self.weight = nn.Parameter(w.float())
        self.bias = nn.Parameter(b.float())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.weight.shape[0] == 1:  # one member: a plain GEMM is faster than a batched one
            return torch.addmm(self.bias[0], x[0], self.weight[0]).unsqueeze(0)
        return torch.baddbmm(self.bias, x, self.weight)


class MixtureNet(nn.Module):
    """Inputs (n, d) in physical units / level indices -> mixture parameters.

    Parameters
    ----------
    n_levels : for each input column, 0 for a continuous input, else its number of levels.
    hidden : widths of the hidden layers.
    n_members, n_components : M networks with K components each.
    seed : seed of the initial weights.
    harmonics : K harmonics of the crossing phase (0: none; see the module docstring);
        with K > 0, ``speed_col`` is the speed column (it then enters as 1/v, and
        ``x_offset``/``x_scale`` of that column apply to 1/v), ``pen_col`` the corrosion
        penetration column (µm; None: r = 1) and ``ratio`` the coefficients b_i of r(C).
    thickness : (t_0 mm, corroding faces) of the plate consumed first: the network also
        sees ln(t_0 - faces C) (mm; C from ``pen_col``, µm); empty: not.
    spread_scale : hold a factor ``sd_scale`` (buffer, 1 while training) on the predicted
        standard deviations of ln D_p, fitted to held-out runs after training; it widens
        the predictive law of single runs (:meth:`forward`) but not E[D_p]
        (:meth:`mean_damage` and ``damage_mean`` of :func:`mixture_moments` keep the
        trained, aleatory spread; see :class:`surrogate.StressSurrogate`).
    """

    def __init__(
        self,
        n_levels: list[int],
        hidden: tuple[int, ...],
        n_members: int = 1,
        n_components: int = 1,
        seed: int = 0,
        *,
        harmonics: int = 0,
        speed_col: int | None = None,
        pen_col: int | None = None,
        ratio: tuple[float, ...] = (),
        thickness: tuple[float, ...] = (),
        spread_scale: bool = False,
    ):
        super().__init__()
        self.n_levels = [int(k) for k in n_levels]
        self.n_members = int(n_members)
        self.n_components = int(n_components)
        d = len(self.n_levels)
        self.register_buffer("x_offset", torch.zeros(d))
        self.register_buffer("x_scale", torch.ones(d))
        self.register_buffer("y_offset", torch.zeros(2))
        self.register_buffer("y_scale", torch.ones(2))
        self._cont = [j for j, k in enumerate(self.n_levels) if k == 0]
        self._cat = [j for j, k in enumerate(self.n_levels) if k > 0]
        self.harmonics = int(harmonics)
        self.speed_col, self.pen_col = speed_col, pen_col
        self.ratio = tuple(float(b) for b in ratio)
        if self.harmonics:
            if speed_col not in self._cont or (pen_col is not None and pen_col not in self._cont):
                raise ValueError("speed_col and pen_col must be continuous input columns")
            self.register_buffer("phase_range", torch.tensor([0.0, 1.0]))
            self.register_buffer("harmonic_freq", math.pi * torch.arange(1.0, self.harmonics + 1))
        self.thickness = tuple(float(v) for v in thickness)
        if self.thickness:
            if len(self.thickness) != 2 or pen_col not in self._cont:
                raise ValueError("thickness needs (t_0, faces) and a continuous pen_col")
            # offset and scale of ln t over the training runs (set by the trainer)
            self.register_buffer("thickness_scale", torch.tensor([0.0, 1.0]))
        self.spread_scale = bool(spread_scale)
        if self.spread_scale:
            self.register_buffer("sd_scale", torch.ones(()))
        width = (
            len(self._cont)
            + bool(self.thickness)
            + 2 * self.harmonics
            + sum(self.n_levels[j] for j in self._cat)
        )
        gen = torch.Generator().manual_seed(int(seed))
        layers = []
        for h in hidden:
            layers.append(_Linear(self.n_members, width, int(h), gen))
            width = int(h)
        self.hidden = nn.ModuleList(layers)
        self.head = _Linear(self.n_members, width, self.n_components * _N_PAR, gen)

    def phase(self, x: torch.Tensor) -> torch.Tensor:
        """theta = r(C) / v of each row (s/m), shape (n,) (only with ``harmonics``)."""
        theta = 1.0 / x[:, self.speed_col]
        if self.pen_col is not None and self.ratio:
            c = x[:, self.pen_col] * 1e-3  # µm -> mm
            r = torch.zeros_like(c)
            for b in reversed(self.ratio):  # Horner: r - 1 = c (b1 + c (b2 + ...))
                r = (r + b) * c
            theta = theta * (1.0 + r)
        return theta

    def log_thickness(self, x: torch.Tensor) -> torch.Tensor:
        """ln t(C) (t in mm) of each row, shape (n,) (only with ``thickness``); NaN where
        the plate is consumed (t <= 0): the model refuses such inputs before this."""
        t0, faces = self.thickness
        # in µm, then mm: 1e3 t_0 - f C is exact in float32 for whole µm (t = 1 mm -> ln 0)
        return torch.log(1e3 * t0 - faces * x[:, self.pen_col]) - math.log(1e3)

    def _continuous(self, x: torch.Tensor):
        """(features, offsets, scales) of the continuous block of the first layer's input:
        the continuous inputs (the speed as 1/v with ``harmonics``), ln t(C) with
        ``thickness``, then the sin and cos of the crossing phase's harmonics (offset 0,
        scale 1)."""
        cont = self._cont
        off, sc = self.x_offset[cont], self.x_scale[cont]
        if not (self.harmonics or self.thickness):
            return x[:, cont], off, sc
        h = self.harmonics
        cols = [1.0 / x[:, j] if h and j == self.speed_col else x[:, j] for j in cont]
        offs, scs = [off], [sc]
        if self.thickness:
            cols.append(self.log_thickness(x))
            offs.append(self.thickness_scale[:1])
            scs.append(self.thickness_scale[1:])
        f = torch.stack(cols, 1)
        if h:
            lo, hi = self.phase_range[0], self.phase_range[1]
            ang = ((self.phase(x) - lo) / (hi - lo))[:, None] * self.harmonic_freq
            f = torch.cat([f, torch.sin(ang), torch.cos(ang)], dim=1)
            offs.append(off.new_zeros(2 * h))
            scs.append(sc.new_ones(2 * h))
        return f, torch.cat(offs), torch.cat(scs)

    def _first_layer(self, x: torch.Tensor) -> torch.Tensor:
        """Pre-activation of the first hidden layer, (M, n, h).

        Equal to ``W^T [scaled continuous, one-hot levels] + b``, with the input scaling
        folded into the weights and the one-hot product replaced by a gather of the rows
        of the levels' joint table (the products of one-hot vectors with W are its rows):
        the same numbers, several times faster on large batches.
        """
        xc, off, sc = self._continuous(x)
        wc, table = self._folded(off, sc)
        xc = xc.unsqueeze(0).expand(self.n_members, -1, -1)
        return torch.baddbmm(table[:, self._codes(x), :], xc, wc)

    def _folded(self, off: torch.Tensor, sc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The first layer folded: weights of the scaled continuous block (M, n_cont, h) and
        the table of the levels' joint codes (M, n_codes, h), bias and input offsets
        included; ``off``, ``sc``: the continuous block's offsets and scales
        (:meth:`_continuous`)."""
        layer = self.hidden[0]
        w, b = layer.weight, layer.bias[:, 0, :]
        nc = off.shape[0]
        wc = w[:, :nc, :] / sc[None, :, None]
        table = (b - torch.einsum("c,mch->mh", off / sc, w[:, :nc, :]))[:, None]
        start = nc
        for j in self._cat:
            k = self.n_levels[j]
            rows = w[:, start : start + k, :]
            table = (table[:, :, None, :] + rows[:, None, :, :]).flatten(1, 2)
            start += k
        return wc, table

    def _codes(self, x: torch.Tensor) -> torch.Tensor:
        """Row of each input's level combination in the table of :meth:`_folded`, (n,)."""
        code = torch.zeros(x.shape[0], dtype=torch.long, device=x.device)
        for j in self._cat:
            code = code * self.n_levels[j] + x[:, j].round().long()
        return code

    def design(self, x: torch.Tensor) -> torch.Tensor:
        """The first layer's input ``[scaled continuous, one-hot levels]``, (n, width).

        Training evaluates it once for all runs (the scalers are fixed while training) and
        passes it with ``design=True``: fewer operations per step than the folded path.
        """
        xc, off, sc = self._continuous(x)
        parts = [(xc - off) / sc]
        for j in self._cat:
            parts.append(nn.functional.one_hot(x[:, j].round().long(), self.n_levels[j]))
        return torch.cat([p.to(x.dtype) for p in parts], dim=1)

    def raw(self, x: torch.Tensor, *, design: bool = False) -> torch.Tensor:
        """Head outputs before the output transforms, (M, n, K*6); ``design``: ``x`` is
        the output of :meth:`design` rather than inputs in physical units."""
        if design:
            h = self.hidden[0](x.unsqueeze(0).expand(self.n_members, -1, -1))
        else:
            h = self._first_layer(x)
        inplace = not torch.is_grad_enabled()  # no graph to keep: reuse the activations
        for layer in self.hidden[1:]:
            h = layer(nn.functional.silu(h, inplace=inplace))
        return self.head(nn.functional.silu(h, inplace=inplace))

    def forward(self, x: torch.Tensor, *, design: bool = False) -> dict[str, torch.Tensor]:
        """Mixture parameters, each of shape (n, M, K), in physical units (ln MPa^m, ln 1);
        ``design``: ``x`` is the output of :meth:`design`."""
        out = self.raw(x, design=design)
        n = x.shape[0]
        out = out.view(self.n_members, n, self.n_components, _N_PAR).permute(1, 0, 2, 3)
        ys, yo = self.y_scale, self.y_offset
        logw = torch.log_softmax(out[..., 0], dim=-1) - math.log(self.n_members)
        sd_d = SIGMA_FLOOR[0] + ys[0] * nn.functional.softplus(out[..., 3] - 1.0)
        p = {"sd_d_mean": sd_d} if self.spread_scale else {}
        if self.spread_scale:
            sd_d = sd_d * self.sd_scale
        return {
            **p,
            "logw": logw,
            "mu_d": yo[0] + ys[0] * out[..., 1],
            "mu_n": yo[1] + ys[1] * out[..., 2],
            "sd_d": sd_d,
            "sd_n": SIGMA_FLOOR[1] + ys[1] * nn.functional.softplus(out[..., 4] - 1.0),
            "rho": 0.98 * torch.tanh(out[..., 5]),
        }

    def mean_damage(self, x: torch.Tensor) -> torch.Tensor:
        """E[D_p] (MPa^m), shape (n,): only the outputs it needs (the fast path of predict)."""
        out = self.raw(x).view(self.n_members, x.shape[0], self.n_components, _N_PAR)
        ys, yo = self.y_scale[0], self.y_offset[0]
        sd = SIGMA_FLOOR[0] + ys * nn.functional.softplus(out[..., 3] - 1.0)
        e = yo + ys * out[..., 1] + 0.5 * sd * sd
        if self.n_components > 1:
            e = e + torch.log_softmax(out[..., 0], dim=-1)
        if self.n_members == 1 and self.n_components == 1:
            return torch.exp(e[0, :, 0])
        return torch.exp(e).sum(-1).mean(0)

    def mean_damage_batched(self, x: torch.Tensor, chunk: int = PREDICT_CHUNK) -> torch.Tensor:
        """:meth:`mean_damage` of many rows without gradients, shape (n,).

        Evaluated in slices of ``chunk`` rows in inference mode with in-place activations:
        a slice's activations (chunk x width floats) stay in the CPU caches, where one
        pass over a million rows at once would stream gigabytes through memory. One
        Gaussian network on ``BATCH_PATH_ROWS`` rows or more takes the batch path of
        :mod:`surrogate._batch` (slices shared among ``torch.get_num_threads()`` worker
        threads).
        """
        with torch.inference_mode():
            plain = self.n_members == 1 and self.n_components == 1
            if plain and x.shape[0] >= BATCH_PATH_ROWS:
                from ._batch import mean_damage_plain

                return mean_damage_plain(self, x, chunk)
            if x.shape[0] == 0:
                return self.mean_damage(x)
            parts = [self.mean_damage(x[i : i + chunk]) for i in range(0, x.shape[0], chunk)]
            return torch.cat(parts) if len(parts) > 1 else parts[0]


def _norm_logpdf(z: torch.Tensor) -> torch.Tensor:
    return -0.5 * z * z - 0.5 * math.log(2 * math.pi)


def mixture_log_prob(
    p: dict, y_d: torch.Tensor, y_n: torch.Tensor | None = None, *, per_member: bool = False
) -> torch.Tensor:
    """Log density of ln D_p (and of ln N_c given ln D_p when ``y_n`` is given).

    Parameters
    ----------
    p : output of :meth:`MixtureNet.forward`.
    y_d, y_n : observed ln D_p and ln N_c, shape (n,).
    per_member : return each member's own log density, shape (n, M) (ensemble training:
        every member is fitted to the data on its own), else the mixture's, shape (n,).
    """
    zd = (y_d[:, None, None] - p["mu_d"]) / p["sd_d"]
    lp = _norm_logpdf(zd) - torch.log(p["sd_d"])
    if y_n is not None:
        rho = p["rho"]
        s = p["sd_n"] * torch.sqrt(1 - rho * rho)
        zn = (y_n[:, None, None] - p["mu_n"] - rho * p["sd_n"] * zd) / s
        lp = lp + _norm_logpdf(zn) - torch.log(s)
    logw = p["logw"]
    if per_member:
        m = logw.shape[1]
        return torch.logsumexp(logw + math.log(m) + lp, dim=-1)
    return torch.logsumexp((logw + lp).flatten(1), dim=-1)


def mixture_moments(p: dict, m: float) -> dict[str, torch.Tensor]:
    """Closed-form moments of the mixture, each of shape (n,).

    E[D_p] = sum_k w_k exp(mu_k + sigma_k^2/2) (lognormal components), likewise E[N_c],
    with the trained sigma_k (``sd_d_mean`` where the spread was recalibrated);
    ln S_re = (ln D_p - ln N_c) / m, so its mean and variance follow from the first two
    moments of (ln D_p, ln N_c).
    """
    w = torch.exp(p["logw"]).flatten(1)
    mu_d, mu_n = p["mu_d"].flatten(1), p["mu_n"].flatten(1)
    sd_d, sd_n, rho = p["sd_d"].flatten(1), p["sd_n"].flatten(1), p["rho"].flatten(1)
    md = (w * mu_d).sum(1)
    mn = (w * mu_n).sum(1)
    vd = (w * (sd_d**2 + mu_d**2)).sum(1) - md**2
    vn = (w * (sd_n**2 + mu_n**2)).sum(1) - mn**2
    cov = (w * (rho * sd_d * sd_n + mu_d * mu_n)).sum(1) - md * mn
    vd, vn = vd.clamp_min(0), vn.clamp_min(0)
    sd_e = p.get("sd_d_mean", p["sd_d"]).flatten(1)
    e_d = (w * torch.exp(mu_d + 0.5 * sd_e**2)).sum(1)
    e_n = (w * torch.exp(mu_n + 0.5 * sd_n**2)).sum(1)
    vs = ((vd + vn - 2 * cov) / (m * m)).clamp_min(0)
    return {
        "log_damage_mean": md,
        "log_damage_std": torch.sqrt(vd),
        "damage_mean": e_d,
        "log_n_cycles_mean": mn,
        "log_n_cycles_std": torch.sqrt(vn),
        "n_cycles": e_n,
        "log_s_re_mean": (md - mn) / m,
        "log_s_re_std": torch.sqrt(vs),
        "s_re_mpa": (e_d / e_n) ** (1.0 / m),
        "corr_log_damage_log_n_cycles": cov / torch.sqrt(vd * vn).clamp_min(1e-30),
        # cov(ln D, ln S_re) = (var ln D - cov(ln D, ln N)) / m
        "corr_log_damage_log_s_re": (vd - cov) / (m * torch.sqrt(vd * vs).clamp_min(1e-30)),
    }


def mixture_cdf(p: dict, y_d: torch.Tensor) -> torch.Tensor:
    """Predictive CDF of ln D_p at ``y_d`` (n,): the probability integral transform."""
    z = (y_d[:, None, None] - p["mu_d"]) / p["sd_d"]
    phi = 0.5 * (1 + torch.erf(z / math.sqrt(2)))
    return (torch.exp(p["logw"]) * phi).flatten(1).sum(1)
