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

from ..errors import InputError, LiftOffWarning, TimeStepWarning
from ..fatigue.cycles import CycleOptions
from ..road import RoadProfile, realise_batch
from ..validation import (
    check_memory,
    finite,
    format_bytes,
    index,
    non_negative,
    positive,
    real_array,
)
from ..vehicles import VehicleModel
from .crossing import Crossing

__all__ = [
    "SolverOptions",
    "simulate",
    "simulate_batch",
    "default_dt",
    "static_stress_history",
    "PreparedBatch",
    "prepare_batch",
    "check_history_memory",
    "run_group",
    "GroupResult",
    "LIFT_OFF_WARN_FRACTION",
    "interrupt_kernels",
    "clear_kernel_interrupt",
]

log = logging.getLogger(__name__)

#: Read by the compiled kernel every few steps (``_kernel.ABORT_EVERY``); see interrupt_kernels.
_KERNEL_ABORT = np.zeros(1, np.int64)


def interrupt_kernels() -> None:
    """Stop the running kernel calls (any thread may call this, e.g. a Ctrl-C watchdog).

    The compiled kernel releases the GIL, so Python's own SIGINT handler waits
    until it returns; with this flag set it returns within a few dozen steps and
    :func:`run_group` raises KeyboardInterrupt instead of returning a partial
    result. Every later call raises at once until :func:`clear_kernel_interrupt`.
    """
    _KERNEL_ABORT[0] = 1


def clear_kernel_interrupt() -> None:
    """Let kernel calls run again after :func:`interrupt_kernels`."""
    _KERNEL_ABORT[0] = 0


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
    backend : ``"numba"`` (the compiled CPU kernel), ``"torch"`` (the same equations
        vectorised in torch, on ``device``) or ``"auto"`` (torch on CUDA when a GPU is
        present, else numba).
    device : torch device for the torch backend (default: CUDA if available, else CPU).
    """

    dt: float | None = None
    points_per_period: float = 20.0
    approach_m: float = 50.0
    tail_s: float = 0.5
    road_dx_m: float = 0.02
    record_every: int = 1
    backend: str = "auto"
    device: str | None = None

    def __post_init__(self) -> None:
        if self.backend not in ("auto", "numba", "torch"):
            raise InputError(f"backend must be 'auto', 'numba' or 'torch', got {self.backend!r}")
        if self.dt is not None:
            positive("dt", self.dt, "s")
        positive("points_per_period", self.points_per_period)
        non_negative("approach_m", self.approach_m, "m")
        non_negative("tail_s", self.tail_s, "s")
        positive("road_dx_m", self.road_dx_m, "m")
        if self.device is not None and not isinstance(self.device, str):
            raise InputError(f"device must be a string such as 'cuda', got {self.device!r}")
        if isinstance(self.record_every, bool) or not isinstance(
            self.record_every, (int, np.integer)
        ):
            raise InputError(f"record_every must be an integer, got {self.record_every!r}")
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


def static_stress_history(
    bridge, vehicle: VehicleModel, lateral_y_m: float, dx_m: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Static (crawl-speed, flat-road) stress at every detail versus front-axle position.

    Returns ``x_front`` (n,) and ``stress`` (n, n_details), MPa. Cached on the bridge
    object; entries hold their vehicle, so a recycled ``id`` can never alias.
    """
    cache = bridge.__dict__.setdefault("_static_history_cache", {})
    key = (id(vehicle), round(lateral_y_m, 9), dx_m)
    hit = cache.get(key)
    if hit is not None and hit[0] is vehicle:
        return hit[1], hit[2]
    xf = np.arange(0.0, bridge.span_m + vehicle.length_m + dx_m, dx_m)
    xw = xf[:, None] - vehicle.wheel_x_m[None, :]
    yw = np.broadcast_to(lateral_y_m + vehicle.wheel_y_m, xw.shape)
    s = bridge.static_stress_mpa(xw, yw, np.broadcast_to(vehicle.static_load, xw.shape))
    if len(cache) > 64:
        cache.clear()
    cache[key] = (vehicle, xf, s)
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
    keep_forces: bool = True,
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
    keep_forces : keep the tyre-force histories (their minimum is always kept).

    Raises
    ------
    InputError
        For a non-positive or non-finite speed, a bad lane, dt or option.
    """
    cyc = cycle_options or CycleOptions()
    prep = prepare_batch(
        bridge, vehicles, roads, speeds, lane, lateral_offset_m, rng, options, option_overrides
    )
    nm, nd = bridge.modal.n_modes, len(bridge.modal.details)
    nw = max(v.n_wheels for v in prep.vehicles)
    check_history_memory(prep, bridge, prep.n, nd + nw * keep_forces + nm * keep_modal + 2)
    results: list[Crossing | None] = [None] * prep.n
    names = tuple(d.name for d in bridge.modal.details)
    for idx in prep.groups():
        g = run_group(bridge, prep, idx, keep_modal=keep_modal, keep_forces=keep_forces)
        for k, i in enumerate(idx):
            m = int(g.lengths()[k])
            t = np.arange(m) * g.dt[k] * g.record_every
            results[i] = Crossing(
                time=t,
                stress=g.stress[k, :m].copy(),
                tyre_force=g.force[k, :m].copy() if keep_forces else None,
                front_axle_x=g.x0[k] + prep.speeds[i] * t,
                static_peak_stress=g.static_peak[k],
                speed_mps=float(prep.speeds[i]),
                vehicle_name=prep.vehicles[i].name,
                phi_n0=float(prep.roads[i].phi_n0),
                lateral_y_m=float(g.lateral_y[k]),
                cycle_options=cyc,
                min_tyre_force_n=float(g.min_force[k]),
                modal=g.modal[k, :m].copy() if keep_modal else None,
                detail_names=names,
                _bridge=bridge,
                _vehicle=prep.vehicles[i],
            )
    if keep_forces:
        _warn_lift_off(results, bridge.span_m)
    return results  # type: ignore[return-value]


#: Share of the time on the span with a tyre in the air above which a crossing is flagged.
LIFT_OFF_WARN_FRACTION = 0.3


def _warn_lift_off(results: list, span_m: float) -> None:
    """Warn when tyres are airborne for a large share of the time a vehicle is on the span."""
    worst, n_bad = 0.0, 0
    for c in results:
        on = (c.front_axle_x >= 0.0) & (c.front_axle_x <= span_m)
        if not on.any() or c.tyre_force.shape[1] == 0:
            continue
        frac = float(np.mean(c.tyre_force[on].min(axis=1) <= 0.0))
        if frac > LIFT_OFF_WARN_FRACTION:
            n_bad += 1
            worst = max(worst, frac)
    if n_bad:
        warnings.warn(
            f"{n_bad} of {len(results)} crossing(s) had a tyre off the road for up to "
            f"{worst:.0%} of the time on the span (point contact, no landing impact): their "
            "stresses are not to be trusted; check the road roughness and bump height",
            LiftOffWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class PreparedBatch:
    """Validated, per-crossing inputs of a batch (from :func:`prepare_batch`).

    ``line_cache`` maps a wheel line's y (m) to its element blocks, shared by the groups.
    ``rngs[i]`` is the generator of road i's phases; ``None`` stands for
    ``default_rng(roads[i].seed)``, made when the road is drawn.
    """

    n: int
    speeds: np.ndarray
    vehicles: list
    roads: list
    lanes: list
    offsets: list
    centres: np.ndarray
    rngs: list
    dts: np.ndarray
    opts: SolverOptions
    line_cache: dict
    n_steps: np.ndarray

    def groups(self) -> list[list[int]]:
        """Crossings whose vehicles share DOF and wheel counts run in one kernel call."""
        out: dict[tuple[int, int], list[int]] = {}
        for i, v in enumerate(self.vehicles):
            out.setdefault((v.n_dof, v.n_wheels), []).append(i)
        return list(out.values())


#: Fastest vehicle with a suspension accepted, m/s (360 km/h: beyond any road vehicle). A
#: moving force (no DOFs) may go faster, for moving-load benchmarks near critical speed.
MAX_VEHICLE_SPEED_MPS = 100.0

#: Most RK4 steps one crossing may take (a default crossing takes a few thousand; 2e6 steps
#: is a truck at about 0.01 m/s, some 15 s of compiled work and ~150 MB of histories).
MAX_STEPS = 2_000_000


def _check_kinds(bridge, vehs: list, rds: list) -> None:
    """Refuse arguments of the wrong kind (e.g. swapped), naming the argument."""
    if not (hasattr(bridge, "modal") and hasattr(bridge, "lane_centres_m")):
        raise InputError(
            f"bridge must be a physics.GirderBridge or physics.Beam, got {type(bridge).__name__} "
            "(the arguments are bridge, vehicle, road, speed)"
        )
    for v in vehs:
        if not isinstance(v, VehicleModel):
            raise InputError(
                f"vehicle must be a physics vehicle model (e.g. physics.HS20Truck()), "
                f"got {type(v).__name__}"
            )
    for r in rds:
        if not isinstance(r, RoadProfile):
            raise InputError(f"road must be a physics.RoadProfile, got {type(r).__name__}")


def _rngs(rng, rds: list, n: int) -> list:
    if isinstance(rng, np.random.Generator):
        return rng.spawn(n)
    if rng is None:  # default_rng(road.seed), made as the road is drawn (realise_batch)
        return [None] * n
    if not isinstance(rng, (list, tuple)):
        raise InputError(
            f"rng must be a numpy Generator, a list of them or None, got {type(rng).__name__} "
            "(for a seed use np.random.default_rng(seed))"
        )
    out = _as_list(rng, n, "rng")
    for g in out:
        if not isinstance(g, np.random.Generator):
            raise InputError(f"rng entries must be numpy Generators, got {type(g).__name__}")
    return out


def _check_geometry(bridge, vehs, lats, sp, dts, opts) -> np.ndarray:
    """Wheels on the deck, a step shorter than an element, a static stress to compare with.

    Returns the number of RK4 steps of each crossing. The checks run on whole arrays;
    if any crossing fails one, :func:`_check_each` finds and names the first.
    """
    half = getattr(bridge, "width_m", None)
    le = float(bridge.spec.element_length_m)
    n = len(vehs)
    uniq: dict[int, VehicleModel] = {}
    for v in vehs:
        uniq.setdefault(id(v), v)
    of = {key: j for j, key in enumerate(uniq)}
    which = np.array([of[id(v)] for v in vehs], np.int64)
    length = np.array([v.length_m for v in uniq.values()])[which]
    has_dof = np.array([bool(v.n_dof) for v in uniq.values()])[which]
    lat = np.asarray(lats, float)
    ok = np.ones(n, bool)
    if half is not None:
        lo = np.array([np.min(np.asarray(v.wheel_y_m, float)) for v in uniq.values()])[which]
        hi = np.array([np.max(np.asarray(v.wheel_y_m, float)) for v in uniq.values()])[which]
        ok &= (np.abs(lat + lo) <= half / 2 + 1e-9) & (np.abs(lat + hi) <= half / 2 + 1e-9)
    ok &= ~has_dof | (sp <= MAX_VEHICLE_SPEED_MPS)
    ok &= sp * dts <= le
    with np.errstate(over="ignore", invalid="ignore"):  # _check_each names such a value
        dur = (opts.approach_m + bridge.span_m + length) / sp + opts.tail_s
        n_steps = np.minimum(np.ceil(dur / dts - 1e-9), 2.0**62).astype(np.int64)
    ok &= n_steps <= MAX_STEPS
    if not ok.all():
        return _check_each(bridge, vehs, lats, sp, dts, opts)
    seen: set = set()
    for i, v in enumerate(vehs):
        key = (id(v), round(float(lats[i]), 9))
        if key not in seen:
            seen.add(key)
            _check_static(bridge, v, float(lats[i]))
    return n_steps


def _check_static(bridge, v: VehicleModel, lat: float) -> None:
    st = static_stress_history(bridge, v, lat)[1].max(axis=0)
    if st[0] <= 1e-6:
        name = bridge.modal.details[0].name
        raise InputError(
            f"{v.name} at lateral position {lat:g} m gives no static tension at "
            f"detail {name!r} (static peak {st[0]:.3g} MPa): S_re and DAF would be "
            "meaningless; check the span, the detail and the lane"
        )


def _check_each(bridge, vehs, lats, sp, dts, opts) -> np.ndarray:
    """:func:`_check_geometry` a crossing at a time: raises for the first bad one."""
    half = getattr(bridge, "width_m", None)
    le = float(bridge.spec.element_length_m)
    n_steps = np.empty(len(vehs), np.int64)
    seen: set = set()
    for i, v in enumerate(vehs):
        y = lats[i] + np.asarray(v.wheel_y_m, float)
        if half is not None and np.any(np.abs(y) > half / 2 + 1e-9):
            raise InputError(
                f"lateral position {lats[i]:g} m (lane centre + lateral_offset_m) puts wheels "
                f"at y = {y.min():g}..{y.max():g} m, off the {half:g} m wide deck "
                f"(|y| <= {half / 2:g} m)"
            )
        if v.n_dof and sp[i] > MAX_VEHICLE_SPEED_MPS:
            raise InputError(
                f"speed {sp[i]:g} m/s is beyond any road vehicle (at most "
                f"{MAX_VEHICLE_SPEED_MPS:g} m/s for {v.name})"
            )
        step = sp[i] * dts[i]
        if step > le:
            raise InputError(
                f"speed {sp[i]:g} m/s with dt {dts[i]:.3g} s moves {step:.3g} m per step, more "
                f"than an element ({le:.3g} m): the wheels would skip the span; lower the speed "
                "or dt"
            )
        dur = (opts.approach_m + bridge.span_m + v.length_m) / sp[i] + opts.tail_s
        n_steps[i] = int(min(np.ceil(dur / dts[i] - 1e-9), 2**62))
        if n_steps[i] > MAX_STEPS:
            raise InputError(
                f"speed {sp[i]:g} m/s with dt {dts[i]:.3g} s needs {n_steps[i]:.3g} RK4 steps "
                f"for one crossing (at most {MAX_STEPS:.0e}; about "
                f"{format_bytes(n_steps[i] * 8.0 * (v.n_wheels + 4))} of histories); raise the "
                "speed or dt"
            )
        key = (id(v), round(float(lats[i]), 9))
        if key not in seen:
            seen.add(key)
            _check_static(bridge, v, float(lats[i]))
    return n_steps


def check_history_memory(prep: PreparedBatch, bridge, n_at_once: int, per_step: int) -> None:
    """Refuse histories that cannot fit: ``n_at_once`` crossings of ``per_step`` values a step."""
    rec = int(prep.opts.record_every)
    longest = np.sort(prep.n_steps // rec + 1)[::-1][: max(1, int(n_at_once))]
    check_memory(
        f"integrating {min(n_at_once, prep.n)} crossing(s) of up to {int(longest[0]):,} steps",
        float(longest.sum()) * per_step * 8 * 2,
        "raise the speed, dt or record_every, or lower the batch / chunk size",
    )


def prepare_batch(
    bridge, vehicles, roads, speeds, lane, lateral_offset_m, rng, options, option_overrides
) -> PreparedBatch:
    """Check a batch's inputs (naming any bad value) and expand them to one per crossing.

    The arguments are those of :func:`simulate_batch`, ``option_overrides`` as a dict.
    """
    if options is not None and not isinstance(options, SolverOptions):
        raise InputError(f"options must be a SolverOptions, got {type(options).__name__}")
    opts = options or SolverOptions()
    if option_overrides:
        unknown = sorted(set(option_overrides) - set(opts.__dict__))
        if unknown:
            raise InputError(
                f"unknown solver option(s) {unknown}; allowed: {sorted(opts.__dict__)}"
            )
        opts = SolverOptions(**{**opts.__dict__, **option_overrides})
    if opts.backend == "torch":
        _check_device(opts.device)
    sp = real_array("speed", speeds)
    n = sp.size
    if n == 0:
        raise InputError("speed must hold at least one speed, got an empty array")
    if not np.all(np.isfinite(sp) & (sp > 0)):
        for s in sp:
            positive("speed", s, "m/s")
    vehs = _as_list(vehicles, n, "vehicles")
    rds = _as_list(roads, n, "roads")
    _check_kinds(bridge, vehs, rds)
    lanes = _as_list(lane, n, "lane")
    offs = [
        finite("lateral_offset_m", o) for o in _as_list(lateral_offset_m, n, "lateral_offset_m")
    ]
    centres = bridge.lane_centres_m()
    for ln in lanes:
        index("lane", ln, len(centres))
    rngs = _rngs(rng, rds, n)
    # each crossing gets its own step (from its own vehicle when automatic), so a crossing
    # gives the same numbers alone or in any batch
    dts = np.empty(n)
    checked: dict[int, float] = {}
    with warnings.catch_warnings(record=True) as coarse:  # warn only if nothing is refused
        warnings.simplefilter("always", TimeStepWarning)
        for i, v in enumerate(vehs):
            if id(v) not in checked:
                d = (
                    opts.dt
                    if opts.dt is not None
                    else default_dt(bridge, [v], opts.points_per_period)
                )
                _check_dt(float(d), bridge, [v])
                checked[id(v)] = d
            dts[i] = checked[id(v)]
    lats = [float(centres[lanes[i]]) + offs[i] for i in range(n)]
    n_steps = _check_geometry(bridge, vehs, lats, sp, dts, opts)
    for w in coarse:
        warnings.warn(w.message, w.category, stacklevel=4)
    return PreparedBatch(n, sp, vehs, rds, lanes, offs, centres, rngs, dts, opts, {}, n_steps)


def _integrator(opts: SolverOptions):
    """The integration routine the options ask for (see ``SolverOptions.backend``)."""
    import os

    backend = opts.backend
    if backend == "auto":
        backend = "numba"
        if os.path.exists("/dev/nvidiactl"):  # only then is importing torch worth it
            import torch

            if torch.cuda.is_available():
                backend = "torch"
    if backend == "numba":
        from ._kernel import integrate

        return integrate
    from functools import partial

    from ._torch_kernel import integrate_torch

    _check_device(opts.device)
    return partial(integrate_torch, device=opts.device)


def _check_device(device: str | None) -> None:
    """A torch device that exists here, or an InputError naming it."""
    if device is None:
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise InputError(f"device {device!r} is not a torch device (e.g. 'cpu', 'cuda')") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device {device!r}: torch sees no CUDA GPU here; use device='cpu'")
    if dev.type not in ("cpu", "cuda"):
        raise InputError(f"device {device!r}: only 'cpu' and 'cuda' devices are supported")


def _vehicle_arrays(v: VehicleModel, cache: dict) -> tuple:
    key = id(v)
    if key not in cache:
        if v.n_dof:
            minv = np.linalg.inv(v.mass)
            cache[key] = (minv @ v.stiffness, minv @ v.damping, minv @ v.wheel_map.T)
        else:
            cache[key] = (np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, v.n_wheels)))
    return cache[key]


def run_group(
    bridge, prep: PreparedBatch, idx: list[int], *, keep_modal: bool, keep_forces: bool
) -> GroupResult:
    """Integrate the crossings ``idx`` of ``prep`` (one DOF and wheel count) in one kernel call.

    Parameters
    ----------
    bridge : the bridge ``prep`` was prepared for.
    prep : from :func:`prepare_batch`.
    idx : crossing indices of one of ``prep.groups()`` (or a chunk of one).
    keep_modal, keep_forces : record the modal coordinates / tyre forces too.
    """
    integrate = _integrator(prep.opts)
    mm, opts = bridge.modal, prep.opts
    nb, nm, nd = len(idx), mm.n_modes, len(mm.details)
    nw = prep.vehicles[idx[0]].n_wheels
    dt = prep.dts[idx]
    x0 = np.full(nb, -opts.approach_m)
    n_steps = _group_steps(bridge, prep, idx, dt)
    rec = int(opts.record_every)
    n_rec = int(n_steps.max()) // rec + 1
    lat = np.array([prep.centres[prep.lanes[i]] + float(prep.offsets[i]) for i in idx])
    line_of, blocks = _wheel_line_blocks(bridge, prep, idx, lat)
    veh = _vehicle_block(prep, idx)
    rg, drg, gx0, y0 = _road_block(bridge, prep, idx, x0)
    out_s = np.zeros((nb, n_rec, nd))
    out_f = np.zeros((nb, n_rec, nw)) if keep_forces else np.zeros((0, 0, 0))
    out_q = np.zeros((nb, n_rec, nm)) if keep_modal else np.zeros((0, 0, 0))
    out_min = np.zeros(nb)
    integrate(
        np.ascontiguousarray(dt, dtype=float),
        n_steps,
        rec,
        mm.omega,
        mm.zeta,
        blocks,
        line_of,
        bridge.spec.element_length_m,
        float(bridge.span_m),
        mm.stress_modal_mpa,
        *veh,
        prep.speeds[idx],
        x0,
        y0,
        rg,
        drg,
        gx0,
        float(opts.road_dx_m),
        out_s,
        out_f,
        out_q,
        out_min,
        _KERNEL_ABORT,
    )
    if _KERNEL_ABORT[0]:  # the outputs are incomplete: never hand them on
        raise KeyboardInterrupt("physics kernel interrupted")
    peaks: dict[tuple[int, float], np.ndarray] = {}  # one per vehicle and lateral position
    statics = np.empty((nb, nd))
    for k, i in enumerate(idx):
        v, y = prep.vehicles[i], float(lat[k])
        if (id(v), y) not in peaks:
            peaks[id(v), y] = static_stress_history(bridge, v, y)[1].max(axis=0)
        statics[k] = peaks[id(v), y]
    return GroupResult(idx, dt, n_steps, rec, x0, lat, out_s, out_f, out_q, out_min, statics)


def _group_steps(bridge, prep: PreparedBatch, idx: list[int], dt: np.ndarray) -> np.ndarray:
    """RK4 steps of each crossing: approach, span and vehicle length at its speed, plus the tail.

    Counted once by :func:`prepare_batch` (``prep.n_steps``).
    """
    return np.ascontiguousarray(prep.n_steps[np.asarray(idx, dtype=np.int64)], dtype=np.int64)


def _wheel_line_blocks(
    bridge, prep: PreparedBatch, idx: list[int], lat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each wheel's line index and the element blocks of the batch's distinct wheel lines.

    Returns ``line_of`` (nb, n_wheels), an index into ``blocks`` (n_lines, n_elements, 6,
    modes + details); the crossings of a batch on the same lane and offset share their
    lines, so a DOE batch holds a few lines, not a copy per crossing. The blocks of a line
    are computed once per batch (``prep.line_cache``).
    """
    from ._kernel import element_blocks

    nw = prep.vehicles[idx[0]].n_wheels
    line_of = np.empty((len(idx), nw), np.int64)
    # crossings of one vehicle at one lateral position share their lines: found once
    ys: dict[float, int] = {}
    rows: dict[tuple[int, float], np.ndarray] = {}
    for k, i in enumerate(idx):
        v = prep.vehicles[i]
        key = (id(v), float(lat[k]))
        row = rows.get(key)
        if row is None:
            row = rows[key] = np.empty(nw, np.int64)
            for w in range(nw):
                y = round(float(lat[k] + v.wheel_y_m[w]), 12)
                j = ys.get(y)
                if j is None:
                    j = ys[y] = len(ys)
                    if y not in prep.line_cache:
                        prep.line_cache[y] = element_blocks(bridge.wheel_line(y))
                row[w] = j
        line_of[k] = row
    blocks = np.stack([prep.line_cache[y] for y in ys])
    return line_of, blocks


def _vehicle_block(prep: PreparedBatch, idx: list[int]) -> tuple[np.ndarray, ...]:
    """The vehicles' arrays in the kernel's order: M^-1 K, M^-1 C, M^-1 T^T, T, tyre k, c, load,
    wheel x and track, each stacked over the crossings."""
    v0 = prep.vehicles[idx[0]]
    nb, nv, nw = len(idx), v0.n_dof, v0.n_wheels
    kt, ct, ps, wx = (np.empty((nb, nw)) for _ in range(4))
    track = np.empty((nb, nw), np.int64)
    minv_k = np.empty((nb, nv, nv))
    minv_c = np.empty((nb, nv, nv))
    minv_tt = np.empty((nb, nv, nw))
    tmap = np.empty((nb, nw, nv))
    cache: dict = {}
    for k, i in enumerate(idx):
        v = prep.vehicles[i]
        kt[k], ct[k], ps[k], wx[k], track[k] = (
            v.tyre_stiffness,
            v.tyre_damping,
            v.static_load,
            v.wheel_x_m,
            v.wheel_track,
        )
        minv_k[k], minv_c[k], minv_tt[k] = _vehicle_arrays(v, cache)
        tmap[k] = v.wheel_map
    return minv_k, minv_c, minv_tt, tmap, kt, ct, ps, wx, track


def _road_block(
    bridge, prep: PreparedBatch, idx: list[int], x0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each crossing's road (two tracks) on one grid, and the vehicles' initial states.

    Returns ``rg, drg`` (nb, 2, n_grid) elevation and slope, ``gx0`` (nb,) each grid's start
    and ``y0`` (nb, 2 modes + 2 DOF): bridge at rest, each vehicle in equilibrium on its road.
    """
    opts, span = prep.opts, bridge.span_m
    nm = bridge.modal.n_modes
    v0 = prep.vehicles[idx[0]]
    nb, nv = len(idx), v0.n_dof
    lengths: dict[int, float] = {}
    for i in idx:
        v = prep.vehicles[i]
        if id(v) not in lengths:
            lengths[id(v)] = v.length_m
    margins = [max(ROAD_MARGIN_M, lengths[id(prep.vehicles[i])] + 5.0) for i in idx]
    n_grid = max(
        int(np.ceil((opts.approach_m + span + 2 * mg) / opts.road_dx_m)) + 2 for mg in margins
    )
    rg = np.empty((nb, 2, n_grid))
    drg = np.empty((nb, 2, n_grid))
    gx0 = np.empty(nb)
    y0 = np.zeros((nb, 2 * nm + 2 * nv))
    # runs of consecutive crossings with the same margin, in crossing order: a generator
    # shared by several roads then feeds them in the order it always has
    runs: list[tuple[float, list[int]]] = []
    for k, mg in enumerate(margins):
        if runs and runs[-1][0] == mg:
            runs[-1][1].append(k)
        else:
            runs.append((mg, [k]))
    for mg, ks in runs:
        # The road extent depends only on the approach, the span and (for very long
        # vehicles) the vehicle, never on the speed or the batch: one seed, one road.
        whole = len(ks) == nb
        x, r, dr = realise_batch(
            [prep.roads[idx[k]] for k in ks],
            [prep.rngs[idx[k]] for k in ks],
            -opts.approach_m - mg,
            opts.approach_m + span + 2 * mg,
            dx_m=opts.road_dx_m,
            out_r=rg if whole else None,
            out_dr=drg if whole else None,
        )
        m_k = x.size
        if not whole:
            rg[ks, :, :m_k], drg[ks, :, :m_k] = r, dr
        rg[ks, :, m_k:] = r[:, :, -1:]  # beyond its own end a road stays level
        drg[ks, :, m_k:] = 0.0
        gx0[ks] = x[0]
        if nv:
            y0[ks, 2 * nm : 2 * nm + nv] = _start_equilibria(
                prep, [idx[k] for k in ks], x, r, x0[ks]
            )
    return rg, drg, gx0, y0


def _start_equilibria(
    prep: PreparedBatch, idx: list[int], x: np.ndarray, r: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """Vehicle DOFs (len(idx), n_dof) at rest on each road ``r`` (len(idx), 2, len(x)) at ``x0``.

    The road under each wheel comes from np.interp point by point (one call a track), the
    right-hand side is ``VehicleModel.equilibrium_rhs``, a crossing at a time; the
    rigid-ground stiffness is formed once per vehicle and the solves run as one stacked call
    (LAPACK gesv on each, the same numbers as ``equilibrium_on`` one by one).
    """
    v0 = prep.vehicles[idx[0]]
    rhs = np.empty((len(idx), v0.n_dof))
    stiff = np.empty((len(idx), v0.n_dof, v0.n_dof))
    per_vehicle: dict[int, np.ndarray] = {}
    wheels: dict[tuple[int, float], list] = {}  # the wheels' start points, by track
    for k, i in enumerate(idx):
        v = prep.vehicles[i]
        if id(v) not in per_vehicle:
            per_vehicle[id(v)] = v.rigid_ground_stiffness()
        key = (id(v), float(x0[k]))
        if key not in wheels:
            xs = x0[k] - v.wheel_x_m
            wheels[key] = [(t, on, xs[on]) for t in (0, 1) if (on := v.wheel_track == t).any()]
        r_start = np.empty(v.n_wheels)
        for trk, on, xs_on in wheels[key]:
            r_start[on] = np.interp(xs_on, x, r[k, trk])
        rhs[k] = v.equilibrium_rhs(r_start)
        stiff[k] = per_vehicle[id(v)]
    return np.linalg.solve(stiff, rhs[:, :, None])[:, :, 0]


@dataclass(frozen=True)
class GroupResult:
    """Recorded histories of one group of crossings (from :func:`run_group`), padded to the longest."""

    idx: list[int]
    dt: np.ndarray
    n_steps: np.ndarray
    record_every: int
    x0: np.ndarray
    lateral_y: np.ndarray
    stress: np.ndarray
    force: np.ndarray
    modal: np.ndarray
    min_force: np.ndarray
    static_peak: np.ndarray

    def lengths(self) -> np.ndarray:
        return (self.n_steps // self.record_every + 1).astype(np.int64)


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
    keep_forces: bool = True,
    **option_overrides,
) -> Crossing:
    """One crossing (a batch of one); see :func:`simulate_batch` for the parameters."""
    finite("speed", speed)  # one number (not a list), named before it is wrapped in one
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise InputError(
            f"rng must be a numpy Generator or None, got {type(rng).__name__} "
            "(for a seed use np.random.default_rng(seed))"
        )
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
        keep_forces=keep_forces,
        **option_overrides,
    )[0]
