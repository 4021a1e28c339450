"""Probability of fatigue failure: random variables, Nataf transform, FORM, SORM,
importance sampling and Monte Carlo, with one result type for all methods.

Damage models, fatigue load per stress block, the life limit state and beta(t) are in the
modules of the life stage (``damage``, ``load``, ``limit_state``, ``life``).
"""

from .check import (
    CheckResult,
    check_point,
    physics_check,
)
from .config import (
    CheckConfig,
    ReliabilityConfig,
    StressConfig,
    reliability_config,
)
from .damage import (
    ChabocheParameters,
    chaboche_alpha,
    chaboche_blocks,
    chaboche_damage,
    chaboche_m_constant,
    miner_damage,
    two_level_remaining,
)
from .evaluation import LimitStateEvaluator, TorchLimitState
from .form import form, form_batch, importance_factors
from .joint import JointDistribution
from .life import (
    fatigue_life,
    life_curve,
    life_limit_state,
    stress_source,
)
from .limit_state import (
    LifeLimitState,
    RandomInputs,
)
from .load import (
    BlockLoads,
    block_loads,
)
from .result import ReliabilityResult
from .sampling import importance_sampling, monte_carlo
from .sorm import sorm
from .stress import (
    HistogramStress,
    LognormalStress,
    PerTruckTable,
    SurrogateStress,
    speed_quadrature,
)
from .transform import nataf_correlation, nataf_correlation_matrix
from .variables import (
    DISTRIBUTION_KINDS,
    gumbel,
    lognormal,
    lognormal_parameters,
    make_distribution,
    normal,
    truncated,
    uniform,
    weibull,
)

__all__ = [
    "lognormal",
    "normal",
    "weibull",
    "gumbel",
    "uniform",
    "truncated",
    "make_distribution",
    "lognormal_parameters",
    "DISTRIBUTION_KINDS",
    "JointDistribution",
    "nataf_correlation",
    "nataf_correlation_matrix",
    "TorchLimitState",
    "LimitStateEvaluator",
    "ReliabilityResult",
    "form",
    "form_batch",
    "importance_factors",
    "sorm",
    "importance_sampling",
    "monte_carlo",
    "ChabocheParameters",
    "miner_damage",
    "chaboche_alpha",
    "chaboche_damage",
    "chaboche_m_constant",
    "chaboche_blocks",
    "two_level_remaining",
    "PerTruckTable",
    "LognormalStress",
    "HistogramStress",
    "SurrogateStress",
    "speed_quadrature",
    "BlockLoads",
    "block_loads",
    "RandomInputs",
    "LifeLimitState",
    "life_curve",
    "fatigue_life",
    "stress_source",
    "life_limit_state",
    "CheckResult",
    "physics_check",
    "check_point",
    "ReliabilityConfig",
    "StressConfig",
    "CheckConfig",
    "reliability_config",
]
