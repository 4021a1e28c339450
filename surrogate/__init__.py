"""From physics runs to a cheap model: design of experiments, run store, runner, and the
torch surrogate of the per-passage damage sum D_p (:class:`StressSurrogate`).
"""

from physics.errors import ExtrapolationWarning

from .augment import augment_design, design_criterion, optimal_allocation, points_near
from .config import DoeConfig
from .design import DesignSpace, Variable, replicate_seed
from .model import StressSurrogate, load_torch
from .runner import DoeReport, evaluate_runs, run_doe
from .store import RunStore, run_key
from .surrogate_config import SurrogateConfig
from .version import physics_model_version

__all__ = [
    "DoeConfig",
    "DesignSpace",
    "Variable",
    "replicate_seed",
    "optimal_allocation",
    "augment_design",
    "design_criterion",
    "points_near",
    "RunStore",
    "run_key",
    "run_doe",
    "evaluate_runs",
    "DoeReport",
    "physics_model_version",
    "StressSurrogate",
    "ExtrapolationWarning",
    "SurrogateConfig",
    "load_torch",
]
