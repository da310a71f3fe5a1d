"""The passive link-side equivalent controller (66) / (27): gravity compensation on q̄(θ).

On a robot with stiffness motors or motor pairs (m motors > n joints) it is the generalised (66)
of the energy construction: u = −∂V_c/∂θ − K_D θ̇ with
V_c(θ) = −U(θ, q̄) − V_g(q̄) + ½|q̄ − q_d|²_KP + ½|s(θ) − s_d|²_KS, that is
u = ∂U/∂θ(θ, q̄) − J_q̄ᵀ K_P (q̄ − q_d) − (∂s/∂θ)ᵀ K_S (s − s_d) − K_D θ̇, which regulates the
links to q_d and the stiffness coordinates s to s_d together.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..backends import LoopLaw, QbarSolver
from ..dynamics.equilibrium import (
    NEWTON_MAX_ITER,
    RTOL,
    QbarResult,
    check_tolerances,
    not_converged,
    solver_result,
)
from ..exceptions import ConvergenceError, VsaPinError
from ..dynamics.robot import VectorLike, VSARobot
from .base import Controller, FloatArray, Measurements, _StiffnessControl, _StiffnessGoal, has_stiffness_motors, refuse_stiffness

__all__ = ["LinkSideController"]


class ViaQbar:
    """q̄(θ) of a robot with m motors: the q solving g(q) + ∂U/∂q(θ, q) = 0 (the general (61)), by Newton's
    method on f(q) = g(q) − τ_s(θ, q) with Jacobian H = ∂g/∂q + ∂²U/∂q² (62), warm-started from the last solve,
    globalised by backtracking on ½‖f‖²; and J_q̄ = −H⁻¹ ∂²U/∂q∂θ (n×m).

    Attributes:
        q: q̄ [rad] of the last solve (None before the first).
        hessian: H [N m/rad] at q̄ (n×n), for J_q̄.
        converged: Whether the last solve reached its tolerance.
        residual: max |f(q̄)| [N m] of the last solve.
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.q: FloatArray | None = None
        self.hessian: FloatArray | None = None
        self.converged = False
        self.residual = float("nan")
        self.iterations = 0
        self._last: tuple[FloatArray, FloatArray] | None = None

    def forget(self) -> None:
        """Drop the warm start."""
        self.q = None
        self.hessian = None
        self._last = None

    def predict(self, theta: FloatArray) -> FloatArray | None:
        """The first-order prediction q̄ + J_q̄ (θ − θ_last) [rad] from the last solve and its coupling (None without)."""
        if self._last is None or self.q is None or self.hessian is None:
            return self.q
        theta_last, coupling = self._last
        return np.asarray(self.q - np.linalg.solve(self.hessian, coupling @ (theta - theta_last)))

    def keep(self, theta: FloatArray, coupling: FloatArray) -> None:
        """Keep θ and ∂²U/∂q∂θ at the last q̄, for the next solve's prediction."""
        self._last = (np.array(theta, dtype=float), coupling)

    def solve(self, theta: FloatArray, q0: FloatArray | None = None, tol: float = 1e-10, rtol: float = RTOL,
              max_iter: int = NEWTON_MAX_ITER) -> FloatArray:
        """q̄ [rad] at motor positions θ [rad] (m), from ``q0`` (default: the last q̄, else the position coordinates)."""
        r = self.robot
        theta = np.asarray(theta, dtype=float)
        if q0 is None:
            q0 = self.predict(theta)
        if q0 is None:
            q0 = np.asarray(r.position_coordinates(theta), dtype=float)
        q = np.array(q0, dtype=float)

        def residual(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            g = r.gravity(q)
            tau = np.asarray(r.elastic_link_torque(theta, q), dtype=float)
            return g - tau, g, tau

        f, g, tau = residual(q)
        self.iterations = 0
        converged = False
        for it in range(max_iter + 1):
            scale = float(np.max(np.abs(tau)) + np.max(np.abs(g))) if len(q) else 0.0
            worst = float(np.max(np.abs(f))) if len(q) else 0.0
            H = r.gravity_jacobian(q) + np.diag(np.asarray(r.joint_stiffness(theta, q), dtype=float))
            if worst <= tol + rtol * scale:
                converged = True
                break
            if it == max_iter:
                break
            step = np.linalg.solve(H, f)
            norm0, a = float(f @ f), 1.0
            for _ in range(30):  # backtracking on ½‖f‖²
                trial = q - a * step
                f_t, g_t, tau_t = residual(trial)
                if np.all(np.isfinite(f_t)) and float(f_t @ f_t) < norm0:
                    break
                a *= 0.5
            q, f, g, tau = trial, f_t, g_t, tau_t
            self.iterations += 1
        self.q, self.hessian, self.converged, self.residual = q, H, converged, float(np.max(np.abs(f))) if len(q) else 0.0
        return q

    def jacobian(self, theta: FloatArray) -> FloatArray:
        """J_q̄ = −H⁻¹ ∂²U/∂q∂θ (n×m) at the last q̄."""
        if self.q is None or self.hessian is None:
            raise ConvergenceError("J_q̄ needs a q̄ solve first")
        return np.asarray(-np.linalg.solve(self.hessian, self.robot.elastic_coupling(theta, self.q)))


class LinkSideController(_StiffnessControl, Controller):
    """u = g(q̄) − J_q̄ᵀ K_P (q̄ − q_d) − K_D θ̇ (66), q̄ = q̄(θ) solving (61) every cycle.

    Reads θ and θ̇ only: q̄ is computed from θ (Newton, warm-started from the previous
    cycle's result, so one step per cycle at 3.33 kHz). Stable for any K_P ⪰ 0 under
    (7), (8) (Proposition 1); K_P = K_D = 0 is the zero-torque, gravity-compensated mode
    of Fig. 7, in which the motor follows the link and q̄ tracks q.

    The whole cycle, the q̄ solve, J_q̄ᵀ and u, is one call into the robot's backend
    (:meth:`~vsa_pin.backends.QbarSolver.link_side`); the compiled loop runs it for stretches of
    cycles (:meth:`loop_law`).

    On a robot with stiffness motors or motor pairs (m > n) it is the generalised (66) (module doc):
    u = ∂U/∂θ(θ, q̄) − J_q̄ᵀ K_P (q̄ − q_d) − (∂s/∂θ)ᵀ K_S (s − s_d) − K_D θ̇, J_q̄ (n×m), K_D m×m,
    the Lyapunov function V = H + V_c with V_c = −U(θ, q̄) − V_g(q̄) + ½|q̄ − q_d|²_KP + ½|s − s_d|²_KS
    (:meth:`shaping_energy`). It runs in Python on every backend (:meth:`loop_law` is None there).
    A ``SigmaChange`` on such a robot changes the stiffness target s_d (:meth:`set_stiffness_target`).

    Args:
        kd: K_D [N m s/rad] on θ̇: a scalar, one value per motor, a mapping by motor name or an m×m matrix.
        sigma_des: The stiffness coordinates' target s_d [rad] (robots with stiffness motors or pairs only):
            a scalar, m − n values (one per such joint, in joint order), a mapping by joint name, or a
            reference s_d(t) (a :class:`~vsa_pin.Trajectory` or a callable of t [s]); default the initial σ.
        ks: K_S [N m/rad of s], on s − s_d: a scalar, m − n values or a mapping by joint name; default 1.
        stiffness_des: In place of ``sigma_des``, the joint stiffness k_d = ∂²U/∂q² [N m/rad] wanted at
            q_d (scalar, values or mapping by joint name, or a reference k_d(t)); s_d solves K(θ, q_d) = k_d
            with the arm held at rest at q_d, refused where no s in the motor's range reaches it.
        tol: Tolerance of the q̄ solve [N m].
        rtol: Its relative tolerance, of the springs' torque scale (:func:`~vsa_pin.solve_qbar`).

    Attributes:
        last: The :class:`~vsa_pin.QbarResult` of the last cycle (None before the first; None with m > n).
        solver: The backend's solver of (61) that this controller warm-starts (a :class:`ViaQbar` with m > n).
    """

    equation = "(66)"

    def __init__(
        self, robot: VSARobot, kp: ArrayLike, kd: ArrayLike, q_des: VectorLike, sigma_des: Any = None, ks: Any = None,
        stiffness_des: Any = None, tol: float = 1e-10, rtol: float = RTOL,
    ) -> None:
        check_tolerances(tol, rtol, None)
        self.tol = tol
        self.rtol = rtol
        self.goal: _StiffnessGoal | None = None
        self.via = has_stiffness_motors(robot)
        if self.via:
            self.solver: Any = ViaQbar(robot)
            self.goal = _StiffnessGoal(robot, type(self).__name__, sigma_des, ks, stiffness_des)
        else:
            refuse_stiffness(robot, type(self).__name__, sigma_des, ks, stiffness_des)
            self.solver = robot.engine.qbar_solver()
        super().__init__(robot, kp, kd, q_des)
        if self.goal is not None:
            self.goal.check_motors(self.q_des)

    def reset(self) -> None:
        super().reset()
        self.solver.forget()

    def _target_changed(self) -> None:
        goal = self.goal
        if goal is not None and goal.wanted is not None and goal.stiffness_reference is None:  # k_d holds at the new q_d
            goal.track(0.0, self.q_des)

    def track(self, t: float) -> None:
        super().track(t)
        if self.goal is not None:
            self.goal.track(t, self.q_des)

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if self.via or not self._law_is(LinkSideController):
            return None
        q_des = self.target_rows(times)
        return LoopLaw("link_side", {
            "solver": self.solver, "q_des": q_des, "kp": self.kp.matrix, "kd": self.kd.matrix, "tol": self.tol,
            "rtol": self.rtol, "max_iter": NEWTON_MAX_ITER,
        }, q_des)

    @property
    def last(self) -> QbarResult | None:
        if self.via:
            return None
        return solver_result(self.solver) if self.solver.solved else None

    def compute(self, state: Measurements) -> FloatArray:
        if self.via:
            return self._compute_via(state)
        u, _, _ = self.solver.link_side(
            state.theta, state.dtheta, self.q_des, self.kp, self.kd, self.tol, self.rtol, NEWTON_MAX_ITER
        )
        if not self.solver.converged:
            raise not_converged(solver_result(self.solver), self.tol, self.rtol)
        if not self.solver.has_factor:
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        return u

    def compute_general(self, state: Measurements, solver: ViaQbar | None = None) -> FloatArray:
        """u [N m] (m) of the generalised (66) evaluated on the robot's elastic potential U(θ, q), for any m:
        u = ∂U/∂θ(θ, q̄) − J_q̄ᵀ K_P (q̄ − q_d) − (∂s/∂θ)ᵀ K_S (s − s_d) − K_D θ̇, q̄ by :class:`ViaQbar`.

        :meth:`compute` is this law where m > n; with one motor per joint it equals (66) (∂U/∂θ(θ, q̄) = g(q̄))
        and :meth:`compute` runs (66) on the robot's backend. ``solver``: the :class:`ViaQbar` to warm-start
        (default the controller's own where m > n, a fresh one otherwise).
        """
        if solver is None:
            solver = self.solver if self.via else ViaQbar(self.robot)
        return self._general(state, solver)

    def _compute_via(self, state: Measurements) -> FloatArray:
        return self._general(state, self.solver)

    def _general(self, state: Measurements, solver: ViaQbar) -> FloatArray:
        """The generalised (66) on m motors."""
        r, goal = self.robot, self.goal
        theta = np.asarray(state.theta, dtype=float)
        q = solver.solve(theta, None, self.tol, self.rtol, NEWTON_MAX_ITER)
        if not solver.converged:
            raise ConvergenceError(
                f"q̄ (61) did not converge at θ = {np.round(theta, 6).tolist()}: residual {solver.residual:.3g} N m after "
                f"{solver.iterations} Newton steps"
            )
        coupling = np.asarray(r.elastic_coupling(theta, q), dtype=float)  # ∂²U/∂q∂θ (n×m)
        solver.keep(theta, coupling)
        hessian = solver.hessian
        assert hessian is not None  # set by the solve
        pull = np.linalg.solve(hessian, self.kp @ (q - self.q_des))  # H⁻¹ K_P e: −J_q̄ᵀ K_P e = ∂²U/∂θ∂q H⁻¹ K_P e
        u = np.asarray(r.elastic_motor_torque(theta, q), dtype=float) + coupling.T @ pull - self.kd @ state.dtheta
        return u if goal is None else np.asarray(u - goal.force(theta))

    def shaping_energy(
        self, theta: FloatArray, qbar: FloatArray, kp: FloatArray, q_des: FloatArray, s_des: FloatArray, ks: FloatArray
    ) -> FloatArray:
        """V_c = −U(θ, q̄) − V_g(q̄) + ½|q̄ − q_d|²_KP + ½|s − s_d|²_KS [J] per row (m > n): V = H + V_c.

        Rows: θ (samples, m), q̄, q_d (samples, n), K_P (samples, n, n), s_d, K_S (samples, m − n) (diagonal).
        """
        r = self.robot
        out = np.empty(len(theta))
        for k in range(len(theta)):
            out[k] = -float(r.elastic_potential(theta[k], qbar[k])) - r.gravity_potential(qbar[k])
        e = qbar - q_des
        es = np.asarray(theta, dtype=float) @ np.asarray(r.stiffness_map, dtype=float).T - s_des
        return np.asarray(out + 0.5 * np.einsum("ij,ijk,ik->i", e, kp, e) + 0.5 * np.einsum("ij,ij,ij->i", es, ks, es))

    @property
    def qbar(self) -> FloatArray | None:
        if self.via:
            return self.solver.q
        return self.solver.q if self.solver.solved else None

    def error(self) -> FloatArray:
        """e = q̄ − q_d [rad] of the last cycle (27)."""
        qbar = self.qbar
        return np.full(self.robot.nq, np.nan) if qbar is None else qbar - self.q_des

