"""The flexible-joint plant (53)–(55) with damping and external torques.

    M(q) q̈ + C(q, q̇) q̇ + g(q) = τ + τ_ext − D_q q̇        (53)
    B θ̈ + τ = τ_m − D_θ θ̇                                 (54)
    τ = ψ(θ − q, σ)                                         (55)

With stiffness motors or motor pairs (m > n motors, :mod:`vsa_pin.model.actuators`) the same plant reads
M q̈ + C q̇ + g = −∂U/∂q(θ, q) + τ_ext − D_q q̇ and B θ̈ + ∂U/∂θ(θ, q) = τ_m − D_θ θ̇ − friction + range stops,
the state (q, q̇, θ, θ̇) has 2n + 2m entries, and it runs on the pure-Python backend.

Integrated with the classical 4th-order Runge–Kutta method, the inputs held over each
step (zero-order hold). ``Plant.step`` advances by ``dt`` in one or more sub-steps whose
size is controlled by a local error estimate: the 3rd-order solution embedded in RK4 by
its first-same-as-last stage, x₄ − x₃ = h/6 (k₄ − k₅) with k₅ = ẋ(x_{n+1}), which costs no
extra evaluation inside a step (k₅ is the next sub-step's k₁). A sub-step whose estimate
exceeds ``atol + rtol |x|`` on any state component is redone smaller, so the integration
stays accurate when springs are stiff, damping is zero or the arm moves fast. The first
sub-step size comes from the stiffest mode, ω_max h = 0.3.

``integrator="fixed"`` trades the error control for speed: equal RK4 sub-steps with
ω_max h ≤ 0.3 (ω_max from the stiffest spring over the admissible deflections and the
lightest joint inertia, :meth:`Plant.highest_frequency`). ``benchmarks/`` measures both
against a tight reference.

The sub-steps run on the robot's backend (:class:`~vsa_pin.backends.Integrator`): in
NumPy, or in the compiled kernel in one call per :meth:`Plant.step`, by the same rules.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..backends import Integrator
from ..backends.python import friction_velocity
from ..exceptions import (
    ConvergenceError,
    DeflectionLimitError,
    DeflectionLimitWarning,
    InitialContactWarning,
    NonFiniteStateError,
    StepBudgetError,
    VsaPinError,
)
from .robot import VectorLike, VSARobot
from ..model.springs import PassiveJoint

__all__ = [
    "DeflectionLimitError",
    "DeflectionLimitWarning",
    "MAX_SUBSTEPS",
    "Plant",
    "PlantEvent",
    "State",
    "StepBudgetError",
    "check_plant_options",
    "drive_bounds",
    "saturate_drive",
    "spring_limits",
]

FloatArray = NDArray[np.float64]

ON_DEFLECTION = ("ignore", "raise", "record", "warn")
INITIAL_DEPTH = 1e-3
"""[m] A reset with the arm deeper than this in an object warns (:class:`InitialContactWarning`)."""
INTEGRATORS = ("adaptive", "fixed")
MAX_SUBSTEPS = 1000
"""The default sub-step budget of one adaptive step of ``dt`` (:class:`Plant`'s ``max_substeps``): 20 × the
most that a Panda hitting a box takes (43 at 3.33 kHz), while an arm started deep in an object
takes thousands per step (and seconds of wall time each)."""


def spring_limits(robot: VSARobot) -> FloatArray:
    """Per joint, the |θ − q| [rad] its spring may reach: ``max_deflection``, inf on a joint without a spring
    (a passive joint has no deflection, so no limit to pass)."""
    passive = np.array([isinstance(j.spring, PassiveJoint) for j in robot.joints], dtype=bool)
    return np.where(passive, np.inf, np.asarray(robot.max_deflection, dtype=float))


def drive_bounds(dtheta: Any, max_torque: Any, max_speed: Any) -> tuple[FloatArray, FloatArray]:
    """The torques [N m] each drive can apply at motor speed θ̇ [rad/s], (lower, upper), from its torque–speed line.

    A DC motor's line: driving (τ and θ̇ of one sign) the torque falls linearly from the stall torque
    τ_max at θ̇ = 0 to 0 at |θ̇| = v_max; braking (τ against θ̇) it is bounded by τ_max; past v_max the
    drive can only brake. So upper = τ_max · clip(1 − θ̇/v_max, 0, 1), lower = −τ_max · clip(1 + θ̇/v_max, 0, 1),
    ±τ_max where v_max is inf. Rows of ``dtheta`` broadcast against the per-motor τ_max [N m] and v_max [rad/s].
    """
    ratio = np.asarray(dtheta, dtype=float) / np.asarray(max_speed, dtype=float)
    tau_max = np.asarray(max_torque, dtype=float)
    return -tau_max * np.clip(1.0 + ratio, 0.0, 1.0), tau_max * np.clip(1.0 - ratio, 0.0, 1.0)


def saturate_drive(tau_m: Any, dtheta: Any, max_torque: Any, max_speed: Any) -> FloatArray:
    """The torque [N m] the drives apply for the command τ_m at motor speed θ̇ [rad/s]: τ_m clipped to
    :func:`drive_bounds` (the torque limit, and the torque–speed line where v_max is finite).

    ``simulate`` applies it once per control cycle with the plant's θ̇ at the cycle's start, and holds the result
    over the cycle (a drive's current loop is faster than the control cycle).
    """
    lower, upper = drive_bounds(dtheta, max_torque, max_speed)
    return np.minimum(np.maximum(np.asarray(tau_m, dtype=float), lower), upper)


def _real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_plant_options(
    integrator: str = "adaptive", substeps: Any = None, atol: Any = 1e-8, rtol: Any = 1e-8, max_substeps: Any = None
) -> None:
    """Refuse :class:`Plant` options its integrator cannot honour (a clear :class:`VsaPinError` naming the option)."""
    if integrator not in INTEGRATORS:
        raise VsaPinError(f"unknown integrator '{integrator}'; integrators are: {', '.join(INTEGRATORS)}")
    if substeps is not None:
        if not isinstance(substeps, (int, np.integer)) or isinstance(substeps, bool) or substeps < 1:
            raise VsaPinError(f"substeps must be a whole number ≥ 1 or None (got {substeps!r})")
        if integrator != "fixed":
            raise VsaPinError(
                f"substeps={substeps!r} sets the equal sub-steps of integrator='fixed'; the adaptive integrator sizes "
                "its own by atol and rtol: pass integrator='fixed' with it, or leave substeps out"
            )
    if not (_real(atol) and math.isfinite(atol) and atol > 0):
        raise VsaPinError(
            f"atol must be a finite number > 0 [rad, rad/s] (got {atol!r}): the error test |err| ≤ atol + rtol |x| "
            "needs an absolute floor where a state passes 0"
        )
    if not (_real(rtol) and math.isfinite(rtol) and rtol >= 0):
        raise VsaPinError(f"rtol must be a finite number ≥ 0 (got {rtol!r})")
    if max_substeps is not None and (
        not isinstance(max_substeps, (int, np.integer)) or isinstance(max_substeps, bool) or max_substeps < 1
    ):
        raise VsaPinError(f"max_substeps must be a whole number ≥ 1 or None (got {max_substeps!r})")


class State(NamedTuple):
    """A plant state: time t [s], link q [rad], q̇ [rad/s], motor θ [rad], θ̇ [rad/s].

    Immutable, and cheap to make (a controller reads one every cycle).
    """

    t: float
    q: FloatArray
    dq: FloatArray
    theta: FloatArray
    dtheta: FloatArray


@dataclass(frozen=True)
class PlantEvent:
    """Something the plant noticed during a step.

    Attributes:
        kind: ``"deflection_limit"`` (|θ − q| passed ``max_deflection``) or ``"non_finite"``.
        t: Simulated time [s].
        joint: Joint name (None for ``"non_finite"``).
        value: The deflection θ − q [rad] (NaN for ``"non_finite"``).
        limit: The joint's ``max_deflection`` [rad].
    """

    kind: str
    t: float
    joint: str | None
    value: float
    limit: float

    def __str__(self) -> str:
        if self.kind == "deflection_limit":
            return (
                f"t = {self.t:.4f} s: {self.joint}: deflection {self.value:+.4g} rad passed "
                f"max_deflection {self.limit:.4g} rad"
            )
        return f"t = {self.t:.4f} s: the state stopped being finite"


class Plant:
    """Simulates a :class:`VSARobot` by (53)–(55).

    Args:
        robot: The robot.
        dt: Step of :meth:`step` [s] (the period inputs are held for).
        integrator: ``"adaptive"`` (error-controlled RK4 sub-steps) or ``"fixed"`` (equal
            sub-steps, no error control); see the module doc.
        substeps: Sub-steps per step for ``"fixed"``; default from ω_max h ≤ 0.3. The adaptive
            integrator sizes its own sub-steps by ``atol`` and ``rtol`` and refuses it.
        atol: Absolute tolerance of the local error estimate [rad, rad/s], finite and > 0: the
            test |err| ≤ atol + rtol |x| needs an absolute floor where a state passes 0.
        rtol: Relative tolerance of the local error estimate, finite and ≥ 0.
        on_deflection: What to do when |θ − q| passes ``max_deflection``: ``"warn"``
            (record the event and warn), ``"record"`` (only record), ``"raise"``
            (:class:`DeflectionLimitError`) or ``"ignore"``.
        max_substeps: The most sub-steps (accepted and rejected) the adaptive integrator may
            take in one step of ``dt``; past it the step ends with :class:`StepBudgetError`,
            which names the environment object the arm is deepest in (the usual cause: a
            start inside an object). Default :data:`MAX_SUBSTEPS`, or 100 × the sub-steps
            the stiffest mode needs (dt ω_max / 0.3) where that is more.

    Attributes:
        events: The :class:`PlantEvent` s noticed so far.
    """

    def __init__(
        self,
        robot: VSARobot,
        dt: float,
        integrator: str = "adaptive",
        *,
        substeps: int | None = None,
        atol: float = 1e-8,
        rtol: float = 1e-8,
        on_deflection: str = "warn",
        max_substeps: int | None = None,
    ) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise VsaPinError(f"dt must be a positive number of seconds (got {dt!r})")
        if on_deflection not in ON_DEFLECTION:
            raise VsaPinError(
                f"unknown on_deflection '{on_deflection}'; choices are: {', '.join(ON_DEFLECTION)}"
            )
        self.robot = robot
        self.dt = float(dt)
        self.on_deflection = on_deflection
        check_plant_options(integrator, substeps, atol, rtol, max_substeps)
        self.atol = float(atol)
        self.rtol = float(rtol)
        self.max_substeps = max_substeps
        self.integrator = integrator
        self._substeps_given = substeps
        self._fixed_substeps = 0
        n = robot.nq
        self.n = n
        self.m = m = robot.nm
        self._inv_b = robot.inverse_motor_inertia  # 0 on an unactuated joint: no motor acceleration, no input
        self._limit = spring_limits(robot)
        self._tau_max = np.asarray(robot.max_motor_torque)
        self._limited = bool(np.isfinite(self._tau_max).any())
        self._v_max = np.asarray(robot.max_motor_speed, dtype=float)
        self._speed_limited = bool(np.isfinite(self._v_max).any())
        self._hold = np.asarray(robot.holding_torque, dtype=float) * np.asarray(robot.actuated, dtype=float)
        self._holds = bool(np.any(self._hold > 0))  # motors with static friction: stick–slip at each step
        self._held = np.zeros(robot.nm, dtype=bool)
        self._over = np.zeros(n, dtype=bool)
        self.events: list[PlantEvent] = []
        self._x = np.zeros(2 * n + 2 * m)
        self.t = 0.0
        self.substeps = 0
        self.rejected = 0
        self._placeholder = True  # the first state is a placeholder: no warning about where it is
        try:  # a first state; callers set theirs with reset()
            self.reset(np.zeros(n))
        except ConvergenceError:  # no motor position holds q = 0 (a passive joint under gravity)
            self.reset(np.zeros(n), theta=np.zeros(m))
        self._placeholder = False

    # ------------------------------------------------------------------ set-up
    def reset(
        self,
        q: VectorLike,
        dq: VectorLike | None = None,
        theta: VectorLike | None = None,
        dtheta: VectorLike | None = None,
        t: float = 0.0,
    ) -> State:
        """Set the state; θ defaults to the motor position holding q statically, velocities to 0.

        Joints without a motor keep θ = 0 (their spring's anchor) and θ̇ = 0. With stiffness motors or pairs
        (m > n) θ has m entries, and its default holds q at rest with each joint's initial σ
        (:meth:`~vsa_pin.VSARobot.motors_for`).
        """
        r = self.robot
        q = r.vector(q, "q")
        n, m = self.n, self.m
        x = np.empty(2 * n + 2 * m)
        x[:n] = q
        x[n : 2 * n] = 0.0 if dq is None else r.vector(dq, "dq")
        if theta is None:  # the motors hold q statically; an unactuated joint's anchor sits at 0
            x[2 * n : 2 * n + m] = np.where(r.actuated, r.motors_for(q), 0.0)
        else:
            x[2 * n : 2 * n + m] = r.motor_vector(theta, "theta")
        x[2 * n + m :] = 0.0 if dtheta is None else r.motor_vector(dtheta, "dtheta") * np.asarray(r.actuated)
        if not np.all(np.isfinite(x)):
            raise VsaPinError("the initial state must be finite")
        x.flags.writeable = False
        self._x = x
        self.t = float(t)
        self.events = []
        self._over[:] = False
        self._any_over = False
        self._bank = r.spring_bank()
        self._contact = r.contact_model()
        if self._contact is not None and not self._contact.empty and not self._placeholder:
            self._check_start(self._contact, x)
        self._integrator = r.engine.integrator()
        self._held = np.zeros(m, dtype=bool)
        omega = self.highest_frequency(q)
        h = 0.3 / omega if omega > 0 else self.dt  # no spring, no stiff mode (all joints passive): steps of dt
        if self.integrator == "fixed":
            self._fixed_substeps = self._substeps_given or max(1, math.ceil(self.dt / h - 1e-9))
            h = self.dt / self._fixed_substeps
        self._h = h
        self._budget = self.max_substeps or max(MAX_SUBSTEPS, 100 * math.ceil(self.dt / h - 1e-9))
        self.substeps = 0
        self.rejected = 0
        return self.state

    def _check_start(self, contact: Any, x: FloatArray) -> None:
        """Warn when the arm starts deeper than :data:`INITIAL_DEPTH` in an object (a pose or placement mistake)."""
        n = self.n
        force, _, depth, _ = contact.per_object(self.robot.configuration(x[:n]), x[n : 2 * n])
        deep = np.flatnonzero(depth > INITIAL_DEPTH)
        if deep.size:
            worst = int(deep[np.argmax(depth[deep])])
            warnings.warn(
                f"the arm starts {1e3 * depth[worst]:.3g} mm inside environment object '{contact.names[worst]}' (it pushes "
                f"with {np.linalg.norm(force[worst]):.4g} N); check the start pose and the objects' poses",
                InitialContactWarning, stacklevel=3,
            )

    def highest_frequency(self, q: VectorLike | None = None) -> float:
        """Estimate of the stiffest mode ω_max [rad/s]: max over joints of √(k_max (1/B + (M⁻¹)_ii)).

        k_max is the stiffest the spring gets over |φ| ≤ max_deflection; M⁻¹ is taken at q
        and at sampled configurations of the joint range (its largest diagonal). Motor friction
        f tanh(θ̇/v) adds its rate at rest, f / (v B) ≤ 1/τ [1/s], where that is faster. With
        stiffness motors or pairs k_max is taken over σ's range too, 1/B is the lightest of the
        joint's motors', and a motor's range stops add √(k_s / B).
        """
        r = self.robot
        if r.has_stiffness_motors:
            return self._highest_frequency_many(q)
        _, kmax = r.spring_bank().stiffness_bounds(np.asarray(r.max_deflection))

        def largest_minv(configs: Iterable[FloatArray]) -> FloatArray:
            out = np.zeros(self.n)
            for qc in configs:
                pin.computeMinverse(r.model, r.data, r.configuration(qc))
                out = np.maximum(out, np.diagonal(r.data.Minv))  # the diagonal: the upper triangle holds it
            return out

        sampled = r.cached("plant.sampled_minv", lambda: largest_minv(r.sample_configurations(32, np.random.default_rng(0))))
        minv = np.maximum(sampled, largest_minv([self.state.q if q is None else r.vector(q)]))
        omega = float(np.sqrt(np.max(kmax * (self._inv_b + minv))))
        friction = np.asarray(r.motor_friction)
        rub = friction * self._inv_b / friction_velocity(friction, self._inv_b)  # the friction's slope at rest
        stop = np.sqrt(np.asarray(r.end_stop_stiffness) * minv)  # an end stop's spring on the link
        return max(omega, float(np.max(rub)), float(np.max(stop)))

    def _highest_frequency_many(self, q: VectorLike | None) -> float:
        """:meth:`highest_frequency` of a robot with m > n motors."""
        r = self.robot
        lay = r._layout
        kmax = np.asarray(r.spring_bank().stiffness_bounds(np.asarray(r.max_deflection))[1], dtype=float)
        for c, i in enumerate(r.stiffness_joints):  # the stiffest σ of the range (finite ends; else the initial σ)
            sigmas = [float(r.sigma[i])] + [v for v in (r.stiffness_lower[c], r.stiffness_upper[c]) if math.isfinite(v)]
            for sg in sigmas:
                spring = r.joints[i].spring
                try:
                    kmax[i] = max(kmax[i], spring.stiffness_bounds(float(r.max_deflection[i]), sg)[1])
                except VsaPinError:  # a σ the spring refuses at rest (a slack tension pair): no stiffer than the rest
                    pass
        inv_b = np.zeros(self.n)
        np.maximum.at(inv_b, lay.motor_joint, np.asarray(self._inv_b))
        two = np.isin(np.arange(self.n), r.stiffness_joints)
        inv_b = np.where(two, 2.0 * inv_b, inv_b)  # a joint's two motors both load its springs

        def largest_minv(configs: Iterable[FloatArray]) -> FloatArray:
            out = np.zeros(self.n)
            for qc in configs:
                pin.computeMinverse(r.model, r.data, r.configuration(qc))
                out = np.maximum(out, np.diagonal(r.data.Minv))
            return out

        sampled = r.cached("plant.sampled_minv", lambda: largest_minv(r.sample_configurations(32, np.random.default_rng(0))))
        minv = np.maximum(sampled, largest_minv([self.state.q if q is None else r.vector(q)]))
        omega = float(np.sqrt(np.max(kmax * (inv_b + minv))))
        friction = np.asarray(r.motor_friction)
        rub = friction * self._inv_b / friction_velocity(friction, self._inv_b)
        stop = np.sqrt(np.asarray(r.end_stop_stiffness) * minv)
        motor_stop = np.sqrt(np.asarray(r.motor_stop_stiffness) * np.asarray(self._inv_b))
        return max(omega, float(np.max(rub)), float(np.max(stop)), float(np.max(motor_stop)))

    @property
    def backend(self) -> str:
        """The name of the robot's backend, which takes the sub-steps (``"native"`` or ``"python"``)."""
        return self.robot.backend

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> State:
        """The current state: read-only snapshots (the plant never writes into them); θ and θ̇ have m entries."""
        n, x = self.n, self._x
        m2 = 2 * n + self.m
        return State(self.t, x[:n], x[n : 2 * n], x[2 * n : m2], x[m2:])

    @property
    def x(self) -> FloatArray:
        """The state as one read-only vector (q, q̇, θ, θ̇); the plant never writes into it."""
        return self._x

    def spring_torque(self) -> FloatArray:
        """τ = ψ(θ − q, σ) [N m] at the current state (what a joint torque sensor measures); −∂U/∂q with m motors."""
        n, x = self.n, self._x
        if self.m != n:
            return self.robot.elastic_link_torque(x[2 * n : 2 * n + self.m], x[:n])
        return self._bank.torque(x[2 * n : 3 * n] - x[:n])

    def joint_stiffness(self) -> FloatArray:
        """K = ∂²U/∂q² [N m/rad] per joint at the current state: the stiffness at the link."""
        n, x = self.n, self._x
        return self.robot.joint_stiffness(x[2 * n : 2 * n + self.m], x[:n])

    def energy(self) -> float:
        """Total energy [J]: link and motor kinetic energy + gravity + elastic potential (58), (59),
        the end stops' springs and the contact springs ½ k δ² (:mod:`vsa_pin.contact`). With m motors: every
        motor's kinetic energy, U(θ, q) (a stiffness motor's preload included) and the motors' range stops."""
        r, n, x = self.robot, self.n, self._x
        if self.m != n:
            return self._energy_many()
        q, dq, th, dth = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        kin = r.kinetic_energy(q, dq) + 0.5 * float(dth @ (np.asarray(r.motor_inertia) * dth))
        contact = r.contact_model()
        touch = 0.0 if contact is None else contact.potential(r.configuration(q))
        return kin + r.gravity_potential(q) + float(np.sum(self._bank.potential(th - q))) + r.end_stop_potential(q) + touch

    def _energy_many(self) -> float:
        r, n, m, x = self.robot, self.n, self.m, self._x
        q, dq, th, dth = x[:n], x[n : 2 * n], x[2 * n : 2 * n + m], x[2 * n + m :]
        kin = r.kinetic_energy(q, dq) + 0.5 * float(dth @ (np.asarray(r.motor_inertia) * dth))
        contact = r.contact_model()
        touch = 0.0 if contact is None else contact.potential(r.configuration(q))
        stops = float(r._layout.stop_potential(th))
        return kin + r.gravity_potential(q) + float(r.elastic_potential(th, q)) + r.end_stop_potential(q) + stops + touch

    # ------------------------------------------------------------------ dynamics
    def dynamics(self, x: FloatArray, tau_m: FloatArray, tau_ext: FloatArray | None = None) -> FloatArray:
        """ẋ for the state vector x = (q, q̇, θ, θ̇) under motor torque τ_m and external τ_ext [N m]."""
        tau_ext = None if tau_ext is None else np.asarray(tau_ext, dtype=float)
        return self._integrator.rhs(np.asarray(x, dtype=float), np.asarray(tau_m, dtype=float) * self._inv_b, tau_ext)

    def step(
        self, tau_m: VectorLike, tau_ext: VectorLike | None = None, dt: float | None = None, drive_speed: VectorLike | None = None
    ) -> None:
        """Advance by ``dt`` [s] (default ``plant.dt``) with τ_m [N m] and external link torque τ_ext [N m] held.

        τ_m is what the drives apply: clipped to ``max_motor_torque`` and, where ``max_motor_speed`` is finite,
        to the torque–speed line at the motor speed ``drive_speed`` [rad/s] (default: the speed the step starts
        from; ``simulate`` gives the control cycle's, so that the torque is held over a cycle of several steps)
        (:func:`saturate_drive`).
        ``substeps`` counts the sub-steps taken since :meth:`reset`, ``rejected`` those redone.
        An adaptive step that needs more than :attr:`step_budget` of them raises
        :class:`StepBudgetError` and leaves the state where the step began.
        """
        dt = self.dt if dt is None else float(dt)
        r = self.robot
        if r.spring_bank() is not self._bank:  # σ was changed since the last step
            self._bank = r.spring_bank()
            self._integrator.forget()
        if r.contact_model() is not self._contact:  # the environment was changed since the last step
            self._contact = r.contact_model()
            self._integrator.forget()
        tau_m = r.motor_vector(tau_m, "tau_m")
        if self._speed_limited:  # the drives' torque–speed lines
            speed = self._x[2 * self.n + self.m :] if drive_speed is None else r.motor_vector(drive_speed, "drive_speed")
            tau_m = saturate_drive(tau_m, speed, self._tau_max, self._v_max)
        elif self._limited:  # the drives saturate at max_motor_torque
            tau_m = np.clip(tau_m, -self._tau_max, self._tau_max)
        tm_b = tau_m * self._inv_b
        tau_ext = None if tau_ext is None else r.vector(tau_ext, "tau_ext")
        x = self._stick(tau_m, dt) if self._holds else self._x
        if self.integrator == "fixed":
            x = self._fixed(x, tm_b, tau_ext, dt)
        else:
            x = self._adaptive(x, tm_b, tau_ext, dt)
        if not math.isfinite(x @ x):  # one reduction: NaN or inf anywhere makes it non-finite
            self.events.append(PlantEvent("non_finite", self.t, None, math.nan, math.nan))
            self._integrator.forget()
            raise NonFiniteStateError(
                f"the plant state stopped being finite after t = {self.t:.6g} s "
                "(a spring beyond its range, or a torque too large?)",
                self.t,
            )
        x.flags.writeable = False  # states handed out are views of it
        self._x = x
        self.t += dt
        if self.on_deflection != "ignore":
            self._check_deflection()

    def stuck_motors(self, tau_m: FloatArray, dt: float | None = None) -> NDArray[np.bool_]:
        """Which motors stick over the next step of ``dt`` [s] under the applied τ_m [N m] (stick–slip friction).

        A motor with a ``holding_torque`` F_s [N m] sticks when it would come to rest within the step under
        what slows it while it slides, B |θ̇| ≤ (F_c + D_θ |θ̇| − sign(θ̇) τ) dt (its Coulomb ``motor_friction``
        F_c, its damping, and the torque on it at rest τ = τ_m − ∂U/∂θ (+ its range stop) where it opposes the
        motion; a motor at rest always qualifies), and that torque is at most F_s: |τ| ≤ F_s. It then stays
        where it is over the step (θ̇ = 0, θ̈ = 0: the static friction balances τ); otherwise it slides. The
        same rule runs in the compiled loop.
        """
        r, n, m, x = self.robot, self.n, self.m, self._x
        dt = self.dt if dt is None else float(dt)
        q, th, dth = x[:n], x[2 * n : 2 * n + m], x[2 * n + m :]
        if m == n:
            net = np.asarray(tau_m, dtype=float) - r.spring_bank().torque(th - q)
        else:
            net = np.asarray(tau_m, dtype=float) - r.elastic_motor_torque(th, q) + r._layout.stop_torque(th, np.zeros(m))
        hold = self._hold
        slowing = np.asarray(r.motor_friction) + np.asarray(r.motor_damping) * np.abs(dth) - np.sign(dth) * net
        return np.asarray((hold > 0) & (np.abs(dth) <= slowing * dt * self._inv_b) & (np.abs(net) <= hold))

    def _stick(self, tau_m: FloatArray, dt: float) -> FloatArray:
        """The state the step starts from with the stuck motors (:meth:`stuck_motors`) at rest; the integrator holds them."""
        held = self.stuck_motors(tau_m, dt)
        x = self._x
        rows = x[2 * self.n + self.m :]
        if held.any() and rows[held].any():  # a slow motor catches: its last bit of speed goes into the friction
            x = x.copy()
            x[2 * self.n + self.m :][held] = 0.0
            self._integrator.forget()
        self._held = held
        self._integrator.hold(held)  # a mask it holds already changes nothing
        return x

    @property
    def held(self) -> NDArray[np.bool_]:
        """Per motor, whether it stuck over the last step (stick–slip friction, ``holding_torque``)."""
        return self._held.copy()

    def _fixed(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, dt: float) -> FloatArray:
        h, n = self._h, self._fixed_substeps
        if dt != self.dt:  # a shorter or longer step: sub-steps no longer than the usual ones
            n = max(1, math.ceil(dt / h - 1e-9))
            h = dt / n
        self.substeps += n
        return self._integrator.fixed(x, tm_b, tau_ext, h, n)

    def _adaptive(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, dt: float) -> FloatArray:
        budget = self._budget if dt <= self.dt else math.ceil(self._budget * dt / self.dt)
        x, self._h, accepted, rejected, left = self._integrator.adaptive(
            x, tm_b, tau_ext, dt, self._h, self.atol, self.rtol, budget
        )
        self.substeps += accepted
        self.rejected += rejected
        if left > 0.0:  # the budget ran out: the state stays where the step began
            self._integrator.forget()
            raise self._budget_error(x, accepted + rejected, dt - left, dt)
        return x

    def _budget_error(self, x: FloatArray, taken: int, reached: float, dt: float) -> StepBudgetError:
        """The error for a step that ran out of sub-steps at x (where it got to), naming the object the arm is deepest in."""
        n, name, why = self.n, None, "the dynamics are faster here than atol and rtol can follow (a torque too large?)"
        contact = self._contact
        if contact is not None and not contact.empty and np.all(np.isfinite(x)):
            force, _, depth, _ = contact.per_object(self.robot.configuration(x[:n]), x[n : 2 * n])
            if depth.size and float(np.max(depth)) > 0.0:
                k = int(np.argmax(depth))
                name = str(contact.names[k])
                why = (
                    f"the arm is {1e3 * depth[k]:.4g} mm inside environment object '{name}' (it pushes with "
                    f"{np.linalg.norm(force[k]):.4g} N); check the start pose, the object's pose and size, and its stiffness"
                )
        return StepBudgetError(
            f"t = {self.t:.6g} s: the adaptive step ran out of sub-steps (max_substeps = {taken}) {reached:.3g} s into "
            f"its {dt:.3g} s, the sub-step down to {self._h:.3g} s: {why}",
            self.t, taken, name,
        )

    @property
    def step_budget(self) -> int:
        """The most sub-steps (accepted and rejected) an adaptive step of ``dt`` may take (``max_substeps``, or its default)."""
        return self._budget

    # ------------------------------------------------------------------ for a backend's fused loop
    @property
    def stepper(self) -> Integrator:
        """The backend integrator taking this plant's sub-steps."""
        return self._integrator

    @property
    def substep(self) -> float:
        """The sub-step size [s] the next step starts from (fixed: the equal sub-step)."""
        return self._h

    @property
    def fixed_substeps(self) -> int:
        """Sub-steps per ``plant.dt`` with ``integrator="fixed"`` (0 for ``"adaptive"``)."""
        return self._fixed_substeps

    @property
    def deflection_limits(self) -> FloatArray:
        """|θ − q| [rad] past which a spring's crossing is an event (inf where ``on_deflection="ignore"``)."""
        return self._limit if self.on_deflection != "ignore" else np.full(self.n, np.inf)

    @property
    def past_limit(self) -> NDArray[np.bool_]:
        """Per joint, whether |θ − q| is past ``max_deflection`` now (as the last event check saw it)."""
        return self._over

    def take_state(
        self, x: FloatArray, substep: float, accepted: int, rejected: int, periods: int, held: Any = None
    ) -> None:
        """Adopt the state x that a backend reached over ``periods`` steps of ``plant.dt`` on its own.

        ``substep`` is the next sub-step size [s]; ``accepted``/``rejected`` count its sub-steps; ``held`` the motors
        stuck over its last step (stick–slip).
        """
        if held is not None:
            self._held = np.asarray(held, dtype=bool).copy()
        x.flags.writeable = False
        self._x = x
        self._h = substep
        self.substeps += accepted
        self.rejected += rejected
        self.t += periods * self.dt

    def _check_deflection(self) -> None:
        n, x = self.n, self._x
        if self.m == n:
            phi = x[2 * n : 3 * n] - x[:n]
        else:  # the position coordinate's deflection
            phi = self.robot.position_coordinates(x[2 * n : 2 * n + self.m]) - x[:n]
        over = np.abs(phi) > self._limit
        if not self._any_over and not over.any():  # the usual case: one comparison, nothing to record
            return
        new = over & ~self._over
        self._over = over
        self._any_over = bool(over.any())
        if not new.any():
            return
        for i in np.flatnonzero(new):
            event = PlantEvent("deflection_limit", self.t, self.robot.joint_names[i], float(phi[i]), float(self._limit[i]))
            self.events.append(event)
            if self.on_deflection == "raise":
                raise DeflectionLimitError(event)
            if self.on_deflection == "warn":
                warnings.warn(str(event), DeflectionLimitWarning, stacklevel=3)
