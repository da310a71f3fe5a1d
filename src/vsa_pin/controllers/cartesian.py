"""Cartesian impedance on q̄: the link-side controller (66) with a tool-space spring in place of K_P.

The tool pose is read on the link-side equivalent position, x̄ = FK(q̄(θ)), so that the
controller needs only θ and θ̇, as (66) does. The spring is a potential of q̄:

    V_x(q̄) = ½ eᵀ K_e e + ½ (q̄ − q_n)ᵀ (Z Zᵀ K_n Z Zᵀ + K_q) (q̄ − q_n),   e = log₆(x_d⁻¹ x̄(q̄))  [m, rad]

with e the SE(3) error as a twist in the desired frame (translation first), K_e the
stiffness, q_n the posture, K_n the null-space stiffness and K_q the posture stiffness.
Z is an orthonormal basis of the null space of the task Jacobian J_e at the holding pose q*
(fixed while x_d, q_n and the gains are), so the null-space term is a spring on the
coordinates h(q̄) = Zᵀ (q̄ − q_n), complementary to the task: [J_e; Zᵀ] is nonsingular at q*.

Its gradient is exact: ∇V_x = J_eᵀ K_e e + (Z Zᵀ K_n Z Zᵀ + K_q)(q̄ − q_n), J_e =
Jlog₆(x_d⁻¹ x̄) J_tool(q̄) with J_tool the tool frame's Jacobian in its own (local) frame.
The command is (66) with ∇V_x in place of K_P (q̄ − q_d):

    u = g(q̄) − J_q̄ᵀ ∇V_x(q̄) − K_D θ̇,   J_q̄ᵀ w = K (∂g/∂q + K)⁻¹ w  (25)

**Rests.** A rest of the controller's own model has q = q̄ and ∇V_x(q̄) = 0 (37)–(38), a
condition on the kinematics alone (σ does not enter). Near q*, J_eᵀ K_e e lies in the row
space of J_e and the null-space term in the span of Z, two complementary spaces there, so
both vanish: e = 0 (the tool at x_d) and Zᵀ (q̄ − q_n) = 0. The holding pose q* is the pose with the tool at x_d closest to q_n
(least squares over the self-motion), found by Gauss–Newton on e with the step toward q_n
projected on the null space. ``posture_stiffness`` K_q is a plain joint-space spring toward
q_n: it also pulls on the task, so with K_q > 0 the tool rests off x_d.

**Energy.** V_x is a potential, so V = H − U(θ, q̄) + V_x(q̄) is (28)–(29) with V_x for the
joint spring and V̇ = −θ̇ᵀ K_D θ̇ − q̇ᵀ D_q q̇ − θ̇ᵀ D_θ θ̇ ≤ 0 (41), by the argument of
Proposition 1, for every K_n, K_q ⪰ 0: ``simulate`` logs it as ``V`` and it never rises,
and :class:`~vsa_pin.controllers.LinkSideDamping` keeps its passivity. V is positive
definite about q* when K_e ≻ 0 and Zᵀ K_n Z ≻ 0 (or K_q ≻ 0). With K_n = K_q = 0 on a
redundant arm, V_x is flat along the self-motion through x_d: every rest holds the tool at x_d
but the posture may drift. The null-space term acts exactly in the task's null space at q*
and only approximately away from it: in a transient far along the self-motion it also
pushes on the task, and there (as near singularities of J_e) rests other than x_d can exist.
On an arm without redundancy for the task (no more joints than task rows, J_e of full rank),
Z is empty and K_n has no effect.

**Where it runs.** On the compiled backend the closed loop runs the whole law in the kernel
(:meth:`~CartesianImpedanceController.loop_law`: the q̄ solve, J_q̄ and the task terms V_x, ∇V_x
of the kernel's ``CartesianTask``, built from :meth:`~CartesianImpedanceController.task_setting` by
:func:`vsa_pin.native.cartesian_task`); :meth:`~CartesianImpedanceController.compute` is the
Python reference, with the forward kinematics and Jlog₆ from Pinocchio's Python bindings.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..backends import LoopLaw
from ..dynamics.equilibrium import (
    NEWTON_MAX_ITER,
    RTOL,
    check_tolerances,
    not_converged,
    solver_result,
)
from ..exceptions import ConvergenceError, VsaPinError
from ..dynamics.robot import VSARobot
from .base import Controller, FloatArray, Gain, Measurements, one_motor_per_joint

__all__ = ["CartesianImpedanceController", "as_pose", "as_stiffness"]

REACH_TOL = 1e-10
"""|e| [m, rad] within which the holding pose counts as reaching x_d."""

RANK_RCOND = 1e-9
"""Singular values of the weighted task Jacobian below this fraction of the largest count as zero."""

_REACH_ITER = 200  # Gauss–Newton steps at most for the holding pose
_MAX_STEP = 0.5  # [rad] largest joint step of one Gauss–Newton iteration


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
    form = "a 6x6 matrix or a (translational [N/m], rotational [N m/rad]) pair, each a number or 3 numbers"
    if isinstance(value, str):
        raise VsaPinError(f"{what} must be {form} (got {value!r})")
    if isinstance(value, (tuple, list)) and len(value) == 2:  # a 6x6 matrix has 6 rows
        parts = []
        for label, v in zip(("translational", "rotational"), value):
            try:
                part = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise VsaPinError(f"{what}: the {label} part must be a number or 3 numbers (got {v!r})") from None
            if part.ndim > 1 or part.size not in (1, 3):
                raise VsaPinError(f"{what}: the {label} part must be a number or 3 numbers (got {part.size} values)")
            parts.append(np.broadcast_to(part.reshape(-1), (3,)))
        k = np.diag(np.concatenate(parts))
    else:
        try:
            k = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise VsaPinError(f"{what} must be {form} (got {value!r})") from None
        if k.shape != (6, 6):
            raise VsaPinError(f"{what} must be a 6x6 matrix or a (translational, rotational) pair (got shape {k.shape})")
    if not np.all(np.isfinite(k)) or np.max(np.abs(k - k.T)) > 1e-9 * max(1.0, float(np.max(np.abs(k)))):
        raise VsaPinError(f"{what} must be a finite symmetric 6x6 matrix")
    smallest = float(np.linalg.eigvalsh(k)[0])
    if smallest <= 0:
        raise VsaPinError(f"{what} must be positive definite (its smallest eigenvalue is {smallest:g})")
    return k


class CartesianImpedanceController(Controller):
    """u = g(q̄) − J_q̄ᵀ (J_eᵀ K_e e + (Z Zᵀ K_n Z Zᵀ + K_q)(q̄ − q_n)) − K_D θ̇, a tool-space spring on x̄ = FK(q̄) (module doc).

    Args:
        robot: The robot (its model: the nominal one under model error).
        frame: The tool frame (a Pinocchio frame of the URDF).
        stiffness: K_x, a 6×6 SPD matrix or a pair (translational [N/m], rotational
            [N m/rad]), each a scalar or 3 values, along the world axes (``local=False``) or
            the tool's own (``local=True``).
        damping: K_D on θ̇ [N m s/rad], as in (66): a scalar, per joint, or a matrix.
        x_des: The desired tool pose, a ``pin.SE3`` or a 4×4 homogeneous matrix [m].
        nullspace_stiffness: K_n [N m/rad] toward ``q_nullspace`` in the task's null space
            (it leaves the tool at x_d at rest): a scalar, per joint, or a matrix.
        q_nullspace: The posture q_n [rad] (default: the robot's default pose).
        posture_stiffness: K_q [N m/rad], a joint-space spring toward q_n that also pulls on
            the task (the tool then rests off x_d): a scalar, per joint, or a matrix.
        local: Whether ``stiffness`` is in the tool frame.

    World-frame stiffness is expressed in the desired frame, K_e = Adᵀ K_x Ad with Ad the
    rotation of x_d, so that V_x depends on x̄ alone and its gradient stays exact.

    ``q_des`` (what the log keeps as the target, and what the metrics score) is the joint
    pose at which this controller holds its own model at rest: the holding pose q* (the tool
    at x_d, closest to the posture), or with K_q > 0 the rest of V_x near it. Where x_d is out
    of reach it is the posture. ``set_target`` sets the posture ``q_nullspace``; ``kp`` is the
    null-space stiffness K_n and ``kd`` the damping. All of them depend on x_d, q_n and the
    gains only, never on σ or on earlier runs.

    Attributes:
        null_space: Z, an orthonormal basis (n × r) of the task Jacobian's null space at q*.
        holding_pose: q* [rad].
    """

    equation = "Cartesian impedance on q̄"
    names = ("nullspace_stiffness", "damping", "q_nullspace")

    def __init__(
        self, robot: VSARobot, frame: str, stiffness: Any, damping: ArrayLike, x_des: Any,
        nullspace_stiffness: ArrayLike = 0.0, q_nullspace: Any = None, *, posture_stiffness: ArrayLike = 0.0,
        local: bool = False, tol: float = 1e-10, rtol: float = RTOL,
    ) -> None:
        one_motor_per_joint(robot, type(self).__name__)
        check_tolerances(tol, rtol, None)
        names = [f.name for f in robot.model.frames]
        if not isinstance(frame, str) or frame not in names:
            raise VsaPinError(f"unknown frame {frame!r}; frames are: {', '.join(names)}")
        self.frame = frame
        self.frame_id = robot.model.getFrameId(frame)
        self.local = bool(local)
        self.stiffness = as_stiffness(stiffness)
        self.posture_stiffness = Gain(robot, posture_stiffness, "posture_stiffness")
        self.tol, self.rtol = tol, rtol
        self.solver = robot.engine.qbar_solver()
        self._zero_gain = Gain(robot, 0.0, "kp")  # (66) with K_P = 0 gives g(q̄) − K_D θ̇
        self.data = robot.model.createData()
        self.q_nullspace = np.asarray(robot.default_pose(), dtype=float)
        self.null_space = np.zeros((robot.nq, 0))
        self._posture = np.zeros((robot.nq, robot.nq))
        self._built = False
        self.set_pose(x_des)
        super().__init__(robot, nullspace_stiffness, damping, robot.default_pose() if q_nullspace is None else q_nullspace)

    # ------------------------------------------------------------------ targets
    def set_pose(self, x_des: Any) -> None:
        """A new desired tool pose (``pin.SE3`` or 4×4 matrix); the holding pose follows from the posture."""
        self.x_des = as_pose(x_des)
        rot = self.x_des.rotation
        if self.local:
            self.k_e = self.stiffness
        else:  # along the world axes, seen from the desired frame
            ad = np.zeros((6, 6))
            ad[:3, :3] = ad[3:, 3:] = rot
            self.k_e = ad.T @ self.stiffness @ ad
        self._weight = np.linalg.cholesky(self.k_e).T  # eᵀ K_e e = |W e|²
        self._x_inv = self.x_des.inverse()
        if self._built:
            self._hold()

    def _target_changed(self) -> None:
        """A new posture (``set_target``): keep it, and find the holding pose from it."""
        self.q_nullspace = np.asarray(self.q_des, dtype=float).copy()
        self._built = True
        self._hold()

    def _gains_changed(self) -> None:
        """New K_n (``kp``) or K_D: the null-space spring, and the rest with K_q > 0, follow."""
        self._hold()

    def _model_changed(self) -> None:
        """σ changed: nothing to do, the holding pose is kinematic (module doc)."""

    def _hold(self) -> None:
        """The holding pose q*, the null space Z at q*, the posture matrix and q_des, from x_d, q_n and the gains."""
        q, reached = self._closest_reach(self.q_nullspace)
        self.holding_pose = q
        _, j_e = self._task(q)
        _, s, vt = np.linalg.svd(self._weight @ j_e)
        rank = int(np.count_nonzero(s > RANK_RCOND * s[0])) if s.size and s[0] > 0 else 0
        z = vt[rank:].T
        self.null_space = z
        k_n = z @ (z.T @ self.kp.matrix @ z) @ z.T
        posture = k_n + self.posture_stiffness.matrix
        self._posture = 0.5 * (posture + posture.T)
        if not reached:  # x_d out of reach: score against the posture
            self.q_des = self.q_nullspace.copy()
        elif np.any(self.posture_stiffness.matrix):
            self.q_des = self._gradient_root(q)
        else:
            self.q_des = q

    def _closest_reach(self, q_n: FloatArray) -> tuple[FloatArray, bool]:
        """(q, reached): Gauss–Newton on W e from q_n, each step's move toward q_n projected on null(J_e).

        Its fixed points have J_eᵀ K_e e = 0 and (q − q_n) in the row space of J_e: with the tool
        at x_d, the pose closest to q_n on the self-motion.
        """
        q = q_n.copy()
        n = q.size
        for _ in range(_REACH_ITER):
            e, j_e = self._task(q)
            a = self._weight @ j_e
            a_pinv = np.linalg.pinv(a, rcond=RANK_RCOND)
            step = -a_pinv @ (self._weight @ e) + (np.eye(n) - a_pinv @ a) @ (q_n - q)
            size = float(np.max(np.abs(step)))
            if size > _MAX_STEP:
                step *= _MAX_STEP / size
            q = q + step
            if not np.all(np.isfinite(q)):
                return q_n.copy(), False
            if size <= 1e-13 * (1.0 + float(np.max(np.abs(q)))):
                break
        e, _ = self._task(q)
        return q, bool(np.max(np.abs(e)) <= REACH_TOL)

    def _gradient_root(self, q0: FloatArray) -> FloatArray:
        """The q near q0 with ∇V_x(q) = 0 (the rest with K_q > 0); q0 if none is found."""
        from scipy.optimize import root

        sol = root(self.gradient, q0, method="hybr", options={"xtol": 1e-14})
        if not np.all(np.isfinite(sol.x)) or np.max(np.abs(self.gradient(sol.x))) > 1e-9 * (1.0 + np.max(np.abs(self.k_e))):
            return q0
        return np.asarray(sol.x, dtype=float)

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

    def _task(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(e [m, rad], J_e = Jlog₆(x_d⁻¹ x) J_tool, 6 × n) at q."""
        r = self.robot
        config = r.configuration(np.asarray(q, dtype=float))
        pin.computeJointJacobians(r.model, self.data, config)
        pin.framesForwardKinematics(r.model, self.data, config)
        rel = self._x_inv * self.data.oMf[self.frame_id]
        jac = pin.getFrameJacobian(r.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL)
        return np.asarray(pin.log6(rel).vector), np.asarray(pin.Jlog6(rel) @ jac)  # one column per elastic joint

    def potential(self, q: ArrayLike) -> float:
        """V_x(q) [J]: the tool spring, the null-space spring and the posture spring."""
        e = self.error(q)
        dn = np.asarray(q, dtype=float) - self.q_nullspace
        return float(0.5 * e @ self.k_e @ e + 0.5 * dn @ self._posture @ dn)

    def gradient(self, q: ArrayLike) -> FloatArray:
        """∇V_x(q) [N m] = J_eᵀ K_e e + (Z Zᵀ K_n Z Zᵀ + K_q)(q − q_n), J_e = Jlog₆(x_d⁻¹ x) J_tool (local frame)."""
        q = np.asarray(q, dtype=float)
        e, j_e = self._task(q)
        return np.asarray(j_e.T @ (self.k_e @ e) + self._posture @ (q - self.q_nullspace))

    def joint_stiffness(self, q: ArrayLike) -> FloatArray:
        """J_eᵀ K_e J_e + Z Zᵀ K_n Z Zᵀ + K_q [N m/rad] at q: the Hessian of V_x where the tool is at x_d (e = 0).

        The controller's joint stiffness, in series with the joint springs; with K_q = 0 and the
        tool at x_d its tool-space compliance J_e K⁻¹ J_eᵀ is K_e⁻¹ on a redundant arm.
        """
        _, j_e = self._task(q)
        return np.asarray(j_e.T @ self.k_e @ j_e + self._posture)

    def task_setting(self) -> dict[str, Any]:
        """What the compiled kernel's ``CartesianTask`` needs to evaluate V_x and ∇V_x as :meth:`potential` and :meth:`gradient` do.

        Keys: ``frame`` (the tool frame's name), ``joint`` (its parent joint, Pinocchio's
        numbering: 0 the base, joint j of the robot's arrays is j + 1), ``placement`` (4×4, the
        frame in that joint's frame [m]), ``x_des`` (4×4, x_d in the base frame [m], as
        :meth:`pose`), ``k_e`` (6×6, K_e in the desired frame [N/m, N m/rad]), ``posture``
        (n × n, Z Zᵀ K_n Z Zᵀ + K_q [N m/rad]) and ``q_n`` (n, the posture [rad]); fresh arrays.
        They change with ``set_pose``, ``set_target`` and ``set_gains`` (and follow σ, which
        does not enter them): ask again after any of these. See
        :func:`vsa_pin.native.cartesian_task`.
        """
        self.follow_model()
        frame = self.robot.model.frames[self.frame_id]
        return {
            "frame": self.frame,
            "joint": int(frame.parentJoint),
            "placement": np.array(frame.placement.homogeneous),
            "x_des": np.array(self.x_des.homogeneous),
            "k_e": np.array(self.k_e),
            "posture": np.array(self._posture),
            "q_n": np.array(self.q_nullspace, dtype=float),
        }

    # ------------------------------------------------------------------ the cycle
    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if not self._law_is(CartesianImpedanceController):
            return None
        return LoopLaw("cartesian", {
            "solver": self.solver, "task": self.task_setting(), "kd": self.kd.matrix, "tol": self.tol, "rtol": self.rtol,
            "max_iter": NEWTON_MAX_ITER,
        }, self.q_des)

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
        from scipy.linalg import cho_solve  # on first use: scipy.linalg costs every start-up ~0.4 s

        return np.asarray(u0 - np.asarray(self.solver.stiffness) * cho_solve((factor, False), w))

    @property
    def qbar(self) -> FloatArray | None:
        return self.solver.q if self.solver.solved else None

    def shaping(self, theta: FloatArray, qbar: FloatArray) -> FloatArray:
        """V_C = −U(θ, q̄) + V_x(q̄) [J] per row: the log's V = H + V_C (28)–(29)."""
        from ..dynamics.energy import potential_energy

        theta, qbar = np.atleast_2d(theta), np.atleast_2d(qbar)
        u = np.atleast_1d(potential_energy(self.robot, qbar, theta))
        return np.asarray(-u + np.array([self.potential(q) for q in qbar]))

    def __repr__(self) -> str:
        t = self.x_des.translation
        return (
            f"CartesianImpedanceController(frame={self.frame!r}, x_des at {np.round(t, 4).tolist()} m, "
            f"K_x diag {np.diag(self.stiffness).tolist()}, K_n diag {np.diag(self.kp.matrix).tolist()})"
        )
