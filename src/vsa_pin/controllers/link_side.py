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
    (:meth:`shaping_energy`). The q̄ solve of the general (61) and the law are the robot's backend's, as for (66)
    (:meth:`~vsa_pin.backends.QbarSolver.link_side` with s_d and K_S), and the compiled loop runs it (:meth:`loop_law`,
    s_d one row per cycle along a stiffness reference). A ``SigmaChange`` on such a robot changes the stiffness
    target s_d (:meth:`set_stiffness_target`).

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
        last: The :class:`~vsa_pin.QbarResult` of the last cycle (None before the first).
        solver: The backend's solver of (61) that this controller warm-starts (the general (61) with m > n).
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
            self.goal = _StiffnessGoal(robot, type(self).__name__, sigma_des, ks, stiffness_des)
        else:
            refuse_stiffness(robot, type(self).__name__, sigma_des, ks, stiffness_des)
        self.solver: QbarSolver = robot.engine.qbar_solver()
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
        if not self._law_is(LinkSideController):
            return None
        q_des = self.target_rows(times)
        setting = {
            "solver": self.solver, "q_des": q_des, "kp": self.kp.matrix, "kd": self.kd.matrix, "tol": self.tol,
            "rtol": self.rtol, "max_iter": NEWTON_MAX_ITER,
        }
        goal = self.goal
        if goal is None:
            return LoopLaw("link_side", setting, q_des)
        s_des, ks = goal.rows(times, q_des), goal.ks.copy()  # s_d per cycle along a stiffness reference
        return LoopLaw("link_side", {**setting, "s_des": s_des, "ks": ks}, q_des, (s_des, ks))

    @property
    def last(self) -> QbarResult | None:
        return solver_result(self.solver) if self.solver.solved else None

    def compute(self, state: Measurements) -> FloatArray:
        goal = self.goal
        if goal is None:  # (66)
            u, _, _ = self.solver.link_side(
                state.theta, state.dtheta, self.q_des, self.kp, self.kd, self.tol, self.rtol, NEWTON_MAX_ITER
            )
        else:  # the generalised (66), with the stiffness target
            u, _, _ = self.solver.link_side(
                state.theta, state.dtheta, self.q_des, self.kp, self.kd, self.tol, self.rtol, NEWTON_MAX_ITER, goal.s_des, goal.ks
            )
        if not self.solver.converged:
            raise not_converged(solver_result(self.solver), self.tol, self.rtol)
        if not self.solver.has_factor:
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        return u

    def compute_general(self, state: Measurements, solver: Any = None) -> FloatArray:
        """u [N m] (m) of the generalised (66) evaluated on the robot's elastic potential U(θ, q), for any m:
        u = ∂U/∂θ(θ, q̄) − J_q̄ᵀ K_P (q̄ − q_d) − (∂s/∂θ)ᵀ K_S (s − s_d) − K_D θ̇, by the reference
        :meth:`~vsa_pin.backends.PythonQbarSolver.link_side_general`.

        :meth:`compute` is this law where m > n (on the robot's backend); with one motor per joint it equals (66)
        (∂U/∂θ(θ, q̄) = g(q̄)). ``solver``: the :class:`~vsa_pin.backends.PythonQbarSolver` to warm-start (default a
        fresh one).
        """
        from ..backends.python import PythonQbarSolver

        solver = PythonQbarSolver(self.robot) if solver is None else solver
        goal = self.goal
        empty = np.zeros(0)
        u, _, _ = solver.link_side_general(
            np.asarray(state.theta, dtype=float), np.asarray(state.dtheta, dtype=float), self.q_des, self.kp, self.kd,
            self.tol, self.rtol, NEWTON_MAX_ITER, empty if goal is None else goal.s_des, empty if goal is None else goal.ks,
        )
        if not solver.converged:
            raise not_converged(solver_result(solver), self.tol, self.rtol)
        return u

    def shaping_energy(
        self, theta: FloatArray, qbar: FloatArray, kp: FloatArray, q_des: FloatArray, s_des: FloatArray, ks: FloatArray
    ) -> FloatArray:
        """V_c = −U(θ, q̄) − V_g(q̄) + ½|q̄ − q_d|²_KP + ½|s − s_d|²_KS [J] per row (m > n): V = H + V_c.

        Rows: θ (samples, m), q̄, q_d (samples, n), K_P (samples, n, n), s_d, K_S (samples, m − n) (diagonal).
        """
        r = self.robot
        theta, qbar = np.ascontiguousarray(theta, dtype=float), np.ascontiguousarray(qbar, dtype=float)
        _, v_g = r.engine.link_energies(qbar, None)  # V_g(q̄) of every row in one call
        out = -np.atleast_1d(np.asarray(r.elastic_potential(theta, qbar), dtype=float)) - v_g
        e = qbar - q_des
        es = np.asarray(theta, dtype=float) @ np.asarray(r.stiffness_map, dtype=float).T - s_des
        return np.asarray(out + 0.5 * np.einsum("ij,ijk,ik->i", e, kp, e) + 0.5 * np.einsum("ij,ij,ij->i", es, ks, es))

    @property
    def qbar(self) -> FloatArray | None:
        return self.solver.q if self.solver.solved else None

    def error(self) -> FloatArray:
        """e = q̄ − q_d [rad] of the last cycle (27)."""
        qbar = self.qbar
        return np.full(self.robot.nq, np.nan) if qbar is None else qbar - self.q_des

