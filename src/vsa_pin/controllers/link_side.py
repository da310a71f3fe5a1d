"""The passive link-side equivalent controller (66) / (27): gravity compensation on q̄(θ)."""

from __future__ import annotations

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
from ..exceptions import ConvergenceError
from ..dynamics.robot import VectorLike, VSARobot
from .base import Controller, FloatArray, Measurements

__all__ = ["LinkSideController"]


class LinkSideController(Controller):
    """u = g(q̄) − J_q̄ᵀ K_P (q̄ − q_d) − K_D θ̇ (66), q̄ = q̄(θ) solving (61) every cycle.

    Reads θ and θ̇ only: q̄ is computed from θ (Newton, warm-started from the previous
    cycle's result, so one step per cycle at 3.33 kHz). Stable for any K_P ⪰ 0 under
    (7), (8) (Proposition 1); K_P = K_D = 0 is the zero-torque, gravity-compensated mode
    of Fig. 7, in which the motor follows the link and q̄ tracks q.

    The whole cycle, the q̄ solve, J_q̄ᵀ and u, is one call into the robot's backend
    (:meth:`~vsa_pin.backends.QbarSolver.link_side`); the compiled loop runs it for stretches of
    cycles (:meth:`loop_law`).

    Args:
        tol: Tolerance of the q̄ solve [N m].
        rtol: Its relative tolerance, of the springs' torque scale (:func:`~vsa_pin.solve_qbar`).

    Attributes:
        last: The :class:`~vsa_pin.QbarResult` of the last cycle (None before the first).
        solver: The backend's solver of (61) that this controller warm-starts.
    """

    equation = "(66)"

    def __init__(
        self, robot: VSARobot, kp: ArrayLike, kd: ArrayLike, q_des: VectorLike, tol: float = 1e-10, rtol: float = RTOL
    ) -> None:
        check_tolerances(tol, rtol, None)
        self.tol = tol
        self.rtol = rtol
        self.solver: QbarSolver = robot.engine.qbar_solver()
        super().__init__(robot, kp, kd, q_des)

    def reset(self) -> None:
        super().reset()
        self.solver.forget()

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if not self._law_is(LinkSideController):
            return None
        q_des = self.target_rows(times)
        return LoopLaw("link_side", {
            "solver": self.solver, "q_des": q_des, "kp": self.kp.matrix, "kd": self.kd.matrix, "tol": self.tol,
            "rtol": self.rtol, "max_iter": NEWTON_MAX_ITER,
        }, q_des)

    @property
    def last(self) -> QbarResult | None:
        return solver_result(self.solver) if self.solver.solved else None

    def compute(self, state: Measurements) -> FloatArray:
        u, _, _ = self.solver.link_side(
            state.theta, state.dtheta, self.q_des, self.kp, self.kd, self.tol, self.rtol, NEWTON_MAX_ITER
        )
        if not self.solver.converged:
            raise not_converged(solver_result(self.solver), self.tol, self.rtol)
        if not self.solver.has_factor:
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        return u

    @property
    def qbar(self) -> FloatArray | None:
        return self.solver.q if self.solver.solved else None

    def error(self) -> FloatArray:
        """e = q̄ − q_d [rad] of the last cycle (27)."""
        qbar = self.qbar
        return np.full(self.robot.nq, np.nan) if qbar is None else qbar - self.q_des
