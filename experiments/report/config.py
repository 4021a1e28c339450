"""The ``[report]`` table of a scenario: which studies the report runs and how finely.

The scenario parser of :mod:`physics` keeps the sections of the later stages
(``[doe]``, ``[surrogate]``, ``[reliability]``, ``[report]``) as read and rejects
any other, so every other command reads the same file unchanged.
:func:`load_report_inputs` parses ``[report]`` strictly (unknown keys and wrong
types are errors naming the key); every value has a default.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from physics.errors import ConfigError, InputError

__all__ = ["ReportConfig", "load_report_inputs", "STUDIES", "ENVIRONMENTS", "SOBOL_N_MAX"]

#: Largest Saltelli base sample (ours: N (d + 2) surrogate rows stay well under 1 GB).
SOBOL_N_MAX = 65536

#: Studies of the report, in the order of its sections.
STUDIES = ("speed", "road", "corrosion", "mechanism", "damage", "sensitivity")

#: (steel, environment) pairs of Albrecht & Naeemi (1984) via Kayser & Nowak (1989).
ENVIRONMENTS = (
    ("carbon", "rural"),
    ("carbon", "urban"),
    ("carbon", "marine"),
    ("weathering", "rural"),
    ("weathering", "urban"),
    ("weathering", "marine"),
)


@dataclass(frozen=True)
class ReportConfig:
    """Settings of ``bridgelife report``.

    Attributes
    ----------
    studies : the studies to run (names of :data:`STUDIES`).
    method : reliability method of every life curve.
    speed_classes : road classes of the speed study (their class-centre phi(n0)).
    speed_grid : speeds of the surrogate lines of the speed study.
    physics_speeds, physics_replicates : physics points of the speed study: this many
        speeds evenly over the traffic's speed range, each with this many road phases.
    life_road_classes : constant road classes of the road study (beside the
        scenario's deteriorating road with and without renovation).
    sobol_n : base sample size N of the Saltelli design (N (d + 2) model runs).
    late_renovation_iri_m_km : the later renovation threshold of the road study, m/km (ours:
        past the FHWA "acceptable" 2.7 m/km, roughness stays inside the DOE's phi(n0) range).
    road_iri_spread, road_eta_spread : relative half-widths of the uniform initial IRI and
        Paterson rate eta in the Sobol' analysis (ours).
    seed : seed of the physics points and of the Sobol sample.
    """

    studies: tuple[str, ...] = STUDIES
    method: Literal["form", "sorm", "is", "mc"] = "form"
    speed_classes: tuple[str, ...] = ("very good", "good", "average", "poor")
    speed_grid: int = 41
    physics_speeds: int = 6
    physics_replicates: int = 4
    life_road_classes: tuple[str, ...] = ("good", "average", "poor")
    sobol_n: int = 512
    late_renovation_iri_m_km: float = 3.5
    road_iri_spread: float = 0.4
    road_eta_spread: float = 0.5
    seed: int = 2014
    environments: tuple[tuple[str, str], ...] = field(default=ENVIRONMENTS)

    def __post_init__(self) -> None:
        from physics.road import ROAD_CLASSES

        bad = [s for s in self.studies if s not in STUDIES]
        if bad:
            raise InputError(f"unknown studies {bad}; expected some of {list(STUDIES)}")
        if self.method not in ("form", "sorm", "is", "mc"):
            raise InputError(f"method must be form, sorm, is or mc, got {self.method!r}")
        for name in ("road_iri_spread", "road_eta_spread"):
            v = getattr(self, name)
            if not 0 <= v < 1:
                raise InputError(f"{name} must be in [0, 1), got {v!r}")
        if not 0 < self.late_renovation_iri_m_km < float("inf"):
            raise InputError(
                f"late_renovation_iri_m_km must be > 0, got {self.late_renovation_iri_m_km}"
            )
        for name in ("speed_grid", "physics_speeds"):
            if int(getattr(self, name)) < 2:
                raise InputError(f"{name} must be >= 2, got {getattr(self, name)}")
        if int(self.physics_replicates) < 2:
            raise InputError(
                f"physics_replicates must be >= 2 (a standard error needs two), "
                f"got {self.physics_replicates}"
            )
        if not 16 <= int(self.sobol_n) <= SOBOL_N_MAX:
            raise InputError(f"sobol_n must be in [16, {SOBOL_N_MAX}], got {self.sobol_n}")
        if not 0 <= int(self.seed) <= 2**63 - 1:
            raise InputError(f"seed must lie in [0, 2**63 - 1], got {self.seed}")
        for name in ("speed_classes", "life_road_classes", "environments"):
            if not getattr(self, name):
                raise InputError(f"{name} must not be empty (drop the study from studies instead)")
        for c in (*self.speed_classes, *self.life_road_classes):
            if c not in ROAD_CLASSES:
                raise InputError(f"unknown road class {c!r}; expected one of {list(ROAD_CLASSES)}")
        for pair in self.environments:
            if tuple(pair) not in ENVIRONMENTS:
                raise InputError(
                    f"unknown corrosion environment {list(pair)}; expected pairs of "
                    f"{[list(p) for p in ENVIRONMENTS]}"
                )

    @classmethod
    def from_table(cls, table: dict) -> ReportConfig:
        """Parse a ``[report]`` table strictly (unknown keys, wrong types: ConfigError)."""
        kinds = {
            "studies": list,
            "method": str,
            "speed_classes": list,
            "speed_grid": int,
            "physics_speeds": int,
            "physics_replicates": int,
            "life_road_classes": list,
            "sobol_n": int,
            "late_renovation_iri_m_km": (int, float),
            "road_iri_spread": (int, float),
            "road_eta_spread": (int, float),
            "seed": int,
            "environments": list,
        }
        unknown = sorted(set(table) - set(kinds))
        if unknown:
            raise ConfigError(f"[report] unknown key(s) {unknown}; allowed: {sorted(kinds)}")
        kw: dict = {}
        for k, v in table.items():
            want = kinds[k] if isinstance(kinds[k], tuple) else (kinds[k],)
            if not isinstance(v, want) or isinstance(v, bool):
                raise ConfigError(f"[report] {k} must be {want[-1].__name__}, got {v!r}")
            if k == "environments":
                if not all(isinstance(p, list) and len(p) == 2 for p in v):
                    raise ConfigError(
                        f"[report] environments must be [steel, environment] pairs, got {v!r}"
                    )
                v = tuple(tuple(str(x) for x in p) for p in v)
            elif k in ("road_iri_spread", "road_eta_spread", "late_renovation_iri_m_km"):
                v = float(v)
            elif isinstance(v, list):
                if not all(isinstance(x, str) for x in v):
                    raise ConfigError(f"[report] {k} must be a list of names, got {v!r}")
                v = tuple(v)
            kw[k] = v
        try:
            return cls(**kw)
        except InputError as e:
            raise ConfigError(f"[report] {e}") from None


def load_report_inputs(path: str | Path):
    """Read a scenario file that may hold a ``[report]`` table.

    Returns
    -------
    (scenario, report_config, raw) : the :class:`physics.Scenario`, the
    :class:`ReportConfig` and the file's TOML table (the base of the studies' scenario
    variants).

    Raises
    ------
    ConfigError
        If the file is missing, is not TOML, or a section is invalid.
    """
    from physics import scenario_from_mapping

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise ConfigError(f"cannot read scenario file {str(p)!r}: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    meta = data.get("meta")
    if isinstance(meta, dict) and "report" in meta:  # the table's former place
        raise ConfigError(f"{p}: the report's settings go in [report], not [meta.report]")
    table = data.get("report", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{p}: [report] must be a table, got {table!r}")
    cfg = ReportConfig.from_table(table)
    sc = scenario_from_mapping(copy.deepcopy(data), source=str(p))
    from ..common import check_sections

    check_sections(sc)  # [doe], [surrogate], [reliability]: before the DOE's minutes
    return sc, cfg, data
