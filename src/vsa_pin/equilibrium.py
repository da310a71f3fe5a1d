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
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg import lapack

from .exceptions import ConvergenceError, VsaPinError
from .native import load_kernel
from .robot import VSARobot, VectorLike

__all__ = ["METHODS", "QbarResult", "contraction_constant", "qbar_jacobian", "solve_qbar"]

FloatArray = NDArray[np.float64]

METHODS = ("fixed_point", "newton")
"""Methods accepted by :func:`solve_qbar`."""

MAX_STEP = 0.5  # [rad] largest Newton step on any joint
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

    @property
    def jacobian(self) -> FloatArray | None:
        """J_q̄ = ∂q̄/∂θ = (∂g/∂q + K)⁻¹ K (25) at the solution [rad/rad]; None if not available."""
        if self.factor is None:
            return None
        c, k = self.factor
        return lapack.dpotrs(c, np.diag(k).T)[0]

    def jacobian_transpose_dot(self, v: FloatArray) -> FloatArray:
        """J_q̄ᵀ v = K (∂g/∂q + K)⁻¹ v, without forming J_q̄ (the term of (27), (66))."""
        if self.factor is None:
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        c, k = self.factor
        return k * lapack.dpotrs(c, v)[0]

    def predict(self, theta: FloatArray) -> FloatArray:
        """First-order prediction q̄ + J_q̄ (θ − θ_prev) [rad] of q̄ at new motor positions θ [rad]."""
        if self.factor is None or self.theta is None:
            return self.q.copy()
        c, k = self.factor
        return self.q + lapack.dpotrs(c, k * (theta - self.theta))[0]

    def __repr__(self) -> str:
        return (
            f"QbarResult(q={self.q!r}, iterations={self.iterations}, residual={self.residual:.3g}, "
            f"converged={self.converged}, method={self.method!r})"
        )


def contraction_constant(robot: VSARobot, sigma: VectorLike | None = None) -> float:
    """α₂ of (45) at σ (default ``robot.sigma``) [N m/rad]: 1.05 × the largest eigenvalue of
    ∂²U/∂q² estimated by ``check_conditions``, cached per σ."""
    sigma = robot.sigma if sigma is None else robot.vector(sigma, "sigma")
    key = ("alpha2", sigma.tobytes())
    if key not in robot._cache:
        with robot.at_sigma(sigma):
            robot._cache[key] = 1.05 * robot.check_conditions().alpha2
    return robot._cache[key]


def solve_qbar(
    robot: VSARobot,
    theta: VectorLike,
    q0: VectorLike | QbarResult | None = None,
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
        q0: Start: a vector [rad], or the previous :class:`QbarResult` (warm start from the
            first-order prediction q̄_prev + J_q̄ (θ − θ_prev), O(|Δθ|²) from the answer);
            default θ.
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
    if q0 is None:
        q = theta.copy()
    elif isinstance(q0, QbarResult):
        q = q0.predict(theta)
    else:
        q = robot.vector(q0, "q0").copy()
    bank = robot._bank if sigma is None else robot.spring_bank(sigma)
    factor = g = None
    if method == "newton" and sigma is None and robot.kernel is not None:  # the compiled solver
        solver = qbar_solver(robot)
        solver.solve(theta, q, tol, NEWTON_MAX_ITER if max_iter is None else int(max_iter))
        result = native_state(solver, tol)
    elif method == "newton":
        q, it, res, G, k, g = _newton(robot, bank, theta, q, tol, NEWTON_MAX_ITER if max_iter is None else int(max_iter))
        if res <= tol:
            factor = _factorize(G, k)
        result = QbarResult(q, it, res, res <= tol, method, theta.copy(), factor, g)
    else:
        n_max = 10_000 if max_iter is None else int(max_iter)
        if alpha2 is None:
            alpha2 = contraction_constant(robot, sigma)
        q, it, res = _fixed_point(robot, bank, theta, q, tol, n_max, float(alpha2))
        result = QbarResult(q, it, res, res <= tol, method, theta.copy())
    if not result.converged and raise_on_failure:
        raise not_converged(result, tol)
    return result


def not_converged(result: QbarResult, tol: float) -> ConvergenceError:
    """The error for a q̄ solve that did not reach ``tol`` [N m]."""
    return ConvergenceError(
        f"q̄ ({result.method}) did not converge in {result.iterations} iterations: residual "
        f"{result.residual:.3g} N m > tol {tol:.3g} N m; "
        "check the springs hold the arm (robot.check_conditions()) or raise max_iter",
        result,
    )


def qbar_solver(robot: VSARobot) -> Any:
    """The robot's compiled Newton solver of (61) for :func:`solve_qbar` (made on first use)."""
    solver = robot._cache.get("qbar_solver")
    if solver is None:
        solver = robot._cache["qbar_solver"] = load_kernel().QbarSolver(robot.kernel)
    return solver


def native_state(solver: Any, tol: float) -> QbarResult:
    """The :class:`QbarResult` of a compiled solver's last solve."""
    res = solver.residual
    factor = solver.factor
    return QbarResult(
        solver.q, solver.iterations, res, res <= tol, "newton", solver.theta,
        None if factor is None else (factor, solver.stiffness), solver.gravity,
    )


def _lu_solve(J: FloatArray, b: FloatArray) -> FloatArray | None:
    """x with J x = b for a square J, by LU (the fallback where Cholesky fails)."""
    _, _, x, info = lapack.dgesv(J, b)
    return x if info == 0 else None


def _newton(robot, bank, theta, q, tol, n_max):  # type: ignore[no-untyped-def]
    """Globalised Newton on f_q(q) = g(q) − ψ(θ − q); returns q, iterations, residual, ∂g/∂q, K, g.

    The hot path of the link-side controller: few NumPy calls per iteration, the gravity
    and its derivative from one Pinocchio call, Cholesky on the transposed (Fortran-ordered)
    view of the symmetric C-ordered matrix Pinocchio returns, so nothing is copied.
    """
    model, data = robot.model, robot.data
    gder = pin.computeGeneralizedGravityDerivatives
    config = robot.configuration if robot._cont_v.size else None
    evaluate = bank.evaluate if bank.single is None else bank.single.evaluate
    posv = lapack.dposv
    n1 = robot.nq + 1
    G = gder(model, data, q if config is None else config(q))
    tau, k = evaluate(theta - q)
    F = data.g - tau
    res = abs(F).max()
    it = 0
    while res > tol and it < n_max and res < math.inf:
        G.ravel()[::n1] += k  # ∂²U/∂q² = ∂g/∂q + K (62); ravel is a view of the C-ordered G
        _, dq, info = posv(G.T, F)
        if info:
            dq = _lu_solve(G, F)  # not positive definite here: (7) fails at q
            if dq is None:
                break
        if res > 1.0:  # far from q̄: bound the step
            big = abs(dq).max()
            if big > MAX_STEP:
                dq *= MAX_STEP / big
        t = 1.0
        while True:  # backtracking on max|f_q| (Armijo); the full step nearly always passes
            q_new = q - dq if t == 1.0 else q - t * dq
            G = gder(model, data, q_new if config is None else config(q_new))
            tau, k = evaluate(theta - q_new)
            F = data.g - tau
            res_new = abs(F).max()
            if res_new <= (1.0 - 1e-4 * t) * res or t < 1e-6:
                break
            t *= 0.5
        it += 1
        q, res = q_new, res_new
    return q, it, float(res), G, k, data.g.copy()


def _fixed_point(robot, bank, theta, q, tol, n_max, alpha2):  # type: ignore[no-untyped-def]
    model, data, config = robot.model, robot.data, robot.configuration
    gravity = pin.computeGeneralizedGravity
    inv = 1.0 / alpha2
    F = gravity(model, data, config(q)) - bank.torque(theta - q)
    res = abs(F).max()
    it = 0
    while res > tol and it < n_max and res < math.inf:
        q = q - inv * F  # (48): q_i = W(θ, q_{i-1}) of (45)
        F = gravity(model, data, config(q)) - bank.torque(theta - q)
        res = abs(F).max()
        it += 1
    return q, it, float(res)


def qbar_jacobian(
    robot: VSARobot, theta: VectorLike, qbar: VectorLike, sigma: VectorLike | None = None
) -> FloatArray:
    """J_q̄ = ∂q̄/∂θ = (K + ∂g/∂q)⁻¹ K at (θ, q̄) (25), K = diag(∂ψ/∂φ(θ − q̄, σ)) [rad/rad]."""
    theta = robot.vector(theta, "theta")
    qbar = robot.vector(qbar, "qbar")
    k = robot.spring_bank(sigma).stiffness(theta - qbar)
    G = robot.gravity_jacobian(qbar)
    K = np.diag(k)
    return np.linalg.solve(G + K, K)


def _factorize(G: FloatArray, k: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """Cholesky factor of ∂g/∂q + K (G, C-ordered as Pinocchio returns it, is overwritten), or None."""
    G.ravel()[:: G.shape[0] + 1] += k
    c, info = lapack.dpotrf(G.T, overwrite_a=1, clean=0)
    return (c, k) if info == 0 else None

