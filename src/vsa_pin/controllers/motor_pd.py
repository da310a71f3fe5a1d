"""Motor PD with gravity compensation at the desired pose, (65) / (10)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..backends import LoopLaw
from ..exceptions import GainBelowBoundWarning
from .base import Controller, FloatArray, Measurements, Target, _StiffnessControl, _StiffnessGoal, has_stiffness_motors, refuse_stiffness

__all__ = ["GainBelowBoundWarning", "MotorPDController"]


class MotorPDController(_StiffnessControl, Controller):
    """u = g(q_d) − K_P (θ − θ_d) − K_D θ̇ (65), θ_d the motor position holding q_d.

    Reads θ and θ̇ only. Stable only for K_P above a lower bound (footnote 6, Remark 2):
    :meth:`minimum_gain` gives it at q_d and a :class:`GainBelowBoundWarning` is issued
    when K_P is set below it.

    On a robot with stiffness motors or motor pairs (m > n) it is (65) generalised: a PD on the motor
    pose θ_d = ``robot.motors_for(q_d, s_d)`` that holds the links at rest at q_d with stiffness
    coordinates s_d, with the spring torques there as feed-forward,
    u = ∂U/∂θ(θ_d, q_d) − Pᵀ K_P P (θ − θ_d) − Sᵀ K_S S (θ − θ_d) − K_D θ̇, P = ∂p/∂θ the position
    coordinates' map (n×m) and S = ∂s/∂θ the stiffness coordinates' (``sigma_des``, ``ks`` and
    ``stiffness_des`` as for :class:`~vsa_pin.controllers.LinkSideController`). Its gain bound
    (:meth:`minimum_gain`) is that of the motor-space stiffness Pᵀ K_P P + Sᵀ K_S S, at the K_S given.
    A ``SigmaChange`` changes s_d.
    """

    equation = "(65)"

    def __init__(
        self, robot: Any, kp: ArrayLike, kd: ArrayLike, q_des: Target, sigma_des: Any = None, ks: Any = None,
        stiffness_des: Any = None,
    ) -> None:
        self.goal: _StiffnessGoal | None = None
        self.via = has_stiffness_motors(robot)
        if self.via:
            self.goal = _StiffnessGoal(robot, type(self).__name__, sigma_des, ks, stiffness_des)
            m = robot.nm
            self._positions = np.column_stack([np.asarray(robot.position_coordinates(e), dtype=float) for e in np.eye(m)])
        else:
            refuse_stiffness(robot, type(self).__name__, sigma_des, ks, stiffness_des)
        super().__init__(robot, kp, kd, q_des)
        if self.goal is not None:
            self.goal.check_motors(self.q_des)

    def _stiffness_changed(self) -> None:
        self._reference_moved()

    def track(self, t: float) -> None:
        super().track(t)
        if self.goal is not None and (self.goal.reference is not None or self.goal.stiffness_reference is not None):
            self.goal.track(t, self.q_des)
            self._reference_moved()

    def _target_changed(self) -> None:
        self._reference_moved()
        self._bound: float | None = None
        self._check_gain()

    def _reference_moved(self) -> None:  # every cycle along a reference: θ_d and g(q_d), no gain check
        r = self.robot
        if self.goal is not None:  # m > n: θ_d holds (q_d, s_d), its spring torques the feed-forward
            if self.goal.wanted is not None and self.goal.stiffness_reference is None:  # k_d holds at the new q_d
                self.goal.track(0.0, self.q_des)
            self.theta_des = np.asarray(r.motors_for(self.q_des, self.goal.s_des), dtype=float)
            self.g_des = np.asarray(r.elastic_motor_torque(self.theta_des, self.q_des), dtype=float)
            P, S = self._positions, np.asarray(r.stiffness_map, dtype=float)
            self._stiff = P.T @ self.kp.matrix @ P + S.T @ np.diag(self.goal.ks) @ S
            return
        self.g_des = r.gravity(self.q_des)
        self.theta_des = r.motor_position_for(self.q_des)

    def _gains_changed(self) -> None:
        self._check_gain()

    def minimum_gain(self) -> float:
        """Smallest scalar K_P [N m/rad] for which x_d is a strict minimum of V_P1 (14).

        The Hessian (15) of V_P1 at x_d = (θ_d, q_d), with the gain on the θ block where (13)
        puts it, is [[K + K_P, −K], [−K, K + ∂g/∂q]]. With K + ∂g/∂q ≻ 0 (condition (7)) it is
        positive definite iff K_P ≻ K (K + ∂g/∂q)⁻¹ K − K, whose largest eigenvalue this returns
        (0 if gravity nowhere destabilises). It is the footnote-6 bound ‖K_P + ∂²U/∂θ²‖ > α₃²/α₁
        with the α's taken at x_d; ``robot.check_conditions().gain_bound`` is the global one.

        With stiffness motors or motor pairs (m > n) the Hessian is
        [[∂²U/∂θ² + Pᵀ K_P P + Sᵀ K_S S, ∂²U/∂θ∂q], [∂²U/∂q∂θ, ∂²U/∂q² + ∂g/∂q]]. In the coordinates
        (p, s) = (Pθ, Sθ) the gain is diag(K_P, K_S) and the rest is R = T⁻ᵀ (∂²U/∂θ² − C A⁻¹ Cᵀ) T⁻¹,
        T = [P; S], C = ∂²U/∂θ∂q, A = ∂²U/∂q² + ∂g/∂q; K_P must exceed the largest eigenvalue of
        R_ps (R_ss + K_S)⁻¹ R_sp − R_pp. Inf where A is not positive definite, or where the stiffness
        block R_ss + K_S is not (no K_P holds that: raise K_S).
        """
        if self._bound is None:
            self._bound = self._via_bound() if self.via else self._joint_bound()
        return self._bound

    def _joint_bound(self) -> float:
        r = self.robot
        k = r.spring_stiffness(self.theta_des - self.q_des)
        H = r.gravity_jacobian(self.q_des) + np.diag(k)
        if np.linalg.eigvalsh(0.5 * (H + H.T))[0] <= 0:
            return float("inf")
        S = np.diag(k) @ np.linalg.solve(H, np.diag(k)) - np.diag(k)
        return max(0.0, float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1]))

    def _via_bound(self) -> float:
        r, n = self.robot, self.robot.nq
        assert self.goal is not None  # set with m > n
        theta, q = self.theta_des, self.q_des
        A = r.gravity_jacobian(q) + np.diag(np.asarray(r.joint_stiffness(theta, q), dtype=float))
        A = 0.5 * (A + A.T)
        if np.linalg.eigvalsh(A)[0] <= 0:
            return float("inf")
        C = np.asarray(r.elastic_coupling(theta, q), dtype=float).T  # ∂²U/∂θ∂q (m × n)
        R = np.asarray(r.motor_stiffness(theta, q), dtype=float) - C @ np.linalg.solve(A, C.T)
        T_inv = np.linalg.inv(np.vstack([self._positions, np.asarray(r.stiffness_map, dtype=float)]))
        R = T_inv.T @ R @ T_inv
        R = 0.5 * (R + R.T)
        R_pp, R_ps, R_ss = R[:n, :n], R[:n, n:], R[n:, n:] + np.diag(self.goal.ks)
        if np.linalg.eigvalsh(R_ss)[0] <= 0:
            return float("inf")
        S = R_ps @ np.linalg.solve(R_ss, R_ps.T) - R_pp
        return max(0.0, float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1]))

    def _check_gain(self) -> None:
        if self.via:
            self._reference_moved()  # K_P enters the motor-space stiffness
            self._bound = None  # and the bound depends on the motor pose at the target
        bound = self.minimum_gain()
        if self.kp.smallest() <= bound:
            warnings.warn(
                f"motor PD (65): K_P = {self.kp.smallest():.4g} N m/rad is below the bound "
                f"{bound:.4g} N m/rad at q_d: the arm may sag away from q_d or fall (Remark 2)",
                GainBelowBoundWarning,
                stacklevel=_caller_level(),
            )

    def compute(self, state: Measurements) -> FloatArray:
        self.follow_model()  # θ_d and g(q_d) hold for the σ they were computed at
        if self.via:
            return np.asarray(self.g_des - self._stiff @ (state.theta - self.theta_des) - self.kd @ state.dtheta)
        return self.g_des - self.kp @ (state.theta - self.theta_des) - self.kd @ state.dtheta

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if not self._law_is(MotorPDController):
            return None
        self.follow_model()
        r = self.robot
        q_des = self.target_rows(times)
        if self.goal is not None:  # m > n: θ_d = motors_for(q_d, s_d) and its springs' torques, per cycle where they move
            goal = self.goal
            s_des = goal.rows(times, q_des)
            if q_des.ndim == 2 or s_des.ndim == 2:
                count = len(q_des) if q_des.ndim == 2 else len(s_des)
                qs = np.broadcast_to(q_des, (count, r.nq))
                ss = np.broadcast_to(s_des, (count, len(goal.joints)))
                theta_des = np.array([r.motors_for(qs[k], ss[k]) for k in range(count)], dtype=float)
                g_des = np.array([r.elastic_motor_torque(theta_des[k], qs[k]) for k in range(count)], dtype=float)
            else:
                g_des, theta_des = self.g_des, self.theta_des
            setting = {"g_des": g_des, "theta_des": theta_des, "kp": self._stiff, "kd": self.kd.matrix}
            return LoopLaw("motor_pd", setting, q_des, (s_des, goal.ks.copy()))
        if q_des.ndim == 2:  # along a reference: g(q_d) and θ_d of each cycle (θ_d holds q_d: ψ(θ_d − q_d) = g(q_d))
            g_des = np.array([r.gravity(q) for q in q_des])
            theta_des = q_des + r.deflection_for(g_des)
        else:
            g_des, theta_des = self.g_des, self.theta_des
        return LoopLaw("motor_pd", {"g_des": g_des, "theta_des": theta_des, "kp": self.kp.matrix, "kd": self.kd.matrix}, q_des)


_PACKAGE = str(Path(__file__).resolve().parents[1])


def _caller_level() -> int:
    """The ``stacklevel`` of the first frame outside vsa_pin: a warning names the user's line that set the gain or target."""
    frame, level = sys._getframe(1), 1
    while frame is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1  # type: ignore[assignment]
    return level
