"""The minimum time of a stiffness motor's rest-to-rest move, and the check that it can move and hold σ."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin.dynamics.stiffening import check_stiffness_motor, minimum_stiffening_time, stiffening_time

from .helpers import ROBOTS


def _two_phase(length: float, a1: float, a2: float) -> tuple[float, float]:
    """Rest-to-rest time and switch of a move under constant acceleration a1, then constant deceleration a2."""
    v = math.sqrt(2.0 * a1 * a2 * length / (a1 + a2))
    return v / a1 + v / a2, v / a1


def test_a_free_motor_takes_two_root_length_inertia_over_torque() -> None:
    """With no reaction, damping or friction T_min = 2√(L B/τ), switched half way, peak speed √(L τ/B)."""
    B, tau, L = 0.01, 2.0, 0.25
    out = minimum_stiffening_time(B, lambda s: 0.0, 0.1, 0.1 + L, tau)
    assert out.time == pytest.approx(2.0 * math.sqrt(L * B / tau), rel=1e-8)
    assert out.switch == pytest.approx(out.time / 2, rel=1e-8)
    assert out.peak_speed == pytest.approx(math.sqrt(L * tau / B), rel=1e-6)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_constant_reaction_and_friction_give_the_two_phase_time(direction: float) -> None:
    """A constant reaction r and Coulomb friction F: stiffening accelerates at (τ − r − F)/B and brakes at (τ + r + F)/B; softening the other way."""
    B, tau, r, F, L = 0.02, 3.0, 1.2, 0.3, 0.2
    out = minimum_stiffening_time(B, lambda s: r, 0.5, 0.5 + direction * L, tau, friction=F)
    a_push, a_brake = (tau - direction * r - F) / B, (tau + direction * r + F) / B
    T, ts = _two_phase(L, a_push, a_brake)
    assert out.time == pytest.approx(T, rel=1e-7) and out.switch == pytest.approx(ts, rel=1e-7)
    assert out.peak_reaction == pytest.approx(r)


def test_up_and_down_take_equally_long_without_dissipation_and_damping_slows_both() -> None:
    """Against r(σ) = 2k sinh(aσ) a step up takes as long as the step down (time reversal), switching later; damping lengthens it."""
    k, a = 6.0, 7.0

    def reaction(s: float) -> float:
        return 2 * k * math.sinh(a * s)

    up = minimum_stiffening_time(0.01, reaction, 0.05, 0.25, 80.0)
    down = minimum_stiffening_time(0.01, reaction, 0.25, 0.05, 80.0)
    damped = minimum_stiffening_time(0.01, reaction, 0.05, 0.25, 80.0, damping=0.5)
    assert up.time == pytest.approx(down.time, rel=1e-8) and up.switch > down.switch
    assert up.switch == pytest.approx(up.time - down.switch, rel=1e-6)  # the reversed down move is the up move
    assert damped.time > up.time
    assert up.peak_reaction == pytest.approx(reaction(0.25))


def test_the_switch_found_by_shooting_stops_at_the_target() -> None:
    """Integrating the bang-bang input with the found switch ends at rest at σ₁ (an independent fixed-step RK4 run)."""
    k, a, B, tau = 6.0, 7.0, 0.01, 80.0

    def reaction(s: float) -> float:
        return 2 * k * math.sinh(a * s)

    s0, s1 = 0.05, 0.25
    out = minimum_stiffening_time(B, reaction, s0, s1, tau)
    steps = 20_000
    h = out.time / steps
    x = np.array([s0, 0.0])

    def f(t: float, x: np.ndarray) -> np.ndarray:
        u = tau if t < out.switch else -tau
        return np.array([x[1], (u - reaction(x[0])) / B])

    for i in range(steps):
        t = i * h
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert x[0] == pytest.approx(s1, abs=1e-5) and abs(x[1]) < 1e-2 * out.peak_speed


def test_a_motor_weaker_than_the_reaction_is_refused_before_the_run() -> None:
    """A torque limit below the reaction on the way, or below what holding the target takes, is refused with both torques."""
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"^joint2_sigma: its torque limit 1 N m cannot move sigma from 0 to 0.2 rad: "
                       r"the mechanism pushes back with 2 N m \(plus friction 0 N m\) at sigma = 0.1 rad"):
        check_stiffness_motor(lambda s: 2.0 if s >= 0.1 else 0.0, 0.0, 0.2, 1.0, name="joint2_sigma")
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"cannot hold sigma = 0 rad against the mechanism's reaction 3 N m"):
        check_stiffness_motor(lambda s: 3.0 * math.cos(10 * s), 0.2, 0.0, 2.0)  # softening: the way is fine, holding is not
    with pytest.raises(vsa_pin.StiffnessMotorError, match="inertia and max_torque must be > 0"):
        minimum_stiffening_time(0.0, lambda s: 0.0, 0.0, 0.1, 1.0)


def test_static_friction_holds_what_the_torque_limit_cannot_and_must_be_broken_away_from() -> None:
    """A holding torque holds σ₁ where τ_max alone cannot; to move at all τ_max must beat the reaction plus it at σ₀."""
    softening = lambda s: 3.0 * math.cos(10 * s)  # noqa: E731: the reaction at 0 rad is 3 N m
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"torque limit 2.5 N m cannot hold sigma = 0 rad"):
        check_stiffness_motor(softening, 0.2, 0.0, 2.5)
    assert check_stiffness_motor(softening, 0.2, 0.0, 2.5, holding=0.9) == pytest.approx(3.0)
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"torque limit 2.5 N m and its static friction 0.4 N m cannot hold sigma = 0 rad"):
        check_stiffness_motor(softening, 0.2, 0.0, 2.5, holding=0.4)
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"^m: its torque limit 2 N m cannot break sigma away from 0 rad towards 0.1 rad: the "
                       r"mechanism pushes back with 1 N m there and the static friction holds 1.5 N m"):
        check_stiffness_motor(lambda s: 1.0, 0.0, 0.1, 2.0, name="m", holding=1.5)
    fast = minimum_stiffening_time(0.01, lambda s: 1.0, 0.0, 0.1, 3.0, holding=1.5)
    assert fast.time == pytest.approx(minimum_stiffening_time(0.01, lambda s: 1.0, 0.0, 0.1, 3.0).time, rel=1e-12)


def _fsj_arm(max_torque: float) -> vsa_pin.VSARobot:
    """The 2-DoF arm without gravity, an FSJ-like stiffness motor on each joint (k = 2 N m, a = 10 /rad, B_σ = 0.01 kg m²)."""
    block = {"motor_inertia": 0.01, "motor_damping": 0.0, "max_motor_torque": max_torque, "range": [0.0, 0.4]}
    spec = {"urdf": "vsa_arm2.urdf", "gravity": [0.0, 0.0, 0.0],
            "defaults": {"motor_inertia": 0.15, "link_damping": 0.05, "motor_damping": 0.02, "max_deflection": 0.5,
                         "sigma": 0.05, "spring": {"type": "antagonistic", "torque_scale": 2.0, "rate": 10.0},
                         "stiffness_motor": block}}
    return vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)


def _settling_time(log: vsa_pin.SimLog, robot: vsa_pin.VSARobot, s0: float, s1: float) -> float:
    """The time [s] after which the shoulder's σ stays within 1 % of the step s0 → s1."""
    s = np.array([robot.stiffness_coordinates(th)[0] for th in log.theta])
    outside = np.nonzero(np.abs(s - s1) > 0.01 * abs(s1 - s0))[0]
    return float(log.t[outside[-1] + 1])


@pytest.mark.parametrize("s0, s1", [(0.05, 0.3), (0.3, 0.05)])
def test_a_saturated_stiffness_step_takes_between_t_min_and_three_t_min(s0: float, s1: float) -> None:
    """Under (66) with a high saturating K_S the shoulder's σ settles no sooner than the bang-bang T_min and within 3 T_min."""
    robot = _fsj_arm(60.0)
    t_min = stiffening_time(robot, "shoulder", s0, s1, q=[0.0, 0.0]).time
    reach = minimum_stiffening_time(0.01, lambda s: 2 * 2.0 * math.sinh(10 * s), s0, s1, 60.0).time
    assert t_min == pytest.approx(reach, rel=1e-9)  # no spring torque at q = 0: r(σ) = 2k sinh(aσ)
    plant = vsa_pin.Plant(robot, 1e-4)
    plant.reset([0.0, 0.0], theta=robot.motors_for([0.0, 0.0], [s0, 0.05]))
    kd = {name: (20.0 if name.endswith("_sigma") else 2.0) for name in robot.motor_names}
    ctrl = C.LinkSideController(robot, kp=20.0, kd=kd, q_des=[0.0, 0.0], sigma_des={"shoulder": s1, "elbow": 0.05}, ks=1e4)
    log = vsa_pin.simulate(plant, ctrl, 6 * t_min, control_rate=1e4, log_rate=1e4, progress=False)
    T = _settling_time(log, robot, s0, s1)
    assert t_min <= T <= 3 * t_min, (T, t_min)


def test_a_stiffness_target_the_motor_cannot_hold_is_refused_before_the_run() -> None:
    """A σ target whose reaction 2k sinh(aσ) exceeds the stiffness motor's torque limit is refused when the controller is made."""
    robot = _fsj_arm(30.0)  # holding σ = 0.3 takes 40.1 N m
    with pytest.raises(vsa_pin.StiffnessMotorError, match=r"^shoulder_sigma: its torque limit 30 N m cannot move sigma from 0.05 to 0.3 rad"):
        C.LinkSideController(robot, kp=20.0, kd=2.0, q_des=[0.0, 0.0], sigma_des={"shoulder": 0.3, "elbow": 0.05}, ks=1e4)
