"""The controller protocol: measurements in, desired motor-side torque u out.

A controller is built as ``Controller(robot, kp, kd, q_des)``; gains are a scalar, a
per-joint vector (or name-keyed mapping) or a matrix, ``q_des`` a vector or mapping.
:meth:`Controller.compute` reads only the measurements the controller is allowed to
(:attr:`Controller.reads`), as a real controller gets them from its sensors.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backends import LoopLaw
from ..exceptions import ConvergenceError, VsaPinError
from ..dynamics.robot import VectorLike, VSARobot
from .trajectory import Trajectory

__all__ = ["Controller", "Gain", "Measurements", "Target"]

FloatArray = NDArray[np.float64]

Target = VectorLike | Trajectory | Callable[[float], Any]
"""What a controller may aim at: q_d [rad] as a vector or mapping, or a reference q_d(t)."""


class _Rest:
    """Measurements of a robot at rest (rest_pose's evaluations)."""

    def __init__(self, q: FloatArray, dq: FloatArray, theta: FloatArray, dtheta: FloatArray) -> None:
        self.t, self.q, self.dq, self.theta, self.dtheta = 0.0, q, dq, theta, dtheta


class Measurements(Protocol):
    """What a controller may read: link q [rad], q̇ [rad/s], motor θ [rad], θ̇ [rad/s]."""

    @property
    def q(self) -> FloatArray: ...
    @property
    def dq(self) -> FloatArray: ...
    @property
    def theta(self) -> FloatArray: ...
    @property
    def dtheta(self) -> FloatArray: ...


class Gain:
    """A gain matrix given as a scalar, a per-joint vector, a mapping or a full matrix.

    Diagonal gains are applied elementwise (cheap); full matrices by a product.
    """

    def __init__(self, robot: VSARobot, value: ArrayLike | Mapping[str, float], name: str) -> None:
        n = robot.nq
        try:
            if isinstance(value, Mapping) or np.ndim(value) <= 1:
                diag = robot.vector(value, name).copy()  # the caller's array may change later
                self.matrix = np.diag(diag)
                self.diagonal: FloatArray | None = diag
            else:
                m = np.asarray(value, dtype=float)
                if m.shape != (n, n):
                    raise VsaPinError(f"{name} must be a scalar, {n} values or a {n}x{n} matrix (got shape {m.shape})")
                self.matrix = m
                self.diagonal = np.diagonal(m).copy() if np.count_nonzero(m - np.diag(np.diagonal(m))) == 0 else None
        except VsaPinError:
            raise
        except (TypeError, ValueError):  # not numbers, or ragged
            raise VsaPinError(
                f"{name} must be a number, {n} numbers (one per joint), a {{joint: number}} mapping or a {n}x{n} matrix "
                f"(got {value!r})"
            ) from None
        if not np.all(np.isfinite(self.matrix)):
            raise VsaPinError(f"{name} must be finite")
        sym = 0.5 * (self.matrix + self.matrix.T)
        if np.max(np.abs(self.matrix - sym)) > 1e-12 * max(1.0, np.max(np.abs(self.matrix))):
            raise VsaPinError(f"{name} must be symmetric")
        eig = np.linalg.eigvalsh(sym)
        if eig[0] < 0:
            raise VsaPinError(f"{name} must be positive semi-definite (got eigenvalues {eig})")
        self.name = name

    def __matmul__(self, x: FloatArray) -> FloatArray:
        return self.diagonal * x if self.diagonal is not None else self.matrix @ x

    def smallest(self) -> float:
        """The smallest eigenvalue [N m/rad or N m s/rad]."""
        return float(np.linalg.eigvalsh(self.matrix)[0])


class Controller(ABC):
    """Regulation to a desired link position q_d, or tracking of a reference q_d(t); ``compute``
    returns u [N m] for the motor side.

    Args:
        robot: The robot model the controller uses.
        kp: Proportional gain K_P [N m/rad].
        kd: Damping gain K_D on θ̇ [N m s/rad].
        q_des: Desired link position q_d [rad] (vector or mapping), or a reference: a
            :class:`~vsa_pin.Trajectory` or any callable t [s] → q_d [rad]. The paper's
            controllers regulate; along a reference they are followed set-point by set-point.
    """

    reads: ClassVar[tuple[str, ...]] = ("theta", "dtheta")
    """The measurements :meth:`compute` reads."""

    names: ClassVar[tuple[str, str, str]] = ("kp", "kd", "q_des")
    """What errors call K_P, K_D and q_d: the names of the constructor's arguments."""

    equation: ClassVar[str] = ""
    """The paper's equation number."""

    def __init__(self, robot: VSARobot, kp: ArrayLike, kd: ArrayLike, q_des: Target) -> None:
        self.robot = robot
        self.kp = Gain(robot, kp, self.names[0])
        self.kd = Gain(robot, kd, self.names[1])
        self._sigma_at = robot.sigma  # the σ what the controller derived from the model holds for
        self.reference: Callable[[float], Any] | None = None
        self.set_target(q_des)

    def set_gains(self, kp: ArrayLike | None = None, kd: ArrayLike | None = None) -> None:
        """Change K_P [N m/rad] and/or K_D [N m s/rad] at run time."""
        if kp is not None:
            self.kp = Gain(self.robot, kp, self.names[0])
        if kd is not None:
            self.kd = Gain(self.robot, kd, self.names[1])
        self._gains_changed()

    def set_target(self, q_des: Target) -> None:
        """Change the target at run time: a position q_d [rad] (vector or mapping), or a reference
        q_d(t): a :class:`~vsa_pin.Trajectory` or any callable of the run's time t [s].

        A reference is checked against the robot when it is given (joint count; a
        trajectory's waypoints within the joint limits); :meth:`track` then follows it.
        """
        target: VectorLike
        if callable(q_des) and not isinstance(q_des, Mapping):
            if isinstance(q_des, Trajectory):
                q_des.check(self.robot.joint_names, self.robot.lower_limit, self.robot.upper_limit)
            self.reference = q_des
            target = q_des(0.0)
        else:
            self.reference = None
            target = cast(VectorLike, q_des)  # not callable: a vector or a mapping
        self.q_des = self._target(target)
        self._sigma_at = self.robot.sigma
        self._target_changed()

    def track(self, t: float) -> None:
        """Aim at the reference's q_d(t) [rad], t the run's time [s] (nothing for a fixed target)."""
        if self.reference is not None:
            self.q_des = self._target(self.reference(t))
            self._sigma_at = self.robot.sigma
            self._reference_moved()

    def _target(self, q_des: VectorLike) -> FloatArray:
        name = self.names[2]
        try:
            q = self.robot.vector(q_des, name).copy()
        except VsaPinError:
            raise
        except (TypeError, ValueError):  # not numbers, or ragged
            raise VsaPinError(
                f"{name} must be {self.robot.nq} numbers [rad] (one per joint) or a {{joint: number}} mapping (got {q_des!r})"
            ) from None
        if not np.all(np.isfinite(q)):  # one reduction per call: references call this every cycle
            bad = [n for n, v in zip(self.robot.joint_names, q) if not np.isfinite(v)]
            raise VsaPinError(f"{name} must be finite; it is not for joints: {', '.join(bad)}")
        return q

    def follow_model(self) -> None:
        """Recompute what the controller derives from σ and the model if σ changed since (cheap otherwise).

        :meth:`compute` calls it first, so a ``SigmaChange`` or ``robot.sigma = …`` between
        cycles never leaves a target computed at the old σ.
        """
        sigma = self.robot.sigma
        if sigma is not self._sigma_at:  # the same σ object: unchanged (cheap, every cycle)
            same = np.array_equal(sigma, self._sigma_at)  # σ assigned again with the same values: nothing to redo
            self._sigma_at = sigma
            if not same:
                self._model_changed()

    def reset(self) -> None:
        """Forget what was kept between cycles (warm starts), and follow the model (σ)."""
        self.follow_model()

    def _gains_changed(self) -> None:
        """Hook: gains were set."""

    def _target_changed(self) -> None:
        """Hook: the target was set."""

    def _model_changed(self) -> None:
        """Hook: σ changed (by value); by default as for a new target."""
        self._target_changed()

    def _reference_moved(self) -> None:
        """Hook: a reference moved the target (every cycle); by default as for a new target."""
        self._target_changed()

    @abstractmethod
    def compute(self, state: Measurements) -> FloatArray:
        """The motor-side torque command u [N m] for the current measurements."""

    @property
    def qbar(self) -> FloatArray | None:
        """q̄ [rad] computed in the last cycle, if the controller computes it."""
        return None

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        """What a backend's closed loop needs to run this controller's law over a stretch of cycles, or None:
        the loop calls :meth:`compute` back every cycle (a controller of your own).

        ``times`` [s] is the run's time of each cycle of the stretch, for a reference q_d(t). A
        shipped controller returns its law only where its own ``compute`` is the one that runs: a
        subclass that overrides ``compute`` runs its own law.
        """
        return None

    def _law_is(self, cls: type) -> bool:
        """Whether this controller's ``compute`` is ``cls``'s (not a subclass's own)."""
        return type(self).compute is cls.compute  # type: ignore[attr-defined]

    def target_rows(self, times: FloatArray | None) -> FloatArray:
        """q_d [rad] at each of ``times`` [s] (the run's time), one row each, following the reference; the fixed
        target (one row) without a reference or without times."""
        ref = self.reference
        if ref is None or times is None:
            return self.q_des
        if isinstance(ref, Trajectory):
            rows = ref.position(times)
        else:
            rows = np.stack([self.robot.vector(ref(float(x)), self.names[2]) for x in times])
        if not np.all(np.isfinite(rows)):
            raise VsaPinError(f"the reference {self.names[2]}(t) is not finite over the run")
        return np.ascontiguousarray(rows, dtype=float)

    def rest_pose(
        self, plant_robot: VSARobot | None = None, q0: VectorLike | None = None, tau_ext: Any = None
    ) -> tuple[FloatArray, FloatArray]:
        """The pose (q, θ) [rad] where this controller holds ``plant_robot`` at rest, q_d fixed: the statics.

        At rest (q̇ = θ̇ = 0) the true links balance, ψ(θ − q) + τ_stop(q) = g(q) (53), and the
        motors need τ_m = ψ(θ − q) (54), so the command must equal the spring torque,
        u(q, θ) = ψ(θ − q) (also inside the torque loop (56)). With ``plant_robot`` the plant
        the controller does not know (model error; default: its own model) this is the
        offset the model error predicts. It says nothing about whether the rest is stable.

        Args:
            plant_robot: The true robot (same joints as the controller's).
            q0: Start of the search [rad] (default q_d).
            tau_ext: A constant external joint torque [N m] on the links, or a function of q
                returning one (a wrench F at a frame: q ↦ J(q)ᵀ F); the links then balance
                ψ(θ − q) + τ_ext = g(q).

        Raises:
            ConvergenceError: No rest pose was found from ``q0``.
        """
        from scipy.optimize import root

        true = plant_robot if plant_robot is not None else self.robot
        n = true.nq
        zero = np.zeros(n)
        start = self.q_des if q0 is None else true.vector(q0, "q0")
        scale = 1.0 + float(np.max(np.abs(true.gravity(start))))

        def residual(x: FloatArray) -> FloatArray:
            q, theta = x[:n], x[n:]
            tau = true.spring_torque(theta - q)
            link = tau + true.end_stop_torque(q, zero) - true.gravity(q)
            if tau_ext is not None:
                link = link + (np.asarray(tau_ext(q), dtype=float) if callable(tau_ext) else np.asarray(tau_ext, dtype=float))
            try:
                u = self.compute(_Rest(q, zero, theta, zero))
            except (ConvergenceError, ValueError, FloatingPointError) as e:  # the search left where the law is defined
                raise ConvergenceError(f"no rest pose of {type(self).__name__} found from q0 = {np.round(start, 4).tolist()}: {e}") from None
            return np.concatenate([link, u - tau]) / scale

        x0 = np.concatenate([start, true.motor_position_for(start)])
        try:
            sol = root(residual, x0, method="hybr", options={"xtol": 1e-14})
        finally:
            self.reset()
        worst = float(np.max(np.abs(sol.fun))) * scale
        if not np.all(np.isfinite(sol.x)) or worst > 1e-9 * scale:
            raise ConvergenceError(
                f"no rest pose of {type(self).__name__} on this robot found from q0 = {np.round(start, 4).tolist()}: "
                f"the statics are off by {worst:.3g} N m; try another q0"
            )
        return sol.x[:n].copy(), sol.x[n:].copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.equation}, kp={self.kp.matrix.diagonal()}, q_des={self.q_des})"
