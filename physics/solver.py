"""Coupled vehicle–bridge crossings: set-up, batching and the call into the RK4 kernel.

Eq. (1) of Zhang & Yuan (2014) is integrated in the bridge's modal coordinates
and the vehicles' physical DOFs. The tyre contact force of wheel i is
``P_i = P_s,i + k_t (w_b + r - u_i) + c_t (dw_b/dt + v dr/dx - du_i/dt)`` with
the deck deflection ``w_b`` and its total time derivative (including the
convective ``v dw_b/dx``) sampled at the wheel, the road elevation ``r`` and
slope, and the tyre-point displacement ``u_i``; ``P_i`` is set to zero when it
would turn tensile (lift-off), as in the paper. The truck starts on an
approach (at static equilibrium on the local road), crosses and leaves the
span, and the bridge is followed in free vibration for a tail time.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._validate import non_negative, positive
from .crossing import Crossing
from .cycles import CycleOptions
from .errors import InputError, TimeStepWarning
from .road import RoadProfile
from .vehicles import VehicleModel

__all__ = ["SolverOptions", "simulate", "simulate_batch", "default_dt", "static_stress_history"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SolverOptions:
    """Integration and set-up options.

    Attributes
    ----------
    dt : time step, s (``None``: ``1 / (points_per_period * f_high)`` with ``f_high``
        the highest bridge mode kept or vehicle frequency).
    points_per_period : steps per period of ``f_high`` for the automatic step.
    approach_m : road length before the entrance joint on which the truck starts.
    tail_s : free vibration followed after the last axle leaves the span.
    road_dx_m : spacing of the road grid.
    record_every : keep every n-th step in the histories.
    """

    dt: float | None = None
    points_per_period: float = 20.0
    approach_m: float = 50.0
    tail_s: float = 0.5
    road_dx_m: float = 0.02
    record_every: int = 1

    def __post_init__(self) -> None:
        if self.dt is not None:
            positive("dt", self.dt, "s")
        positive("points_per_period", self.points_per_period)
        non_negative("approach_m", self.approach_m, "m")
        non_negative("tail_s", self.tail_s, "s")
        positive("road_dx_m", self.road_dx_m, "m")
        if int(self.record_every) < 1:
            raise InputError(f"record_every must be >= 1, got {self.record_every}")


def _high_frequency(bridge, vehicles: Sequence[VehicleModel]) -> float:
    f = float(bridge.modal.frequencies_hz.max())
    for v in vehicles:
        if v.n_dof:
            f = max(f, float(v.frequencies_hz().max()))
    return f


def default_dt(bridge, vehicles: Sequence[VehicleModel], points_per_period: float = 20.0) -> float:
    """Automatic step: ``points_per_period`` steps per period of the highest frequency."""
    return 1.0 / (points_per_period * _high_frequency(bridge, vehicles))


def _check_dt(dt: float, bridge, vehicles) -> None:
    f = _high_frequency(bridge, vehicles)
    if 2 * np.pi * f * dt > 2.7:
        raise InputError(
            f"dt={dt} s is beyond the RK4 stability limit for {f:.1f} Hz "
            f"(needs dt < {2.7 / (2 * np.pi * f):.3g} s)"
        )
    if dt * f > 0.1:
        warnings.warn(
            f"dt={dt:.3g} s gives {1 / (dt * f):.1f} steps per period of the highest frequency "
            f"({f:.1f} Hz); use dt <= {0.1 / f:.3g} s for accurate RK4 results",
            TimeStepWarning,
            stacklevel=3,
        )


#: Road beyond each end of approach + span, m (longer than any vehicle, so that no axle
#: reads the levelled road beyond the grid while another is on the span).
ROAD_MARGIN_M = 30.0

_static_cache: dict = {}


def static_stress_history(
    bridge, vehicle: VehicleModel, lateral_y_m: float, dx_m: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Static (crawl-speed, flat-road) stress at every detail versus front-axle position.

    Returns ``x_front`` (n,) and ``stress`` (n, n_details), MPa.
    """
    key = (id(bridge), id(vehicle), round(lateral_y_m, 9), dx_m)
    if key in _static_cache:
        return _static_cache[key]
    xf = np.arange(0.0, bridge.span_m + vehicle.length_m + dx_m, dx_m)
    xw = xf[:, None] - vehicle.wheel_x_m[None, :]
    yw = np.broadcast_to(lateral_y_m + vehicle.wheel_y_m, xw.shape)
    s = bridge.static_stress_mpa(xw, yw, np.broadcast_to(vehicle.static_load, xw.shape))
    if len(_static_cache) > 64:
        _static_cache.clear()
    _static_cache[key] = (xf, s)
    return xf, s


def _as_list(x, n: int, name: str) -> list:
    if isinstance(x, (list, tuple)):
        if len(x) != n:
            raise InputError(f"{name} has {len(x)} entries for {n} crossings")
        return list(x)
    return [x] * n


def simulate_batch(
    bridge,
    vehicles: VehicleModel | Sequence[VehicleModel],
    roads: RoadProfile | Sequence[RoadProfile],
    speeds: float | Sequence[float] | np.ndarray,
    *,
    lane: int | Sequence[int] = 0,
    lateral_offset_m: float | Sequence[float] = 0.0,
    rng: np.random.Generator | Sequence[np.random.Generator] | None = None,
    options: SolverOptions | None = None,
    cycle_options: CycleOptions | None = None,
    keep_modal: bool = False,
    **option_overrides,
) -> list[Crossing]:
    """Integrate many crossings together; returns one :class:`Crossing` each, in order.

    Parameters
    ----------
    bridge : :class:`~physics.GirderBridge` or :class:`~physics.Beam`.
    vehicles, roads, speeds : one per crossing, or one for all (speeds in m/s).
    lane : lane index per crossing (0 = most negative y).
    lateral_offset_m : offset of the vehicle centreline from the lane centre.
    rng : generator(s) for the road phases; default: each profile's own ``seed``.
        A single generator is split into independent children, one per crossing.
    options : :class:`SolverOptions`; keyword overrides (``dt=...``) are applied on top.
    keep_modal : keep the modal coordinates (needed for ``Crossing.displacement``).

    Raises
    ------
    InputError
        For a non-positive or non-finite speed, a bad lane, dt or option.
    """
    from ._kernel import integrate

    opts = options or SolverOptions()
    if option_overrides:
        opts = SolverOptions(**{**opts.__dict__, **option_overrides})
    cyc = cycle_options or CycleOptions()
    sp = np.atleast_1d(np.asarray(speeds, dtype=float))
    n = sp.size
    for s in sp:
        positive("speed", s, "m/s")
    vehs = _as_list(vehicles, n, "vehicles")
    rds = _as_list(roads, n, "roads")
    lanes = _as_list(lane, n, "lane")
    offs = _as_list(lateral_offset_m, n, "lateral_offset_m")
    centres = bridge.lane_centres_m()
    for ln in lanes:
        if not (isinstance(ln, (int, np.integer)) and 0 <= ln < len(centres)):
            raise InputError(f"lane must be an index in [0, {len(centres) - 1}], got {ln!r}")
    if isinstance(rng, np.random.Generator):
        rngs = rng.spawn(n)
    elif rng is None:
        rngs = [np.random.default_rng(r.seed) for r in rds]
    else:
        rngs = _as_list(rng, n, "rng")
    # each crossing gets its own step (from its own vehicle when automatic), so a crossing
    # gives the same numbers alone or in any batch
    dts = np.empty(n)
    for i, v in enumerate(vehs):
        dts[i] = opts.dt if opts.dt is not None else default_dt(bridge, [v], opts.points_per_period)
    checked: set[int] = set()
    for i, v in enumerate(vehs):
        if id(v) not in checked:
            checked.add(id(v))
            _check_dt(float(dts[i]), bridge, [v])
    mm = bridge.modal
    results: list[Crossing | None] = [None] * n
    groups: dict[tuple[int, int], list[int]] = {}
    for i, v in enumerate(vehs):
        groups.setdefault((v.n_dof, v.n_wheels), []).append(i)
    line_cache: dict[float, np.ndarray] = {}
    for idx in groups.values():
        _run_group(
            bridge,
            mm,
            idx,
            vehs,
            rds,
            sp,
            lanes,
            offs,
            centres,
            rngs,
            dts[idx],
            opts,
            cyc,
            keep_modal,
            line_cache,
            results,
            integrate,
        )
    return results  # type: ignore[return-value]


def _run_group(
    bridge,
    mm,
    idx,
    vehs,
    rds,
    sp,
    lanes,
    offs,
    centres,
    rngs,
    dt,
    opts,
    cyc,
    keep_modal,
    line_cache,
    results,
    integrate,
) -> None:
    nb = len(idx)
    v0 = vehs[idx[0]]
    nv, nw, nm, nd = v0.n_dof, v0.n_wheels, mm.n_modes, len(mm.details)
    span = bridge.span_m
    spec = bridge.spec
    x0 = np.full(nb, -opts.approach_m)
    durations = np.array(
        [(opts.approach_m + span + vehs[i].length_m) / sp[i] + opts.tail_s for i in idx]
    )
    n_steps = np.ceil(durations / dt - 1e-9).astype(np.int64)
    rec = int(opts.record_every)
    n_rec = int(n_steps.max()) // rec + 1
    lines = np.empty((nb, nw, 3, spec.n_nodes, nm + nd))
    kt, ct, ps, wx = (np.empty((nb, nw)) for _ in range(4))
    track = np.empty((nb, nw), np.int64)
    minv_k = np.empty((nb, nv, nv))
    minv_c = np.empty((nb, nv, nv))
    minv_tt = np.empty((nb, nv, nw))
    tmap = np.empty((nb, nw, nv))
    y0 = np.zeros((nb, 2 * nm + 2 * nv))
    lat = np.empty(nb)
    reals = []
    for k, i in enumerate(idx):
        v = vehs[i]
        lat[k] = centres[lanes[i]] + float(offs[i])
        for w in range(nw):
            y = round(float(lat[k] + v.wheel_y_m[w]), 12)
            if y not in line_cache:
                line_cache[y] = bridge.wheel_line(y)
            lines[k, w] = line_cache[y]
        kt[k], ct[k], ps[k], wx[k], track[k] = (
            v.tyre_stiffness,
            v.tyre_damping,
            v.static_load,
            v.wheel_x_m,
            v.wheel_track,
        )
        if nv:
            minv = np.linalg.inv(v.mass)
            minv_k[k], minv_c[k] = minv @ v.stiffness, minv @ v.damping
            minv_tt[k] = minv @ v.wheel_map.T
            tmap[k] = v.wheel_map
        # The road extent depends only on the approach, the span and (for very long
        # vehicles) the vehicle, never on the speed or the batch: one seed, one road.
        margin = max(ROAD_MARGIN_M, v.length_m + 5.0)
        x_lo = -opts.approach_m - margin
        real = rds[i].realise(
            x_lo, opts.approach_m + span + 2 * margin, dx_m=opts.road_dx_m, rng=rngs[i]
        )
        reals.append(real)
        if nv:
            r_start = np.array(
                [
                    np.interp(x0[k] - v.wheel_x_m[w], real.x_m, real.r[v.wheel_track[w]])
                    for w in range(nw)
                ]
            )
            y0[k, 2 * nm : 2 * nm + nv] = v.equilibrium_on(r_start)
    n_grid = max(r.x_m.size for r in reals)
    rg = np.empty((nb, 2, n_grid))
    drg = np.zeros((nb, 2, n_grid))
    for k, real in enumerate(reals):
        m_k = real.x_m.size
        rg[k, :, :m_k], drg[k, :, :m_k] = real.r, real.dr
        rg[k, :, m_k:] = real.r[:, -1:]  # beyond its own end a road stays level
    gx0 = np.array([r.x_m[0] for r in reals])
    out_s = np.zeros((nb, n_rec, nd))
    out_f = np.zeros((nb, n_rec, nw))
    out_q = np.zeros((nb, n_rec, nm)) if keep_modal else np.zeros((0, 0, 0))
    integrate(
        np.ascontiguousarray(dt, dtype=float),
        n_steps,
        rec,
        mm.omega,
        mm.zeta,
        lines,
        spec.element_length_m,
        float(span),
        spec.n_elements,
        mm.stress_modal_mpa,
        minv_k,
        minv_c,
        minv_tt,
        tmap,
        kt,
        ct,
        ps,
        wx,
        track,
        sp[idx],
        x0,
        y0,
        rg,
        drg,
        gx0,
        float(opts.road_dx_m),
        out_s,
        out_f,
        out_q,
    )
    names = tuple(d.name for d in mm.details)
    for k, i in enumerate(idx):
        m = int(n_steps[k]) // rec + 1
        t = np.arange(m) * dt[k] * rec
        _, s_static = static_stress_history(bridge, vehs[i], float(lat[k]))
        results[i] = Crossing(
            time=t,
            stress=out_s[k, :m].copy(),
            tyre_force=out_f[k, :m].copy(),
            front_axle_x=x0[k] + sp[i] * t,
            static_peak_stress=s_static.max(axis=0),
            speed_mps=float(sp[i]),
            vehicle_name=vehs[i].name,
            phi_n0=float(rds[i].phi_n0),
            lateral_y_m=float(lat[k]),
            cycle_options=cyc,
            modal=out_q[k, :m].copy() if keep_modal else None,
            detail_names=names,
            _bridge=bridge,
            _vehicle=vehs[i],
        )


def simulate(
    bridge,
    vehicle: VehicleModel,
    road: RoadProfile,
    speed: float,
    *,
    dt: float | None = None,
    rng: np.random.Generator | None = None,
    lane: int = 0,
    lateral_offset_m: float = 0.0,
    options: SolverOptions | None = None,
    cycle_options: CycleOptions | None = None,
    keep_modal: bool = False,
    **option_overrides,
) -> Crossing:
    """One crossing (a batch of one); see :func:`simulate_batch` for the parameters."""
    if dt is not None:
        option_overrides["dt"] = dt
    return simulate_batch(
        bridge,
        [vehicle],
        [road],
        [speed],
        lane=lane,
        lateral_offset_m=lateral_offset_m,
        rng=None if rng is None else [rng],
        options=options,
        cycle_options=cycle_options,
        keep_modal=keep_modal,
        **option_overrides,
    )[0]
