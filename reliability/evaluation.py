"""Evaluating a limit state in standard normal space: call counting, checks, gradients.

A limit state is a callable ``g(x) -> ndarray of shape (n,)`` taking physical values
``x`` of shape (n, d) (columns in ``JointDistribution.names`` order); failure is
``g <= 0``. A limit state written in torch is declared with :class:`TorchLimitState`;
its gradient in u is then autograd's ``dg/dx`` chained with the analytic Jacobian of the
Nataf map, ``dg/du = L^T diag(phi(z)/f(x)) dg/dx``. Any other callable gets central
finite differences in u, whose step (default 1e-4 standard deviations) is independent
of the physical scale of the variables (an S-N coefficient A ~ 4e12 MPa^3 is no harder
than a critical damage ~ 1).

Non-finite values of g (or of its gradient) raise :class:`~physics.errors.InputError`
naming the first offending point, in every method including sampling: a NaN is neither
a failure nor a survival, so no method guesses. A limit state that models an abrupt
failure (a plate consumed by corrosion) should return a negative value there.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from physics.errors import InputError

from .joint import JointDistribution

__all__ = ["TorchLimitState", "LimitStateEvaluator", "GradientMode"]

GradientMode = Literal["auto", "autograd", "fd"]


class TorchLimitState:
    """A limit state written in torch, so that FORM and SORM use autograd gradients.

    Parameters
    ----------
    fn : callable
        ``fn(x: torch.Tensor of shape (n, d)) -> torch.Tensor of shape (n,)``, differentiable
        in x (physical units, columns in ``JointDistribution.names`` order).
    dtype : torch.dtype, default torch.float64
        Dtype of the tensor passed to ``fn``.

    Calling the object with a numpy array evaluates ``fn`` without gradients and returns a
    numpy array, so it is also an ordinary limit state for sampling.
    """

    def __init__(self, fn: Callable, *, dtype=None) -> None:
        import torch

        if not callable(fn):
            raise InputError(f"limit state must be callable, got {type(fn).__name__}")
        self.fn = fn
        self.dtype = torch.float64 if dtype is None else dtype

    def __call__(self, x: np.ndarray, *args) -> np.ndarray:
        import torch

        with torch.no_grad():
            g = self.fn(torch.as_tensor(np.asarray(x, dtype=float), dtype=self.dtype), *args)
        return g.detach().cpu().numpy().astype(float)

    def value_and_grad(self, x: np.ndarray, *args) -> tuple[np.ndarray, np.ndarray]:
        """g (n,) and dg/dx (n, d) at x (n, d), by one forward and one backward pass.

        ``args`` (e.g. the problem of each row, :func:`reliability.form.form_batch`) are
        passed to ``fn``. Rows must not depend on each other: the gradient is that of the
        sum of g over rows.
        """
        import torch

        xt = torch.as_tensor(np.asarray(x, dtype=float), dtype=self.dtype).requires_grad_(True)
        g = self.fn(xt, *args)
        (grad,) = torch.autograd.grad(g.sum(), xt)
        return g.detach().cpu().numpy().astype(float), grad.detach().cpu().numpy().astype(float)


class LimitStateEvaluator:
    """g and its u-space gradient and Hessian, counting every point evaluated.

    Parameters
    ----------
    limit_state : callable or TorchLimitState
    joint : JointDistribution
    gradient : {"auto", "autograd", "fd"}
        "auto": autograd for a :class:`TorchLimitState`, finite differences otherwise;
        "autograd": wrap a plain callable in :class:`TorchLimitState` (it must accept
        torch tensors); "fd": finite differences even for a torch limit state.
    fd_step : float
        Central-difference step in u (standard deviations).
    n_problems : int, optional
        A batch of limit states (:func:`reliability.form.form_batch`): ``limit_state(x,
        problems)`` gets the problem index (int array (n,)) of each row of x, and calls are
        counted per problem (``calls``, ``batches``). None: one limit state ``g(x)``.
    """

    def __init__(
        self,
        limit_state: Callable,
        joint: JointDistribution,
        *,
        gradient: GradientMode = "auto",
        fd_step: float = 1e-4,
        n_problems: int | None = None,
    ) -> None:
        if not isinstance(joint, JointDistribution):
            raise InputError(f"joint must be a JointDistribution, got {type(joint).__name__}")
        if not callable(limit_state):
            raise InputError(f"limit state must be callable, got {type(limit_state).__name__}")
        if gradient not in ("auto", "autograd", "fd"):
            raise InputError(f"gradient must be 'auto', 'autograd' or 'fd', got {gradient=!r}")
        if not (np.isfinite(fd_step) and 0.0 < fd_step < 1.0):
            raise InputError(f"fd_step must be in (0, 1) standard deviations, got {fd_step=}")
        if gradient == "autograd" and not isinstance(limit_state, TorchLimitState):
            limit_state = TorchLimitState(limit_state)
        self.limit_state = limit_state
        self.joint = joint
        self.autograd = gradient != "fd" and isinstance(limit_state, TorchLimitState)
        self.fd_step = float(fd_step)
        self.batched = n_problems is not None
        self.n_calls = 0
        self.n_batches = 0
        self.calls = np.zeros(1 if n_problems is None else int(n_problems), dtype=int)
        self.batches = np.zeros_like(self.calls)

    def _count(self, problems: np.ndarray) -> None:
        self.n_calls += problems.size
        self.n_batches += 1
        np.add.at(self.calls, problems, 1)
        self.batches[np.unique(problems)] += 1

    def _args(self, problems: np.ndarray) -> tuple:
        return (problems,) if self.batched else ()

    def _check(self, g, x: np.ndarray) -> np.ndarray:
        g = np.asarray(g, dtype=float)
        if g.shape != (x.shape[0],):
            g = g.reshape(-1) if g.size == x.shape[0] else g
            if g.shape != (x.shape[0],):
                raise InputError(
                    f"limit state must return shape ({x.shape[0]},) for x of shape {x.shape}, "
                    f"got {np.shape(g)}"
                )
        bad = ~np.isfinite(g)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(
                f"limit state returned {int(bad.sum())} non-finite value(s) of {g.size} "
                f"(g={g[i]} at x={self.joint.to_dict(x[i])}); g must be finite everywhere "
                "(return a negative value where the structure has failed)"
            )
        return g

    def value_x(self, x: np.ndarray, problems: np.ndarray | None = None) -> np.ndarray:
        """g at physical points x (n, d) (of ``problems`` (n,) for a batch)."""
        x = np.atleast_2d(x)
        problems = np.zeros(x.shape[0], dtype=int) if problems is None else problems
        self._count(problems)
        return self._check(self.limit_state(x, *self._args(problems)), x)

    def value(self, u: np.ndarray, problems: np.ndarray | None = None) -> np.ndarray:
        """g at standard-normal points u (n, d) -> (n,)."""
        return self.value_x(self.joint.to_x(np.atleast_2d(u)), problems)

    def value_and_grad(self, u: np.ndarray, g: float | None = None) -> tuple[float, np.ndarray]:
        """g(u) and dg/du (d,) at one point u (d,); ``g`` (if known) saves one call."""
        u = np.asarray(u, dtype=float)
        gv, grad = self.values_and_grads(
            u[None, :], np.zeros(1, dtype=int), None if g is None else np.array([g], float)
        )
        return float(gv[0]), grad[0]

    def values_and_grads(
        self, u: np.ndarray, problems: np.ndarray, g: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """g (n,) and dg/du (n, d) at points u (n, d) of ``problems`` (n,); ``g`` (if known)
        saves one call per point (finite differences)."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        n, d = u.shape
        if self.autograd:
            x, dxdz = self.joint.to_x_with_jacobian(u)
            self._count(problems)
            gv, gx = self.limit_state.value_and_grad(x, *self._args(problems))
            gv = self._check(gv, x)
            # dg/du = L^T diag(dx/dz) dg/dx, row by row
            grad = (dxdz * np.asarray(gx, dtype=float).reshape(n, d)) @ self.joint.cholesky
            bad = ~np.all(np.isfinite(grad), axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(
                    f"limit state gradient is not finite at x={self.joint.to_dict(x[i])}"
                )
            return gv, grad
        h = self.fd_step
        steps = np.vstack([np.eye(d) * h, -np.eye(d) * h])
        if g is None:
            steps = np.vstack([np.zeros((1, d)), steps])
        pts = (u[:, None, :] + steps[None, :, :]).reshape(-1, d)
        vals = self.value(pts, np.repeat(problems, steps.shape[0])).reshape(n, -1)
        if g is None:
            g, vals = vals[:, 0], vals[:, 1:]
        grad = (vals[:, :d] - vals[:, d:]) / (2.0 * h)
        return np.asarray(g, float), grad

    def hessian(self, u: np.ndarray, g: float, step: float) -> np.ndarray:
        """Symmetric d x d Hessian of g in u at u by central differences.

        With autograd: differences of exact gradients (2d calls); otherwise second
        differences of values (2 d**2 calls; ``g`` is g(u), already known).
        """
        u = np.asarray(u, dtype=float)
        d = u.size
        e = np.eye(d) * step
        if self.autograd:
            cols = []
            for i in range(d):
                gp = self.value_and_grad(u + e[i])[1]
                gm = self.value_and_grad(u - e[i])[1]
                cols.append((gp - gm) / (2.0 * step))
            hess = np.column_stack(cols)
            return 0.5 * (hess + hess.T)
        pts = [u + e[i] for i in range(d)] + [u - e[i] for i in range(d)]
        pairs = [(i, j) for i in range(d) for j in range(i)]
        for i, j in pairs:
            pts += [u + e[i] + e[j], u + e[i] - e[j], u - e[i] + e[j], u - e[i] - e[j]]
        vals = self.value(np.array(pts))
        hess = np.empty((d, d))
        hess[np.arange(d), np.arange(d)] = (vals[:d] - 2.0 * g + vals[d : 2 * d]) / step**2
        for k, (i, j) in enumerate(pairs):
            pp, pm, mp, mm = vals[2 * d + 4 * k : 2 * d + 4 * k + 4]
            hess[i, j] = hess[j, i] = (pp - pm - mp + mm) / (4.0 * step**2)
        return hess
