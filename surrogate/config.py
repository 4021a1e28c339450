"""The ``[doe]`` section of a scenario: the design of experiments over the physics.

Bounds default to what the scenario implies: speeds from ``[traffic.speed]``,
vehicle types from ``[traffic.mix]``, the corrosion penetration from zero to
twice the mean C(t) at the end of the service life, phi(n0) over the good to
poor classes. ``edge_weight`` (with ``edge_shape``) draws chosen continuous inputs
denser toward the ends of their ranges (:class:`surrogate.design.EdgeDensity`); the
fresh validation DOE of ``[surrogate]`` stays uniform over the same box.
``antithetic_below_phi_n0`` adds, for every design point smoother than it, an
antithetic partner run of each replicate (the same seed, the negated road: see
:meth:`surrogate.design.DesignSpace.design`); the validation DOE has none.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from physics.errors import ConfigError, InputError
from physics.validation import NUMBER, check_memory, check_table, config_call

from .design import EdgeDensity

#: Bytes one design run holds at once (design and store frames, its key and results), an upper bound.
DESIGN_RUN_BYTES = 2048

#: The continuous design inputs, optional ones included: those an edge density may apply to
#: (``surrogate.model.CONTINUOUS_INPUTS`` plus ``OPTIONAL_INPUTS``; not imported from there,
#: which would load torch).
_EDGE_INPUTS = (
    "speed_mps",
    "log_phi_n0",
    "penetration_um",
    "bump_height_m",
    "lateral_offset_m",
)

__all__ = ["DoeConfig"]


@dataclass(frozen=True)
class DoeConfig:
    """Design-of-experiments settings.

    Attributes
    ----------
    n_points, replicates : design points and road-phase replicates at each.
    method : ``"sobol"`` (scrambled, the default) or ``"lhs"``.
    seed : seed of the design and of the replicate seeds.
    speed_range_mps, phi_n0_range, penetration_range_um : bounds (None: from the scenario).
    corrosion_levels : the penetration coordinate snaps to this many equally spaced levels
        (0: continuous); section loss changes the response little and smoothly, and each
        level costs one modal model.
    bump_range_m, lateral_offset_range_m : optional inputs (None: not varied).
    lanes : lanes the DOE varies as a categorical input (None: every lane of the bridge;
        both lanes carry trucks and the detail sees very different stresses from each).
    chunk_size : crossings per physics call in a worker.
    edge_weight : ``(input, w)`` pairs (a mapping is accepted): the training design draws
        that continuous input from ``(1 - w) U + w Beta(a, a)`` over its range, denser
        toward both ends (:class:`surrogate.design.EdgeDensity`); empty (the default):
        uniform. The penetration's ``corrosion_levels`` snapping applies after it.
    edge_shape : a in (0, 1) of that Beta(a, a) (0.5: the arcsine law).
    antithetic_below_phi_n0 : phi(n0) threshold, m³/cycle (None, the default: off). Each
        design point whose phi(n0) lies below it gets, for each replicate r, a partner run
        (replicate r, ``antithetic`` 1) on the antithetic road of r's seed (the same random profile
        negated, :class:`physics.road.RoadProfile`). On smooth roads the response is
        nearly linear in the road, so the pair's ln D_p deviations are strongly negatively
        correlated (about -0.95 below ln phi(n0) = -13 at lane 0, -0.6 at -12..-11; positive
        on rough roads, where the tyres lift off): a partner is worth several independent
        runs there.
    """

    n_points: int = 256
    replicates: int = 4
    method: Literal["sobol", "lhs"] = "sobol"
    seed: int = 2014
    speed_range_mps: tuple[float, float] | None = None
    phi_n0_range: tuple[float, float] = (1e-6, 128e-6)
    penetration_range_um: tuple[float, float] | None = None
    corrosion_levels: int = 17
    bump_range_m: tuple[float, float] | None = None
    lateral_offset_range_m: tuple[float, float] | None = None
    lanes: tuple[int, ...] | None = None
    chunk_size: int = 64
    edge_weight: tuple[tuple[str, float], ...] = ()
    edge_shape: float = 0.5
    antithetic_below_phi_n0: float | None = None

    def __post_init__(self) -> None:
        self._check_edges()
        a = self.antithetic_below_phi_n0
        if a is not None:
            if isinstance(a, bool) or not isinstance(a, NUMBER) or not (np.isfinite(a) and a > 0):
                raise InputError(
                    f"antithetic_below_phi_n0 must be a positive finite phi(n0) in m³/cycle "
                    f"(or absent: off), got {a!r}"
                )
            object.__setattr__(self, "antithetic_below_phi_n0", float(a))
        if int(self.n_points) < 1:
            raise InputError(f"n_points must be >= 1, got {self.n_points}")
        if int(self.replicates) < 1:
            raise InputError(f"replicates must be >= 1, got {self.replicates}")
        runs = int(self.n_points) * int(self.replicates)
        check_memory(
            f"a design of n_points={self.n_points} x replicates={self.replicates} "
            f"({runs:.3g} runs)",
            runs * DESIGN_RUN_BYTES,
            "lower n_points or replicates",
        )
        if self.method not in ("sobol", "lhs"):
            raise InputError(f"method must be 'sobol' or 'lhs', got {self.method!r}")
        if int(self.corrosion_levels) < 0 or self.corrosion_levels == 1:
            raise InputError(f"corrosion_levels must be 0 or >= 2, got {self.corrosion_levels}")
        if int(self.chunk_size) < 1:
            raise InputError(f"chunk_size must be >= 1, got {self.chunk_size}")
        if self.lanes is not None:
            if (
                len(self.lanes) == 0
                or any(not float(x).is_integer() or x < 0 for x in self.lanes)
                or len(set(self.lanes)) != len(self.lanes)
            ):
                raise InputError(f"lanes must be distinct lane indices >= 0, got {self.lanes!r}")
        for name in (
            "speed_range_mps",
            "phi_n0_range",
            "penetration_range_um",
            "bump_range_m",
            "lateral_offset_range_m",
        ):
            r = getattr(self, name)
            if r is None:
                continue
            if len(r) != 2:
                raise InputError(f"{name} must be [min, max], got {r!r}")
            if not all(np.isfinite(r)):
                raise InputError(f"{name} must be finite [min, max], got {list(r)!r}")
            if r[0] > r[1]:
                raise InputError(f"{name}: min > max, got {list(r)}")
        if self.phi_n0_range[0] <= 0:
            raise InputError(
                f"phi_n0_range must be > 0 (it is sampled in log), got {self.phi_n0_range}"
            )
        if self.speed_range_mps is not None and self.speed_range_mps[0] <= 0:
            raise InputError(f"speed_range_mps must be > 0, got {self.speed_range_mps}")

    def _check_edges(self) -> None:
        ew = self.edge_weight
        pairs = tuple(ew.items()) if isinstance(ew, dict) else tuple(ew)
        if not all(isinstance(p, tuple) and len(p) == 2 for p in pairs):
            raise InputError(f"edge_weight must be (input, weight) pairs, got {ew!r}")
        names = [p[0] for p in pairs]
        bad = [x for x in names if x not in _EDGE_INPUTS]
        if bad:
            raise InputError(
                f"edge_weight: {bad} are not continuous inputs; expected some of "
                f"{list(_EDGE_INPUTS)}"
            )
        if len(set(names)) != len(names):
            raise InputError(f"edge_weight names an input twice: {names}")
        a = self.edge_shape
        if isinstance(a, bool) or not isinstance(a, NUMBER):
            raise InputError(f"edge_shape must be a number, got {a!r}")
        EdgeDensity(0.0, float(a))  # a in (0, 1), also when no input is named
        for name, w in pairs:
            if isinstance(w, bool) or not isinstance(w, NUMBER):
                raise InputError(f"edge_weight of {name} must be a number, got {w!r}")
            EdgeDensity(float(w), float(a))  # w in [0, 1]
        object.__setattr__(self, "edge_weight", tuple(sorted((str(k), float(w)) for k, w in pairs)))

    @property
    def edges(self) -> dict[str, EdgeDensity]:
        """Input name -> :class:`surrogate.design.EdgeDensity` of the training design
        (inputs of weight 0 left out: uniform)."""
        return {k: EdgeDensity(w, self.edge_shape) for k, w in self.edge_weight if w > 0}

    @classmethod
    def from_scenario(cls, scenario, **overrides) -> DoeConfig:
        table = dict(scenario.extra.get("doe", {}))
        allowed = {
            "n_points": (int,),
            "replicates": (int,),
            "method": (str,),
            "seed": (int,),
            "speed_range_mps": (list,),
            "phi_n0_range": (list,),
            "penetration_range_um": (list,),
            "corrosion_levels": (int,),
            "bump_range_m": (list,),
            "lateral_offset_range_m": (list,),
            "lanes": (list,),
            "chunk_size": (int,),
            "edge_weight": (dict,),
            "edge_shape": NUMBER,
            "antithetic_below_phi_n0": NUMBER,
        }
        check_table(table, "doe", allowed)
        for k, v in table.items():
            if k == "edge_weight":
                bad = {
                    n: x for n, x in v.items() if isinstance(x, bool) or not isinstance(x, NUMBER)
                }
                if bad:
                    raise ConfigError(f"[doe] edge_weight values must be numbers, got {bad!r}")
                table[k] = tuple((n, float(x)) for n, x in v.items())
            elif isinstance(v, list):
                if not all(isinstance(x, NUMBER) and not isinstance(x, bool) for x in v):
                    raise ConfigError(f"[doe] {k} must be a list of numbers, got {v!r}")
                table[k] = tuple((int(x) if k == "lanes" else float(x)) for x in v)
        table.update({k: v for k, v in overrides.items() if v is not None})
        return config_call("doe", cls, **table)
