"""The plant (53)–(55): energy conservation and balance, agreement with a tight reference, events."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

import vsa_pin
from vsa_pin.plant import DeflectionLimitError, DeflectionLimitWarning

from .helpers import MGL, ROBOTS, pendulum

pytestmark = pytest.mark.usefixtures("backend")  # each test runs on both backends

Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
KICK = np.array([0.1, -0.1, 0.1, -0.1, 0.1, -0.1, 0.1])


def undamped_panda() -> vsa_pin.VSARobot:
    data = yaml.safe_load((ROBOTS / "panda.yaml").read_text())
    for entry in [data["defaults"], *data["joints"].values()]:
        entry.update(link_damping=0.0, motor_damping=0.0)
    return vsa_pin.VSARobot.from_dict(data, base_dir=ROBOTS)


def reference_rhs(robot: vsa_pin.VSARobot, tau_m: np.ndarray):
    """(53)–(55) written independently of Plant: M q̈ from CRBA and RNEA terms, not ABA."""
    n = robot.nq
    B = np.asarray(robot.motor_inertia)

    def f(_t, x):
        q, dq, th, dth = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        tau = robot.spring_torque(th - q)
        ddq = np.linalg.solve(robot.mass_matrix(q), tau - robot.link_damping * dq - robot.nonlinear_effects(q, dq))
        ddth = (tau_m - tau - robot.motor_damping * dth) / B
        return np.concatenate([dq, ddq, dth, ddth])

    return f


def test_energy_is_conserved_without_damping():
    """Undamped, τ_m = 0, from a deflected Panda holding ≥ 1 J of spring energy: |ΔE| ≤ 1e-4 J over 5 s."""
    r = undamped_panda()
    theta = r.motor_position_for(Q0) + KICK
    assert np.sum(r.spring_potential(theta - Q0)) >= 1.0
    p = vsa_pin.Plant(r, 1e-3, on_deflection="record")
    p.reset(Q0, theta=theta)
    e0 = p.energy()
    worst = 0.0
    for i in range(5_000):
        p.step(np.zeros(7))
        if i % 20 == 0:
            worst = max(worst, abs(p.energy() - e0))
    assert worst <= 1e-4
    assert np.max(np.abs(p.state.dq)) > 1.0  # the arm really moved (it falls, motors unpowered)


def test_energy_balance_with_damping_and_inputs(panda, rng):
    """E(T) − E(0) = ∫ (τ_mᵀθ̇ + τ_extᵀq̇ − q̇ᵀD_q q̇ − θ̇ᵀD_θ θ̇) dt along a driven, damped run."""
    p = vsa_pin.Plant(panda, 2e-4)
    p.reset(Q0, theta=panda.motor_position_for(Q0) + 0.5 * KICK)
    g0 = panda.gravity(Q0)
    e0 = p.energy()
    power = []
    for i in range(2500):
        t = i * p.dt
        tau_m = g0 + 2.0 * np.sin(2 * np.pi * 3 * t + np.arange(7))
        tau_ext = 1.5 * np.cos(2 * np.pi * 2 * t + np.arange(7))
        s0 = p.state
        p.step(tau_m, tau_ext)
        s1 = p.state
        inflow = [
            tau_m @ s.dtheta + tau_ext @ s.dq - s.dq @ (panda.link_damping * s.dq) - s.dtheta @ (panda.motor_damping * s.dtheta)
            for s in (s0, s1)
        ]
        power.append(0.5 * (inflow[0] + inflow[1]) * p.dt)  # trapezoid, inputs held over the step
    assert p.energy() - e0 == pytest.approx(sum(power), abs=2e-4 * max(1.0, abs(sum(power))))


@pytest.mark.parametrize("integrator", ["adaptive", "fixed"])
def test_trajectory_matches_tight_reference(panda, integrator):
    """Over 2 s the plant's q stays within 1e-4 rad of a DOP853 (rtol 1e-12) solution of (53)–(55)."""
    tau_m = panda.gravity(Q0)
    theta0 = panda.motor_position_for(Q0) + 0.3 * KICK
    p = vsa_pin.Plant(panda, 1e-3, integrator)
    p.reset(Q0, theta=theta0)
    x0 = p.x
    ref = solve_ivp(reference_rhs(panda, tau_m), (0, 2.0), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    worst = 0.0
    for _ in range(2000):
        p.step(tau_m)
        worst = max(worst, float(np.max(np.abs(p.state.q - ref.sol(p.t)[:7]))))
    assert worst <= 1e-4
    assert np.max(np.abs(ref.y[:7] - Q0[:, None])) > 1e-2  # it really oscillated


def test_rest_state_stays_at_rest(panda):
    """Reset at q with the default θ and held by τ_m = g(q), the arm does not move."""
    p = vsa_pin.Plant(panda, 1e-3)
    s = p.reset(Q0)
    np.testing.assert_allclose(panda.spring_torque(s.theta - s.q), panda.gravity(Q0), atol=1e-10)
    for _ in range(500):
        p.step(panda.gravity(Q0))
    np.testing.assert_allclose(p.state.q, Q0, atol=1e-9)
    assert p.state.t == pytest.approx(0.5)


def test_external_torque_shifts_the_pendulum_equilibrium():
    """With τ_m held and a constant τ_ext, the damped pendulum settles where mgl sin q = mgl sin q₀ + τ_ext."""
    r = pendulum(3 * MGL, link_damping=0.5, motor_damping=0.5)
    q0, tau_ext = 0.4, 0.8
    p = vsa_pin.Plant(r, 2e-3)
    p.reset([q0])
    hold = r.gravity([q0])
    for _ in range(10_000):
        p.step(hold, [tau_ext])
    expected = np.arcsin((MGL * np.sin(q0) + tau_ext) / MGL)
    assert p.state.q[0] == pytest.approx(expected, abs=1e-6)


def test_deflection_limit_is_an_event_not_a_clip():
    """Passing max_deflection records an event (with a warning), or raises when asked; the state is not clipped."""
    r = pendulum(3 * MGL, max_deflection=0.05)
    p = vsa_pin.Plant(r, 1e-3)
    p.reset([0.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(200):
            p.step([2.0])
    assert any(issubclass(w.category, DeflectionLimitWarning) for w in caught)
    event = p.events[0]
    assert event.kind == "deflection_limit" and event.joint == "hinge" and abs(event.value) > 0.05
    assert abs(p.state.theta[0] - p.state.q[0]) > 0.05
    p2 = vsa_pin.Plant(r, 1e-3, on_deflection="raise")
    p2.reset([0.0])
    with pytest.raises(DeflectionLimitError, match=r"hinge: deflection \+0\.05\d* rad passed max_deflection 0\.05 rad"):
        for _ in range(200):
            p2.step([2.0])


def test_non_finite_state_raises(panda):
    """An input that makes the state non-finite raises NonFiniteStateError and keeps the last finite state."""
    p = vsa_pin.Plant(panda, 1e-3, "fixed")
    p.reset(Q0)
    with pytest.raises(vsa_pin.NonFiniteStateError), np.errstate(invalid="ignore", over="ignore"):
        p.step(np.full(7, np.inf))
    assert np.all(np.isfinite(p.x)) and p.events[-1].kind == "non_finite"


def test_sigma_change_takes_effect(panda_mixed):
    """Changing σ between steps changes the spring torque the plant integrates."""
    r = panda_mixed
    p = vsa_pin.Plant(r, 1e-3)
    p.reset(Q0, theta=r.motor_position_for(Q0) + 0.02)
    before = p.spring_torque()
    saved = r.sigma.copy()
    try:
        r.sigma = {"panda_joint6": 0.2}
        p.step(r.gravity(Q0))
        assert p.spring_torque()[5] != pytest.approx(before[5], rel=1e-2)
    finally:
        r.sigma = saved


def test_bad_plant_arguments(panda):
    """Bad dt, integrator or event policy are refused with the valid choices."""
    with pytest.raises(vsa_pin.VsaPinError, match="dt must be a positive number"):
        vsa_pin.Plant(panda, 0.0)
    with pytest.raises(vsa_pin.VsaPinError, match="integrators are: adaptive, fixed"):
        vsa_pin.Plant(panda, 1e-3, "euler")
    with pytest.raises(vsa_pin.VsaPinError, match="choices are: ignore, raise, record, warn"):
        vsa_pin.Plant(panda, 1e-3, on_deflection="clip")


ATOL_RULE = (
    "[rad, rad/s] (got {}): the error test |err| ≤ atol + rtol |x| needs an absolute floor where a state passes 0"
)


@pytest.mark.parametrize(("options", "message"), [
    ({"atol": 0, "rtol": 0}, "atol must be a finite number > 0 " + ATOL_RULE.format("0")),
    ({"atol": 0.0, "rtol": 1e-8}, "atol must be a finite number > 0 " + ATOL_RULE.format("0.0")),
    ({"atol": math.nan}, "atol must be a finite number > 0 " + ATOL_RULE.format("nan")),
    ({"atol": -1.0}, "atol must be a finite number > 0 " + ATOL_RULE.format("-1.0")),
    ({"atol": math.inf}, "atol must be a finite number > 0 " + ATOL_RULE.format("inf")),
    ({"atol": "x"}, "atol must be a finite number > 0 " + ATOL_RULE.format("'x'")),
    ({"rtol": math.nan}, "rtol must be a finite number ≥ 0 (got nan)"),
    ({"rtol": -1e-8}, "rtol must be a finite number ≥ 0 (got -1e-08)"),
    ({"substeps": 4}, "substeps=4 sets the equal sub-steps of integrator='fixed'; the adaptive integrator sizes its own "
                      "by atol and rtol: pass integrator='fixed' with it, or leave substeps out"),
    ({"integrator": "fixed", "substeps": 0}, "substeps must be a whole number ≥ 1 or None (got 0)"),
    ({"max_substeps": 0}, "max_substeps must be a whole number ≥ 1 or None (got 0)"),
])
def test_tolerances_the_error_control_cannot_honour_are_refused(options, message):
    """Non-finite, negative or zero atol, a bad rtol, and substeps with the adaptive integrator are refused, by name."""
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(message)):
        vsa_pin.Plant(pendulum(30.0), 1e-3, **options)


def test_a_scenario_s_plant_tolerances_are_checked():
    """Scenario(plant={...}) reaches the plant's checks: atol = 0 is refused, and substeps with the adaptive integrator."""
    with pytest.raises(vsa_pin.VsaPinError, match="atol must be a finite number > 0"):
        vsa_pin.Scenario(spec=ROBOTS / "vsa_arm2.yaml", duration=0.01, plant={"atol": 0.0, "rtol": 1e-8}).run()
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("substeps=4 sets the equal sub-steps of integrator='fixed'")):
        vsa_pin.Scenario(spec=ROBOTS / "vsa_arm2.yaml", duration=0.01, plant={"substeps": 4}).run()


def test_a_collapsing_step_ends_with_an_error_naming_the_object():
    """An arm started deep inside a box: the step's sub-step collapses and the budget ends it, naming the box; state kept."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    robot.environment.add(name="block", shape="box", size=[1e6] * 3, xyz=[0, 0, 0], stiffness=1e4)
    q = np.array([0.8, 0.6])
    with pytest.warns(vsa_pin.InitialContactWarning):
        plant = vsa_pin.Plant(robot, 1e-3, max_substeps=40)
        plant.reset(q)
    x0 = plant.x.copy()
    assert plant.step_budget == 40 and vsa_pin.Plant(robot, 1e-3).step_budget == vsa_pin.plant.MAX_SUBSTEPS
    with pytest.raises(vsa_pin.StepBudgetError, match=r"^t = 0 s: the adaptive step ran out of sub-steps \(max_substeps = 40\) "
                       r".* the arm is 5e\+08 mm inside environment object 'block' \(it pushes with .* N\); check the start "
                       r"pose, the object's pose and size, and its stiffness$") as caught:
        plant.step(robot.gravity(q))
    assert caught.value.contact == "block" and caught.value.substeps == 40 and caught.value.t == 0.0
    assert np.array_equal(plant.x, x0) and plant.t == 0.0
    with pytest.warns(vsa_pin.InitialContactWarning):
        plant.reset(q)
    with pytest.raises(vsa_pin.StepBudgetError, match="inside environment object 'block'"):  # the closed loop (compiled: fused) too
        vsa_pin.simulate(plant, vsa_pin.controllers.LinkSideController(robot, 20.0, 3.0, q), 0.01, 1000, progress=False)


def test_a_joint_without_a_spring_has_no_deflection_limit():
    """A passive joint swinging 1 rad from its spring-less anchor never passes a max_deflection: no event, no warning."""
    robot = vsa_pin.VSARobot.from_dict(
        {"urdf": "pendulum.urdf", "defaults": {"motor_inertia": 0.05, "max_deflection": 0.05, "motor": False, "spring": {"type": "passive"}}},
        base_dir=ROBOTS,
    )
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([1.0], theta=[0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeflectionLimitWarning)
        for _ in range(100):
            plant.step([0.0])
    assert plant.events == [] and abs(plant.state.theta[0] - plant.state.q[0]) > 0.5
    assert np.array_equal(plant.deflection_limits, [np.inf])
