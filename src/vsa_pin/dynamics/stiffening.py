"""How fast a stiffness motor can move σ: the one-dimensional minimum-time problem.

A stiffness motor of inertia B_σ [kg m²] moves the stiffness mechanism's coordinate σ [rad]
against the mechanism's reaction r(σ) = ∂U/∂σ [N m] (with the link held at rest), its damping
D_σ [N m s/rad] and its Coulomb friction F_c [N m]:

    B_σ σ̈ = u − r(σ) − D_σ σ̇ − F_c sign(σ̇),   |u| ≤ τ_max.

From rest at σ₀ to rest at σ₁ the fastest input is bang-bang (Pontryagin: the Hamiltonian is
linear in u): full torque towards σ₁ until a switch time t_s, then full torque back until σ̇ = 0.
The stopping position grows with t_s, so the switch that stops exactly at σ₁ is found by
shooting on t_s; T_min is the time of that stop. Without damping and friction a step up takes
exactly as long as the same step down (each is the other run backwards in time); the reaction
only moves the switch, later where it opposes the move.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import StiffnessMotorError, UnknownJointError

if TYPE_CHECKING:
    from .robot import VSARobot

__all__ = ["StiffeningTime", "check_stiffness_motor", "minimum_stiffening_time", "stiffening_reaction", "stiffening_time"]

PATH_SAMPLES = 65
"""Points along σ₀ → σ₁ where the reaction is compared with the torque limit."""


@dataclass(frozen=True)
class StiffeningTime:
    """The fastest rest-to-rest move of a stiffness motor.

    Attributes:
        time: T_min [s].
        switch: When the input reverses [s].
        peak_speed: The largest |σ̇| on the way [rad/s].
        peak_reaction: The largest reaction |r(σ)| on the path [N m].
    """

    time: float
    switch: float
    peak_speed: float
    peak_reaction: float


def check_stiffness_motor(
    reaction: Callable[[float], float], s0: float, s1: float, max_torque: float, friction: float = 0.0,
    name: str = "the stiffness motor", holding: float = 0.0,
) -> float:
    """The largest reaction |∂U/∂σ| [N m] on the path σ₀ → σ₁; refuses a motor that cannot move σ there or hold it.

    Raises:
        StiffnessMotorError: the torque limit τ_max [N m] is not above the reaction plus the
            friction where the reaction opposes the move (plus the static friction ``holding`` F_s [N m]
            to break away at σ₀), or τ_max + F_s is below |r(σ₁)|, which the motor and its static friction
            must give for ever to hold σ₁ (a regularised friction does not hold statically: it does not help).
    """
    path = np.linspace(s0, s1, PATH_SAMPLES)
    r = np.array([float(reaction(float(s))) for s in path])
    direction = 1.0 if s1 >= s0 else -1.0
    opposing = direction * r + friction  # what the motor must beat to keep moving towards s1
    worst = int(np.argmax(opposing))
    start = direction * r[0] + max(holding, friction)  # breaking away from rest at s0
    if holding > friction and s1 != s0 and not start < max_torque:
        raise StiffnessMotorError(
            f"{name}: its torque limit {max_torque:g} N m cannot break sigma away from {s0:g} rad towards {s1:g} rad: the "
            f"mechanism pushes back with {direction * r[0]:g} N m there and the static friction holds {holding:g} N m; "
            "give max_motor_torque above their sum"
        )
    if s1 != s0 and not opposing[worst] < max_torque:
        raise StiffnessMotorError(
            f"{name}: its torque limit {max_torque:g} N m cannot move sigma from {s0:g} to {s1:g} rad: the mechanism "
            f"pushes back with {direction * r[worst]:g} N m (plus friction {friction:g} N m) at sigma = {path[worst]:g} rad; "
            "give max_motor_torque above that, or a smaller step"
        )
    if not abs(r[-1]) <= max_torque + holding:
        held = f" and its static friction {holding:g} N m" if holding > 0 else ""
        raise StiffnessMotorError(
            f"{name}: its torque limit {max_torque:g} N m{held} cannot hold sigma = {s1:g} rad against the mechanism's "
            f"reaction {abs(r[-1]):g} N m; sigma would creep back"
        )
    return float(np.max(np.abs(r)))


def minimum_stiffening_time(
    inertia: float,
    reaction: Callable[[float], float],
    s0: float,
    s1: float,
    max_torque: float,
    damping: float = 0.0,
    friction: float = 0.0,
    *,
    holding: float = 0.0,
    name: str = "the stiffness motor",
    rtol: float = 1e-10,
) -> StiffeningTime:
    """T_min [s] of the rest-to-rest move σ₀ → σ₁ [rad] under |u| ≤ τ_max [N m], found by shooting on the switch time.

    Args:
        inertia: B_σ [kg m²].
        reaction: r(σ) = ∂U/∂σ [N m] with the link at rest (the motor feels −r).
        s0, s1: Start and target σ [rad].
        max_torque: τ_max [N m].
        damping: D_σ [N m s/rad].
        friction: Coulomb friction F_c [N m] (ideal: it always opposes the motion).
        holding: Static friction F_s [N m] (``holding_torque``): the motor breaks away from rest only where
            τ_max beats the reaction plus F_s, and stays at σ₁ once there; in between it slides with F_c.
        name: How messages name the motor.
        rtol: Relative tolerance of the integration and of the stop at σ₁.

    Raises:
        StiffnessMotorError: see :func:`check_stiffness_motor`.
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    if not (inertia > 0 and max_torque > 0 and damping >= 0 and friction >= 0):
        raise StiffnessMotorError(
            f"{name}: inertia and max_torque must be > 0, damping and friction ≥ 0 "
            f"(got {inertia!r}, {max_torque!r}, {damping!r}, {friction!r})"
        )
    peak_reaction = check_stiffness_motor(reaction, s0, s1, max_torque, friction, name, holding)
    length = abs(s1 - s0)
    if length == 0.0:
        return StiffeningTime(0.0, 0.0, 0.0, peak_reaction)
    d = 1.0 if s1 > s0 else -1.0

    def rhs(sign: float) -> Callable[[float, np.ndarray], list[float]]:
        def f(_t: float, x: np.ndarray) -> list[float]:
            y, v = x
            drag = friction if v > 0 else 0.0
            return [v, (sign * max_torque - d * reaction(s0 + d * y) - damping * v - drag) / inertia]

        return f

    atol = rtol * max(length, 1e-12)
    scale = math.sqrt(inertia * length / max_torque)  # the time of a free move of this length

    def accelerate(until: float) -> tuple[np.ndarray, float]:
        sol = solve_ivp(rhs(1.0), (0.0, until), [0.0, 0.0], rtol=rtol, atol=atol, dense_output=True, method="DOP853")
        return sol.y[:, -1], float(np.max(np.abs(sol.y[1])))

    def stop_from(x: np.ndarray) -> tuple[float, float, float]:
        """Full reverse torque from x until σ̇ = 0: (position, duration, peak speed)."""
        if x[1] <= 0.0:
            return float(x[0]), 0.0, 0.0

        def halted(_t: float, z: np.ndarray) -> float:
            return float(z[1])

        halted.terminal = True  # type: ignore[attr-defined]
        halted.direction = -1  # type: ignore[attr-defined]
        horizon = 100.0 * scale + 10.0 * inertia * x[1] / max_torque
        sol = solve_ivp(rhs(-1.0), (0.0, horizon), list(x), rtol=rtol, atol=atol, events=halted, method="DOP853")
        if not sol.t_events[0].size:
            raise StiffnessMotorError(f"{name}: full reverse torque does not stop the move at sigma = {s1:g} rad; the mechanism pushes on")
        return float(sol.y_events[0][0][0]), float(sol.t_events[0][0]), float(np.max(np.abs(sol.y[1])))

    def reached(_t: float, x: np.ndarray) -> float:
        return float(x[0] - length)

    reached.terminal = True  # type: ignore[attr-defined]
    reached.direction = 1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs(1.0), (0.0, 1000.0 * scale), [0.0, 0.0], rtol=rtol, atol=atol, events=reached, method="DOP853")
    if not sol.t_events[0].size:
        raise StiffnessMotorError(f"{name}: full torque does not bring sigma from {s0:g} to {s1:g} rad")
    upper = float(sol.t_events[0][0])

    def miss(ts: float) -> float:
        x, _ = accelerate(ts) if ts > 0 else (np.zeros(2), 0.0)
        return stop_from(x)[0] - length

    switch = brentq(miss, 0.0, upper, xtol=rtol * upper, rtol=4 * np.finfo(float).eps)
    x, peak1 = accelerate(switch)
    _, tail, peak2 = stop_from(x)
    return StiffeningTime(switch + tail, switch, max(peak1, peak2), peak_reaction)


def _stiffness_motor(robot: VSARobot, joint: str) -> tuple[int, int]:
    """(joint index, index in θ of its stiffness motor)."""
    if joint not in robot.joint_names:
        raise UnknownJointError(joint, robot.joint_names)
    i = robot.joint_names.index(joint)
    with_motor = [robot.joint_names[j] for j in robot.stiffness_motors]
    if i not in set(robot.stiffness_motors.tolist()):
        raise StiffnessMotorError(
            f"joint '{joint}' has no stiffness motor; joints with one: {', '.join(with_motor) or 'none'}"
        )
    motor = robot.motor_names.index(f"{joint}_sigma")
    return i, motor


def stiffening_reaction(robot: VSARobot, joint: str, q: Any) -> Callable[[float], float]:
    """r(σ) = ∂U/∂σ [N m] of ``joint``'s stiffness motor with the links held at rest at q [rad] (the motors at
    :meth:`~vsa_pin.VSARobot.motors_for` (q, s)); the other joints keep their initial σ."""
    i, motor = _stiffness_motor(robot, joint)
    q = robot.vector(q)
    row = int(np.searchsorted(robot.stiffness_joints, i))
    s = np.asarray(robot.stiffness_coordinates(robot.motors_for(q)), dtype=float)

    def reaction(sigma: float) -> float:
        s[row] = sigma
        return float(robot.elastic_motor_torque(robot.motors_for(q, s), q)[motor])

    return reaction


def stiffening_time(robot: VSARobot, joint: str, s0: float, s1: float, q: Any, **options: Any) -> StiffeningTime:
    """T_min [s] for ``joint``'s stiffness motor to move σ from s0 to s1 [rad], rest to rest, with the links held at
    rest at q [rad]: :func:`minimum_stiffening_time` with the motor's inertia, damping, friction, static friction and
    torque limit.
    Exact where the joint's spring carries no torque at q (no gravity load on it); elsewhere moving σ moves the
    deflection too, and the one-dimensional problem is a quasi-static estimate."""
    _, motor = _stiffness_motor(robot, joint)
    return minimum_stiffening_time(
        float(robot.motor_inertia[motor]), stiffening_reaction(robot, joint, q), s0, s1,
        float(robot.max_motor_torque[motor]), float(robot.motor_damping[motor]), float(robot.motor_friction[motor]),
        holding=float(robot.holding_torque[motor]), name=robot.motor_names[motor], **options,
    )
