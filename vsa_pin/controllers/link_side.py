"""The passive link-side equivalent controller (66) / (27): gravity compensation on q̄(θ)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..equilibrium import QbarResult, solve_qbar
from ..robot import VectorLike, VSARobot
from .base import Controller, FloatArray, Measurements

__all__ = ["LinkSideController"]


class LinkSideController(Controller):
    """u = g(q̄) − J_q̄ᵀ K_P (q̄ − q_d) − K_D θ̇ (66), q̄ = q̄(θ) solving (61) every cycle.

    Reads θ and θ̇ only: q̄ is computed from θ (Newton, warm-started from the previous
    cycle's result, so one step per cycle at 3.33 kHz). Stable for any K_P ⪰ 0 under
    (7), (8) (Proposition 1); K_P = K_D = 0 is the zero-torque, gravity-compensated mode
    of Fig. 7, in which the motor follows the link and q̄ tracks q.

    Args:
        tol: Tolerance of the q̄ solve [N m].
    """

    equation = "(66)"

    def __init__(
        self, robot: VSARobot, kp: ArrayLike, kd: ArrayLike, q_des: VectorLike, tol: float = 1e-10
    ) -> None:
        self.tol = tol
        self.last: QbarResult | None = None
        super().__init__(robot, kp, kd, q_des)

    def reset(self) -> None:
        self.last = None

    def compute(self, state: Measurements) -> FloatArray:
        res = solve_qbar(self.robot, state.theta, q0=self.last, tol=self.tol)
        self.last = res
        e = res.q - self.q_des
        return res.gravity - res.jacobian_transpose_dot(self.kp @ e) - self.kd @ state.dtheta

    @property
    def qbar(self) -> FloatArray | None:
        return None if self.last is None else self.last.q

    def error(self) -> FloatArray:
        """e = q̄ − q_d [rad] of the last cycle (27)."""
        if self.last is None:
            return np.full(self.robot.nq, np.nan)
        return self.last.q - self.q_des
