"""The link-side equivalent position q̄(θ): the q solving ψ(θ − q, σ) = g(q) (61), and J_q̄ (25).

Two methods:

* ``"newton"`` (default): Newton's method on f_q(q) = g(q) − ψ(θ − q, σ) with Jacobian
  ∂f_q/∂q = ∂g/∂q + K(θ − q) (62), globalised by backtracking on ½‖f_q‖² and a bounded
  step. Under (7) the Jacobian is positive definite everywhere, so the iteration converges
  from any start; warm-started it needs one or two steps. It runs on the robot's backend
  (:class:`~vsa_pin.backends.QbarSolver`).
* ``"fixed_point"``: the paper's contraction q_i = q_{i-1} − f_q(θ, q_{i-1})/α₂ (44)–(48),
  with α₂ the largest eigenvalue of ∂²U/∂q² over the admissible deflection range (from
  :func:`~vsa_pin.conditions.check_conditions`, cached per σ). It converges linearly with
  rate about 1 − α₁/α₂. A reference method: pure Python on every backend (about 30 µs an
  iteration on the Panda).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..backends import QbarSolver
from ..backends.python import _lapack
from ..exceptions import ConvergenceError, VsaPinError
from .robot import VectorLike, VSARobot

__all__ = [
    "METHODS",
    "QbarResult",
    "RTOL",
    "check_tolerances",
    "contraction_constant",
    "qbar_jacobian",
    "solve_qbar",
    "solver_result",
]

FloatArray = NDArray[np.float64]

METHODS = ("fixed_point", "newton")
"""Methods accepted by :func:`solve_qbar`."""

RTOL = 1e-14
"""Default relative tolerance of the Newton solve: about 45 ε, of the springs' torque scale
s = maxⱼ kⱼ(|θⱼ| + |qⱼ|) + |τⱼ| (what round-off leaves of ψ(θ − q) on stiff springs)."""

NEWTON_MAX_ITER = 50  # Newton updates at most, by default


class QbarResult(NamedTuple):
    """Result of :func:`solve_qbar` (immutable).

    Attributes:
        q: q̄ [rad], one entry per joint.
        iterations: Updates of q made (0 when the start already solved (61)).
        residual: max |g(q̄) − ψ(θ − q̄, σ)| [N m], the error in (61).
        converged: Whether ``residual <= tol``.
        method: The method used.
        theta: The motor positions θ [rad] it solves (61) for.
        factor: Cholesky factor of ∂²U/∂q² = ∂g/∂q + K at q̄ and the stiffnesses K, or
            None (contraction, or not converged); used by :attr:`jacobian` and :meth:`predict`.
        gravity: g(q̄) [N m] (Newton only, else None).
        threshold: The residual [N m] it had to reach: tol + rtol · s (Newton), tol (contraction).
        scale: s = maxⱼ kⱼ(|θⱼ| + |q̄ⱼ|) + |τⱼ| [N m], the springs' round-off scale (Newton).
        coupling: ∂²U/∂q∂θ (n × m) [N m/rad] at the solution of a robot with stiffness motors or pairs (m > n),
            None with one motor per joint (where it is −K).

    Pass a result as ``q0`` of the next :func:`solve_qbar` to warm-start from the
    first-order prediction :meth:`predict`.
    """

    q: FloatArray
    iterations: int
    residual: float
    converged: bool
    method: str
    theta: FloatArray | None = None
    factor: tuple[FloatArray, FloatArray] | None = None
    gravity: FloatArray | None = None
    threshold: float = math.nan
    scale: float = 0.0
    coupling: FloatArray | None = None

    @property
    def jacobian(self) -> FloatArray | None:
        """J_q̄ = ∂q̄/∂θ = (∂g/∂q + K)⁻¹ K (25) at the solution [rad/rad], n × m with m motors:
        −(∂g/∂q + ∂²U/∂q²)⁻¹ ∂²U/∂q∂θ; None if not available."""
        if self.factor is None:
            return None
        c, k = self.factor
        if self.coupling is not None:
            return -_lapack().dpotrs(c, self.coupling)[0]
        return _lapack().dpotrs(c, np.diag(k).T)[0]

    def jacobian_transpose_dot(self, v: FloatArray) -> FloatArray:
        """J_q̄ᵀ v = K (∂g/∂q + K)⁻¹ v, without forming J_q̄ (the term of (27), (66)); m entries with m motors."""
        if self.factor is None:
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        c, k = self.factor
        if self.coupling is not None:
            return -self.coupling.T @ _lapack().dpotrs(c, v)[0]
        return k * _lapack().dpotrs(c, v)[0]

    def predict(self, theta: FloatArray) -> FloatArray:
        """First-order prediction q̄ + J_q̄ (θ − θ_prev) [rad] of q̄ at new motor positions θ [rad]."""
        if self.factor is None or self.theta is None:
            return self.q.copy()
        c, k = self.factor
        if self.coupling is not None:
            return self.q - _lapack().dpotrs(c, self.coupling @ (theta - self.theta))[0]
        return self.q + _lapack().dpotrs(c, k * (theta - self.theta))[0]

    def __repr__(self) -> str:
        return (
            f"QbarResult(q={self.q!r}, iterations={self.iterations}, residual={self.residual:.3g}, "
            f"converged={self.converged}, method={self.method!r})"
        )


def contraction_constant(robot: VSARobot, sigma: VectorLike | None = None) -> float:
    """α₂ of (45) at σ (default ``robot.sigma``) [N m/rad]: 1.05 × the largest eigenvalue of
    ∂²U/∂q² estimated by ``check_conditions``, cached per σ."""
    sigma = robot.sigma if sigma is None else robot.vector(sigma, "sigma")

    def compute() -> float:
        with robot.at_sigma(sigma):
            return 1.05 * robot.check_conditions().alpha2

    return float(robot.cached(("alpha2", sigma.tobytes()), compute))


def solve_qbar(
    robot: VSARobot,
    theta: VectorLike,
    q0: VectorLike | QbarResult | None = None,
    method: str = "newton",
    tol: float = 1e-10,
    max_iter: int | None = None,
    *,
    rtol: float = RTOL,
    sigma: VectorLike | None = None,
    alpha2: float | None = None,
    raise_on_failure: bool = True,
) -> QbarResult:
    """Solve (61) for q̄(θ): the link position the springs hold statically at motor position θ.

    Args:
        robot: The robot.
        theta: Motor positions θ [rad].
        q0: Start: a vector [rad], or the previous :class:`QbarResult` (warm start from the
            first-order prediction q̄_prev + J_q̄ (θ − θ_prev), O(|Δθ|²) from the answer);
            default θ.
        method: ``"newton"`` or ``"fixed_point"`` (the contraction (48)).
        tol: Required max |g(q̄) − ψ(θ − q̄)| [N m], > 0.
        max_iter: Most updates of q (≥ 1); default 50 for Newton, 10 000 for the contraction.
        rtol: Newton also stops at a residual ≤ tol + rtol · s, s = maxⱼ kⱼ(|θⱼ| + |q̄ⱼ|) + |τⱼ|
            [N m] the springs' torque scale, below which round-off keeps very stiff springs
            (10⁶–10⁷ N m/rad); ≥ 0. The contraction uses ``tol`` alone.
        sigma: Stiffness adjusters [rad]; default ``robot.sigma``.
        alpha2: The contraction constant α₂ [N m/rad]; default :func:`contraction_constant`.
        raise_on_failure: Raise :class:`ConvergenceError` if not converged (else return it
            with ``converged=False``).
    """
    if method not in METHODS:
        raise VsaPinError(f"unknown method '{method}'; methods are: {', '.join(METHODS)}")
    check_tolerances(tol, rtol, max_iter)
    many = robot.has_stiffness_motors
    theta = robot.motor_vector(theta, "theta") if many else robot.vector(theta, "theta")
    if many and sigma is not None:
        raise VsaPinError("solve_qbar(sigma=) is for robots whose sigma is a parameter: with stiffness motors or "
                          "pairs σ is part of θ")
    if q0 is None:
        q = robot.position_coordinates(theta).copy() if many else theta.copy()
    elif isinstance(q0, QbarResult):
        q = q0.predict(theta)
    else:
        q = robot.vector(q0, "q0").copy()
    if method == "newton":
        if sigma is None:
            solver = robot.cached("qbar_solver", robot.engine.qbar_solver)
        else:
            solver = robot.engine.qbar_solver(robot.spring_bank(sigma))
        solver.solve(theta, q, tol, rtol, NEWTON_MAX_ITER if max_iter is None else int(max_iter))
        result = solver_result(solver)
    else:
        n_max = 10_000 if max_iter is None else int(max_iter)
        if alpha2 is None:
            alpha2 = contraction_constant(robot, sigma)
        bank = robot.spring_bank(sigma)
        q, it, res = _fixed_point(robot, bank, theta, q, tol, n_max, float(alpha2))
        result = QbarResult(q, it, res, res <= tol, method, theta.copy(), threshold=tol)
    if not result.converged and raise_on_failure:
        raise not_converged(result, tol, rtol)
    return result


def check_tolerances(tol: float, rtol: float, max_iter: int | None) -> None:
    """Refuse a tolerance or iteration count the solve cannot honour."""
    if type(tol) is float and type(rtol) is float and max_iter is None and 0.0 < tol < math.inf and 0.0 <= rtol < math.inf:
        return  # the usual call, every cycle: plain floats in range
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise VsaPinError(f"tol must be a number > 0 N m (got {tol!r})")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and rtol >= 0):
        raise VsaPinError(f"rtol must be a number ≥ 0 (got {rtol!r})")
    if max_iter is not None and (isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1):
        raise VsaPinError(f"max_iter must be a whole number ≥ 1 or None (got {max_iter!r})")


def not_converged(result: QbarResult, tol: float, rtol: float) -> ConvergenceError:
    """The error for a q̄ solve that did not reach its threshold, with the remedy that works."""
    head = (
        f"q̄ ({result.method}) did not converge in {result.iterations} iterations: residual "
        f"{result.residual:.3g} N m > {result.threshold:.3g} N m"
    )
    scale = result.scale
    theta = None if result.theta is None else np.asarray(result.theta, dtype=float)
    if theta is not None and not np.all(np.isfinite(theta)):  # the input, not the springs
        bad = ", ".join(str(int(i)) for i in np.flatnonzero(~np.isfinite(theta)))
        return ConvergenceError(f"{head}: θ is not finite (at joint index {bad}); check where θ comes from, not the springs", result)
    if scale > 0 and result.residual <= 1e3 * np.finfo(float).eps * scale:  # round-off: the springs are too stiff for tol
        remedy = (
            f" (tol {tol:.3g} N m + rtol {rtol:.3g} × {scale:.3g} N m, the springs' torque scale); "
            f"round-off leaves up to {16 * np.finfo(float).eps * scale:.2g} N m with springs this stiff: "
            f"pass rtol={max(RTOL, rtol, 4 * result.residual / scale):.2g} (the default) or tol={2 * result.residual:.2g}"
        )
    else:
        remedy = "; check the springs hold the arm (robot.check_conditions()) or raise max_iter"
    return ConvergenceError(head + remedy, result)


def solver_result(solver: QbarSolver) -> QbarResult:
    """The :class:`QbarResult` of a backend solver's last solve."""
    q, iterations, residual, converged, theta, factor, stiffness, gravity, threshold, scale = solver.results()
    return QbarResult(
        q, iterations, residual, bool(converged), "newton", theta,
        None if factor is None else (factor, stiffness), gravity, threshold, scale,
        None if factor is None else getattr(solver, "coupling", None),
    )


def _fixed_point(
    robot: VSARobot, bank: Any, theta: FloatArray, q: FloatArray, tol: float, n_max: int, alpha2: float
) -> tuple[FloatArray, int, float]:
    model, data, config = robot.model, robot.data, robot.configuration
    gravity = pin.computeGeneralizedGravity
    inv = 1.0 / alpha2
    if robot.has_stiffness_motors:
        el = robot._elastic

        def springs(qq: FloatArray) -> FloatArray:
            return el.link_torque(theta, qq, bank)
    else:
        def springs(qq: FloatArray) -> FloatArray:
            return bank.torque(theta - qq)
    F = gravity(model, data, config(q)) - springs(q)
    res = abs(F).max()
    it = 0
    while res > tol and it < n_max and res < math.inf:
        q = q - inv * F  # (48): q_i = W(θ, q_{i-1}) of (45)
        F = gravity(model, data, config(q)) - springs(q)
        res = abs(F).max()
        it += 1
    return q, it, float(res)


def qbar_jacobian(
    robot: VSARobot, theta: VectorLike, qbar: VectorLike, sigma: VectorLike | None = None
) -> FloatArray:
    """J_q̄ = ∂q̄/∂θ = (K + ∂g/∂q)⁻¹ K at (θ, q̄) (25), K = diag(∂ψ/∂φ(θ − q̄, σ)) [rad/rad].

    With m motors (stiffness motors, pairs) J_q̄ = −(∂g/∂q + ∂²U/∂q²)⁻¹ ∂²U/∂q∂θ, n × m (the general (25)).
    """
    if robot.has_stiffness_motors:
        if sigma is not None:
            raise VsaPinError("qbar_jacobian(sigma=) is for robots whose sigma is a parameter: with stiffness motors "
                              "or pairs σ is part of θ")
        th = robot.motor_vector(theta, "theta")
        qb = robot.vector(qbar, "qbar")
        A = robot.gravity_jacobian(qb) + np.diag(robot.joint_stiffness(th, qb))
        return np.asarray(-np.linalg.solve(A, robot.elastic_coupling(th, qb)), dtype=float)
    theta = robot.vector(theta, "theta")
    qbar = robot.vector(qbar, "qbar")
    k = robot.spring_bank(sigma).stiffness(theta - qbar)
    G = robot.gravity_jacobian(qbar)
    K = np.diag(k)
    return np.asarray(np.linalg.solve(G + K, K), dtype=float)
