"""The inner torque loop (56): scales the motor inertia from B to B_θ, (57)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import VsaPinError
from ..dynamics.robot import VSARobot
from .base import Controller, FloatArray, Measurements, Target, motor_vector

__all__ = ["TorqueFeedback"]


class TorqueFeedback:
    """τ_m = B B_θ⁻¹ u + (I − B B_θ⁻¹) τ (56) around an outer controller's u.

    τ = ψ(θ − q, σ) is the measured joint (spring) torque (with stiffness motors or motor pairs: the springs'
    torque on each motor, ∂U/∂θ, m of them). The motor side then behaves as
    B_θ θ̈ + τ = u (57) (its damping scaled by B_θ/B too), so the outer controller sees a
    motor of inertia B_θ: smaller B_θ, lighter, faster motor (kinetic-energy shaping, Sec. 7).

    Args:
        inner: The outer controller (65), (66) or (67).
        motor_inertia_scaled: B_θ [kg m^2], a scalar, one value per motor or a mapping by motor name;
            diagonal, as Remark 3 requires for a diagonal B.

    Attributes:
        reads: The inner controller's measurements plus q and θ (for τ).
    """

    def __init__(self, inner: Controller, motor_inertia_scaled: ArrayLike | Mapping[str, float]) -> None:
        self.inner = inner
        robot = inner.robot
        try:
            b_theta = motor_vector(robot, motor_inertia_scaled, "motor_inertia_scaled")
        except VsaPinError:
            raise
        except (TypeError, ValueError):
            raise VsaPinError(
                f"motor_inertia_scaled (B_θ) must be a number [kg m^2], {robot.nq} numbers or a {{joint: number}} mapping "
                f"(got {motor_inertia_scaled!r})"
            ) from None
        bad = [f"{n} = {v:g}" for n, v in zip(robot.motor_names, b_theta) if not (np.isfinite(v) and v > 0)]
        if bad:
            raise VsaPinError(f"motor_inertia_scaled (B_θ) must be finite and > 0 kg m^2 on every joint; it is not for: {', '.join(bad)}")
        self.motor_inertia_scaled = b_theta
        self.ratio = np.asarray(robot.motor_inertia) / b_theta  # B B_θ⁻¹
        self.reads = tuple(sorted(set(inner.reads) | {"q", "theta"}))
        self.equation = f"(56) around {inner.equation}"

    @property
    def robot(self) -> VSARobot:
        """The inner controller's robot."""
        return self.inner.robot

    @property
    def qbar(self) -> FloatArray | None:
        return self.inner.qbar

    def set_gains(self, kp: ArrayLike | None = None, kd: ArrayLike | None = None) -> None:
        """Change the inner controller's gains."""
        self.inner.set_gains(kp, kd)

    def set_target(self, q_des: Target) -> None:
        """Change the inner controller's target."""
        self.inner.set_target(q_des)

    def reset(self) -> None:
        self.inner.reset()

    def torque(self, u: FloatArray, state: Measurements, tau: FloatArray | None = None) -> FloatArray:
        """τ_m of (56) for the outer command u [N m] and the measured spring torque τ [N m]
        (default: ψ(θ − q) of the controller's model)."""
        if tau is None:
            r = self.inner.robot
            tau = r.spring_bank().torque(state.theta - state.q) if r.nm == r.nq else r.elastic_motor_torque(state.theta, state.q)
        return self.ratio * u + (1.0 - self.ratio) * tau

    def compute(self, state: Measurements) -> FloatArray:
        """τ_m [N m] of (56), from the inner controller's u."""
        return self.torque(self.inner.compute(state), state)

    def command(self, state: Measurements, tau: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """(u, τ_m): the outer command and the motor torque for the measured τ [N m], for logging."""
        u = self.inner.compute(state)
        return u, self.torque(u, state, tau)

    def __repr__(self) -> str:
        return f"TorqueFeedback({self.inner!r}, B_theta={self.motor_inertia_scaled})"
