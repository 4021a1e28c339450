"""Torch surrogate of the per-passage fatigue load, in the scikit-learn manner.

It learns, from a run store's export (one row per physics run), the distribution
over the road's random phase of the per-passage damage sum
D_p = N_c * S_re^m = sum_i n_i S_i^m (MPa^m; exact for S_re = (sum n_i S_i^m / N_c)^(1/m)),
jointly with the cycle count N_c, as a function of the design inputs (speed,
ln phi(n0), corrosion penetration, vehicle, lane, optional bump and lateral offset).
D_p is what Miner's rule sums and is smooth in the inputs; S_re alone jumps when a
small cycle crosses the cut-off. The distribution is a mixture of bivariate
Gaussians over (ln D_p, ln N_c) (see :mod:`surrogate._net`), so E[D_p], the spread
of ln D_p and the moments of ln S_re = (ln D_p - ln N_c) / m are closed forms.

Whole design points (all replicates of a point together) are held out for early
stopping and for the metrics in ``metrics_["holdout"]`` (per lane; per (lane, vehicle)
in ``metrics_["holdout_by_lane_vehicle"]``). These describe the split network, whose
epoch the held-out likelihood itself chose (so they are optimistic), and with
``refit=True`` the saved network is then retrained on every point for that number of
epochs: ``metrics_["holdout_info"]`` says so. The reference is a validation DOE of
fresh points (:func:`surrogate.validation.evaluate`). On a warm start only points the
previous model was never trained on (``trained_points_``) are held out.

Antithetic partner runs (``[doe] antithetic_below_phi_n0``; a store export's column
``antithetic``) are not an input: ``fit`` ignores the column like the other extra
columns and trains on every run (each is marginally a correct draw of the road); a
partner shares its point, so it is held out with it; the point-level held-out metrics
leave partners out (their within-point variance would be wrong, see
:mod:`surrogate.validation`).

Choice of the output form (quick preset, held-out design points, NLL of ln D_p per run,
lane 0 / lane 1): on 2,048 runs (150 epochs, 64x64) gaussian 0.093 / 0.023, mixture of
3 0.096 / 0.022, ensemble of 5 0.091 / 0.012; on 8,192 runs (300 epochs) gaussian
0.072 / 0.020 (128x128: 0.073 / 0.020), ensemble of 5 x 64x64 0.072 / 0.014. The
mixture gains nothing (the conditional law of ln D_p is unimodal and close to
Gaussian), the ensemble gains at most 0.01 nat per run at five times the cost of a
prediction, and on fresh points the wider Gaussian network was the most accurate of
the three (mean z^2 3.3 / 3.3 against 4.0 / 5.9 for the ensemble): ``gaussian`` is the
default, the other forms stay available.

Size of the network and of the training set (quick preset; mean z^2 of the mean of ln D_p
on three fresh validation DOEs of 32, 32 and 64 points x 32 replicates, averaged over
the six (DOE, lane) values; one seed unless said): on 2,000 runs 128x128 5.7,
128x128x128 5.8, 64x64x64 6.7; on 8,000 runs 128x128 4.9 (256x256 4.6, 600 epochs 4.7,
weight decay 1e-4 4.6), 128x128x128 3.7 (seed 1: 4.1), 64x64x64 3.9; on 16,000 runs
128x128x128 2.95, 64x64x64 3.2, 128x128 3.6. The largest errors sit at the smoothest
roads (ln phi(n0) near -13.5), where the standard error of a 32-replicate mean of ln D_p
is 0.01-0.02, so the target (mean z^2 <= 2) asks for ln D_p to 1-2 % there. More runs
is the main lever (a third hidden layer helps only from about 8,000 runs on); width,
epochs and weight decay gain nothing beyond the seed-to-seed scatter (about 0.4). The
presets, at about 2,000 runs, keep 128x128; with 8,000 runs or more, 64x64x64 is as
accurate as 128x128x128 at a quarter of its multiply-adds per prediction.

Speed features and the paper preset (issue 9; paper bridge, mean z^2 of the mean ln D_p
per lane on a fresh 64-point x 32-replicate validation DOE, one thread): the physics mean
of ln D_p oscillates in speed by about +-0.15 with a period of 2-4 m/s (the number of
first-mode periods per crossing, f1 L / v, runs from about 13 to 4 over 10-30 m/s), which
the network on the plain speed smooths away, whatever the training settings: 128x128 on
512 x 4 runs 6.8 / 12.3, on 2,048 x 4 4.5 / 8.4, on 8,192 x 1 4.5 / 7.5 (epochs, batch,
learning rate, weight decay and a 3-member ensemble all within the seed scatter of about
0.4). Harmonics of 1/v (``speed_harmonics`` 12) bring 8,192 x 1 to 2.4 / 3.0; the phase
r(C)/v with the modal frequency ratio r of the corroded bridge (``frequency_ratio``; f1
falls 27 % over the 5.5 mm allowance) to 1.6-1.9 / 1.9-2.2 (two seeds, 96x96 or 112x112;
8 or 16 harmonics no better). More points beat more replicates at a fixed run count
(4,096 x 2: 2.0-2.3 / 2.2-2.7), and 4,096 runs are not enough (4.0 / 4.1). 96x96 with 12
harmonics costs fewer multiply-adds per prediction than 128x128 without (about 1.1x its
throughput on one thread). On small DOEs the harmonics overfit: on the quick preset's
512 runs (128 x 4, 64 x 32 validation) 12 harmonics gave 36 / 128 against 8.5 / 17 without,
so the quick preset keeps the plain speed.

Where the remaining error of the paper preset comes from (issue 9; 96x96, 12 harmonics;
the report's validation DOE of 64 points x 32 replicates, "R", and the benchmark's eight
speed-averaged states against 64 speeds x 32 physics replicates, one thread):

* Not the shape of the law: at every state the lognormal mean exp(ybar + s^2 / 2) of
  the physics replicates' own log moments is within 0.7 % of their mean of D_p (ln D_p
  is light-tailed, excess kurtosis -0.4 to -0.7), so a mixture cannot help; and hardly
  the spread: the surrogate's sigma moves E[D_p] by 1.5 % at most. The misses are in
  the mean of ln D_p (:func:`surrogate.validation.damage_error_sources`).
* Mostly the road-phase noise of the training runs: four independent 8,192 x 1 DOEs
  (design seeds 2014, 3001-3003) give mean z^2 on R of 2.3-4.4 / 3.3-4.4 per lane and
  an RMS state error of 2.9-5.7 %, while two network seeds on one DOE differ by 0.6-1.8 %
  RMS (correlation 0.83-0.98 of their state errors; more when early stopping picks
  40-55 epochs): averaging networks (an ensemble) cannot remove it. The 1.6-1.9 /
  1.9-2.2 above is one favourable DOE (seed 2014), on the set its settings were chosen
  on. Early stopping, a fixed 120-epoch schedule, an offset of m ln(static stress) and
  corrosion levels of equal weight all stay within that scatter. 16,384 runs: R 2.4 / 2.5, RMS state error 1.9 %; 24,576 runs: 2.6 / 2.4,
  2.3 % (no further gain), at 3-5 times the training time.
* One bias: D_p accelerates as the web nears its minimum thickness (lane 1, last
  corrosion level: ln D_p - 3 ln S_static rises by 0.11 over the last step against
  0.01-0.06 before), which the network smooths: on average -4 to -6 % at lane 1,
  C = 5.5 mm (states 3 and 7 of the benchmark). The remaining web thickness
  ln(t_w0 - 2C) as an extra input removes it (RMS state error 3.3 % against 4.3 %, four
  8,192-run DOEs; z^2 on R not lower: lane 1 3.6 -> 4.1). With 16,384 runs (two DOE
  pairs, 120 epochs, no early stopping) and that input the RMS state error is 1.7 / 1.8 %
  against 1.9 / 3.0 % without it, z^2 on R 2.7 / 2.9 and 2.8 / 2.8; 8 of 8 states within
  max(3 %, 2.5 SE) of the 32-replicate physics on one pair, 7 of 8 on the other (-3.7 % at
  lane 1 on the roughest road, C = 5.5 mm, against 3 %); all 8 within the benchmark's own
  4/8-replicate tolerance on both (``plate_thickness_input``, the input of the plate
  consumed first, :func:`surrogate.surrogate_config.first_consumed_plate`).
  The report's own 16,384-run DOE (one more design, the preset's seed): z^2 on R 2.3 /
  3.5, RMS state error 2.8 %, 5 of 8 states within the tolerance (-3.6, +5.4 and -4.2 %
  outside; its 8,192-run DOE: 2.9 / 3.7, 4.1 %, 4 of 8): the DOE's road-phase noise still
  decides whether the target is met. First left out of the paper preset because with that
  model the report's Chaboche life study had FORM retrying for minutes (the cause, a kink
  of N_c held at the stress table's end, and a retry that repeated the batch's work were
  fixed in reliability/: 363 -> 10.7 s); then the paper preset (16,384 runs, the thickness
  input, up to 120 epochs, patience 0, calibrate_spread): its cold report took 247 s
  idle against 168 s for the 8,192-run preset, and moves the no-corrosion life 51 -> 52
  years and the Chaboche life 27 -> 26 years.
  ``epoch_selection = "fixed"`` (exactly 120 epochs, no choice on the held-out points):
  RMS 1.9 / 1.8 %, z^2 2.7 / 2.6 and 2.7 / 2.7, the same within the scatter.
* Not the density of the training points at the box's edges. On R the error of the
  8,192-run preset is largest in the outer quartiles of speed and penetration (z^2 4.9 /
  5.5 at the lowest speeds, 5.5 / 6.0 at the highest penetrations), but over R and two
  more 64 x 32 validation DOEs of the same box at other Sobol' seeds (96 points per lane;
  the benchmark scores R only) the outer quartiles
  of speed and penetration are only mildly worse than the inner ones (2.2-3.2 / 2.5-3.1
  against 1.4-2.0 / 1.9-2.6, design seed 2014): much of R's edge error is R's own few
  points (8 per quartile and lane). Training designs
  denser toward the edges (``[doe] edge_weight``, (1 - w) U + w Beta(1/2, 1/2) through
  the inverse CDF, w = 0.5) and a wider speed range, mean z^2 per lane on R | on R and
  the two others pooled | speed-averaged states within max(3 %, 2.5 SE) of 32-replicate
  physics and their RMS error, design seeds 2014, 1, 2, 3
  (``benchmarks/bench_doe_edges.py``, one thread, load 1.5-5.6):
  uniform 2.9/3.7, 2.9/4.1, 2.3/3.4, 3.0/3.3 | 2.1/2.5, 2.5/3.0, 2.1/3.6, 2.5/3.2 |
  4, 4, 2, 4 of 8, 4.1, 3.6, 5.8, 4.0 %; speed and penetration (seeds 2014, 1, 2)
  3.4/4.1, 2.7/4.6, 2.0/3.3 | 2.3/3.5, 1.8/3.1, 2.0/3.2 | 3, 3, 6 of 8, 4.0, 9.4, 3.7 %;
  speed, penetration and phi(n0) 2.2/3.6, 1.9/3.6, 1.4/3.3, 2.6/4.2 | 2.3/3.3, 2.0/4.1,
  1.9/3.1, 2.2/3.2 | 3, 5, 3, 4 of 8, 4.1, 3.4, 6.9, 4.4 %; uniform over 8.5-31.5 m/s
  instead of 9.5-30.5: 1.4/3.0, 1.8/2.6, 2.9/3.5, 1.9/3.9 | 2.1/2.5, 1.7/2.7, 2.1/3.9,
  2.6/3.6 | 5, 2, 3, 4 of 8, 5.4, 4.7, 4.4, 6.0 %. Averaged over the seeds, pooled sets:
  uniform 2.29 / 3.10, edge-dense speed, penetration and phi(n0) 2.10 / 3.39, wider speed
  range 2.12 / 3.17; RMS state error 4.4, 4.7 and 5.1 %. The edge densities move error
  from the edges to the interior (whose density falls to 0.82 of the uniform's at the
  centre): lane 0 gains about 0.2, lane 1 loses about 0.3, and the states are no better.
  The wider range gains on R in both lanes for two seeds of four, loses in lane 1 for the
  other two (in both lanes for one); its states are worse. Neither is adopted (with the wider range the report's validation
  DOE, which takes the [doe] box, would move too).
* Single-run calibration (coverage of the 50 / 90 % intervals on R, 16,384 runs): 0.46-0.48 /
  0.88-0.89 (lane 0), 0.45-0.46 / 0.88-0.89 (lane 1). The spread is not too narrow: the
  likelihood-optimal factor on the held-out points is c = 1.015 / 1.018 on the two DOE
  pairs (``calibrate_spread``, off by default: coverage +0.4 to +1.0 points, to
  0.47-0.48 / 0.90 and 0.45-0.47 / 0.89-0.90; E[D_p] unchanged). What remains of the 50 %
  interval's shortfall is likely the law's shape rather than its scale (not measured
  apart): ln D_p is light-tailed (excess kurtosis -0.4 to -0.7), and a Gaussian of the
  right variance holds less than half of such a law within +-0.674 sigma.
* Antithetic partners on smooth roads (``[doe] antithetic_below_phi_n0``, the paper preset
  since issue 9's last round). The error concentrates on the smoothest roads: pooled over
  R and two more 64 x 32 validation DOEs, 24,576 independent runs give mean z^2 2.6 / 3.4
  per lane for ln phi(n0) < -12.7 against 1.6 / 1.7-1.9 above. There the response is
  nearly linear in the road, and the run on the same phases + pi (the negated profile)
  has a deviation of ln D_p from the point's mean that correlates with the plain run's
  -0.95 (ln phi(n0) < -13), -0.87 (-13..-12), -0.62 (-12..-11), -0.21 (-11..-10) and
  +0.29 (rougher) at lane 0; -0.60, -0.32, +0.05, +0.51, +0.78 at lane 1 (8,192 pairs,
  deviations from a trained model's mean). Mean z^2 over the three validation DOEs per
  lane, two design seeds each (12 harmonics, 96x96, 120 epochs, the thickness input):
  16,384 points + a partner for each point below phi(n0) = 8e-6 (the very good and good
  classes, 24,576 runs) 1.33 / 2.35 and 1.25 / 2.36 (R alone 1.24 / 2.34, 0.83 / 2.23;
  lane 0 below -12.7: 1.2-1.5), 8 and 7 of 8 speed-averaged states; 12,288 points + their
  partners (18,432 runs) 1.27 / 2.53 and 1.26 / 2.70, 7 and 8 of 8; a partner for every
  point (8,192 x 2) 1.52 / 2.39 and 1.53 / 2.95, but 5 and 3 of 8 states (the rough roads
  lose half their points); against 24,576 independent runs 1.94 / 2.27 (8 of 8) and
  16,384 2.2-2.5 / 2.6-2.7. Lane 1 gains little: its pairs are less anticorrelated, and a
  share of its error is a bias that more runs do not remove (a speed sweep at ln phi(n0)
  -13.8, C = 0, 16 replicates every 0.25 m/s: two different models miss the same -0.05
  to -0.07 at 22-26 m/s, where the mean of ln D_p varies with a period of 3-4 m/s, finer
  than the 12 harmonics of r(C)/v resolve there). 16 or 20 harmonics: within the seed
  scatter (1.17-1.52 / 2.14-2.63; states 5-8 of 8), not adopted; nor sin/cos of the third
  mode's (6.71 Hz) crossing phase as two more inputs (lane 1: 2.68 and 2.18), nor 200
  epochs (1.34 / 2.41, 1.22 / 2.18) or 128x128 (1.33 / 2.58, 1.50 / 2.26). Rerun with
  the option itself (``benchmarks/bench_doe_edges.py --seeds 6001 6002 --setting preset``,
  R only): 1.12 / 2.19 and 0.92 / 2.22, 6 and 7 of 8 states (RMS 1.9, 1.7 %). The
  report's own DOE (seed 2014): R 2.2-2.5 / 2.8-2.9, 5-6 of 8 states, over two trainings
  that differ in the order of the runs; network seeds 1 and 2 on it give 1.43 / 2.53 and
  1.82 / 3.01: the training's own scatter is about +-0.5 in lane 0.
* The size of the validation DOE. R has 32 points per lane, and z^2 is chi^2-like and
  heavy-tailed (sd 2.3 / 3.0 per lane here), so its mean over a lane scatters by about
  +-0.4 / 0.5 between validation DOEs. Rerun on the same points with fresh seeds, the
  model of the last report before this change gave 1.76 / 2.25 against R's 2.51 / 2.91.
  The DOE of 512 points (256 per lane) at R's seed, whose first 64 points are R's, gives
  that model 1.54 +- 0.16 / 1.96 +- 0.18; network seeds 1 and 2 on its runs 1.40 / 1.82
  and 1.48 / 1.89; the two other design seeds 1.72 / 1.64 and 1.56 / 1.58; the report
  trained after the change (cold runs: the runs in other orders) 1.48 +- 0.14 / 1.93 +-
  0.18 and 1.51 +- 0.15 / 1.96 +- 0.19, and 2.1 / 3.0 and 2.2 / 3.0 on R; 6 of 8 states
  in both. The paper preset now validates on it (``[surrogate] validation_points = 512``,
  16,384 runs, about 30 s), and the metrics report mean z^2's standard error over the
  points (``mean_z2_se``). Where the error sits: products of the residuals against two
  independent 32-replicate sets of R, D and F (an estimate of the model's squared error
  over the 32-replicate SE^2 with no noise floor) give 0.2-0.9 in lane 0 and 0.4-1.3 in
  lane 1 for five models. The five trained on independent designs share much of it
  (the average of their predictions still has mean z^2 2.06 in lane 1 on R, D and F), yet
  a GP on each training set's standardized residuals per lane and vehicle finds no
  structure in them (signal variance at its lower bound), so what is left varies on
  scales finer than the training points resolve. Tried and not adopted: the flat-road
  ln D_p of each (speed, C, vehicle, lane) from physics as a further input (lane 1 2.35 ->
  2.17 on R, D, F for two designs, lane 0 1.3 -> 1.5) or as an offset of the mean (2.26 /
  2.31, lane 0 unchanged): the deterministic crossing response is not what is missed.
* Twice the points. The DOE of 32,768 points (its first 16,384 are the former preset's
  design; with the antithetic partners 49,152 runs) gives on the report's 512 x 32
  validation DOE mean z^2 1.41 +- 0.13 / 1.53 +- 0.15 per lane (network seed 1: 1.38 /
  1.49; 60 epochs instead of 120: 1.37 / 1.67) against 1.51 +- 0.15 / 1.96 +- 0.19 for the
  16,384 points, and 7 of 8 speed-averaged states in the benchmark (and against
  32-replicate physics, both network seeds) against 6. The state that remains outside is
  hs20, lane 0, average road at the plate allowance (C = 5.5 mm): +6.6 % against a
  tolerance of 4.4 %. Against 64 speeds x 16 physics replicates on that road and lane,
  the models (16,384 or 32,768 points, either seed, 60 or 120 epochs; nested designs, so
  they share training runs) show one shape of error in C: -2 to -4 % at 4 mm, +1 to +3 %
  at 5.3 mm, +3 to +7 % at 5.45 mm, -0.5 to +4 % at 5.5 mm (standard error 0.8-0.9 %),
  where D_p doubles from 4.5 to 5.5 mm. 5.5 mm is the last of the DOE's penetration
  levels (343.75 um apart; 5.3 and 5.45 mm lie between the last two), and as an end level
  it holds half the runs of an inner one: the training runs of hs20, lane 0 there with
  ln phi(n0) in (-11.5, -10.5] are 49, their mean residual -0.026 +- 0.034, so the
  training noise there is as large as the miss. The paper preset takes the 32,768
  points: its cold report takes about 2 minutes longer (DOE stage 108 s, surrogate 226 s).
"""

from __future__ import annotations

import copy
import logging
import time
from typing import Literal

import numpy as np

from physics.errors import InputError
from physics.validation import check_memory

from ._inputs import check_box, check_tensor, encode_inputs

__all__ = [
    "StressSurrogate",
    "CONTINUOUS_INPUTS",
    "CATEGORICAL_INPUTS",
    "OPTIONAL_INPUTS",
    "load_torch",
]

log = logging.getLogger(__name__)

CONTINUOUS_INPUTS = ("speed_mps", "log_phi_n0", "penetration_um")
CATEGORICAL_INPUTS = ("vehicle", "lane")
OPTIONAL_INPUTS = ("bump_height_m", "lateral_offset_m")
_FORMS = ("gaussian", "mixture", "ensemble")
_BATCH_EVAL = 1 << 16


def load_torch() -> None:
    """Import torch now, before the first compiled physics kernel of this process runs.

    Measured on the 2-core machine: once numba's OpenMP thread pool had started (a
    physics DOE in the same process), torch's two-thread batch predictions ran at
    0.6M rows/s instead of 1.4M (the paper preset's 96 x 96 network; the cause was not
    pinned down, importing torch first avoids it). Commands that run physics and then
    the surrogate in one process (report, train, life) call this first.
    """
    import torch  # noqa: F401


def _is_int(v) -> bool:
    """An integer (Python or NumPy), not a bool, a float or a string."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def check_network_memory(what: str, form: str, n_members, hidden, batch_size) -> None:
    """Refuse a network that cannot be trained in the memory available: its weights (with
    their gradients and Adam's two moments) and a batch's activations, 4 bytes each; at most
    64 inputs and 16 outputs (an upper bound)."""
    w = [64, *map(int, hidden), 16]
    n_weights = sum((a + 1) * b for a, b in zip(w, w[1:], strict=False))
    copies = int(n_members) if form == "ensemble" else 1
    check_memory(
        f"{what} a network of hidden = {list(hidden)}".strip(),
        copies * 16 * (n_weights + int(batch_size) * sum(map(int, hidden))),
        "use smaller hidden widths or batch_size",
    )


def _check_finite(mom: dict) -> None:
    """Refuse predictions that are not finite (inputs so far outside the training box that
    the network's float32 overflows), rather than hand on inf or NaN."""
    for k in ("log_damage_mean", "log_damage_std", "damage_mean", "n_cycles", "s_re_mpa"):
        v = mom.get(k)
        if v is None:
            continue
        t = v.detach()
        a = t.numpy() if t.device.type == "cpu" else t.cpu().numpy()  # NumPy: no thread pool
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a.reshape(-1)))
            raise InputError(
                f"{bad.size} input row(s) (first: row {int(bad[0])}) give a non-finite {k}: "
                f"they lie too far outside the training box for the surrogate"
            )


def _check_converged(net, x: np.ndarray, m: float, lr) -> None:
    """Refuse a network whose predictions on its own training inputs are not finite (a
    training run that diverged: the loss stayed finite but the outputs overflow)."""
    import torch

    from ._net import mixture_moments

    with torch.no_grad():
        mom = mixture_moments(net(torch.from_numpy(x)), m)
    if not all(bool(torch.isfinite(v).all()) for v in mom.values()):
        raise InputError(
            f"training diverged: the fitted network's predictions on its own training runs "
            f"are not finite; lower learning_rate (now {lr})"
        )


class StressSurrogate:
    """Conditional distribution of the per-passage damage sum D_p given the design inputs.

    Parameters
    ----------
    form : ``"gaussian"`` (heteroscedastic Gaussian on ln D_p, ln N_c), ``"mixture"``
        (``n_components`` Gaussians) or ``"ensemble"`` (``n_members`` Gaussian networks).
    hidden : widths of the hidden layers (SiLU).
    n_components, n_members : mixture components; ensemble members.
    epochs : passes over the training runs (Adam, mini-batches, cosine-decayed rate).
    patience : stop the run on the split once the held-out likelihood has not improved
        for this many epochs (None: run every epoch); the refit runs the selected count.
    batch_size, learning_rate, weight_decay : optimiser settings.
    validation_fraction : share of design points held out for early stopping and metrics
        (on a warm start: of the points the previous model was not trained on).
    refit : retrain on all points for the selected epoch count after selection.
    m : S-N slope of D_p = N_c S_re^m (the scenario's ``[cycles] m``).
    random_state : seed of the split, the initial weights and the mini-batch order.
    speed_harmonics : K > 0: the speed enters as 1/v, and the network also sees K
        harmonics (sin, cos) of the crossing phase r(C) / v (see :mod:`surrogate._net`);
        0: the plain speed.
    frequency_ratio : coefficients (b_1, b_2, ...) of the first-mode frequency of the
        corroded bridge over the pristine one, r(C) = 1 + sum_i b_i (C / 1 mm)^i, C the
        corrosion penetration (empty: r = 1); only with ``speed_harmonics``.
    plate_thickness : ``(t_0, faces)``, initial thickness (mm) and corroding faces of the
        plate the corrosion consumes first (``[surrogate] plate_thickness_input``): the
        network also sees ln(t_0 - faces C), the log of its remaining thickness (mm), C the
        penetration per face; inputs at which that plate is consumed (t <= 0) are refused.
        Between the physics' minimum thickness (``[deterioration] min_thickness_m``, where
        the DOE's penetration range ends) and t = 0 the model extrapolates (an
        ExtrapolationWarning, as anywhere outside the training box), and the slope of the
        ln t feature grows without bound as t -> 0; the reliability stage's stress table
        stays inside the box and continues linearly beyond it.
        Empty: not (see :mod:`surrogate._net`).
    epoch_selection : ``"held_out"``: the network on the split keeps its epoch of best
        held-out likelihood and the refit runs that many epochs; ``"fixed"``: every network
        runs exactly ``epochs`` (no early stopping, ``patience`` unused), the held-out
        points only measure.
    calibrate_spread : after training, fit one factor c on the standard deviation of
        ln D_p to the held-out design points (the one maximising their likelihood of
        single runs; for the Gaussian form c^2 = mean z^2 of their standardized residuals)
        and apply it to ``log_damage_std``, ``log_s_re_std``, ``sample``, ``predict_cdf`` and
        ``score``: the trained spread is the road phase's alone, and single held-out runs
        also scatter by the network's own error of the mean. E[D_p] (``predict``,
        ``damage_mean``) keeps the trained spread: the mean error is not a per-passage
        scatter (it is systematic at a state and of either sign, and the reliability stage
        models it by its stress model error), so adding it to sigma^2 / 2 would bias
        E[D_p] up (by about (c^2 - 1) sigma^2 / 2: +1 % at sigma 0.45, c 1.1). c is fitted
        on the split network's held-out points and carried over to the refit network;
        without held-out points c = 1.

    Attributes
    ----------
    input_names_ : list of str, the input columns in the order of a tensor input.
    bounds_ : dict, name -> (low, high) for continuous inputs, tuple of levels otherwise.
    levels_ : dict, categorical name -> tuple of levels.
    m_ : float; model_version_ : str, physics model version of the training runs.
    data_hash_ : str, SHA-256 of the training runs' keys.
    trained_points_ : tuple of str, keys (:func:`surrogate._train.point_keys`) of every
        design point the network was trained on, including a warm start's.
    holdout_points_ : tuple of str, keys of the held-out points of the last fit.
    n_extrapolated_ : int, rows outside the training box in the last prediction call.
    spread_scale_ : float, the factor c of ``calibrate_spread`` (1.0 without it).
    net_ : the torch module; metrics_ : dict; history_ : list of (epoch, train, held-out NLL).
    """

    def __init__(
        self,
        *,
        form: Literal["gaussian", "mixture", "ensemble"] = "gaussian",
        hidden: tuple[int, ...] = (64, 64),
        n_components: int = 3,
        n_members: int = 5,
        epochs: int = 400,
        patience: int | None = 60,
        batch_size: int = 256,
        learning_rate: float = 3e-3,
        weight_decay: float = 1e-5,
        validation_fraction: float = 0.2,
        refit: bool = True,
        m: float = 3.0,
        random_state: int = 0,
        speed_harmonics: int = 0,
        frequency_ratio: tuple[float, ...] = (),
        plate_thickness: tuple[float, ...] = (),
        epoch_selection: Literal["held_out", "fixed"] = "held_out",
        calibrate_spread: bool = False,
    ):
        self.form = form
        self.hidden = tuple(hidden)
        self.n_components = n_components
        self.n_members = n_members
        self.epochs = epochs
        self.patience = patience
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.validation_fraction = validation_fraction
        self.refit = refit
        self.m = m
        self.random_state = random_state
        self.speed_harmonics = speed_harmonics
        self.frequency_ratio = tuple(frequency_ratio)
        self.plate_thickness = tuple(plate_thickness)
        self.epoch_selection = epoch_selection
        self.calibrate_spread = calibrate_spread

    # -- parameters ------------------------------------------------------------------------
    def get_params(self, deep: bool = True) -> dict:
        """The constructor's parameters (scikit-learn's protocol; ``deep`` is accepted for
        ``sklearn.base.clone``: there are no nested estimators)."""
        keys = (
            "form hidden n_components n_members epochs patience batch_size learning_rate weight_decay "
            "validation_fraction refit m random_state speed_harmonics frequency_ratio "
            "plate_thickness epoch_selection calibrate_spread"
        ).split()
        return {k: getattr(self, k) for k in keys}

    def set_params(self, **params) -> StressSurrogate:
        """Set constructor parameters (scikit-learn's protocol); an unknown name is refused."""
        known = self.get_params()
        for k, v in params.items():
            if k not in known:
                raise InputError(f"unknown parameter {k!r} of StressSurrogate")
            setattr(self, k, tuple(v) if k in ("hidden", "frequency_ratio", "plate_thickness") else v)
        return self

    def _check_params(self) -> None:
        if self.form not in _FORMS:
            raise InputError(f"form must be one of {list(_FORMS)}, got {self.form!r}")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise InputError(f"hidden must be a non-empty list of widths >= 1, got {self.hidden}")
        for k in ("n_components", "n_members", "epochs", "batch_size"):
            v = getattr(self, k)
            if not _is_int(v) or int(v) < 1:
                raise InputError(f"{k} must be an integer >= 1, got {v!r}")
        if not all(_is_int(h) for h in self.hidden):
            raise InputError(f"hidden must be a list of integer widths, got {self.hidden}")
        if self.patience is not None and (not _is_int(self.patience) or int(self.patience) < 1):
            raise InputError(f"patience must be an integer >= 1 or None, got {self.patience!r}")
        if not _is_int(self.random_state) or not 0 <= int(self.random_state) <= 2**63 - 1:
            raise InputError(
                f"random_state must be an integer in [0, 2**63 - 1], got {self.random_state!r}"
            )
        if not 0.0 <= float(self.validation_fraction) < 1.0:
            raise InputError(
                f"validation_fraction must be in [0, 1), got {self.validation_fraction}"
            )
        if isinstance(self.speed_harmonics, bool) or int(self.speed_harmonics) < 0:
            raise InputError(f"speed_harmonics must be >= 0, got {self.speed_harmonics}")
        if self.frequency_ratio and not int(self.speed_harmonics):
            raise InputError("frequency_ratio needs speed_harmonics > 0 (it sets their phase)")
        if not all(np.isfinite(float(b)) for b in self.frequency_ratio):
            raise InputError(f"frequency_ratio must be finite, got {self.frequency_ratio}")
        t = self.plate_thickness
        if t and not (len(t) == 2 and all(np.isfinite(float(v)) and float(v) > 0 for v in t)):
            raise InputError(
                f"plate_thickness must be (t_0 mm, faces), both > 0, or empty; got {t}"
            )
        if self.epoch_selection not in ("held_out", "fixed"):
            raise InputError(
                f"epoch_selection must be 'held_out' or 'fixed', got {self.epoch_selection!r}"
            )
        if not isinstance(self.calibrate_spread, (bool, np.bool_)):
            raise InputError(
                f"calibrate_spread must be True or False, got {self.calibrate_spread!r}"
            )
        lr, wd, m = (float(self.learning_rate), float(self.weight_decay), float(self.m))
        if not (0 < lr <= 1 and 0 <= wd < 1 and 0 < m < 100):  # NaN fails every test
            raise InputError(
                f"need 0 < learning_rate <= 1, 0 <= weight_decay < 1, 0 < m < 100; got "
                f"{self.learning_rate}, {self.weight_decay}, {self.m}"
            )
        check_network_memory("", self.form, self.n_members, self.hidden, self.batch_size)

    def net_options(self, names: list[str]) -> dict:
        """Keyword arguments of :class:`surrogate._net.MixtureNet` for the speed and
        thickness features."""
        opts: dict = {}
        if int(self.speed_harmonics):
            opts.update(
                harmonics=int(self.speed_harmonics),
                speed_col=names.index("speed_mps"),
                ratio=tuple(float(b) for b in self.frequency_ratio),
            )
        if self.plate_thickness:
            opts["thickness"] = tuple(float(v) for v in self.plate_thickness)
        if opts:
            opts["pen_col"] = names.index("penetration_um")
        if self.calibrate_spread:
            opts["spread_scale"] = True
        return opts

    def mixture_shape(self) -> tuple[int, int]:
        """(members, components) of the output mixture for this ``form``."""
        if self.form == "gaussian":
            return 1, 1
        if self.form == "mixture":
            return 1, int(self.n_components)
        return int(self.n_members), 1

    # -- fit -------------------------------------------------------------------------------
    def fit(
        self, df, *, warm_start: StressSurrogate | None = None, progress: bool = False
    ) -> StressSurrogate:
        """Train on a run-store export (one row per run).

        Parameters
        ----------
        df : DataFrame with the input columns, ``n_cycles``, ``s_re_mpa`` and optionally
            ``status`` (only 'ok' rows are used), ``point_id``, ``key``, ``model_version``.
        warm_start : a fitted model with the same inputs, levels, m and physics model
            version: training starts from its weights and keeps its scalers (the store has
            grown, e.g. near a design point); only points it was not trained on are held out.
        progress : show a tqdm bar of the epochs on stderr.

        Returns
        -------
        self

        Raises
        ------
        InputError
            Bad parameters or runs (see :func:`surrogate._train.prepare_training`), or a
            ``warm_start`` of another architecture, m or physics model version.
        """
        from ._train import prepare_training, train_net

        self._check_params()
        if warm_start is not None and not isinstance(warm_start, StressSurrogate):
            raise InputError(
                f"warm_start must be a fitted StressSurrogate, got {type(warm_start).__name__}"
            )
        t0 = time.perf_counter()
        data = prepare_training(self, df, warm_start)
        self.input_names_ = data.names
        self.levels_ = data.levels
        self.bounds_ = data.bounds
        self.m_ = float(self.m)
        self.model_version_ = data.model_version
        self.data_hash_ = data.data_hash
        self.n_train_runs_ = data.n_runs
        self.n_train_points_ = data.n_points
        res = train_net(self, data, warm_start, progress=progress)
        _check_converged(res.net.eval(), data.x, self.m_, self.learning_rate)
        self.net_ = res.net.eval()
        self.history_ = res.history
        self.best_epoch_ = res.best_epoch
        self.trained_points_ = res.trained_points
        self.spread_scale_ = res.spread_scale
        self.holdout_points_ = res.holdout_points
        self.fit_time_s_ = time.perf_counter() - t0
        hold = res.holdout_metrics or {}
        self.metrics_ = {
            "holdout": hold.get("by_lane"),
            "holdout_by_lane_vehicle": hold.get("by_lane_vehicle"),
            "holdout_info": res.holdout_info,
        }
        log.info(
            "trained %s surrogate on %d runs in %.1f s", self.form, data.n_runs, self.fit_time_s_
        )
        return self

    def check_fitted(self) -> None:
        """Raise InputError unless the model is fitted (or loaded)."""
        if not hasattr(self, "net_"):
            raise InputError("this StressSurrogate is not fitted yet: call fit(df) or load(path)")

    # -- evaluation ------------------------------------------------------------------------
    def _to_tensor(self, X, *, strict: bool = True):
        """X -> (float32 tensor (n, d), is_tensor_input)."""
        import torch

        self.check_fitted()
        if isinstance(X, torch.Tensor):
            check_tensor(X, self.input_names_, self.levels_)
            xd = X.detach()
            if xd.dtype not in (torch.float32, torch.float64):  # float16, bfloat16, integers:
                xd = xd.to(torch.float32)  # NumPy has no bfloat16; the network is float32
            self._check_speeds(xd)
            self._check_thickness(xd)
            self.n_extrapolated_ = check_box(
                xd.cpu().numpy(),
                self.input_names_,
                self.bounds_,
                self.levels_,
                stacklevel=4,
            )
            return X.to(torch.float32), True
        x, _ = encode_inputs(X, self.input_names_, self.levels_, strict=strict)
        self._check_speeds(x)
        self._check_thickness(x)
        self.n_extrapolated_ = check_box(
            x, self.input_names_, self.bounds_, self.levels_, stacklevel=4
        )
        return torch.from_numpy(x), False

    def _check_speeds(self, x) -> None:
        """Refuse inputs outside their physical range (float32, as the network sees them):
        speeds <= 0, negative penetration or bump height, rather than extrapolate there.
        With speed harmonics the speed enters as 1/v: also speeds so small that 1/v
        overflows (the prediction was NaN at 0)."""
        for k in ("speed_mps", "penetration_um", "bump_height_m"):  # meaningless below
            if k in self.input_names_:
                c = self.input_names_.index(k)
                v = np.asarray(  # float32, as the network sees it
                    x[:, c].cpu().numpy() if hasattr(x, "cpu") else x[:, c], np.float32
                )
                out = v <= 0 if k == "speed_mps" else v < 0
                if out.any():
                    what = "> 0" if k == "speed_mps" else ">= 0"
                    raise InputError(
                        f"{int(out.sum())} input row(s) have {k} outside its physical range "
                        f"(must be {what}; e.g. {float(v[out][0]):g})"
                    )
        j = getattr(self.net_, "speed_col", None)
        if not getattr(self.net_, "harmonics", 0) or j is None:
            return
        v = np.asarray(x[:, j].cpu().numpy() if hasattr(x, "cpu") else x[:, j], np.float32)
        with np.errstate(divide="ignore", over="ignore"):
            bad = int(np.count_nonzero(~((v > 0) & np.isfinite(np.float32(1) / v))))
        if bad:
            raise InputError(
                f"{bad} input row(s) have speed_mps <= 0 or so small that 1/v overflows "
                f"(smallest {float(v.min()):g} m/s): this model's speed features "
                f"(speed_harmonics) need speeds > 0"
            )

    def _check_thickness(self, x) -> None:
        """With the plate-thickness feature: refuse inputs at which the plate is consumed
        (remaining thickness t_0 - faces C <= 0, float32 as the network sees it), where
        ln t has no value, as the physics refuses a consumed plate."""
        t = getattr(self.net_, "thickness", ())
        if not t:
            return
        j = self.net_.pen_col
        c = np.asarray(x[:, j].cpu().numpy() if hasattr(x, "cpu") else x[:, j], np.float32)
        rem = np.float32(1e3 * t[0]) - np.float32(t[1]) * c  # µm, as the network has it
        bad = int(np.count_nonzero(~(rem > 0)))
        if bad:
            raise InputError(
                f"{bad} input row(s) have penetration_um at which the corroding plate "
                f"({t[0]:g} mm, {t[1]:g} face(s)) is consumed (largest {float(c.max()):g} µm, "
                f"limit {t[0] / t[1] * 1e3:g} µm): this model's plate_thickness feature "
                f"needs a remaining thickness > 0"
            )

    def _params(self, x):
        """Mixture parameters of (n, d) inputs, evaluated in slices when no grad is needed."""
        import torch

        if x.requires_grad or x.shape[0] <= _BATCH_EVAL:
            out = self.net_(x)
        else:
            with torch.no_grad():
                parts = [
                    self.net_(x[i : i + _BATCH_EVAL]) for i in range(0, x.shape[0], _BATCH_EVAL)
                ]
            out = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
        return out

    def _checked_params(self, x):
        """:meth:`_params`, refused where the predicted moments are not finite (as
        :meth:`predict` refuses those rows): sample, predict_cdf and score agree with it."""
        import torch

        from ._net import mixture_moments

        p = self._params(x)
        with torch.no_grad():
            _check_finite(mixture_moments(p, self.m_))
        return p

    def predict_distribution(self, X):
        """Distribution of D_p (and N_c, S_re) over the road's random phase at each input.

        Parameters
        ----------
        X : DataFrame or dict of arrays with exactly the columns ``input_names_``
            (categoricals as their levels), or a tensor of shape (n, len(input_names_))
            whose categorical columns hold level indices.

        Returns
        -------
        DataFrame with one row per input (a dict of tensors with gradients for a tensor X):
        ``log_damage_mean``, ``log_damage_std`` (mean and std of ln D_p, ln MPa^m),
        ``damage_mean`` (E[D_p], MPa^m), ``log_n_cycles_mean``, ``log_n_cycles_std``,
        ``n_cycles`` (E[N_c]), ``log_s_re_mean``, ``log_s_re_std`` (ln MPa),
        ``s_re_mpa`` (damage-equivalent (E[D_p]/E[N_c])^(1/m), MPa), and the correlations
        over the road phase ``corr_log_damage_log_n_cycles``, ``corr_log_damage_log_s_re``.

        Warns
        -----
        ExtrapolationWarning : inputs outside the training box (with their count).
        """
        import pandas as pd
        import torch

        from ._net import mixture_moments

        x, is_t = self._to_tensor(X)
        if is_t:
            mom = mixture_moments(self.net_(x), self.m_)
            _check_finite(mom)
            return mom
        with torch.no_grad():
            mom = mixture_moments(self._params(x), self.m_)
        _check_finite(mom)
        return pd.DataFrame({k: v.numpy().astype(np.float64) for k, v in mom.items()})

    def predict(self, X):
        """E[D_p] (MPa^m) at each input: ndarray of shape (n,), or a tensor for a tensor X
        (with gradients unless grad mode is off, e.g. under ``torch.no_grad()``)."""
        import torch

        x, is_t = self._to_tensor(X)
        if is_t and torch.is_grad_enabled():
            out = self.net_.mean_damage(x)
            _check_finite({"damage_mean": out})
            return out
        out = self.net_.mean_damage_batched(x)
        _check_finite({"damage_mean": out})
        return out.clone() if is_t else out.numpy().astype(np.float64)

    def sample(self, X, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """``n`` draws of D_p (MPa^m) at each input: ndarray of shape (n_rows, n)."""
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if not _is_int(n) or int(n) < 1:
            raise InputError(f"n must be an integer >= 1, got {n!r}")
        p = {
            k: v.detach().numpy().astype(np.float64)
            for k, v in self._checked_params(self._to_tensor(X)[0].detach()).items()
        }
        rows = p["mu_d"].shape[0]
        w = np.exp(p["logw"].reshape(rows, -1))
        mu, sd = p["mu_d"].reshape(rows, -1), p["sd_d"].reshape(rows, -1)
        u = rng.random((rows, int(n)))
        comp = (u[:, :, None] > np.cumsum(w, axis=1)[:, None, :]).sum(-1)
        comp = np.minimum(comp, w.shape[1] - 1)
        r = np.arange(rows)[:, None]
        return np.exp(mu[r, comp] + sd[r, comp] * rng.standard_normal((rows, int(n))))

    def predict_cdf(self, X, log_damage) -> np.ndarray:
        """Predictive CDF of ln D_p at ``log_damage`` (ln MPa^m), one value per input row.

        Parameters
        ----------
        X : inputs as in :meth:`predict_distribution` (not a tensor), n rows.
        log_damage : ln D_p at which to evaluate each row's CDF, shape (n,).

        Returns
        -------
        ndarray of shape (n,): P(ln D_p <= log_damage | inputs); at observed runs it is the
        probability integral transform, uniform for a calibrated model.
        """
        import torch

        from ._net import mixture_cdf

        x, _ = self._to_tensor(X)
        y = np.asarray(log_damage, np.float64)
        if y.shape != (x.shape[0],):
            raise InputError(f"log_damage must have shape ({x.shape[0]},), got {y.shape}")
        with torch.no_grad():
            cdf = mixture_cdf(self._checked_params(x), torch.from_numpy(y).float())
        return cdf.double().numpy()

    def score(self, df) -> float:
        """Mean log predictive density of the observed ln D_p per successful run (status 'ok'
        rows, like :meth:`fit`; higher is better)."""
        import torch

        from ._net import mixture_log_prob
        from ._train import log_targets

        if not hasattr(df, "columns"):
            raise InputError(
                f"score needs a DataFrame of runs (inputs and n_cycles, s_re_mpa), got "
                f"{type(df).__name__}"
            )
        if "status" in df:
            df = df[df["status"] == "ok"]
        x, _ = self._to_tensor(df, strict=False)
        yd, _ = log_targets(df, self.m_)
        with torch.no_grad():
            lp = mixture_log_prob(self._checked_params(x), torch.from_numpy(yd))
        return float(lp.double().mean())

    # -- persistence -----------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the state dict and JSON metadata (see :mod:`surrogate.persist`)."""
        from .persist import save_model

        self.check_fitted()
        save_model(self, path)

    @classmethod
    def load(cls, path, *, scenario=None, store=None) -> StressSurrogate:
        """Read a model written by :meth:`save` (``torch.load(weights_only=True)``).

        ``scenario`` / ``store``: refuse the file unless its physics model version (and m)
        match that scenario or run store.
        """
        from .persist import load_model

        return load_model(cls, path, scenario=scenario, store=store)

    def __repr__(self) -> str:
        p = self.get_params()
        return f"StressSurrogate({', '.join(f'{k}={v!r}' for k, v in p.items())})"

    def copy(self) -> StressSurrogate:
        return copy.deepcopy(self)
