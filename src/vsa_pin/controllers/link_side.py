"""The passive link-side equivalent controller (66) / (27): gravity compensation on q̄(θ)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..equilibrium import NEWTON_MAX_ITER, QbarResult, native_state, not_converged, solve_qbar
from ..exceptions import ConvergenceError
from ..native import load_kernel
from ..robot import VectorLike, VSARobot
from .base import Controller, FloatArray, Measurements

__all__ = ["LinkSideController"]

class LinkSideController(Controller):
    """u = g(q̄) − J_q̄ᵀ K_P (q̄ − q_d) − K_D θ̇ (66), q̄ = q̄(θ) solving (61) every cycle.

    Reads θ and θ̇ only: q̄ is computed from θ (Newton, warm-started from the previous
    cycle's result, so one step per cycle at 3.33 kHz). Stable for any K_P ⪰ 0 under
    (7), (8) (Proposition 1); K_P = K_D = 0 is the zero-torque, gravity-compensated mode
    of Fig. 7, in which the motor follows the link and q̄ tracks q.

    On a robot with the compiled kernel (``robot.backend == "native"``) the whole cycle,
    the q̄ solve, J_q̄ᵀ and u, is one call into it.

    Args:
        tol: Tolerance of the q̄ solve [N m].

    Attributes:
        last: The :class:`~vsa_pin.QbarResult` of the last cycle (None before the first).
    """

    equation = "(66)"

    def __init__(
        self, robot: VSARobot, kp: ArrayLike, kd: ArrayLike, q_des: VectorLike, tol: float = 1e-10
    ) -> None:
        self.tol = tol
        self._last: QbarResult | None = None
        self._solver: Any = None if robot.kernel is None else load_kernel().QbarSolver(robot.kernel)
        super().__init__(robot, kp, kd, q_des)

    def reset(self) -> None:
        self._last = None
        if self._solver is not None:
            self._solver.forget()

    def kernel_setting(self) -> tuple[Any, tuple[Any, ...]] | None:
        """(kernel solver, (q_d, K_P, K_D, tol, max_iter)) for the compiled loop, or None in pure Python."""
        if self._solver is None:
            return None
        return self._solver, self._setting()

    def _setting(self) -> tuple[Any, ...]:
        return self.q_des, self.kp.matrix, self.kd.matrix, self.tol, NEWTON_MAX_ITER

    @property
    def last(self) -> QbarResult | None:
        if self._solver is not None:
            return native_state(self._solver, self.tol) if self._solver.solved else None
        return self._last

    def compute(self, state: Measurements) -> FloatArray:
        if self._solver is not None:
            u, _, res = self._solver.link_side(state.theta, state.dtheta, *self._setting())
            if not res <= self.tol:
                raise not_converged(native_state(self._solver, self.tol), self.tol)
            if not self._solver.has_factor:
                raise ConvergenceError("J_q̄ needs a converged Newton solve")
            return u
        res = solve_qbar(self.robot, state.theta, q0=self._last, tol=self.tol)
        self._last = res
        e = res.q - self.q_des
        return res.gravity - res.jacobian_transpose_dot(self.kp @ e) - self.kd @ state.dtheta

    @property
    def qbar(self) -> FloatArray | None:
        if self._solver is not None:
            return self._solver.q if self._solver.solved else None
        return None if self._last is None else self._last.q

    def error(self) -> FloatArray:
        """e = q̄ − q_d [rad] of the last cycle (27)."""
        qbar = self.qbar
        return np.full(self.robot.nq, np.nan) if qbar is None else qbar - self.q_des
