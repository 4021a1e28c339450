"""Scenario files (TOML) for the physics stage, read into validated frozen dataclasses.

Every table has a fixed set of keys: an unknown key or a value of the wrong
type is a :class:`~physics.errors.ConfigError` naming the file section, the
key and the value, never silently ignored. Later stages (deterioration,
traffic, DOE, reliability) add their own sections; :func:`load_scenario`
accepts exactly the sections that are registered in ``SECTIONS``.
"""

from __future__ import annotations

import os
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .deterioration.corrosion import DEFAULT_FACES, CorrosionModel
from .deterioration.road_condition import RoadDeterioration
from .deterioration.schedule import DeteriorationConfig
from .dynamics.solver import SolverOptions
from .errors import ConfigError
from .fatigue.cycles import CycleOptions
from .fatigue.strength import StrengthReduction
from .road import Bump, RoadProfile, normalise_road_class
from .structure.bridge import BridgeConfig, GirderBridge
from .traffic import SpeedDistribution, Traffic
from .validation import NUMBER, check_table, config_call, positive
from .vehicles import VEHICLES, VehicleModel, vehicle_from_name

__all__ = [
    "BridgeConfig",
    "RoadConfig",
    "SimulationConfig",
    "VehicleConfig",
    "Scenario",
    "load_scenario",
    "scenario_from_mapping",
]


@dataclass(frozen=True)
class RoadConfig:
    """The ``[road]`` table (and its ``[road.bump]``)."""

    road_class: str = "good"
    phi_n0: float | None = None
    n_min: float = 0.01
    n_max: float = 3.0
    coherence: float = 1.0
    bump_height_m: float = 0.0
    bump_length_m: float = 0.5
    bump_at: str = "entrance"

    @classmethod
    def from_mapping(cls, table: dict) -> RoadConfig:
        t = dict(
            check_table(
                table,
                "road",
                {
                    "road_class": (str,),
                    "phi_n0": NUMBER,
                    "n_min": NUMBER,
                    "n_max": NUMBER,
                    "coherence": NUMBER,
                    "bump": (dict,),
                },
            )
        )
        bump = check_table(
            t.pop("bump", {}), "road.bump", {"height_m": NUMBER, "length_m": NUMBER, "at": (str,)}
        )
        kw = {k: (float(v) if isinstance(v, NUMBER) else v) for k, v in t.items()}
        if "road_class" in kw:
            config_call("road", normalise_road_class, kw["road_class"])
        if bump.get("at", "entrance") not in ("entrance", "both"):
            raise ConfigError(f"[road.bump] at must be 'entrance' or 'both', got {bump['at']!r}")
        cfg = cls(
            **kw,
            bump_height_m=float(bump.get("height_m", 0.0)),
            bump_length_m=float(bump.get("length_m", 0.5)),
            bump_at=bump.get("at", "entrance"),
        )
        cfg.profile(span_m=1.0)
        return cfg

    def profile(
        self,
        *,
        span_m: float,
        road_class: str | None = None,
        phi_n0: float | None = None,
        bump_height_m: float | None = None,
        seed: int | None = None,
        antithetic: bool = False,
    ) -> RoadProfile:
        """The road profile, with optional overrides (e.g. from the command line);
        ``antithetic``: the antithetic road of ``seed`` (:class:`physics.road.RoadProfile`)."""
        if phi_n0 is None:
            if road_class is not None:
                phi_n0 = RoadProfile.from_class(road_class).phi_n0
            elif self.phi_n0 is not None:
                phi_n0 = self.phi_n0
            else:
                phi_n0 = RoadProfile.from_class(self.road_class).phi_n0
        h = self.bump_height_m if bump_height_m is None else bump_height_m
        bumps = ()
        if h != 0.0:
            bumps = (config_call("road.bump", Bump, 0.0, h, self.bump_length_m),)
            if self.bump_at == "both":
                bumps += (Bump(span_m - self.bump_length_m, h, self.bump_length_m),)
        return config_call(
            "road",
            RoadProfile,
            phi_n0=phi_n0,
            n_min=self.n_min,
            n_max=self.n_max,
            coherence=self.coherence,
            bumps=bumps,
            seed=seed,
            antithetic=antithetic,
        )


@dataclass(frozen=True)
class VehicleConfig:
    """The ``[vehicle]`` table: default vehicle and per-vehicle parameter overrides."""

    default: str = "hs20"
    overrides: dict = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, table: dict) -> VehicleConfig:
        schema = {"default": (str,), **{k: (dict,) for k in VEHICLES}}
        t = check_table(table, "vehicle", schema)
        cfg = cls(t.get("default", "hs20"), {k: v for k, v in t.items() if k != "default"})
        config_call("vehicle", vehicle_from_name, cfg.default)
        for k in cfg.overrides:
            cfg.build(k)
        return cfg

    def build(self, name: str | None = None) -> VehicleModel:
        key = (self.default if name is None else str(name)).strip().lower().replace("-", "_")
        return config_call(f"vehicle.{key}", vehicle_from_name, key, **self.overrides.get(key, {}))


@dataclass(frozen=True)
class SimulationConfig:
    """The ``[simulation]`` table: solver options plus default speed and lane."""

    speed_mps: float = 20.0
    lane: int = 0
    lateral_offset_m: float = 0.0
    solver: SolverOptions = field(default_factory=SolverOptions)

    @classmethod
    def from_mapping(cls, table: dict) -> SimulationConfig:
        t = dict(
            check_table(
                table,
                "simulation",
                {
                    "speed_mps": NUMBER,
                    "lane": (int,),
                    "lateral_offset_m": NUMBER,
                    "dt_s": NUMBER,
                    "points_per_period": NUMBER,
                    "approach_m": NUMBER,
                    "tail_s": NUMBER,
                    "road_dx_m": NUMBER,
                    "record_every": (int,),
                },
            )
        )
        solver = {}
        for k in ("points_per_period", "approach_m", "tail_s", "road_dx_m", "record_every"):
            if k in t:
                solver[k] = t.pop(k)
        if "dt_s" in t:
            solver["dt"] = float(t.pop("dt_s"))
        opts = config_call("simulation", SolverOptions, **solver)
        if "speed_mps" in t:
            config_call("simulation", positive, "speed_mps", t["speed_mps"], "m/s")
        return cls(**t, solver=opts)


def _traffic(table: dict) -> Traffic:
    t = dict(
        check_table(
            table,
            "traffic",
            {"adtt_per_lane": (list,), "growth_rate": NUMBER, "mix": (dict,), "speed": (dict,)},
        )
    )
    kw: dict = {}
    if "adtt_per_lane" in t:
        if not all(isinstance(a, NUMBER) and not isinstance(a, bool) for a in t["adtt_per_lane"]):
            raise ConfigError(
                f"[traffic] adtt_per_lane must be numbers, got {t['adtt_per_lane']!r}"
            )
        kw["adtt_per_lane"] = tuple(float(a) for a in t["adtt_per_lane"])
    if "growth_rate" in t:
        kw["growth_rate"] = float(t["growth_rate"])
    if "mix" in t:
        kw["mix"] = {
            k: float(v)
            for k, v in check_table(t["mix"], "traffic.mix", {k: NUMBER for k in VEHICLES}).items()
        }
    if "speed" in t:
        sp = check_table(
            t["speed"],
            "traffic.speed",
            {"kind": (str,), "mean": NUMBER, "std": NUMBER, "low": NUMBER, "high": NUMBER},
        )
        kw["speed"] = config_call("traffic.speed", SpeedDistribution, **sp)
    return config_call("traffic", Traffic, **kw)


#: Most stress blocks a schedule may have (each needs a corroded bridge and its modes).
MAX_BLOCKS = 1000


def _check_blocks(kw: dict) -> None:
    life = kw.get("service_life_years", DeteriorationConfig.service_life_years)
    block = kw.get("block_years", DeteriorationConfig.block_years)
    for name, v in (("service_life_years", life), ("block_years", block)):
        config_call("deterioration", positive, name, v, "years")
    n = life / block
    if n > MAX_BLOCKS:
        raise ConfigError(
            f"[deterioration] block_years={block:g} over service_life_years={life:g} gives "
            f"{n:.3g} blocks, more than {MAX_BLOCKS}; use block_years >= {life / MAX_BLOCKS:.3g}"
        )


def _deterioration(table: dict) -> DeteriorationConfig:
    t = dict(
        check_table(
            table,
            "deterioration",
            {
                "service_life_years": NUMBER,
                "block_years": NUMBER,
                "min_thickness_m": NUMBER,
                "corrosion": (dict,),
                "strength": (dict,),
                "road": (dict,),
            },
        )
    )
    kw: dict = {
        k: float(t[k]) for k in ("service_life_years", "block_years", "min_thickness_m") if k in t
    }
    _check_blocks(kw)
    if "corrosion" in t:
        c = dict(
            check_table(
                t["corrosion"],
                "deterioration.corrosion",
                {
                    "enabled": (bool,),
                    "steel": (str,),
                    "environment": (str,),
                    "coating_life_years": NUMBER,
                    "faces": (dict,),
                },
            )
        )
        if not c.pop("enabled", True):
            kw["corrosion"] = None
        else:
            if "faces" in c:
                c["faces"] = {
                    **DEFAULT_FACES,
                    **check_table(
                        c["faces"],
                        "deterioration.corrosion.faces",
                        {k: (int,) for k in DEFAULT_FACES},
                    ),
                }
            kw["corrosion"] = config_call("deterioration.corrosion", CorrosionModel, **c)
    if "strength" in t:
        st = dict(
            check_table(
                t["strength"],
                "deterioration.strength",
                {
                    "model": (str,),
                    "calibration": (str,),
                    "tau_years": NUMBER,
                    "floor_category": (str,),
                    "steps": (list,),
                    "coating_life_years": NUMBER,
                },
            )
        )
        if "steps" in st:
            steps = []
            for j, step in enumerate(st["steps"]):
                step = check_table(
                    step, f"deterioration.strength.steps[{j}]", {"years": NUMBER, "drop": (int,)}
                )
                if set(step) != {"years", "drop"}:
                    raise ConfigError(f"[deterioration.strength.steps[{j}]] needs years and drop")
                steps.append((float(step["years"]), int(step["drop"])))
            st["steps"] = tuple(steps)
        kw["strength"] = config_call("deterioration.strength", StrengthReduction, **st)
    if "road" in t:
        r = dict(
            check_table(
                t["road"],
                "deterioration.road",
                {
                    "initial_iri_m_km": NUMBER,
                    "eta": NUMBER,
                    "structural_number": NUMBER,
                    "esal_per_truck": NUMBER,
                    "renovation_iri_m_km": NUMBER,
                    "renovation": (bool,),
                    "bump_initial_m": NUMBER,
                    "bump_growth_m_per_year": NUMBER,
                    "bump_max_m": NUMBER,
                },
            )
        )
        if not r.pop("renovation", True):
            r["renovation_iri_m_km"] = None
        kw["road"] = config_call("deterioration.road", RoadDeterioration, **r)
    return config_call("deterioration", DeteriorationConfig, **kw)


def _cycles(table: dict) -> CycleOptions:
    t = check_table(
        table,
        "cycles",
        {"m": NUMBER, "half_cycles": (str,), "cutoff_mpa": NUMBER, "cutoff_fraction": NUMBER},
    )
    return config_call("cycles", CycleOptions, **t)


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file."""

    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    road: RoadConfig = field(default_factory=RoadConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    cycles: CycleOptions = field(default_factory=CycleOptions)
    traffic: Traffic = field(default_factory=Traffic)
    deterioration: DeteriorationConfig = field(default_factory=DeteriorationConfig)
    extra: dict = field(default_factory=dict)
    source: str = "<defaults>"

    def build_bridge(self) -> GirderBridge:
        return self.bridge.build()

    def schedule(self, *, corrosion_ab: tuple[float, float] | None = None):
        """The per-block deterioration schedule (see :func:`physics.deterioration.schedule.deterioration_schedule`)."""
        from .deterioration.schedule import deterioration_schedule

        return deterioration_schedule(
            self.deterioration, self.traffic, self.build_bridge(), corrosion_ab=corrosion_ab
        )


SECTIONS = {
    "bridge": BridgeConfig.from_mapping,
    "vehicle": VehicleConfig.from_mapping,
    "road": RoadConfig.from_mapping,
    "simulation": SimulationConfig.from_mapping,
    "cycles": _cycles,
    "traffic": _traffic,
    "deterioration": _deterioration,
}


#: Sections of later stages (surrogate, reliability, the report of experiments): kept as
#: read, parsed by those packages.
LATER_SECTIONS = ("doe", "surrogate", "reliability", "report")


def scenario_from_mapping(data: dict, source: str = "<mapping>") -> Scenario:
    unknown = sorted(set(data) - set(SECTIONS) - set(LATER_SECTIONS) - {"meta"})
    if unknown:
        allowed = sorted({*SECTIONS, *LATER_SECTIONS, "meta"})
        raise ConfigError(f"{source}: unknown section(s) {unknown}; allowed: {allowed}")
    kw = {name: SECTIONS[name](data[name]) for name in SECTIONS if name in data}
    extra = {k: data[k] for k in LATER_SECTIONS if k in data}
    for k, v in extra.items():  # e.g. `doe = 5` above the tables: one line, not a TypeError
        if not isinstance(v, dict):
            raise ConfigError(f"{source}: [{k}] must be a table, got {v!r}")
    sc = Scenario(**kw, extra=extra, source=source)
    n_lanes = sc.bridge.build().n_lanes
    if len(sc.traffic.adtt_per_lane) != n_lanes:
        raise ConfigError(
            f"{source}: [traffic] adtt_per_lane has {len(sc.traffic.adtt_per_lane)} "
            f"entries for a bridge with {n_lanes} lanes"
        )
    return sc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid TOML, or has unknown keys or bad values, or
        ``path`` is not a path (a mapping goes to :func:`scenario_from_mapping`).

    Warns
    -----
    UserWarning
        For a file with no settings at all (every value is then the default).
    """
    if isinstance(path, dict):
        raise ConfigError(
            "load_scenario(path) takes a TOML file path, got a dict; for a mapping use "
            "physics.scenario_from_mapping(data)"
        )
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ConfigError(
            f"load_scenario(path) takes a TOML file path (str or pathlib.Path), got "
            f"path={path!r} ({type(path).__name__})"
        )
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise ConfigError(f"cannot read scenario file {str(p)!r}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"scenario file {str(p)!r} is not UTF-8 text (a TOML file)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    if not data:
        warnings.warn(
            f"scenario file {str(p)!r} sets nothing: every value is the default",
            UserWarning,
            stacklevel=2,
        )
    return scenario_from_mapping(data, source=str(p))
