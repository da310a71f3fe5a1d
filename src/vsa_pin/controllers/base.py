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


def motor_vector(robot: VSARobot, value: VectorLike, name: str, *, fill: ArrayLike | None = None) -> FloatArray:
    """One entry per motor (the order of θ) from a scalar, m values or a mapping by motor name
    (:meth:`~vsa_pin.VSARobot.motor_vector`; with one motor per joint, ``robot.vector``: the same values and errors)."""
    return robot.motor_vector(value, name, fill=fill)


class Gain:
    """A gain matrix given as a scalar, a per-joint vector, a mapping or a full matrix.

    Diagonal gains are applied elementwise (cheap); full matrices by a product. With
    ``motors=True`` the gain acts on the m motors (K_D): a scalar, m values, a mapping by motor
    name or an m×m matrix; on a robot with one motor per joint that is the per-joint gain.
    """

    def __init__(self, robot: VSARobot, value: ArrayLike | Mapping[str, float], name: str, motors: bool = False) -> None:
        if motors and robot.nm != robot.nq:  # on the m motors
            size, vector = robot.nm, lambda v: motor_vector(robot, v, name)
            values, numbers, key = "values (one per motor)", f"numbers (one per motor: {', '.join(robot.motor_names)})", "motor"
        else:
            size, vector = robot.nq, lambda v: robot.vector(v, name)
            values, numbers, key = "values", "numbers (one per joint)", "joint"
        try:
            if isinstance(value, Mapping) or np.ndim(value) <= 1:
                diag = vector(value).copy()  # the caller's array may change later
                self.matrix = np.diag(diag)
                self.diagonal: FloatArray | None = diag
            else:
                mat = np.asarray(value, dtype=float)
                if mat.shape != (size, size):
                    raise VsaPinError(f"{name} must be a scalar, {size} {values} or a {size}x{size} matrix (got shape {mat.shape})")
                self.matrix = mat
                self.diagonal = np.diagonal(mat).copy() if np.count_nonzero(mat - np.diag(np.diagonal(mat))) == 0 else None
        except VsaPinError:
            raise
        except (TypeError, ValueError):  # not numbers, or ragged
            raise VsaPinError(
                f"{name} must be a number, {size} {numbers}, a {{{key}: number}} mapping or a {size}x{size} matrix "
                f"(got {value!r})"
            ) from None
        self._check(name)

    def _check(self, name: str) -> None:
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
        self.kd = Gain(robot, kd, self.names[1], motors=True)
        self._sigma_at = robot.sigma  # the σ what the controller derived from the model holds for
        self.reference: Callable[[float], Any] | None = None
        self.set_target(q_des)

    def set_gains(self, kp: ArrayLike | None = None, kd: ArrayLike | None = None) -> None:
        """Change K_P [N m/rad] and/or K_D [N m s/rad] at run time."""
        if kp is not None:
            self.kp = Gain(self.robot, kp, self.names[0])
        if kd is not None:
            self.kd = Gain(self.robot, kd, self.names[1], motors=True)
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
        u(q, θ) = ψ(θ − q) (also inside the torque loop (56)). With stiffness motors or motor pairs
        (m motors) it is −∂U/∂q(θ, q) + τ_stop(q) = g(q) and u(q, θ) = ∂U/∂θ(θ, q), θ of m entries. With ``plant_robot`` the plant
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

        via = has_stiffness_motors(true)  # m motors: the springs' link torque −∂U/∂q and motor torque ∂U/∂θ
        mzero = np.zeros(true.nm)

        def residual(x: FloatArray) -> FloatArray:
            q, theta = x[:n], x[n:]
            if via:
                link = true.elastic_link_torque(theta, q) + true.end_stop_torque(q, zero) - true.gravity(q)
                tau = true.elastic_motor_torque(theta, q)
            else:
                tau = true.spring_torque(theta - q)
                link = tau + true.end_stop_torque(q, zero) - true.gravity(q)
            if tau_ext is not None:
                link = link + (np.asarray(tau_ext(q), dtype=float) if callable(tau_ext) else np.asarray(tau_ext, dtype=float))
            try:
                u = self.compute(_Rest(q, zero, theta, mzero))
            except (ConvergenceError, ValueError, FloatingPointError) as e:  # the search left where the law is defined
                raise ConvergenceError(f"no rest pose of {type(self).__name__} found from q0 = {np.round(start, 4).tolist()}: {e}") from None
            return np.concatenate([link, u - tau]) / scale

        goal = getattr(self, "goal", None)
        x0 = np.concatenate([start, true.motors_for(start, None if goal is None else goal.s_des) if via else true.motor_position_for(start)])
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


def has_stiffness_motors(robot: Any) -> bool:
    """Whether the robot has stiffness motors or motor pairs (m > n): its stiffness is a state a motor moves."""
    return bool(robot.nm > robot.nq)


def stiffness_range(robot: Any) -> tuple[FloatArray, FloatArray]:
    """The range [rad] of each stiffness coordinate s = (∂s/∂θ) θ over the motors' ranges (``motor_lower``,
    ``motor_upper``): a stiffness motor's range, or the half difference a pair's ranges allow."""
    lo, hi = np.asarray(robot.motor_lower, dtype=float), np.asarray(robot.motor_upper, dtype=float)
    S = np.asarray(robot.stiffness_map, dtype=float)
    low_end, high_end = np.where(S > 0, lo, hi), np.where(S > 0, hi, lo)  # per entry, the motor's end that s takes
    lower = np.sum(np.multiply(S, low_end, out=np.zeros_like(S), where=S != 0), axis=1)
    upper = np.sum(np.multiply(S, high_end, out=np.zeros_like(S), where=S != 0), axis=1)
    return lower, upper


class _StiffnessGoal:
    """The stiffness part of a controller on a robot with stiffness motors or motor pairs: the target s_d of the
    stiffness coordinates s(θ) [rad] (m − n of them, one per such joint, in joint order) and the gain K_S
    [N m/rad of s] on s − s_d.

    ``sigma_des``: a scalar, m − n values, a mapping by joint name, or a reference s_d(t) (a
    :class:`~vsa_pin.Trajectory` of m − n columns or a callable of t [s]); default the joints' initial σ.
    ``stiffness_des``: k_d [N m/rad], the joint stiffness K(θ, q_d) = ∂²U/∂q² wanted at q_d, per stiffness
    joint (scalar, values or mapping by joint name, or a reference k_d(t)); s_d is solved from it, one 1-D
    root per joint within the motor's range (the root nearest the joint's initial σ).
    ``ks``: K_S, a scalar, m − n values or a mapping by joint name (diagonal); default 1 N m/rad.
    """

    DEFAULT_KS = 1.0
    """K_S [N m/rad] where none is given."""

    GRID = 65
    """Points of the grid over a motor's range on which a stiffness target's root is bracketed."""

    def __init__(self, robot: Any, who: str, sigma_des: Any, ks: Any, stiffness_des: Any) -> None:
        self.robot = robot
        self.who = who
        joints = robot.stiffness_joints
        self.joints = np.asarray(joints, dtype=np.intp)
        self.names = tuple(robot.joint_names[j] for j in self.joints)
        self.map = np.asarray(robot.stiffness_map, dtype=float)  # ∂s/∂θ, (m − n, m)
        self.lower, self.upper = stiffness_range(robot)
        self.initial = np.asarray(robot.sigma, dtype=float)[self.joints].copy()
        if sigma_des is not None and stiffness_des is not None:
            raise VsaPinError(f"{who}: give sigma_des (the stiffness coordinates' target s_d) or stiffness_des (k_d, from which s_d is solved), not both")
        self.ks = self.gain(self.DEFAULT_KS if ks is None else ks)
        self.reference: Callable[[float], Any] | None = None
        self.stiffness_reference: Callable[[float], Any] | None = None
        self.q_at: FloatArray | None = None  # the q_d a stiffness target was solved at
        self.wanted: FloatArray | None = None  # k_d [N m/rad] per stiffness joint, where given so
        self.set(sigma_des, stiffness_des, None)

    # ------------------------------------------------------------------ parsing
    def values(self, value: Any, what: str) -> FloatArray:
        """m − n values (one per stiffness joint) from a scalar, a sequence or a mapping by joint name."""
        k = len(self.joints)
        if isinstance(value, Mapping):
            out = self.initial.copy() if what == "sigma_des" else np.full(k, np.nan)
            index = {name: i for i, name in enumerate(self.names)}
            for key, v in value.items():
                i = index.get(str(key))
                if i is None:
                    others = "" if str(key) not in self.robot.joint_names else " (it has no stiffness motor or motor pair)"
                    raise VsaPinError(
                        f"{self.who}: {what} names joint '{key}'{others}; joints with a stiffness coordinate: {', '.join(self.names)}"
                    )
                out[i] = float(v)
            if np.isnan(out).any():
                missing = [self.names[i] for i in np.flatnonzero(np.isnan(out))]
                raise VsaPinError(f"{self.who}: {what} gives no value for joints: {', '.join(missing)}")
        else:
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise VsaPinError(
                    f"{self.who}: {what} must be a number, {k} numbers (one per joint with a stiffness coordinate: "
                    f"{', '.join(self.names)}) or a {{joint: number}} mapping (got {value!r})"
                ) from None
            if arr.ndim == 0:
                out = np.full(k, float(arr))
            elif arr.shape == (k,):
                out = arr.astype(float).copy()
            else:
                raise VsaPinError(
                    f"{self.who}: {what} needs {k} values, one per joint with a stiffness coordinate ({', '.join(self.names)}); "
                    f"got shape {arr.shape}"
                )
        if not np.all(np.isfinite(out)):
            raise VsaPinError(f"{self.who}: {what} must be finite (got {value!r})")
        return out

    def gain(self, value: Any) -> FloatArray:
        """K_S [N m/rad] per stiffness coordinate (diagonal), ≥ 0."""
        ks = self.values(value, "ks")
        bad = [f"{n} = {v:g}" for n, v in zip(self.names, ks) if v < 0]
        if bad:
            raise VsaPinError(f"{self.who}: ks (K_S) must be ≥ 0 N m/rad; it is not for: {', '.join(bad)}")
        return ks

    def check_range(self, s: FloatArray, what: str = "sigma_des") -> FloatArray:
        """Refuse a target outside the range the motors can reach."""
        out = [
            f"{n} = {v:.6g} (range [{a:.6g}, {b:.6g}])" for n, v, a, b in zip(self.names, s, self.lower, self.upper) if not a <= v <= b
        ]
        if out:
            raise VsaPinError(f"{self.who}: {what} is outside the range of the stiffness motors for: {', '.join(out)}")
        return s

    def check_motors(self, q_des: FloatArray, s_des: FloatArray | None = None) -> None:
        """Refuse a target a stiffness motor cannot reach or hold with the arm at rest at q_d: its torque limit must
        beat the mechanism's reaction ∂U/∂σ (plus friction) on the way from the initial σ, and hold it at the target
        (:func:`~vsa_pin.dynamics.check_stiffness_motor`); a reference s_d(t) given as a Trajectory is checked at its
        extremes. ``s_des`` checks that target instead of the controller's own (a ``SigmaChange`` still to come)."""
        from ..dynamics.stiffening import check_stiffness_motor, stiffening_reaction

        r = self.robot
        targets = [self.s_des if s_des is None else np.asarray(s_des, dtype=float)]
        positions = getattr(self.reference, "positions", None) if s_des is None else None
        if positions is not None:
            rows = np.asarray(positions, dtype=float).reshape(-1, len(self.joints))
            targets += [rows.min(axis=0), rows.max(axis=0)]
        for i, j in enumerate(self.joints):
            if r.actuator_kinds[j] != "stiffness_motor":
                continue
            name = r.joint_names[j]
            motor = r.motor_names.index(f"{name}_sigma")
            reaction = stiffening_reaction(r, name, q_des)
            for target in targets:
                check_stiffness_motor(reaction, float(self.initial[i]), float(target[i]), float(r.max_motor_torque[motor]),
                                      float(r.motor_friction[motor]), name=r.motor_names[motor],
                                      holding=float(r.holding_torque[motor]))

    # ------------------------------------------------------------------ targets
    def set(self, sigma_des: Any, stiffness_des: Any, q_des: FloatArray | None) -> None:
        """Set the target from sigma_des or stiffness_des (None for both: the joints' initial σ)."""
        self.reference = self.stiffness_reference = None
        self.wanted = None
        if stiffness_des is not None:
            if callable(stiffness_des) and not isinstance(stiffness_des, Mapping):
                self.stiffness_reference = stiffness_des
                stiffness_des = stiffness_des(0.0)
            self.wanted = self.values(stiffness_des, "stiffness_des")
            bad = [f"{n} = {v:g}" for n, v in zip(self.names, self.wanted) if not v > 0]
            if bad:
                raise VsaPinError(f"{self.who}: stiffness_des (k_d) must be > 0 N m/rad; it is not for: {', '.join(bad)}")
            self.s_des = self.initial.copy()  # solved at q_d by solve()
            self.q_at = None
            if q_des is not None:
                self.solve(q_des)
            return
        if sigma_des is None:
            self.s_des = self.check_range(self.initial.copy())
            return
        if callable(sigma_des) and not isinstance(sigma_des, Mapping):
            self.reference = sigma_des
            sigma_des = sigma_des(0.0)
        self.s_des = self.check_range(self.values(sigma_des, "sigma_des"))

    def track(self, t: float, q_des: FloatArray) -> None:
        """Follow a reference s_d(t) or k_d(t), t the run's time [s]; re-solve a stiffness target where q_d moved."""
        if self.reference is not None:
            self.s_des = self.check_range(self.values(self.reference(t), "sigma_des"))
        elif self.stiffness_reference is not None:
            self.wanted = self.values(self.stiffness_reference(t), "stiffness_des")
            self.solve(q_des)
        elif self.wanted is not None and (self.q_at is None or not np.array_equal(self.q_at, q_des)):
            self.solve(q_des)

    def rows(self, times: FloatArray | None, q_des: FloatArray) -> FloatArray:
        """s_d [rad] at each of ``times`` [s] (the run's time) with q_d [rad] there (one row, or one per time), one row
        each, as :meth:`track` cycle by cycle leaves it; the fixed target (one row) where s_d does not move."""
        moving = self.reference is not None or self.stiffness_reference is not None or (
            self.wanted is not None and np.ndim(q_des) == 2
        )
        if times is None or not moving:
            return self.s_des.copy()
        out = np.empty((len(times), len(self.joints)))
        for k, t in enumerate(np.asarray(times, dtype=float)):
            self.track(float(t), q_des[k] if np.ndim(q_des) == 2 else q_des)
            out[k] = self.s_des
        return out

    def stiffness_at(self, q_des: FloatArray, s: FloatArray) -> FloatArray:
        """K(θ, q_d) = ∂²U/∂q² [N m/rad] of the stiffness joints with the arm held at rest at q_d with s."""
        r = self.robot
        return np.asarray(r.joint_stiffness(r.motors_for(q_des, s), q_des), dtype=float)[self.joints]

    def solve(self, q_des: FloatArray) -> None:
        """s_d from K(θ, q_d) = k_d, joint by joint (K of a joint depends on its own s only)."""
        from scipy.optimize import brentq

        assert self.wanted is not None
        s = self.initial.copy()
        for i, name in enumerate(self.names):
            lo, hi = self.lower[i], self.upper[i]
            lo_f = lo if np.isfinite(lo) else self.initial[i] - 10.0
            hi_f = hi if np.isfinite(hi) else self.initial[i] + 10.0
            grid = np.linspace(lo_f, hi_f, self.GRID)

            def excess(x: float, i: int = i) -> float:
                trial = s.copy()
                trial[i] = x
                return float(self.stiffness_at(q_des, trial)[i] - self.wanted[i])  # type: ignore[index]

            f = np.array([excess(float(x)) for x in grid])
            roots = []
            for k in range(len(grid) - 1):
                if f[k] == 0.0:
                    roots.append(float(grid[k]))
                elif f[k] * f[k + 1] < 0:
                    roots.append(float(brentq(excess, grid[k], grid[k + 1], xtol=1e-14, rtol=1e-14)))
            if f[-1] == 0.0:
                roots.append(float(grid[-1]))
            if not roots:
                k_lo, k_hi = float(np.min(f)) + self.wanted[i], float(np.max(f)) + self.wanted[i]
                raise VsaPinError(
                    f"{self.who}: stiffness_des {self.wanted[i]:.6g} N m/rad on joint '{name}' is reached by no σ in the "
                    f"motor's range [{lo:.6g}, {hi:.6g}] at q_d: K there spans [{k_lo:.6g}, {k_hi:.6g}] N m/rad"
                )
            s[i] = min(roots, key=lambda x: abs(x - self.initial[i]))
        self.s_des = s
        self.q_at = np.array(q_des, dtype=float)

    def set_sigma(self, sigma: Any) -> None:
        """A SigmaChange: σ [rad] of the stiffness joints becomes the target s_d (the motors must move there).

        ``sigma`` is a mapping by joint name (other joints' names are left to the robot), a scalar, n values
        (one per joint: the stiffness joints' entries are taken) or m − n values.
        """
        if isinstance(sigma, Mapping):
            mine = {k: v for k, v in sigma.items() if k in self.names}
            if not mine:
                return
            value: Any = {**dict(zip(self.names, self.s_des.tolist())), **mine}
        else:
            arr = np.asarray(sigma, dtype=float)
            value = arr[self.joints] if arr.shape == (self.robot.nq,) else arr
        s_des = self.check_range(self.values(value, "sigma"))
        self.reference = self.stiffness_reference = None
        self.wanted = None
        self.s_des = s_des

    def energy(self, s: FloatArray) -> FloatArray:
        """½ |s − s_d|²_KS [J] per row of s."""
        e = np.atleast_2d(s) - self.s_des
        return np.asarray(0.5 * np.einsum("ij,j,ij->i", e, self.ks, e))

    def force(self, theta: FloatArray) -> FloatArray:
        """(∂s/∂θ)ᵀ K_S (s − s_d) [N m], the motor torques of the stiffness spring (m)."""
        return np.asarray(self.map.T @ (self.ks * (self.map @ theta - self.s_des)))


class _StiffnessControl:
    """What a controller with a stiffness target offers (robots with stiffness motors or motor pairs)."""

    goal: _StiffnessGoal | None
    q_des: FloatArray

    def set_stiffness_target(self, sigma_des: Any = None, ks: Any = None, stiffness_des: Any = None) -> None:
        """Change the stiffness target s_d [rad] (or k_d [N m/rad], solved at q_d) and/or K_S [N m/rad] at run time."""
        goal = self._goal()
        if ks is not None:
            goal.ks = goal.gain(ks)
        if sigma_des is not None or stiffness_des is not None:
            goal.set(sigma_des, stiffness_des, self.q_des)
            goal.check_motors(self.q_des)
        self._stiffness_changed()

    def _stiffness_changed(self) -> None:
        """Hook: the stiffness target or K_S changed."""

    def _goal(self) -> _StiffnessGoal:
        if self.goal is None:
            raise VsaPinError(
                f"{type(self).__name__}: this robot has no stiffness motor or motor pair: its σ is set with robot.sigma or a SigmaChange"
            )
        return self.goal

    @property
    def sigma_des(self) -> FloatArray | None:
        """s_d [rad], the stiffness coordinates' target (None on a robot without stiffness motors or pairs)."""
        return None if self.goal is None else self.goal.s_des

    @property
    def ks(self) -> FloatArray | None:
        """K_S [N m/rad] per stiffness coordinate (None on a robot without stiffness motors or pairs)."""
        return None if self.goal is None else self.goal.ks


def refuse_stiffness(robot: Any, who: str, sigma_des: Any, ks: Any, stiffness_des: Any) -> None:
    """Refuse the stiffness arguments on a robot whose σ no motor moves."""
    given = [name for name, v in (("sigma_des", sigma_des), ("ks", ks), ("stiffness_des", stiffness_des)) if v is not None]
    if given:
        raise VsaPinError(
            f"{who}: {', '.join(given)} set{'s' * (len(given) == 1)} the target of stiffness motors or motor pairs, and this robot "
            f"has none (joints {', '.join(robot.joint_names)}: σ is a parameter there): leave {' and '.join(given)} out, and "
            "set σ with robot.sigma or a SigmaChange; stiffness motors are the spec's stiffness_motor: and pair: blocks"
        )


def one_motor_per_joint(robot: Any, who: str) -> None:
    """Refuse a law written for one motor per joint on a robot with stiffness motors or motor pairs."""
    if has_stiffness_motors(robot):
        raise VsaPinError(
            f"{who} runs on robots with one motor per joint; this one has {robot.nm} motors on {robot.nq} joints (stiffness "
            "motors or motor pairs): use LinkSideController (66) or MotorPDController (65), which regulate position and stiffness"
        )
