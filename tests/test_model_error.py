"""Model error: perturbed robots equal hand-edited ones; a nominal controller on a true plant; the statics it predicts."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.optimize import fsolve

import vsa_pin
from vsa_pin import controllers as C

from .helpers import ROBOTS, pendulum, random_configurations

pytestmark = pytest.mark.usefixtures("backend")

PENDULUM = (ROBOTS / "pendulum.urdf").read_text()
DEFAULTS = {"motor_inertia": 0.05, "link_damping": 0.3, "motor_damping": 0.05, "max_deflection": 3.2,
            "spring": {"type": "linear", "stiffness": 20.0}}


def _from_urdf(tmp_path, text, name, **defaults):  # type: ignore[no-untyped-def]
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return vsa_pin.VSARobot.from_dict({"urdf": str(path), "defaults": {**DEFAULTS, **defaults}})


def _same_dynamics(a, b, rng):  # type: ignore[no-untyped-def]
    for q in random_configurations(a, 5, rng, margin=0.0):
        assert np.allclose(a.mass_matrix(q), b.mass_matrix(q), rtol=1e-12, atol=1e-14)
        assert np.allclose(a.gravity(q), b.gravity(q), rtol=1e-12, atol=1e-12)


def test_mass_scale_equals_the_urdf_edited_by_hand(tmp_path, rng):
    """mass_scale = 1.2 (all links, or the rod by name) gives the M and g of the URDF with its mass and inertia × 1.2."""
    base = _from_urdf(tmp_path, PENDULUM, "plain")
    edited = _from_urdf(tmp_path, PENDULUM.replace('<mass value="1.0"/>', '<mass value="1.2"/>').replace(
        'ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"', 'ixx="1.2e-4" ixy="0" ixz="0" iyy="1.2e-4" iyz="0" izz="1.2e-4"'), "heavier")
    _same_dynamics(base.perturbed(mass_scale=1.2), edited, rng)
    _same_dynamics(base.perturbed(mass_scale={"rod": 1.2}), edited, rng)
    assert base.gravity([0.5]) == pytest.approx(_from_urdf(tmp_path, PENDULUM, "again").gravity([0.5]))  # untouched


def test_payload_equals_a_fixed_link_edited_in(tmp_path, rng):
    """A payload at a frame gives the M and g of the URDF with a fixed link of that mass there."""
    base = _from_urdf(tmp_path, PENDULUM, "plain")
    inertia = np.diag([1e-3, 2e-3, 3e-3])
    extra = (
        '<link name="tool"><inertial><origin xyz="0.02 0 -0.1" rpy="0 0 0"/><mass value="0.7"/>'
        '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="3e-3"/></inertial></link>'
        '<joint name="tool_mount" type="fixed"><parent link="rod"/><child link="tool"/></joint></robot>'
    )
    edited = _from_urdf(tmp_path, PENDULUM.replace("</robot>", extra), "with_tool")
    _same_dynamics(base.perturbed(payload=vsa_pin.Payload("rod", 0.7, (0.02, 0.0, -0.1), inertia)), edited, rng)
    with pytest.raises(vsa_pin.UnknownNameError, match=r"unknown frame 'gripper'; frames are: universe, .*rod"):
        base.perturbed(payload={"frame": "gripper", "mass": 1.0})


def test_actuator_scales_equal_the_spec_edited_by_hand(rng):
    """stiffness, motor inertia, damping and σ perturbations equal a spec with those values (every spring type)."""
    robot = vsa_pin.load_robot(ROBOTS.parent / "tests" / "data" / "panda_mixed.yaml")
    scaled = robot.perturbed(stiffness_scale=1.5, motor_inertia_scale=2.0, damping_scale={"link": 3.0, "motor": 0.5})
    phi = rng.uniform(-0.05, 0.05, robot.nq)
    assert np.allclose(scaled.spring_torque(phi), 1.5 * robot.spring_torque(phi), rtol=1e-12)
    assert np.allclose(scaled.spring_stiffness(phi), 1.5 * robot.spring_stiffness(phi), rtol=1e-12)
    assert np.allclose(scaled.motor_inertia, 2.0 * robot.motor_inertia)
    assert np.allclose(scaled.link_damping, 3.0 * robot.link_damping) and np.allclose(scaled.motor_damping, 0.5 * robot.motor_damping)
    shifted = robot.perturbed(sigma_offset={robot.joint_names[-1]: 0.01})
    assert shifted.sigma[-1] == pytest.approx(robot.sigma[-1] + 0.01) and np.allclose(shifted.sigma[:-1], robot.sigma[:-1])
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("stiffness_scale must be > 0 (got")):
        robot.perturbed(stiffness_scale=-1.0)


def _via_arm(b_sigma: float = 1.0, b_pair: float = 1.0, d_motor: float = 1.0, d_link: float = 1.0, k: float = 1.0) -> vsa_pin.VSARobot:
    """The 2-DoF arm with a stiffness motor on the shoulder and a motor pair on the elbow (exponential springs), its
    stiffness motor's and pair's inertia, the motors' and links' damping and the springs × the given factors."""
    spring = {"type": "antagonistic", "torque_scale": 10.0 * k, "rate": 5.0}
    spec = {"urdf": "vsa_arm2.urdf", "defaults": {"motor_inertia": 0.15, "motor_damping": 0.02 * d_motor, "link_damping": 0.05 * d_link,
                                                  "max_deflection": 0.5, "sigma": 0.1, "spring": spring},
            "joints": {"shoulder": {"stiffness_motor": {"motor_inertia": 0.01 * b_sigma, "motor_damping": 0.03 * d_motor, "range": [0.0, 0.4]}},
                       "elbow": {"pair": {"motor_inertia": 0.06 * b_pair, "motor_damping": [0.01 * d_motor, 0.02 * d_motor],
                                          "range": [-3.0, 3.0]}}}}
    return vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)  # m > n: pure Python on either backend


def test_motor_scales_reach_the_motors_of_pairs_and_stiffness_motors():
    """Scaling motor inertia and damping reaches every motor (a stiffness motor's, a pair's), per joint or by motor name; the plant equals the hand-edited spec's bit for bit."""
    robot = _via_arm()
    assert robot.motor_names == ("shoulder", "shoulder_sigma", "elbow_a", "elbow_b")
    heavy = robot.perturbed(motor_inertia_scale={"shoulder_sigma": 3.0, "elbow": 2.0}, damping_scale={"link": 2.0, "motor": 0.5},
                            stiffness_scale=1.5)
    edited = _via_arm(b_sigma=3.0, b_pair=2.0, d_motor=0.5, d_link=2.0, k=1.5)
    assert np.array_equal(heavy.motor_inertia, [0.15, 0.03, 0.12, 0.12]) and np.array_equal(heavy.motor_inertia, edited.motor_inertia)
    assert np.allclose(heavy.motor_damping, [0.01, 0.015, 0.005, 0.01], rtol=1e-15) and np.array_equal(heavy.link_damping, [0.1, 0.1])
    assert np.array_equal(robot.perturbed(motor_inertia_scale=[1.0, 3.0, 2.0, 2.0]).motor_inertia, heavy.motor_inertia)  # per motor
    assert np.array_equal(robot.perturbed(motor_inertia_scale=[1.0, 2.0]).motor_inertia, [0.15, 0.01, 0.12, 0.12])  # per joint
    assert np.array_equal(robot.motor_inertia, [0.15, 0.01, 0.06, 0.06])  # the original is left as it was
    theta, q = robot.motors_for([0.3, 0.2]) + [0.02, 0.0, 0.01, -0.01], np.array([0.3, 0.2])
    assert np.allclose(heavy.elastic_motor_torque(theta, q), 1.5 * robot.elastic_motor_torque(theta, q), rtol=1e-12)
    assert np.allclose(heavy.joint_stiffness(theta, q), 1.5 * robot.joint_stiffness(theta, q), rtol=1e-12)
    tau = np.array([0.5, 2.0, -1.0, 1.0])
    states = []
    for r in (heavy, edited):
        plant = vsa_pin.Plant(r, 1e-3)
        plant.reset(q, theta=theta)
        for _ in range(20):
            plant.step(tau)
        states.append(plant.x.copy())
    assert np.array_equal(states[0], states[1])
    with pytest.raises(vsa_pin.UnknownNameError, match=re.escape(
            "motor_inertia_scale: unknown joint or motor name 'wrist'; joint or motor names are: shoulder, elbow, shoulder_sigma, elbow_a, elbow_b")):
        robot.perturbed(motor_inertia_scale={"wrist": 2.0})
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("motor_inertia_scale must be finite and > 0 (got [1.0, 1.0, -1.0, 1.0])")):
        robot.perturbed(motor_inertia_scale={"elbow_a": -1.0})


def test_a_sigma_offset_on_a_joint_whose_sigma_a_motor_moves_is_refused():
    """σ of a stiffness motor or a pair is a state: a sigma_offset there is refused by name, one on the other joints works."""
    robot = _via_arm()
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(
            "sigma_offset on joints 'shoulder', 'elbow': σ there is the position of a stiffness motor or of a pair's motors")):
        robot.perturbed(sigma_offset=0.01)
    assert robot.perturbed(sigma_offset=0.0).nm == 4


def test_mismatched_joints_are_refused():
    """A controller built on another arm's robot is refused, naming both joint lists."""
    arm = vsa_pin.load_robot("vsa_arm2")
    plant = vsa_pin.Plant(pendulum(20.0), 1e-3)
    with pytest.raises(vsa_pin.VsaPinError, match=r"the controller's robot has joints \(shoulder, elbow\), the plant's \(hinge\)"):
        vsa_pin.simulate(plant, C.LinkSideController(arm, 5.0, 0.5, [0.0, 0.0]), 0.01, progress=False)


def test_static_error_under_an_unknown_payload():
    """(66) built on the nominal pendulum holds the true one (with a 0.3 kg payload) where the static equations say, to 1e-6 rad."""
    nominal = pendulum(30.0, link_damping=3.0, motor_damping=0.5)  # well damped: at rest within seconds
    true = nominal.perturbed(payload=vsa_pin.Payload("rod", 0.3, (0.0, 0.0, -0.5)))
    kp, q_des = 10.0, np.array([0.6])
    plant = vsa_pin.Plant(true, 1e-3)
    plant.reset(q_des)
    log = vsa_pin.simulate(plant, C.LinkSideController(nominal, kp, 2.0, q_des), 10.0, 1000.0, progress=False)

    def statics(x):  # type: ignore[no-untyped-def]
        q, theta, qbar = x
        k = 30.0
        jt = k / (k + float(nominal.gravity_jacobian([qbar])[0, 0]))  # J_q̄ᵀ of the 1-DoF nominal model
        return [
            k * (theta - q) - true.gravity([q])[0],                      # the true link at rest
            k * (theta - qbar) - nominal.gravity([qbar])[0],             # q̄ of the nominal model (61)
            nominal.gravity([qbar])[0] - jt * kp * (qbar - q_des[0]) - k * (theta - q),  # u = τ at rest (66)
        ]

    q, _, _ = fsolve(statics, [0.6, 0.7, 0.6], xtol=1e-14)
    assert abs(q - q_des[0]) > 1e-2  # the payload the controller does not know pulls the arm off q_d
    assert log.q[-1, 0] == pytest.approx(q, abs=1e-6)
    rest_q, rest_theta = C.LinkSideController(nominal, kp, 2.0, q_des).rest_pose(true)
    assert rest_q[0] == pytest.approx(q, abs=1e-9) and rest_theta[0] == pytest.approx(log.theta[-1, 0], abs=1e-6)
    assert log.meta["plant_model"]["perturbations"][0]["payload"]["mass"] == 0.3
    assert log.meta["controller_model"]["perturbations"] == []


def test_sigma_change_reaches_both_models():
    """A SigmaChange sets the plant's σ (with its offset) and the controller model's σ."""
    nominal = vsa_pin.load_robot("vsa_arm2")
    true = nominal.perturbed(sigma_offset=0.01, mass_scale=1.1)
    plant = vsa_pin.Plant(true, 1e-3)
    q = np.array([0.8, 0.6])
    plant.reset(q)
    vsa_pin.simulate(plant, C.LinkSideController(nominal, 20.0, 2.0, q), 0.05, 1000.0, [vsa_pin.SigmaChange(0.02, [0.1, 0.1])], progress=False)
    assert np.allclose(nominal.sigma, 0.1) and np.allclose(true.sigma, 0.11)


def test_rest_pose_predicts_the_offset_on_a_vsa_arm():
    """On the 2-DoF VSA arm with +20 % mass and a payload, inside the torque loop (56): started at rest_pose the run stays there (1e-9 rad), started at q_d it heads there."""
    nominal = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    true = nominal.perturbed(mass_scale=1.2, payload=vsa_pin.Payload("forearm", 0.5))
    q_des = np.array([2.0, -0.5])
    inner = C.LinkSideController(nominal, 200.0, 10.0, q_des)
    q, theta = inner.rest_pose(true)
    assert np.max(np.abs(q - q_des)) > 0.05  # the model error's offset
    assert np.allclose(inner.rest_pose()[0], q_des, atol=1e-9)  # on its own model, (66) rests at q_d
    ctrl = C.TorqueFeedback(inner, np.asarray(nominal.motor_inertia) / 3)
    plant = vsa_pin.Plant(true, 1e-3)  # 1 kHz: the rest pose does not depend on the rate
    plant.reset(q, theta=theta)
    still = vsa_pin.simulate(plant, ctrl, 1.0, 1000.0, progress=False)
    assert np.max(np.abs(still.q - q)) < 1e-9 and np.max(np.abs(still.theta - theta)) < 1e-9
    plant.reset(q_des)
    log = vsa_pin.simulate(plant, ctrl, 8.0, 1000.0, progress=False)
    assert np.max(np.abs(log.q[-1] - q)) < 1e-3 < np.max(np.abs(log.q[-1] - q_des))


@pytest.mark.parametrize(("change", "message"), [
    ({"mass_scale": [1, 2]}, "mass_scale must be one finite factor > 0 for every link, or a {link: factor} mapping (got [1, 2])"),
    ({"mass_scale": "abc"}, "mass_scale must be one finite factor > 0 for every link, or a {link: factor} mapping (got 'abc')"),
    ({"mass_scale": {"upper_arm": "x"}}, "mass_scale of link 'upper_arm' must be a finite number > 0 (got 'x')"),
    ({"stiffness_scale": "abc"}, "stiffness_scale needs a number, one number per joint or a {joint: value} mapping (got 'abc')"),
    ({"damping_scale": {"link": "x"}}, "damping_scale needs a number, one number per joint or a {joint: value} mapping (got 'x')"),
    ({"payload": 3}, "payload must be a Payload or a mapping with frame, mass, com, inertia (got 3)"),
    ({"payload": {"frame": "forearm", "mass": 1.0, "colour": "red"}}, "payload: unknown key 'colour'; keys are: com, frame, inertia, mass"),
    ({"payload": {"frame": "forearm", "mass": 1.0, "inertia": "abc"}},
     "payload at 'forearm': inertia must be a symmetric positive semi-definite 3x3 matrix [kg m^2] (got 'abc')"),
    ({"payload": {"frame": "forearm", "mass": 1.0, "com": [0.1, "y", 0.0]}},
     "payload at 'forearm': com must be 3 finite numbers [m] (got [0.1, 'y', 0.0])"),
])
def test_bad_model_error_is_refused(change, message):
    """A vector where one factor goes, text where numbers go, a payload that is not one: a VsaPinError naming the field, not a TypeError."""
    arm = vsa_pin.load_robot("vsa_arm2")
    with pytest.raises(vsa_pin.VsaPinError, match="^" + re.escape(message) + "$"):
        arm.perturbed(**change)


def test_payload_refuses_text_for_its_inertia():
    """Payload(..., inertia="abc") and a ragged inertia are VsaPinErrors; a diagonal inertia as a nested list is accepted."""
    for inertia in ("abc", [[1.0, 0.0], [0.0, 1.0, 2.0]]):
        with pytest.raises(vsa_pin.VsaPinError, match=re.escape("payload at 'forearm': inertia must be a symmetric positive semi-definite")):
            vsa_pin.Payload("forearm", 1.0, inertia=inertia)
    assert vsa_pin.Payload("forearm", 1.0, inertia=[[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]).spatial_inertia().mass == 1.0
