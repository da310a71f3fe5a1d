"""The link-side equivalent position q̄(θ): the q solving ψ(θ − q, σ) = g(q) (61), and J_q̄ (25).

Two methods:

* ``"newton"`` (default): Newton's method on f_q(q) = g(q) − ψ(θ − q, σ) with Jacobian
  ∂f_q/∂q = ∂g/∂q + K(θ − q) (62), globalised by backtracking on ½‖f_q‖² and a bounded
  step. Under (7) the Jacobian is positive definite everywhere, so the iteration converges
  from any start; warm-started it needs one or two steps.
* ``"fixed_point"``: the paper's contraction q_i = q_{i-1} − f_q(θ, q_{i-1})/α₂ (44)–(48),
  with α₂ the largest eigenvalue of ∂²U/∂q² over the admissible deflection range (from
  :func:`~vsa_pin.conditions.check_conditions`, cached per σ). It converges linearly with
  rate about 1 − α₁/α₂.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg import lapack

from .exceptions import ConvergenceError, VsaPinError
from .robot import VSARobot, VectorLike

__all__ = ["METHODS", "QbarResult", "contraction_constant", "qbar_jacobian", "solve_qbar"]

FloatArray = NDArray[np.float64]

METHODS = ("fixed_point", "newton")
"""Methods accepted by :func:`solve_qbar`."""

DEFAULT_MAX_ITER = {"newton": 50, "fixed_point": 10_000}
MAX_STEP = 0.5  # [rad] largest Newton step on any joint


@dataclass(frozen=True)
class QbarResult:
    """Result of :func:`solve_qbar`.

    Attributes:
        q: q̄ [rad], one entry per joint.
        iterations: Updates of q made (0 when the start already solved (61)).
        residual: max |g(q̄) − ψ(θ − q̄, σ)| [N m], the error in (61).
        converged: Whether ``residual <= tol``.
        method: The method used.
    """

    q: FloatArray
    iterations: int
    residual: float
    converged: bool
    method: str


def solve_linear(J: FloatArray, b: FloatArray) -> FloatArray | None:
    """x with J x = b for the symmetric J = ∂²U/∂q²: Cholesky, LU if not positive definite."""
    _, x, info = lapack.dposv(J, b)
    if info == 0:
        return x
    _, _, x, info = lapack.dgesv(J, b)
    return x if info == 0 else None


def contraction_constant(robot: VSARobot) -> float:
    """α₂ of (45) at ``robot.sigma`` [N m/rad]: an upper bound of λ(∂²U/∂q²), cached per σ."""
    key = ("alpha2", robot.sigma.tobytes())
    if key not in robot._cache:
        report = robot.check_conditions()
        robot._cache[key] = 1.05 * report.alpha2
    return robot._cache[key]


def solve_qbar(
    robot: VSARobot,
    theta: VectorLike,
    q0: VectorLike | None = None,
    method: str = "newton",
    tol: float = 1e-10,
    max_iter: int | None = None,
    *,
    sigma: VectorLike | None = None,
    alpha2: float | None = None,
    raise_on_failure: bool = True,
) -> QbarResult:
    """Solve (61) for q̄(θ): the link position the springs hold statically at motor position θ.

    Args:
        robot: The robot.
        theta: Motor positions θ [rad].
        q0: Start (warm start: the previous q̄); default θ.
        method: ``"newton"`` or ``"fixed_point"`` (the contraction (48)).
        tol: Required max |g(q̄) − ψ(θ − q̄)| [N m].
        max_iter: Most updates of q; default 50 for Newton, 10 000 for the contraction.
        sigma: Stiffness adjusters [rad]; default ``robot.sigma``.
        alpha2: The contraction constant α₂ [N m/rad]; default :func:`contraction_constant`.
        raise_on_failure: Raise :class:`ConvergenceError` if not converged (else return it
            with ``converged=False``).
    """
    if method not in METHODS:
        raise VsaPinError(f"unknown method '{method}'; methods are: {', '.join(METHODS)}")
    theta = robot.vector(theta, "theta")
    q = theta.copy() if q0 is None else robot.vector(q0, "q0").copy()
    bank = robot.spring_bank(sigma)
    n_max = DEFAULT_MAX_ITER[method] if max_iter is None else int(max_iter)
    if method == "newton":
        q, it, res = _newton(robot, bank, theta, q, tol, n_max)
    else:
        if alpha2 is None:
            alpha2 = contraction_constant(robot) if sigma is None else 1.05 * _alpha2_at(robot, sigma)
        q, it, res = _fixed_point(robot, bank, theta, q, tol, n_max, float(alpha2))
    result = QbarResult(q=q, iterations=it, residual=res, converged=res <= tol, method=method)
    if not result.converged and raise_on_failure:
        raise ConvergenceError(
            f"q̄ ({method}) did not converge in {it} iterations: residual {res:.3g} N m > tol {tol:.3g} N m; "
            "check the springs hold the arm (robot.check_conditions()) or raise max_iter",
            result,
        )
    return result


def _alpha2_at(robot: VSARobot, sigma: VectorLike) -> float:
    saved = robot.sigma
    try:
        robot.sigma = sigma
        return robot.check_conditions().alpha2
    finally:
        robot.sigma = saved


def _newton(robot, bank, theta, q, tol, n_max):  # type: ignore[no-untyped-def]
    gj = robot.gravity_and_jacobian
    diag = np.diag_indices(robot.nq)
    g, G = gj(q)
    tau, k = bank.evaluate(theta - q)
    F = g - tau
    res = float(np.max(np.abs(F)))
    merit = float(F @ F)
    it = 0
    while res > tol and it < n_max:
        if not math.isfinite(res):
            break
        G[diag] += k
        dq = solve_linear(G, F)
        if dq is None:
            break
        big = float(np.max(np.abs(dq)))
        if big > MAX_STEP:
            dq *= MAX_STEP / big
        t = 1.0
        for _ in range(30):  # backtracking on ½‖F‖² (Armijo); the full step nearly always passes
            q_new = q - t * dq
            g, G = gj(q_new)
            tau, k = bank.evaluate(theta - q_new)
            F_new = g - tau
            merit_new = float(F_new @ F_new)
            if merit_new <= (1.0 - 1e-4 * t) * merit or merit_new == 0.0:
                break
            t *= 0.5
        it += 1
        q, F, merit = q_new, F_new, merit_new
        res = float(np.max(np.abs(F)))
    return q, it, res


def _fixed_point(robot, bank, theta, q, tol, n_max, alpha2):  # type: ignore[no-untyped-def]
    model, data, config = robot.model, robot.data, robot.configuration
    gravity = pin.computeGeneralizedGravity
    inv = 1.0 / alpha2
    F = gravity(model, data, config(q)) - bank.torque(theta - q)
    res = float(np.max(np.abs(F)))
    it = 0
    while res > tol and it < n_max and math.isfinite(res):
        q = q - inv * F  # (48): q_i = W(θ, q_{i-1}) of (45)
        F = gravity(model, data, config(q)) - bank.torque(theta - q)
        res = float(np.max(np.abs(F)))
        it += 1
    return q, it, res


def qbar_jacobian(
    robot: VSARobot, theta: VectorLike, qbar: VectorLike, sigma: VectorLike | None = None
) -> FloatArray:
    """J_q̄ = ∂q̄/∂θ = (K + ∂g/∂q)⁻¹ K at (θ, q̄) (25), K = diag(∂ψ/∂φ(θ − q̄, σ)) [rad/rad]."""
    theta = robot.vector(theta, "theta")
    qbar = robot.vector(qbar, "qbar")
    k = robot.spring_bank(sigma).stiffness(theta - qbar)
    _, G = robot.gravity_and_jacobian(qbar)
    G[np.diag_indices(robot.nq)] += k
    return np.linalg.solve(G, np.diag(k))

