"""Link-position PD with gravity compensation on q, (67): the non-collocated baseline."""

from __future__ import annotations

import pinocchio as pin

from ..backends import LoopLaw
from typing import Any

from numpy.typing import ArrayLike

from .base import Controller, FloatArray, Measurements, Target, one_motor_per_joint

__all__ = ["LinkPDController"]


class LinkPDController(Controller):
    """u = g(q) − K_P (q − q_d) − K_D θ̇ (67).

    Reads q, θ̇: the position feedback is non-collocated with τ_m, so the loop is not
    passive; for a linear spring k (no gravity) it is stable only for K_P < k (Routh), and
    disturbances can start oscillations that do not decay (Fig. 6c).
    """

    reads = ("q", "dtheta")
    equation = "(67)"

    def __init__(self, robot: Any, kp: ArrayLike, kd: ArrayLike, q_des: Target) -> None:
        one_motor_per_joint(robot, type(self).__name__)
        super().__init__(robot, kp, kd, q_des)

    def compute(self, state: Measurements) -> FloatArray:
        r = self.robot
        g = pin.computeGeneralizedGravity(r.model, r.data, r.configuration(state.q))
        return g - self.kp @ (state.q - self.q_des) - self.kd @ state.dtheta

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if not self._law_is(LinkPDController):
            return None
        q_des = self.target_rows(times)
        return LoopLaw("link_pd", {"q_des": q_des, "kp": self.kp.matrix, "kd": self.kd.matrix}, q_des)
