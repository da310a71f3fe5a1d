"""The controllers (65), (66), (67) and the torque loop (56): the stability claims of the paper."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import yaml

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin.plant import State

from .helpers import MGL, ROBOTS, pendulum

pytestmark = pytest.mark.usefixtures("backend")  # each test runs on both backends

UP = np.pi  # the pendulum upright: gravity pulls away from it


def upright(k: float, **kw: float) -> vsa_pin.VSARobot:
    return pendulum(k, link_damping=0.2, motor_damping=0.1, **kw)


def run(robot, controller, q0, duration, rate=1000.0, **plant_kw):  # type: ignore[no-untyped-def]
    plant = vsa_pin.Plant(robot, 1.0 / rate, **plant_kw)
    plant.reset(q0)
    return vsa_pin.simulate(plant, controller, duration, rate, progress=False)


def test_link_side_converges_at_very_low_gain():
    """(66) brings the upright pendulum (k = 2 mgl) to q_d from 0.3 rad away with K_P = 1 N m/rad."""
    r = upright(2 * MGL)
    log = run(r, C.LinkSideController(r, kp=1.0, kd=1.0, q_des=[UP]), [UP - 0.3], 40.0, rate=500.0)  # slow: 500 Hz ample
    assert abs(log.q[-1, 0] - UP) < 1e-3
    assert np.max(np.abs(log.q[:, 0] - UP)) < 0.35  # never fell over on the way


def test_motor_pd_below_its_bound_falls():
    """(65) with K_P under minimum_gain() = k mgl/(k − mgl) lets the upright pendulum fall; above it, it holds."""
    r = upright(2 * MGL)
    with pytest.warns(C.GainBelowBoundWarning, match="below the bound 9.81 N m/rad"):
        low = C.MotorPDController(r, kp=4.0, kd=1.0, q_des=[UP])
    assert low.minimum_gain() == pytest.approx(2 * MGL * MGL / (2 * MGL - MGL), rel=1e-9)
    log = run(r, low, [UP - 0.05], 10.0, rate=500.0)
    assert abs(log.q[-1, 0] - UP) > 0.5
    high = C.MotorPDController(r, kp=40.0, kd=1.0, q_des=[UP])
    log = run(r, high, [UP - 0.05], 20.0, rate=500.0)
    assert abs(log.q[-1, 0] - UP) < 1e-3


def amplitude_growth(log, q_des):  # type: ignore[no-untyped-def]
    e = np.abs(log.q[:, 0] - q_des)
    n = len(e) // 4
    return e[-n:].max() / max(e[n : 2 * n].max(), 1e-300)


def test_link_pd_routh_condition():
    """(67) on a linear spring k without gravity: unstable for K_P = 2k, stable for K_P = k/2 (Routh: K_P < k)."""
    k = 10.0
    r = vsa_pin.VSARobot.from_dict(
        {"urdf": "pendulum.urdf", "gravity": [0, 0, 0],
         "defaults": {"motor_inertia": 0.05, "max_deflection": 10.0, "spring": {"type": "linear", "stiffness": k}}},
        base_dir=ROBOTS,
    )
    unstable = run(r, C.LinkPDController(r, kp=2 * k, kd=0.5, q_des=[0.0]), [0.01], 6.0, on_deflection="ignore")
    stable = run(r, C.LinkPDController(r, kp=k / 2, kd=0.5, q_des=[0.0]), [0.01], 6.0)
    assert amplitude_growth(unstable, 0.0) > 10.0
    assert amplitude_growth(stable, 0.0) < 0.5


def test_link_side_energy_never_increases(panda):
    """Along a damped (66) run on the Panda, V of (28) never increases (beyond 1e-9 J)."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    log = run(panda, C.LinkSideController(panda, kp=20.0, kd=5.0, q_des=q_des), q_des + 0.05, 1.5, rate=3330.0)
    assert np.max(np.diff(log.V)) <= 1e-9
    assert log.V[-1] < 0.5 * log.V[0]


def test_motor_pd_energy_never_increases(panda):
    """Along a damped (65) run above its gain bound, V₁ of (11) never increases (beyond 1e-9 J)."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    ctrl = C.MotorPDController(panda, kp=300.0, kd=5.0, q_des=q_des)
    assert ctrl.kp.smallest() > ctrl.minimum_gain()
    log = run(panda, ctrl, q_des + 0.05, 1.5, rate=3330.0)
    assert np.max(np.diff(log.V1)) <= 1e-9
    assert log.V1[-1] < 0.5 * log.V1[0]


def test_link_side_holds_the_panda_at_low_gain(panda):
    """(66) at K_P = 20 N m/rad holds the Panda at q_d to 1e-4 rad after settling."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    ctrl = C.LinkSideController(panda, kp=20.0, kd=8.0, q_des=q_des)
    log = run(panda, ctrl, q_des + 0.02, 8.0, rate=1000.0)
    assert np.max(np.abs(log.q[-1] - q_des)) <= 1e-4


def test_torque_feedback_scales_the_motor_inertia():
    """(56) on a plant with motor inertia B behaves as the plant with B_θ (57): the runs agree, closer as the loop speeds up."""
    b_theta = 0.02
    k = 3 * MGL
    base = pendulum(k, motor_inertia=0.08, link_damping=0.1)
    scaled = pendulum(k, motor_inertia=b_theta, link_damping=0.1)
    q_des, q0 = [0.6], [0.2]
    gaps = []
    for rate in (5000.0, 20000.0):
        a = run(base, C.TorqueFeedback(C.LinkSideController(base, 5.0, 0.3, q_des), b_theta), q0, 0.5, rate=rate)
        b = run(scaled, C.LinkSideController(scaled, 5.0, 0.3, q_des), q0, 0.5, rate=rate)
        assert np.max(np.abs(b.q - q_des[0])) > 0.1  # it moved
        gaps.append(np.max(np.abs(a.q - b.q)))
    assert gaps[1] <= 3e-5
    assert gaps[1] < 0.3 * gaps[0]  # the sampled torque loop converges to (57), first order in the period


def test_zero_torque_mode_qbar_equals_q_at_rest():
    """(66) with K_P = K_D = 0 compensates gravity only: pushed, then at rest, |q̄ − q| ≤ 1e-6 rad."""
    spec = yaml.safe_load((ROBOTS / "vsa_arm2.yaml").read_text())
    spec["defaults"].update(link_damping=5.0, motor_damping=2.0)  # well damped: at rest within seconds
    r = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)
    ctrl = C.LinkSideController(r, kp=0.0, kd=0.0, q_des=[2.2, -0.6])
    plant = vsa_pin.Plant(r, 1e-3)
    plant.reset([2.2, -0.6])
    log = vsa_pin.simulate(plant, ctrl, 0.5, 1000.0, [vsa_pin.Impulse(0.05, 0.15, [2.0, 1.0])], progress=False)
    assert np.max(np.abs(log.q[-1] - log.q[0])) > 0.01  # the push moved it and nothing pulled it back
    log = vsa_pin.simulate(plant, ctrl, 6.0, 1000.0, progress=False)  # the damping brings it to rest
    assert np.max(np.abs(log.dq[-1])) < 1e-6
    assert np.max(np.abs(log.qbar[-1] - log.q[-1])) <= 1e-6


@pytest.mark.parametrize("cls", [C.MotorPDController, C.LinkSideController, C.LinkPDController])
def test_controllers_read_only_their_measurements(cls, panda):
    """(65) and (66) read θ, θ̇ only, (67) q and θ̇: the other measurements may be anything."""
    q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    theta = panda.motor_position_for(q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = cls(panda, kp=100.0, kd=2.0, q_des=q)
    full = State(0.0, q, np.zeros(7), theta, np.zeros(7))
    nan = np.full(7, np.nan)
    blind = State(0.0, *(getattr(full, f) if f in cls.reads else nan for f in ("q", "dq", "theta", "dtheta")))
    np.testing.assert_array_equal(ctrl.compute(blind), ctrl.compute(full))


def test_gains_accept_scalars_vectors_matrices_and_names(panda):
    """K_P as a scalar, vector, name-keyed mapping or matrix gives the same command; bad gains are refused."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    s = State(0.0, q_des, np.zeros(7), panda.motor_position_for(q_des) + 0.01, np.full(7, 0.1))
    outs = [
        C.LinkSideController(panda, kp, 2.0, q_des).compute(s)
        for kp in (30.0, np.full(7, 30.0), dict.fromkeys(panda.joint_names, 30.0), 30.0 * np.eye(7))
    ]
    for u in outs[1:]:
        np.testing.assert_allclose(u, outs[0], rtol=1e-12, atol=1e-12)
    with pytest.raises(vsa_pin.VsaPinError, match="kp must be positive semi-definite"):
        C.LinkSideController(panda, -1.0, 2.0, q_des)
    with pytest.raises(vsa_pin.VsaPinError, match="kp must be symmetric"):
        C.LinkSideController(panda, np.triu(np.ones((7, 7))), 2.0, q_des)


def test_set_gains_and_target_at_run_time(panda):
    """set_gains and set_target change the command the next cycle; (65) recomputes θ_d."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    ctrl = C.MotorPDController(panda, 300.0, 2.0, q_des)
    s = State(0.0, q_des, np.zeros(7), panda.motor_position_for(q_des), np.zeros(7))
    np.testing.assert_allclose(ctrl.compute(s), panda.gravity(q_des), atol=1e-9)
    ctrl.set_target(q_des + 0.1)
    np.testing.assert_allclose(ctrl.theta_des, panda.motor_position_for(q_des + 0.1))
    u1 = ctrl.compute(s)
    ctrl.set_gains(kp=600.0)
    u2 = ctrl.compute(s)
    np.testing.assert_allclose(u2 - ctrl.g_des, 2 * (u1 - ctrl.g_des))


def test_motor_pd_follows_a_sigma_change():
    """After a SigmaChange the motor PD (65) holds q_d as one built at the new σ does (θ_d is recomputed)."""
    robot = vsa_pin.load_robot("vsa_arm2")
    q_des = np.array([0.8, 0.6])

    def settled(events, build_at=None):  # type: ignore[no-untyped-def]
        """The mean link position over the last second of a 4 s run [rad]."""
        robot.sigma = [0.0, 0.0] if build_at is None else build_at
        ctrl = C.MotorPDController(robot, kp=3000.0, kd=100.0, q_des=q_des)
        plant = vsa_pin.Plant(robot, 1e-3)
        plant.reset(q_des)
        log = vsa_pin.simulate(plant, ctrl, 4.0, 1000.0, events, progress=False)
        return log.q[log.t >= 3.0].mean(axis=0), ctrl

    changed, ctrl = settled([vsa_pin.SigmaChange(1.0, [0.175, 0.175])])
    assert np.allclose(ctrl.theta_des, robot.motor_position_for(q_des), atol=1e-12)
    built, _ = settled([], build_at=[0.175, 0.175])
    robot.sigma = [0.0, 0.0]
    assert np.max(np.abs(built - q_des)) < 1e-6
    assert np.max(np.abs(changed - q_des)) < 3e-3  # 0.046 rad off while θ_d stayed at the old σ


def test_motor_pd_follows_sigma_set_directly():
    """robot.sigma = … between cycles: the next compute uses θ_d at the new σ; NaN targets are refused."""
    robot = vsa_pin.load_robot("vsa_arm2")
    robot.sigma = [0.0, 0.0]
    q_des = np.array([0.8, 0.6])
    ctrl = C.MotorPDController(robot, kp=3000.0, kd=30.0, q_des=q_des)
    robot.sigma = [0.175, 0.175]
    state = vsa_pin.State(0.0, q_des, np.zeros(2), robot.motor_position_for(q_des), np.zeros(2))
    assert np.allclose(ctrl.compute(state), robot.gravity(q_des), atol=1e-9)  # at θ_d(σ new): u = g(q_d)
    robot.sigma = [0.0, 0.0]
    with pytest.raises(vsa_pin.VsaPinError, match="q_des must be finite; it is not for joints: shoulder"):
        C.MotorPDController(robot, kp=3000.0, kd=30.0, q_des=[np.nan, 0.6])


def test_bad_gains_and_targets_name_the_argument(panda):
    """Gains and targets that are not numbers, or a torque loop with B_θ ≤ 0, are refused by a VsaPinError naming the argument."""
    q_des = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    cases = [
        (lambda: C.LinkSideController(panda, "stiff", 2.0, q_des),
         "kp must be a number, 7 numbers (one per joint), a {joint: number} mapping or a 7x7 matrix (got 'stiff')"),
        (lambda: C.LinkSideController(panda, 30.0, [[1.0, 2.0], [3.0]], q_des), "kd must be a number, 7 numbers"),
        (lambda: C.LinkSideController(panda, {"panda_joint1": "x"}, 2.0, q_des), "kp must be a number, 7 numbers"),
        (lambda: C.LinkSideController(panda, 30.0, 2.0, "home"),
         "q_des must be 7 numbers [rad] (one per joint) or a {joint: number} mapping (got 'home')"),
        (lambda: C.TorqueFeedback(C.LinkSideController(panda, 30.0, 2.0, q_des), 0.0),
         "motor_inertia_scaled (B_θ) must be finite and > 0 kg m^2 on every joint; it is not for: panda_joint1 = 0, "),
        (lambda: C.TorqueFeedback(C.LinkSideController(panda, 30.0, 2.0, q_des), [np.inf] + [0.1] * 6),
         "motor_inertia_scaled (B_θ) must be finite and > 0 kg m^2 on every joint; it is not for: panda_joint1 = inf"),
        (lambda: C.TorqueFeedback(C.LinkSideController(panda, 30.0, 2.0, q_des), "light"),
         "motor_inertia_scaled (B_θ) must be a number [kg m^2], 7 numbers or a {joint: number} mapping (got 'light')"),
    ]
    for build, message in cases:
        with pytest.raises(vsa_pin.VsaPinError, match=re.escape(message)):
            build()


def test_torque_feedback_zero_on_the_command_line_names_the_option(capsys):
    """`vsa-pin simulate … --torque-feedback 0` exits 1 with one line naming --torque-feedback and B_θ."""
    from vsa_pin.cli import main

    assert main(["simulate", "vsa_arm2", "--controller", "link-side", "--torque-feedback", "0", "--duration", "0.01", "--no-view"]) == 1
    err = capsys.readouterr().err
    assert err == ("vsa-pin: error: --torque-feedback: motor_inertia_scaled (B_θ) must be finite and > 0 kg m^2 on every joint; "
                   "it is not for: shoulder = 0, elbow = 0\n")


def test_sigma_assigned_again_with_the_same_values_changes_nothing():
    """robot.sigma = its own values (a new array) leaves (65)'s θ_d untouched (σ is compared by value); other values recompute it."""
    robot = vsa_pin.load_robot("vsa_arm2")
    robot.sigma = [0.0, 0.0]
    ctrl = C.MotorPDController(robot, kp=3000.0, kd=30.0, q_des=[0.8, 0.6])
    before = ctrl.theta_des
    robot.sigma = [0.0, 0.0]
    ctrl.follow_model()
    assert ctrl.theta_des is before
    robot.sigma = [0.175, 0.175]
    ctrl.follow_model()
    assert ctrl.theta_des is not before and np.allclose(ctrl.theta_des, robot.motor_position_for([0.8, 0.6]), atol=1e-12)


def _own_controller_example():  # type: ignore[no-untyped-def]
    """examples/own_controller.py as a module (it imports examples/_cli.py beside it)."""
    import importlib
    import sys

    from .helpers import ROOT

    sys.path.insert(0, str(ROOT / "examples"))
    try:
        return importlib.import_module("own_controller")
    finally:
        sys.path.remove(str(ROOT / "examples"))


def test_own_controller_energy_never_rises_and_a_push_adds_at_most_its_work():
    """The example's own law: its V = H + V_C never rises without input (σ changed too), and over a push rises by at most the push's work ∫ τ_extᵀ q̇ dt."""
    ex = _own_controller_example()
    robot = vsa_pin.load_robot("vsa_arm2")
    q_des = np.array([2.8, -0.3])
    ctrl = ex.OnlineGravityPD(robot, kp=20.0, kd=3.0, q_des=q_des)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(q_des)  # at rest at x_d: V = 0 until the push
    push = vsa_pin.Impulse(0.1, 0.15, [8.0, 3.0])
    log = vsa_pin.simulate(plant, ctrl, 1.0, 1000.0, [push, vsa_pin.SigmaChange(0.6, [0.1, 0.1])], progress=False, log_rate=None)
    assert log.meta["energy"] == "V" and np.all(np.isfinite(log.V))
    np.testing.assert_allclose(ctrl.theta_des, robot.motor_position_for(q_des), atol=1e-12)  # θ_d followed σ
    scale = float(np.max(np.abs(log.V)))
    pushed = np.abs(log.tau_ext[:-1]).sum(axis=1) > 0
    rise = np.diff(log.V)
    quiet = ~pushed & ~np.isclose(log.t[1:], 0.6)  # V jumps where σ changes the springs
    assert rise[quiet].max() <= 1e-9 * scale  # without input V never rises
    first, last = np.flatnonzero(pushed)[[0, -1]]
    work = ex.push_work(log)
    assert work > 0.01 * scale  # the push did work worth checking
    assert log.V[last + 1] - log.V[first] <= work + 1e-9 * scale
    assert log.V[last + 1] - log.V[first] > 0.5 * work  # and V saw most of it (K_D dissipates the rest)
    assert vsa_pin.metrics.summary(log)["energy_decreasing"] is True
    np.testing.assert_allclose(log.qbar[-1], vsa_pin.solve_qbar(robot, log.theta[-1]).q, atol=1e-9)  # V was taken on q̄(θ)


class _BiasedMotorPD(C.MotorPDController):
    """(65) plus a constant bias [N m]: a user's law on a shipped controller."""

    bias = np.array([0.7, -0.4])

    def compute(self, state):  # type: ignore[no-untyped-def]
        return super().compute(state) + self.bias


class _BiasedLinkSide(C.LinkSideController):
    """(66) plus a constant bias [N m]: a user's law on a shipped controller."""

    bias = np.array([0.7, -0.4])

    def compute(self, state):  # type: ignore[no-untyped-def]
        return super().compute(state) + self.bias


@pytest.mark.parametrize("cls", [_BiasedMotorPD, _BiasedLinkSide])
def test_a_subclass_that_overrides_compute_runs_its_own_law(cls, backend):
    """simulate runs a shipped controller's subclass by its own compute: every logged u is the subclass's law at the logged state."""
    robot = vsa_pin.load_robot("vsa_arm2")
    q_des = np.array([2.8, -0.3])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C.GainBelowBoundWarning)
        ctrl, shipped = cls(robot, 200.0, 3.0, q_des), cls.__mro__[1](robot, 200.0, 3.0, q_des)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(q_des)
    push = vsa_pin.Impulse(0.01, 0.02, [4.0, 2.0])
    log = vsa_pin.simulate(plant, ctrl, 0.06, 1000.0, [push], progress=False, log_rate=None)
    for i in range(len(log.t)):
        s = State(0.0, log.q[i], log.dq[i], log.theta[i], log.dtheta[i])
        np.testing.assert_allclose(log.u[i], shipped.compute(s) + cls.bias, rtol=0, atol=1e-8, err_msg=f"cycle {i}")
