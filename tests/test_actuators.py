"""Real drives: torque limits that saturate τ_m, Coulomb friction on the motors; defaults change nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .helpers import MGL, ROBOTS

pytestmark = pytest.mark.usefixtures("backend")


def pendulum(**joint):  # type: ignore[no-untyped-def]
    defaults = {"motor_inertia": 0.05, "link_damping": 0.5, "motor_damping": 0.2, "max_deflection": 3.2,
                "spring": {"type": "linear", "stiffness": 30.0}, **joint}
    return vsa_pin.VSARobot.from_dict({"urdf": "pendulum.urdf", "defaults": defaults}, base_dir=ROBOTS)


def test_defaults_reproduce_todays_run():
    """Zero friction and no torque limit give the same run, bit for bit, as a spec without the keys."""
    logs = []
    for robot in (pendulum(), pendulum(motor_friction=0.0, max_motor_torque=math.inf)):
        plant = vsa_pin.Plant(robot, 1e-3)
        plant.reset([0.3])
        logs.append(vsa_pin.simulate(plant, C.LinkSideController(robot, 10.0, 1.0, [0.8]), 0.5, 1000.0,
                                     [vsa_pin.Impulse(0.1, 0.15, 2.0, "hinge")], progress=False))
    for name in ("q", "theta", "u", "tau_m", "H", "V"):
        assert np.array_equal(getattr(logs[0], name), getattr(logs[1], name)), name


def test_torque_limit_holds_the_torque_and_the_arm_sags():
    """A limit below what q_d needs holds τ_m at the limit; the arm settles where gravity equals it: mgl sin q = limit."""
    limit = 0.5 * MGL * math.sin(1.2)
    robot = pendulum(max_motor_torque=limit)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], theta=[0.0])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 1.0, [1.2]), 15.0, 1000.0, progress=False)
    assert np.all(np.abs(log.tau_m) <= limit * (1 + 1e-12))
    assert log.tau_m[-1, 0] == pytest.approx(limit, rel=1e-9) and log.u[-1, 0] > limit  # commanded more than applied
    assert log.q[-1, 0] == pytest.approx(math.asin(limit / MGL), abs=1e-5)
    s = vsa_pin.metrics.summary(log)
    assert s["saturation_fraction"] > 0.5


def test_urdf_limits():
    """max_motor_torque: urdf takes the URDF's effort limits (the Panda's 87 and 12 N m)."""
    robot = vsa_pin.VSARobot.from_dict({
        "urdf": "example-robot-data:panda",
        "locked_joints": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        "defaults": {"motor_inertia": 0.5, "max_motor_torque": "urdf", "spring": {"type": "linear", "stiffness": 800.0}},
    })
    assert np.allclose(robot.max_motor_torque, [87, 87, 87, 87, 12, 12, 12])


def test_motor_friction_never_adds_energy():
    """With motor friction as the only loss, the plant's energy never rises (sampled every step)."""
    robot = pendulum(link_damping=0.0, motor_damping=0.0, motor_friction=0.3)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.4], dq=[0.0], theta=[0.9], dtheta=[2.0])
    energies = [plant.energy()]
    for _ in range(2000):
        plant.step([0.0])
        energies.append(plant.energy())
    rises = np.diff(energies)
    assert rises.max() <= 1e-9 and energies[-1] < energies[0] - 0.01


@pytest.mark.parametrize("inertia", [0.05, 5e-4])
def test_motor_friction_slope_at_rest_is_bounded_by_the_inertia(inertia):
    """At θ̇ = 0, ∂θ̈/∂θ̇ of the friction is −f / (v B) with v = √(v₀² + (f τ / B)²): at most 1/τ, however light the motor."""
    from vsa_pin.backends.python import FRICTION_TIME, FRICTION_VELOCITY

    f = 0.3
    robot, bare = pendulum(motor_friction=f, motor_inertia=inertia), pendulum(motor_friction=0.0, motor_inertia=inertia)
    slopes = []
    for arm in (robot, bare):
        plant = vsa_pin.Plant(arm, 1e-3)
        x = np.array([0.3, 0.0, 0.5, 0.0])
        rows = [plant.dynamics(x + [0, 0, 0, s], [0.0])[3] for s in (-1e-7, 1e-7)]
        slopes.append((rows[1] - rows[0]) / 2e-7)
    v = math.hypot(FRICTION_VELOCITY, f * FRICTION_TIME / inertia)
    assert slopes[0] - slopes[1] == pytest.approx(-f / (v * inertia), rel=1e-6)
    assert -(slopes[0] - slopes[1]) < 1.0 / FRICTION_TIME


@pytest.mark.parametrize(("joint", "message"), [
    ({"motor_friction": -0.1}, "motor_friction: must be >= 0 N m (got -0.1)"),
    ({"max_motor_torque": 0.0}, "max_motor_torque: must be a torque > 0 N m, or 'urdf' for the URDF's effort limit (got 0.0)"),
    ({"max_motor_torque": "lots"}, "max_motor_torque: must be a torque > 0 N m, or 'urdf' for the URDF's effort limit (got 'lots')"),
])
def test_bad_drive_keys_are_refused(joint, message):
    """Negative friction, a zero or non-numeric torque limit: a clear error naming the key."""
    with pytest.raises(vsa_pin.SpecError, match=message.replace("(", r"\(").replace(")", r"\)")):
        pendulum(**joint)


def _arm(**joint):  # type: ignore[no-untyped-def]
    spec = {"urdf": "vsa_arm2.urdf", "gravity": [0.0, 0.0, 0.0],
            "defaults": {"motor_inertia": 0.15, "link_damping": 0.0, "motor_damping": 0.0, "max_deflection": 0.5,
                         "spring": {"type": "linear", "stiffness": 200.0}, **joint}}
    return vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)


def test_end_stops_hold_the_limit_and_keep_the_energy():
    """A link thrown past its limit (2.6 rad) meets the stop's spring, turns back, and the energy with the stop's potential is kept."""
    robot = _arm(end_stops={"stiffness": 2000.0, "damping": 0.0})
    plant = vsa_pin.Plant(robot, 1e-3, atol=1e-12, rtol=1e-12)  # the stop's kink costs ~1e-5 J per crossing at 1e-8
    plant.reset([0.0, 2.4], dq=[0.0, 3.0], theta=[0.0, 2.4], dtheta=[0.0, 3.0])
    e0 = plant.energy()
    peak = 2.4
    for _ in range(400):
        plant.step([0.0, 0.0])
        peak = max(peak, float(plant.state.q[1]))
        assert plant.energy() == pytest.approx(e0, rel=1e-7)
    assert 2.6 < peak < 2.75 and plant.state.q[1] < peak  # past the limit by a little, then back
    free = _arm()
    p2 = vsa_pin.Plant(free, 1e-3)
    p2.reset([0.0, 2.4], dq=[0.0, 3.0], theta=[0.0, 2.4], dtheta=[0.0, 3.0])
    for _ in range(400):
        p2.step([0.0, 0.0])
    assert p2.state.q[1] > 2.75  # without stops nothing holds the link at the limit


def test_bad_end_stops_are_refused():
    """end_stops needs a stiffness > 0 and a damping ≥ 0."""
    with pytest.raises(vsa_pin.SpecError, match=r"end_stops.stiffness: must be > 0 N m/rad \(got 0\)"):
        _arm(end_stops={"stiffness": 0.0})
    with pytest.raises(vsa_pin.SpecError, match=r"end_stops: must be a mapping"):
        _arm(end_stops=5)


def _flat_pendulum(**joint):  # type: ignore[no-untyped-def]
    """The pendulum turning in a horizontal plane (gravity along its axis): no load but its spring and damping."""
    defaults = {"motor_inertia": 0.05, "link_damping": 0.5, "motor_damping": 0.2, "max_deflection": 3.2,
                "spring": {"type": "linear", "stiffness": 30.0}, **joint}
    return vsa_pin.VSARobot.from_dict({"urdf": "pendulum.urdf", "gravity": [0.0, -9.81, 0.0], "defaults": defaults},
                                      base_dir=ROBOTS)


class _Constant(C.Controller):
    """A constant motor torque command u [N m], whatever the state."""

    def __init__(self, robot, u):  # type: ignore[no-untyped-def]
        super().__init__(robot, 0.0, 0.0, np.zeros(robot.nq))
        self.u = np.asarray(u, dtype=float)

    def compute(self, state):  # type: ignore[no-untyped-def]
        return self.u


def test_speed_limit_gives_the_terminal_speed_of_the_torque_speed_line():
    """A large constant command: θ̇ settles where the line τ_max (1 − θ̇/v_max) meets the damping load (D_θ + D_q) θ̇, never above v_max by more than one cycle's τ_max dt / B."""
    tau_max, v_max, rate = 10.0, 5.0, 1000.0
    robot = _flat_pendulum(max_motor_torque=tau_max, max_motor_speed=v_max, link_damping=0.01, motor_damping=0.01)
    plant = vsa_pin.Plant(robot, 1 / rate)
    plant.reset([0.0])
    log = vsa_pin.simulate(plant, _Constant(robot, [100.0]), 4.0, rate, progress=False, log_rate=None)
    terminal = tau_max / (tau_max / v_max + 0.01 + 0.01)  # the line at the steady state: spring torque D_q θ̇ on the link
    assert 0.98 * v_max < terminal < v_max  # just below v_max
    assert log.dtheta[-1, 0] == pytest.approx(terminal, rel=1e-6) and log.dq[-1, 0] == pytest.approx(terminal, rel=1e-6)
    assert log.dtheta[:, 0].max() <= v_max + tau_max / (rate * 0.05)
    applied = tau_max * np.clip(1.0 - log.dtheta[:-1, 0] / v_max, 0.0, 1.0)  # the command is above the line throughout
    assert np.allclose(log.tau_m[:-1, 0], applied, rtol=0, atol=1e-12) and np.all(log.u[:, 0] == 100.0)
    assert log.meta["saturated_cycles"] == len(log.t) - 1


def test_speed_limit_brakes_with_the_stall_torque_and_cannot_drive_past_v_max():
    """Past v_max a drive gives 0 toward the motion and the full τ_max against it; below v_max braking keeps τ_max too."""
    tau_max, v_max = 2.0, 5.0
    robot = _flat_pendulum(max_motor_torque=tau_max, max_motor_speed=v_max, link_damping=0.0, motor_damping=0.0)
    for speed, command, applied in ((1.5 * v_max, 50.0, 0.0), (1.5 * v_max, -50.0, -tau_max), (0.5 * v_max, -50.0, -tau_max),
                                    (-0.5 * v_max, 50.0, tau_max), (-0.5 * v_max, -50.0, -0.5 * tau_max)):
        plant = vsa_pin.Plant(robot, 1e-3)
        plant.reset([0.0], dq=[speed], dtheta=[speed])
        log = vsa_pin.simulate(plant, _Constant(robot, [command]), 0.002, 1000.0, progress=False, log_rate=None)
        assert log.tau_m[0, 0] == pytest.approx(applied, abs=1e-12), (speed, command)


def test_speed_limit_runs_alike_on_both_backends():
    """The same speed-limited run (a reach under (66) that hits the line) on the compiled and the Python backend: the whole log within 1e-8."""
    if "native" not in vsa_pin.backends.available_backends():
        pytest.skip("vsa_pin._kernel was not built")
    logs = []
    for native in (False, True):
        spec = {"urdf": "vsa_arm2.urdf", "gravity": [0.0, 0.0, 0.0],
                "defaults": {"motor_inertia": 0.15, "link_damping": 0.1, "motor_damping": 0.05, "max_deflection": 0.5,
                             "max_motor_torque": 8.0, "max_motor_speed": 2.0, "spring": {"type": "linear", "stiffness": 200.0}}}
        robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=native)
        plant = vsa_pin.Plant(robot, 1 / 3330)
        plant.reset([0.0, 0.0])
        logs.append(vsa_pin.simulate(plant, C.LinkSideController(robot, 100.0, 2.0, [1.2, -0.8]), 1.0, 3330.0, progress=False,
                                     log_rate=None))
    python, native = logs
    assert native.meta["backend"] == "native" and python.meta["backend"] == "python"
    assert python.meta["saturated_cycles"] == native.meta["saturated_cycles"] > 100
    for name in ("q", "dq", "theta", "dtheta", "u", "tau_m"):
        assert np.allclose(getattr(python, name), getattr(native, name), rtol=0, atol=1e-8), name


@pytest.mark.parametrize(("joint", "message"), [
    ({"max_motor_torque": 2.0, "max_motor_speed": 0.0}, "defaults.max_motor_speed: must be a motor speed > 0 rad/s (got 0)"),
    ({"max_motor_torque": 2.0, "max_motor_speed": "fast"}, "defaults.max_motor_speed: must be a number (got 'fast')"),
    ({"max_motor_speed": 5.0}, "joint 'hinge': max_motor_speed: 5 rad/s needs a finite max_motor_torque (the drive's torque-speed "
     "line falls from the stall torque at rest to 0 at max_motor_speed): give max_motor_torque"),
])
def test_bad_speed_limits_are_refused(joint, message):
    """A speed limit ≤ 0, not a number, or without a stall torque: one line naming where (defaults or the joint) and the key."""
    with pytest.raises(vsa_pin.SpecError) as e:
        pendulum(**joint)
    assert str(e.value) == message


def test_speed_limits_in_motor_blocks():
    """max_motor_speed per motor in a pair (scalar or list, defaults merged) and a stiffness motor; refused there without a torque limit."""
    spring = {"type": "antagonistic", "torque_scale": 1.0, "rate": 3.0}
    spec = {"urdf": "vsa_arm2.urdf", "defaults": {"motor_inertia": 0.1, "max_motor_torque": 10.0, "max_motor_speed": 4.0, "spring": spring,
                                                   "pair": {"max_motor_speed": 6.0, "range": [-3.0, 3.0]}},
            "joints": {"shoulder": {"pair": {"max_motor_speed": [7.0, 8.0]}},
                       "elbow": {"pair": False, "stiffness_motor": {"motor_inertia": 0.01, "range": [0.0, 0.5], "max_motor_torque": 30.0,
                                                                      "max_motor_speed": 20.0}}}}
    robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)
    assert robot.motor_names == ("shoulder_a", "shoulder_b", "elbow", "elbow_sigma")
    assert list(robot.max_motor_speed) == [7.0, 8.0, 4.0, 20.0]
    spec["joints"]["elbow"]["stiffness_motor"].pop("max_motor_torque")
    with pytest.raises(vsa_pin.SpecError) as e:
        vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)
    assert str(e.value) == ("joint 'elbow': stiffness_motor.max_motor_speed: 20 rad/s needs a finite max_motor_torque (the drive's "
                            "torque-speed line falls from the stall torque at rest to 0 at max_motor_speed): give max_motor_torque")


def test_speed_limit_saturates_every_motor_of_a_stiffness_motor_joint():
    """With m > n motors (Python) each drive's applied torque is its command clipped to its own line at the cycle's θ̇, and the count of saturated cycles includes them."""
    spec = {"urdf": "pendulum.urdf", "gravity": [0.0, -9.81, 0.0],
            "joints": {"hinge": {"motor_inertia": 0.05, "max_motor_torque": 2.0, "max_motor_speed": 3.0, "max_deflection": 1.5,
                                 "spring": {"type": "antagonistic", "torque_scale": 1.0, "rate": 3.0},
                                 "stiffness_motor": {"motor_inertia": 0.02, "max_motor_torque": 1.0, "max_motor_speed": 2.0,
                                                     "range": [-1.0, 1.0]}}}}
    robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0])
    log = vsa_pin.simulate(plant, _Constant(robot, [10.0, -10.0]), 0.5, 1000.0, progress=False, log_rate=None)
    expected = vsa_pin.dynamics.saturate_drive(log.u[:-1], log.dtheta[:-1], robot.max_motor_torque, robot.max_motor_speed)
    assert np.array_equal(log.tau_m[:-1], expected)
    assert np.all(np.abs(log.tau_m[-2]) < 0.99 * robot.max_motor_torque)  # both lines bind: below the stall torque
    assert log.meta["saturated_cycles"] == len(log.t) - 1


def test_the_torque_speed_line_holds_over_a_cycle_of_several_plant_steps(backend):
    """The drive's torque is fixed once per control cycle: with plant steps of a tenth of the cycle the run logs and reaches what one step per cycle does."""
    robot = _flat_pendulum(max_motor_torque=2.0, max_motor_speed=5.0)
    ends = []
    for dt in (1e-3, 1e-4):
        plant = vsa_pin.Plant(robot, dt, atol=1e-11, rtol=1e-11)
        plant.reset([0.0])
        log = vsa_pin.simulate(plant, _Constant(robot, [50.0]), 0.5, 1000.0, progress=False, log_rate=None)
        ends.append((log.tau_m.copy(), plant.state.dtheta.copy()))
    (tau_a, speed_a), (tau_b, speed_b) = ends
    assert np.max(np.abs(tau_a - tau_b)) < 1e-8 and abs(speed_a[0] - speed_b[0]) < 1e-8
    assert 0.5 < tau_a[-1, 0] < 2.0  # the line binds: less than the stall torque
