"""The result of every reliability method (FORM, SORM, importance sampling, Monte Carlo)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physics.errors import InputError

__all__ = ["ReliabilityResult", "design_point_u"]


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def design_point_u(result: Any, dim: int, what: str) -> np.ndarray:
    """The design point u (dim,) of ``result`` (a FORM result given to SORM or IS).

    Raises
    ------
    InputError
        The result has no finite design point of dimension ``dim`` (e.g. a Monte Carlo
        result that saw no failure).
    """
    u = getattr(result, "design_point_u", None)
    u = None if u is None else np.asarray(u, dtype=float)
    if u is None or u.shape != (dim,) or not np.all(np.isfinite(u)):
        raise InputError(
            f"{what} needs a FORM result with a finite design point of {dim} coordinates, "
            f"got design_point_u={None if u is None else u.tolist()}"
        )
    return u


@dataclass(frozen=True, eq=False)
class ReliabilityResult:
    """Outcome of one reliability analysis of a limit state g (failure: g <= 0).

    Attributes
    ----------
    beta : float
        Reliability index; for sampling and SORM ``-Phi^-1(pf)``; ``inf`` when a sampling
        method saw no failure.
    pf : float
        Probability of failure P[g(X) <= 0].
    design_point_u : ndarray of shape (d,) or None
        Design point (most probable failure point) in standard normal space. FORM/SORM/IS:
        the FORM point; Monte Carlo: the failed sample nearest the origin (None if none
        failed).
    design_point_x : dict of str to float, or None
        The same point in physical units, by variable name.
    importance_factors : dict of str to float, or None
        Squared direction cosines gamma_i**2 (sum 1) of the design point. For independent
        variables gamma = alpha = u*/beta; with Nataf correlation gamma is Der Kiureghian's
        ``alpha^T L^-1`` normalised, which attributes the variance of the linearised g to
        the physical variables.
    n_calls : int
        Number of points at which g was evaluated (each point of a vectorised batch and
        each finite-difference point counts; an autograd value-and-gradient counts one).
    n_iter : int
        FORM iterations (steps taken); sampling: number of batches.
    converged : bool
        FORM: both convergence criteria met; sampling: target c.o.v. reached. Never True
        when the method stopped on its iteration or sample limit.
    cov : float or None
        Coefficient of variation of the sampling estimate of pf (None for FORM/SORM, and
        for sampling with no failure, where it is undefined).
    method : str
        "form-ihlrf", "form-hlrf", "sorm-<rule>", "importance_sampling" or "monte_carlo".
    wall_time_s : float
        Wall-clock time of the analysis in seconds (for IS/SORM excluding the FORM run
        they were given).
    extra : dict
        Method-specific details (see each method's docstring).
    """

    beta: float
    pf: float
    design_point_u: np.ndarray | None
    design_point_x: dict[str, float] | None
    importance_factors: dict[str, float] | None
    n_calls: int
    n_iter: int
    converged: bool
    cov: float | None
    method: str
    wall_time_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-safe dict (arrays as lists, non-finite floats as None)."""
        return _json_safe(
            {
                "beta": self.beta,
                "pf": self.pf,
                "design_point_u": self.design_point_u,
                "design_point_x": self.design_point_x,
                "importance_factors": self.importance_factors,
                "n_calls": self.n_calls,
                "n_iter": self.n_iter,
                "converged": self.converged,
                "cov": self.cov,
                "method": self.method,
                "wall_time_s": self.wall_time_s,
                "extra": self.extra,
            }
        )
