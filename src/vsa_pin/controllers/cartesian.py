"""Cartesian impedance on q̄: the link-side controller (66) with a tool-space spring in place of K_P.

The tool pose is read on the link-side equivalent position, x̄ = FK(q̄(θ)), so that the
controller needs only θ and θ̇, as (66) does. The spring is a potential of q̄:

    V_x(q̄) = ½ eᵀ K_e e + ½ (q̄ − q_n)ᵀ K_n (q̄ − q_n),   e = log₆(x_d⁻¹ x̄(q̄))  [m, rad]

with e the SE(3) error as a twist in the desired frame (translation first), K_e the
stiffness, and K_n the null-space stiffness toward the posture q_n. Its gradient is exact:
∇V_x = J_eᵀ K_e e + K_n (q̄ − q_n), J_e = Jlog₆(x_d⁻¹ x̄) J_tool(q̄) with J_tool the
tool frame's Jacobian in its own (local) frame. The command is (66) with ∇V_x in place of
K_P (q̄ − q_d):

    u = g(q̄) − J_q̄ᵀ ∇V_x(q̄) − K_D θ̇,   J_q̄ᵀ w = K (∂g/∂q + K)⁻¹ w  (25)

Its energy function is V = H − U(θ, q̄) + V_x(q̄), as (28)–(29) with V_x for the joint
spring, and V̇ = −θ̇ᵀ K_D θ̇ − q̇ᵀ D_q q̇ − θ̇ᵀ D_θ θ̇ ≤ 0 by the argument of Proposition 1.
V is positive definite about the pose when V_x is, that is with ``nullspace_stiffness`` > 0.
On a redundant arm with K_n = 0, V_x is flat along the self-motion through x_d: every rest
holds the tool at x_d (the gradient vanishes there, and only there if the arm is away from
singularities), the energy still never rises, but the posture may drift along that
self-motion.

A Python-only controller: the q̄ solve and J_q̄ run in the robot's backend, the forward
kinematics and Jlog₆ in Pinocchio from Python (about 60 µs a cycle on the Panda, so a closed
loop runs at about 4× real time with the compiled plant).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.linalg import cho_solve

from ..equilibrium import (
    NEWTON_MAX_ITER,
    RTOL,
    check_tolerances,
    not_converged,
    solver_result,
)
from ..exceptions import ConvergenceError, VsaPinError
from ..robot import VSARobot
from .base import Controller, FloatArray, Gain, Measurements

__all__ = ["CartesianImpedanceController", "as_pose", "as_stiffness"]


def as_pose(value: Any, what: str = "x_des") -> pin.SE3:
    """A rigid transform from a ``pin.SE3`` or a 4×4 homogeneous matrix (rotation orthonormal, det +1)."""
    if isinstance(value, pin.SE3):
        return pin.SE3(value)
    try:
        m = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise VsaPinError(f"{what} must be a pin.SE3 or a 4x4 homogeneous matrix (got {value!r})") from None
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise VsaPinError(f"{what} must be a pin.SE3 or a finite 4x4 homogeneous matrix (got shape {m.shape})")
    rot = m[:3, :3]
    if np.max(np.abs(rot.T @ rot - np.eye(3))) > 1e-9 or np.linalg.det(rot) < 0 or np.max(np.abs(m[3] - [0, 0, 0, 1])) > 1e-12:
        raise VsaPinError(f"{what} is not a rigid transform: its rotation must be orthonormal with det +1 and its last row 0 0 0 1")
    return pin.SE3(rot.copy(), m[:3, 3].copy())


def as_stiffness(value: Any, what: str = "stiffness") -> FloatArray:
    """A 6×6 symmetric positive-definite stiffness from a matrix or a (translational [N/m], rotational [N m/rad]) pair."""
    if isinstance(value, (tuple, list)) and len(value) == 2 and all(np.ndim(v) <= 1 for v in value):
        t, r = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in value)
        k = np.diag(np.concatenate([t, r]))
    else:
        k = np.asarray(value, dtype=float)
        if k.shape != (6, 6):
            raise VsaPinError(f"{what} must be a 6x6 matrix or a (translational, rotational) pair (got shape {k.shape})")
    if not np.all(np.isfinite(k)) or np.max(np.abs(k - k.T)) > 1e-9 * max(1.0, float(np.max(np.abs(k)))):
        raise VsaPinError(f"{what} must be a finite symmetric 6x6 matrix")
    smallest = float(np.linalg.eigvalsh(k)[0])
    if smallest <= 0:
        raise VsaPinError(f"{what} must be positive definite (its smallest eigenvalue is {smallest:g})")
    return k


class CartesianImpedanceController(Controller):
    """u = g(q̄) − J_q̄ᵀ (J_eᵀ K_e e + K_n (q̄ − q_n)) − K_D θ̇, a tool-space spring on x̄ = FK(q̄) (module doc).

    Args:
        robot: The robot (its model: the nominal one under model error).
        frame: The tool frame (a Pinocchio frame of the URDF).
        stiffness: K_x, a 6×6 SPD matrix or a pair (translational [N/m], rotational
            [N m/rad]), each a scalar or 3 values, along the world axes (``local=False``) or
            the tool's own (``local=True``).
        damping: K_D on θ̇ [N m s/rad], as in (66): a scalar, per joint, or a matrix.
        x_des: The desired tool pose, a ``pin.SE3`` or a 4×4 homogeneous matrix [m].
        nullspace_stiffness: K_n [N m/rad] toward ``q_nullspace``: a scalar, per joint, or a matrix.
        q_nullspace: The posture q_n [rad] (default: the robot's default pose).
        local: Whether ``stiffness`` is in the tool frame.

    World-frame stiffness is expressed in the desired frame, K_e = Adᵀ K_x Ad with Ad the
    rotation of x_d, so that V_x depends on x̄ alone and its gradient stays exact.

    ``q_des`` (what the log keeps as the target, and what the metrics score) is the joint
    pose at which this controller holds its own model at rest (:meth:`rest_pose`, found from
    the posture): q there puts the tool at x_d. Where none is found (an x_d out of reach) it
    is the posture. ``set_target`` sets the posture ``q_nullspace``; ``kp`` is the null-space
    stiffness.
    """

    equation = "Cartesian impedance on q̄"

    def __init__(
        self, robot: VSARobot, frame: str, stiffness: Any, damping: ArrayLike, x_des: Any,
        nullspace_stiffness: ArrayLike = 0.0, q_nullspace: Any = None, *, local: bool = False,
        tol: float = 1e-10, rtol: float = RTOL,
    ) -> None:
        check_tolerances(tol, rtol, None)
        names = [f.name for f in robot.model.frames]
        if frame not in names:
            raise VsaPinError(f"unknown frame '{frame}'; frames are: {', '.join(names)}")
        self.frame = frame
        self.frame_id = robot.model.getFrameId(frame)
        self.local = bool(local)
        self.stiffness = as_stiffness(stiffness)
        self.tol, self.rtol = tol, rtol
        self.solver = robot.engine.qbar_solver()
        self._zero_gain = Gain(robot, 0.0, "kp")  # (66) with K_P = 0 gives g(q̄) − K_D θ̇
        self.data = robot.model.createData()
        self.x_des = as_pose(x_des)
        self.q_nullspace = np.asarray(robot.default_pose(), dtype=float)
        self._posed = False
        self.set_pose(x_des)
        super().__init__(robot, nullspace_stiffness, damping, robot.default_pose() if q_nullspace is None else q_nullspace)

    # ------------------------------------------------------------------ targets
    def set_pose(self, x_des: Any) -> None:
        """A new desired tool pose (``pin.SE3`` or 4×4 matrix)."""
        self.x_des = as_pose(x_des)
        rot = self.x_des.rotation
        if self.local:
            self.k_e = self.stiffness
        else:  # along the world axes, seen from the desired frame
            ad = np.zeros((6, 6))
            ad[:3, :3] = ad[3:, 3:] = rot
            self.k_e = ad.T @ self.stiffness @ ad
        self._x_inv = self.x_des.inverse()
        if self._posed:  # built: find the joint pose that holds the new x_d
            self.q_des = self._holding_pose()

    def _target_changed(self) -> None:
        """A new posture (``set_target``): keep it, and find the joint pose that holds x_d from it."""
        self.q_nullspace = np.asarray(self.q_des, dtype=float).copy()
        self._posed = True
        self.q_des = self._holding_pose()

    def _holding_pose(self) -> FloatArray:
        """q at which this controller holds its model at rest (the tool at x_d), from the posture; the posture if none."""
        try:
            q, _ = self.rest_pose(q0=self.q_nullspace)
        except (ConvergenceError, VsaPinError, ValueError, FloatingPointError):  # x_d out of reach
            return self.q_nullspace.copy()
        return q

    def reset(self) -> None:
        super().reset()
        self.solver.forget()

    # ------------------------------------------------------------------ the task
    def pose(self, q: ArrayLike) -> pin.SE3:
        """The tool pose FK(q) [m] (x̄ when q = q̄)."""
        r = self.robot
        pin.framesForwardKinematics(r.model, self.data, r.configuration(np.asarray(q, dtype=float)))
        return pin.SE3(self.data.oMf[self.frame_id])

    def error(self, q: ArrayLike) -> FloatArray:
        """e = log₆(x_d⁻¹ FK(q)) [m, rad], translation first, in the desired frame."""
        return np.asarray(pin.log6(self._x_inv * self.pose(q)).vector)

    def potential(self, q: ArrayLike) -> float:
        """V_x(q) [J]: the tool spring and the null-space spring."""
        e = self.error(q)
        dn = np.asarray(q, dtype=float) - self.q_nullspace
        return float(0.5 * e @ self.k_e @ e + 0.5 * dn @ self.kp.matrix @ dn)

    def gradient(self, q: ArrayLike) -> FloatArray:
        """∇V_x(q) [N m] = J_eᵀ K_e e + K_n (q − q_n), J_e = Jlog₆(x_d⁻¹ x) J_tool (local frame)."""
        r = self.robot
        q = np.asarray(q, dtype=float)
        config = r.configuration(q)
        pin.computeJointJacobians(r.model, self.data, config)
        pin.framesForwardKinematics(r.model, self.data, config)
        x = self.data.oMf[self.frame_id]
        rel = self._x_inv * x
        e = np.asarray(pin.log6(rel).vector)
        jac = pin.getFrameJacobian(r.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL)
        j_e = pin.Jlog6(rel) @ jac  # the model's velocity is the elastic joints' q̇: one column each
        return np.asarray(j_e.T @ (self.k_e @ e) + self.kp @ (q - self.q_nullspace))

    # ------------------------------------------------------------------ the cycle
    def compute(self, state: Measurements) -> FloatArray:
        self.follow_model()
        zero = np.zeros(self.robot.nq)
        u0, _, _ = self.solver.link_side(  # g(q̄) − K_D θ̇: (66) with K_P = 0, q̄ warm-started
            state.theta, state.dtheta, zero, self._zero_gain, self.kd, self.tol, self.rtol, NEWTON_MAX_ITER
        )
        if not self.solver.converged:
            raise not_converged(solver_result(self.solver), self.tol, self.rtol)
        factor = self.solver.factor
        if factor is None or not np.all(np.isfinite(factor)):
            raise ConvergenceError("J_q̄ needs a converged Newton solve")
        w = self.gradient(self.solver.q)
        if not np.all(np.isfinite(w)):
            raise ConvergenceError(f"the tool spring's gradient is not finite at q̄ = {np.round(self.solver.q, 4).tolist()}")
        return np.asarray(u0 - np.asarray(self.solver.stiffness) * cho_solve((factor, False), w))

    @property
    def qbar(self) -> FloatArray | None:
        return self.solver.q if self.solver.solved else None

    def shaping(self, theta: FloatArray, qbar: FloatArray) -> FloatArray:
        """V_C = −U(θ, q̄) + V_x(q̄) [J] per row: the log's V = H + V_C."""
        from ..energy import potential_energy

        theta, qbar = np.atleast_2d(theta), np.atleast_2d(qbar)
        u = np.atleast_1d(potential_energy(self.robot, qbar, theta))
        return np.asarray(-u + np.array([self.potential(q) for q in qbar]))

    def __repr__(self) -> str:
        t = self.x_des.translation
        return f"CartesianImpedanceController(frame={self.frame!r}, x_des at {np.round(t, 4).tolist()} m, K_x diag {np.diag(self.stiffness).tolist()})"
