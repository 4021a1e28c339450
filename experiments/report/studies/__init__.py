"""The studies of the report: each a function of the shared
:class:`~experiments.report.context.ReportContext` that returns a report section."""

from .corrosion import corrosion_section, mechanism_section
from .damage import damage_section
from .road import road_section
from .sensitivity import sensitivity_section
from .speed import physics_points, speed_section

__all__ = [
    "physics_points",
    "speed_section",
    "road_section",
    "corrosion_section",
    "mechanism_section",
    "damage_section",
    "sensitivity_section",
]
