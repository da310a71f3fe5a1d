"""The general VIA model: stiffness motors and two-motor pairs in the spec, U(θ, q) and its derivatives, the plant
with m motors, q̄ and J_q̄, the conditions, and the backend choice (pure Python for m > n)."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import vsa_pin
from vsa_pin.dynamics.conditions import diffeomorphism_margin
from vsa_pin.dynamics.equilibrium import qbar_jacobian, solve_qbar
from vsa_pin.exceptions import NativeUnavailable, PurePythonWarning, SpecError, VsaPinError
from vsa_pin.model.actuators import ActuatorLayout
from vsa_pin.model.spec import JointSpec
from vsa_pin.model.springs import AntagonisticSpring, LinearSpring, TensionSpring

from .helpers import ROBOTS

K, A = 10.0, 5.0  # the exponential springs: torque scale [N m], rate [1/rad]
EXP = {"type": "antagonistic", "torque_scale": K, "rate": A}
TENSION = {"type": "tension", "stiffness": 500.0}
Q0 = np.array([0.3, 0.2])


def arm(shoulder: dict[str, Any] | None = None, elbow: dict[str, Any] | None = None, damped: bool = False,
        gravity: bool = True, **defaults: Any) -> vsa_pin.VSARobot:
    """The 2-DoF arm of robots/vsa_arm2.urdf with the given joint entries (no damping unless ``damped``)."""
    base = {"motor_inertia": 0.15, "link_damping": 0.05 if damped else 0.0, "motor_damping": 0.02 if damped else 0.0,
            "max_deflection": 0.5, "sigma": 0.1, "spring": EXP}
    base.update(defaults)
    spec: dict[str, Any] = {"urdf": "vsa_arm2.urdf", "defaults": base,
                            "joints": {"shoulder": shoulder or {}, "elbow": elbow or {}}}
    if not gravity:
        spec["gravity"] = [0.0, 0.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PurePythonWarning)
        return vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)


def stiffness_motor(damped: bool = False, **extra: Any) -> dict[str, Any]:
    """A joint entry with an FSJ-like stiffness motor on the exponential mechanism."""
    block = {"motor_inertia": 0.01, "range": [0.0, 0.4], "stops": {"stiffness": 100.0, "damping": 1.0 if damped else 0.0},
             "motor_damping": 0.01 if damped else 0.0, **extra}
    return {"stiffness_motor": block}


def pair(spring: dict[str, Any] = EXP, damped: bool = False, **extra: Any) -> dict[str, Any]:
    """A joint entry with a two-motor pair (qbmove-like) through ``spring``."""
    rng = [[0.02, 3.0], [-3.0, -0.02]] if spring["type"] == "tension" else [-3.0, 3.0]
    block = {"motor_inertia": 0.06, "range": rng, "stops": {"stiffness": 100.0, "damping": 1.0 if damped else 0.0},
             "motor_damping": [0.01, 0.02] if damped else 0.0, **extra}
    return {"spring": spring, "pair": block}


KINDS = {
    "stiffness_motor": lambda **kw: arm(stiffness_motor(**kw), stiffness_motor(**kw)),
    "pair_exponential": lambda **kw: arm(pair(**kw), pair(**kw)),
    "pair_tension": lambda **kw: arm(pair(TENSION, **kw), pair(TENSION, **kw)),
    "mixed": lambda **kw: arm(stiffness_motor(**kw), pair(TENSION, **kw)),
}


def fd_check(robot: vsa_pin.VSARobot, theta: np.ndarray, q: np.ndarray, h: float = 1e-6, tol: float = 1e-6) -> None:
    """Every derivative of U at (θ, q) against central differences (h [rad])."""
    n, m = robot.nq, robot.nm
    U = robot.elastic_potential
    dq = np.array([(U(theta, q + h * e) - U(theta, q - h * e)) / (2 * h) for e in np.eye(n)])
    dth = np.array([(U(theta + h * e, q) - U(theta - h * e, q)) / (2 * h) for e in np.eye(m)])
    scale = 1.0 + np.abs(robot.elastic_motor_torque(theta, q)).max()
    assert np.allclose(-robot.elastic_link_torque(theta, q), dq, atol=tol * scale)
    assert np.allclose(robot.elastic_motor_torque(theta, q), dth, atol=tol * scale)
    tau = robot.elastic_link_torque
    d2q = np.array([-(tau(theta, q + h * e) - tau(theta, q - h * e)) / (2 * h) for e in np.eye(n)]).T
    d2qth = np.array([-(tau(theta + h * e, q) - tau(theta - h * e, q)) / (2 * h) for e in np.eye(m)]).T
    dem = robot.elastic_motor_torque
    d2th = np.array([(dem(theta + h * e, q) - dem(theta - h * e, q)) / (2 * h) for e in np.eye(m)]).T
    kscale = 1.0 + np.abs(robot.motor_stiffness(theta, q)).max()
    assert np.allclose(np.diag(robot.joint_stiffness(theta, q)), d2q, atol=tol * kscale)
    assert np.allclose(robot.elastic_coupling(theta, q), d2qth, atol=tol * kscale)
    assert np.allclose(robot.motor_stiffness(theta, q), d2th, atol=tol * kscale)


# ---------------------------------------------------------------------------------------------------- the spec
def test_both_kinds_parse_with_their_motors_named_and_counted():
    """A stiffness motor adds '<joint>_sigma' after the joint's motor, a pair gives '<joint>_a', '<joint>_b'."""
    robot = arm(stiffness_motor(), pair(TENSION))
    assert robot.nq == 2 and robot.nm == 4 and robot.has_stiffness_motors
    assert robot.motor_names == ("shoulder", "shoulder_sigma", "elbow_a", "elbow_b")
    assert robot.motor_joint.tolist() == [0, 0, 1, 1] and robot.stiffness_joints.tolist() == [0, 1]
    assert robot.stiffness_motors.tolist() == [0] and robot.pairs.tolist() == [1]
    assert robot.actuator_kinds == ("stiffness_motor", "pair")
    assert robot.motor_inertia.tolist() == [0.15, 0.01, 0.06, 0.06]
    assert robot.motor_lower.tolist() == [-math.inf, 0.0, 0.02, -3.0]
    assert robot.motor_upper.tolist() == [math.inf, 0.4, 3.0, -0.02]
    assert robot.motor_stop_stiffness.tolist() == [0.0, 100.0, 100.0, 100.0]
    assert robot.stiffness_lower.tolist() == [0.0, 0.5 * (0.02 - -0.02)]
    assert robot.stiffness_map.tolist() == [[0, 1, 0, 0], [0, 0, 0.5, -0.5]]
    theta = np.array([0.4, 0.25, 0.5, -0.1])
    assert robot.stiffness_coordinates(theta).tolist() == [0.25, 0.3]
    assert robot.position_coordinates(theta).tolist() == [0.4, 0.2]
    assert robot.joint_sigma(theta).tolist() == [0.25, 0.3]
    assert robot.sigma.tolist() == [0.1, 0.1]


def test_ordinary_robots_keep_one_motor_per_joint():
    """Without the new keys nm == nq, motor names are the joint names and no joint has a stiffness coordinate."""
    robot = arm()
    assert robot.nm == robot.nq == 2 and robot.motor_names == robot.joint_names and not robot.has_stiffness_motors
    assert robot.stiffness_map.shape == (0, 2) and robot.stiffness_coordinates([0.1, 0.2]).shape == (0,)
    assert np.array_equal(robot.joint_sigma([0.1, 0.2]), robot.sigma)
    assert np.array_equal(robot.motors_for(Q0), robot.motor_position_for(Q0))


def test_a_pair_takes_half_the_joints_motor_values_by_default():
    """A pair's motors default to half the joint's motor inertia and damping each, and its torque limit and friction."""
    robot = arm({"pair": {}, "motor_friction": 0.3, "max_motor_torque": 7.0}, motor_damping=0.04)
    assert robot.motor_inertia.tolist()[:2] == [0.075, 0.075]
    assert robot.motor_damping.tolist()[:2] == [0.02, 0.02]
    assert robot.max_motor_torque.tolist()[:2] == [7.0, 7.0] and robot.motor_friction.tolist()[:2] == [0.3, 0.3]
    assert robot.motor_stop_stiffness.tolist()[:2] == [0.0, 0.0]  # no range: no stops


def test_defaults_merge_key_by_key_and_a_joint_opts_out():
    """A defaults block merges key by key under the joint's block (the joint's keys win); `false` opts a joint out."""
    robot = arm({"stiffness_motor": {"motor_inertia": 0.05}}, {"stiffness_motor": False},
                stiffness_motor={"motor_inertia": 0.02, "range": [0.0, 0.3], "max_motor_torque": 4.0})
    assert robot.motor_names == ("shoulder", "shoulder_sigma", "elbow")
    assert robot.motor_inertia.tolist() == [0.15, 0.05, 0.15]
    assert robot.max_motor_torque.tolist() == [math.inf, 4.0, math.inf]
    assert robot.motor_upper.tolist()[1] == 0.3
    other = arm({"pair": {}}, stiffness_motor={"motor_inertia": 0.02, "range": [0.0, 0.3]})
    assert other.motor_names == ("shoulder_a", "shoulder_b", "elbow", "elbow_sigma")  # the joint's kind wins


def test_stops_default_to_the_documented_values():
    """A bounded range without `stops` gets stiffness 100 N m/rad and damping 1 N m s/rad."""
    robot = arm({"stiffness_motor": {"motor_inertia": 0.01, "range": [0.0, 0.3]}})
    assert robot.motor_stop_stiffness.tolist() == [0.0, 100.0, 0.0]
    assert robot.motor_stop_damping.tolist() == [0.0, 1.0, 0.0]
    assert vsa_pin.model.DEFAULT_STOPS == (100.0, 1.0)
    robot = arm({"pair": {"range": [-2.0, 2.0], "stops": {"stiffness": [50.0, 80.0], "damping": 0.5}}})
    assert robot.motor_stop_stiffness.tolist() == [50.0, 80.0, 0.0]
    assert robot.motor_stop_damping.tolist() == [0.5, 0.5, 0.0]
    with pytest.raises(SpecError, match=r"joint 'shoulder': pair.stops.stiffness: must be > 0 N m/rad \(got -1\)"):
        arm({"pair": {"range": [-2.0, 2.0], "stops": {"stiffness": -1.0}}})


@pytest.mark.parametrize(("shoulder", "message"), [
    ({"spring": {"type": "progressive", "stiffness_min": 50.0, "stiffness_max": 200.0, "deflection_scale": 0.1},
      "stiffness_motor": {"motor_inertia": 0.01, "range": [0, 0.3]}},
     "joint 'shoulder': spring: the progressive spring is not allowed with 'stiffness_motor:' (it interpolates its "
     "stiffness linearly in sigma, so the mechanism's reaction dU/dsigma jumps at the knots and a controller would "
     "chatter); springs allowed there: antagonistic"),
    ({"spring": {"type": "linear", "stiffness": 100.0}, "stiffness_motor": {"motor_inertia": 0.01, "range": [0, 0.3]}},
     "joint 'shoulder': spring: the linear spring is not allowed with 'stiffness_motor:' (its stiffness does not depend "
     "on sigma: a stiffness motor would move nothing); springs allowed there: antagonistic"),
    ({"spring": {"type": "linear", "stiffness": 100.0}, "pair": {}},
     "joint 'shoulder': spring: the linear spring is not allowed with 'pair:' (two linear springs give the stiffness "
     "2k at any sigma: not a variable stiffness actuator); springs allowed there: antagonistic, tension"),
    ({"spring": {"type": "passive"}, "pair": {}},
     "joint 'shoulder': spring: the passive spring is not allowed with 'pair:' (a passive joint has no springs for a "
     "pair of motors to pull through); springs allowed there: antagonistic, tension"),
    ({"pair": {"motor_inertia": [0.1, 0.1, 0.1]}},
     "joint 'shoulder': pair.motor_inertia: needs one value (both motors) or a list of two (motor a, motor b), one per "
     "motor (got 3 values)"),
    ({"stiffness_motor": {"motor_inertia": [0.1, 0.1], "range": [0, 0.3]}},
     "joint 'shoulder': stiffness_motor.motor_inertia: needs one value, one per motor (got 2 values)"),
    ({"stiffness_motor": {"motor_inertia": 0.01, "range": [0.3, 0.1]}},
     "joint 'shoulder': stiffness_motor.range: its lower end 0.3 rad must be below its upper end 0.1 rad"),
    ({"pair": {"range": [0.0, 1.0, 2.0]}},
     "joint 'shoulder': pair.range: must be a list [lo, hi] in rad (both motors) or [[lo_a, hi_a], [lo_b, hi_b]] "
     "(got 3 values)"),
    ({"sigma": 0.5, "stiffness_motor": {"motor_inertia": 0.01, "range": [0.0, 0.3]}},
     "joint 'shoulder': sigma: the initial sigma 0.5 rad is outside the stiffness motor's range, [0, 0.3] rad"),
    ({"spring": TENSION},
     "joint 'shoulder': spring: the tension spring is the tendons of a two-motor pair: valid only with a 'pair:' block"),
    ({"stiffness_motor": {"motor_inertia": -0.01, "range": [0.0, 0.3]}},
     "joint 'shoulder': stiffness_motor.motor_inertia: must be > 0 kg m^2 (got -0.01)"),
    ({"pair": {"motor_inertia": [0.05, -1.0]}},
     "joint 'shoulder': pair.motor_inertia: must be > 0 kg m^2 (got -1)"),
    ({"stiffness_motor": {"range": [0.0, 0.3]}},
     "joint 'shoulder': stiffness_motor.motor_inertia: needs 'motor_inertia' [kg m^2] (the stiffness motor's own)"),
    ({"spring": TENSION, "pair": {}},
     "joint 'shoulder': pair.range: a tension pair needs a range that keeps sigma = (θ_a − θ_b)/2 > 0 (both tendons "
     "taut; condition (7)): its motors' ranges allow sigma down to -inf rad; give range: [[lo_a, hi_a], [lo_b, hi_b]] "
     "with lo_a > hi_b"),
    ({"pair": {}, "stiffness_motor": {"motor_inertia": 0.01, "range": [0, 0.3]}},
     "joint 'shoulder': pair: has both a 'pair:' and a 'stiffness_motor:' block; a joint has one kind of actuator: keep one"),
    ({"pair": {"speed": 3}},
     "joint 'shoulder': pair: unknown pair key 'speed'; pair keys are: holding_torque, max_motor_speed, max_motor_torque, motor_damping, motor_friction, "
     "motor_inertia, range, stops"),
    ({"motor": False, "pair": {}},
     "joint 'shoulder': pair: 'motor: false' and 'pair:' contradict: a joint without a motor has no motors to add"),
])
def test_bad_blocks_are_refused_in_one_line(shoulder: dict[str, Any], message: str):
    """Each broken rule of a pair or stiffness-motor block gives a one-line SpecError naming the joint and the key."""
    with pytest.raises(SpecError) as info:
        arm(shoulder)
    assert str(info.value) == message


def test_a_bad_block_in_a_file_names_the_file(tmp_path):
    """A spec file's error starts with the file."""
    (tmp_path / "arm.yaml").write_text(
        f"urdf: {ROBOTS / 'vsa_arm2.urdf'}\ndefaults: {{motor_inertia: 0.1, spring: {{type: tension, stiffness: 3}}}}\n")
    with pytest.raises(SpecError, match=r"arm\.yaml: joint 'shoulder': spring: the tension spring is the tendons"):
        vsa_pin.load_robot(tmp_path / "arm.yaml", native=False)


def test_a_motor_name_that_is_another_joints_name_is_refused():
    """A joint 'wrist' with a pair and a joint named 'wrist_a': the motor name collides, the error names both."""
    joints = [JointSpec("wrist", AntagonisticSpring(1.0, 1.0), 0.1, sigma=0.1,
                        actuator=vsa_pin.model.ActuatorBlock.resolve("pair", (), {"motor_inertia": 0.1, "motor_damping": 0.0,
                                                                                  "max_motor_torque": math.inf, "motor_friction": 0.0})),
              JointSpec("wrist_a", LinearSpring(10.0), 0.1)]
    with pytest.raises(SpecError) as info:
        ActuatorLayout(joints, [0.0, 0.0])
    assert str(info.value) == ("joint 'wrist': its motor 'wrist_a' has the name of joint 'wrist_a'; motor names must "
                               "differ from other joints' names: rename the joint")


# ---------------------------------------------------------------------------------------------------- U and its derivatives
@pytest.mark.parametrize("spring", [
    {"type": "linear", "stiffness": 80.0},
    {"type": "progressive", "stiffness_min": 50.0, "stiffness_max": 300.0, "deflection_scale": 0.1},
    EXP,
    {"type": "table", "sigma": [0.0, 0.2], "deflection": [0.0, 0.1, 0.2, 0.4],
     "torque": [[0.0, 6.0, 14.0, 40.0], [0.0, 10.0, 22.0, 60.0]]},
])
def test_ordinary_derivatives_of_u_match_finite_differences(spring: dict[str, Any], rng: np.random.Generator):
    """On an ordinary joint of each family every derivative of U matches seeded central differences."""
    robot = arm(spring=spring)
    for _ in range(3):
        q = rng.uniform(-1, 1, 2)
        fd_check(robot, q + rng.uniform(-0.3, 0.3, 2), q)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_derivatives_of_u_match_finite_differences(kind: str, rng: np.random.Generator):
    """For a stiffness motor, an exponential pair and a tension pair, ∂U/∂q, ∂U/∂θ and the three Hessian blocks match
    seeded central differences."""
    robot = KINDS[kind]()
    for _ in range(4):
        q = rng.uniform(-1, 1, 2)
        theta = robot.motors_for(q) + rng.uniform(-0.08, 0.08, robot.nm)
        fd_check(robot, theta, q)


def test_tension_derivatives_near_slack(rng: np.random.Generator):
    """Within a milliradian of a tendon going slack (either side) the tension pair's derivatives still match."""
    robot = KINDS["pair_tension"]()
    for side in (-1.0, 1.0):
        q = rng.uniform(-1, 1, 2)
        sigma = 0.1
        phi = side * (sigma + rng.choice([-1.0, 1.0]) * rng.uniform(1e-4, 1e-3))  # |φ| just off σ
        theta = np.array([q[0] + phi + sigma, q[0] + phi - sigma, q[1] + phi + sigma, q[1] + phi - sigma])
        fd_check(robot, theta, q, h=1e-7)


def test_the_stiffness_motor_potential_is_the_two_exponential_springs():
    """With a stiffness motor U = (k/a)[cosh(a(φ+σ)) + cosh(a(φ−σ)) − 2] = V_ψ + P(σ), ∂U/∂σ = 2k sinh(aσ) cosh(aφ)."""
    robot = arm(stiffness_motor(), stiffness_motor(), gravity=False)
    q, phi, sigma = np.array([0.2, -0.4]), np.array([0.03, -0.05]), np.array([0.1, 0.25])
    theta = np.array([q[0] + phi[0], sigma[0], q[1] + phi[1], sigma[1]])
    u = K / A * (np.cosh(A * (phi + sigma)) + np.cosh(A * (phi - sigma)) - 2)
    assert robot.elastic_potential(theta, q) == pytest.approx(u.sum(), rel=1e-13)
    spring = AntagonisticSpring(K, A)
    v_psi = sum(float(spring.potential(p, s)) for p, s in zip(phi, sigma))
    assert robot.elastic_potential(theta, q) == pytest.approx(v_psi + float(np.sum(spring.preload(sigma))), rel=1e-13)
    assert robot.elastic_motor_torque(theta, q)[[1, 3]] == pytest.approx(2 * K * np.sinh(A * sigma) * np.cosh(A * phi), rel=1e-13)
    assert robot.elastic_link_torque(theta, q) == pytest.approx(2 * K * np.cosh(A * sigma) * np.sinh(A * phi), rel=1e-13)


def test_the_tension_spring_is_the_pairs_link_torque(rng: np.random.Generator):
    """TensionSpring's ψ(φ, σ) is the tension pair's link torque at θ ± σ, 4kσφ while |φ| < σ, with matching
    stiffness, curvature and potential (central differences)."""
    spring = TensionSpring(500.0)
    robot = arm(pair(TENSION), pair(TENSION), gravity=False)
    for _ in range(5):
        q, phi, sigma = rng.uniform(-1, 1, 2), rng.uniform(-0.3, 0.3, 2), rng.uniform(0.05, 0.3, 2)
        theta = np.array([q[0] + phi[0] + sigma[0], q[0] + phi[0] - sigma[0], q[1] + phi[1] + sigma[1], q[1] + phi[1] - sigma[1]])
        want = [float(spring.torque(p, s)) for p, s in zip(phi, sigma)]
        assert robot.elastic_link_torque(theta, q) == pytest.approx(want, rel=1e-13, abs=1e-13)
        h = 1e-7
        for p, s in zip(phi, sigma):
            assert float(spring.stiffness(p, s)) == pytest.approx(float(spring.torque(p + h, s) - spring.torque(p - h, s)) / (2 * h), rel=1e-6)
            assert float(spring.torque(p, s)) == pytest.approx(float(spring.potential(p + h, s) - spring.potential(p - h, s)) / (2 * h), rel=1e-6, abs=1e-7)
            if abs(abs(p) - s) > 1e-5:
                fd = float(spring.stiffness(p + h, s) - spring.stiffness(p - h, s)) / (2 * h)
                assert float(spring.curvature(p, s)) == pytest.approx(fd, rel=1e-6, abs=1e-4)
    assert float(spring.torque(0.02, 0.1)) == pytest.approx(4 * 500.0 * 0.1 * 0.02, rel=1e-13)
    assert float(spring.potential(0.0, 0.1)) == pytest.approx(0.0, abs=1e-14)
    lo, hi = spring.stiffness_bounds(0.3, 0.1)
    assert (lo, hi) == pytest.approx((4 * 500.0 * 0.1, 2 * 500.0 * 0.4), rel=1e-13)
    with pytest.raises(SpecError, match="sigma 0 rad must be > 0 for the tension spring"):
        spring.torque(0.0, 0.0)


def test_the_antagonistic_preload_and_its_reaction():
    """P(σ) = 2k(cosh aσ − 1)/a, dP/dσ = 2k sinh(aσ), and ∂U/∂σ = ∂(V_ψ + P)/∂σ = 2k sinh(aσ) cosh(aφ)."""
    spring, h = AntagonisticSpring(K, A), 1e-6
    for phi, sigma in [(0.0, 0.1), (0.07, 0.2), (-0.12, 0.05)]:
        def u(s: float) -> float:
            return float(spring.potential(phi, s) + spring.preload(s))
        assert float(spring.preload(sigma)) == pytest.approx(2 * K * (math.cosh(A * sigma) - 1) / A, rel=1e-14)
        assert float(spring.preload_derivative(sigma)) == pytest.approx(float(spring.preload(sigma + h) - spring.preload(sigma - h)) / (2 * h), rel=1e-7)
        assert float(spring.sigma_reaction(phi, sigma)) == pytest.approx((u(sigma + h) - u(sigma - h)) / (2 * h), rel=1e-7)


def test_with_one_motor_per_joint_the_interface_is_todays_spring():
    """For ordinary joints −∂U/∂q = ∂U/∂θ = ψ(θ − q), ∂²U/∂q∂θ = −diag ψ', ∂²U/∂θ² = diag ψ', U = Σ V_ψ, bit for bit."""
    robot = arm()
    theta, q = np.array([0.35, 0.12]), np.array([0.3, 0.2])
    psi, k = robot.spring_torque(theta - q), robot.spring_stiffness(theta - q)
    assert np.array_equal(robot.elastic_link_torque(theta, q), psi)
    assert np.array_equal(robot.elastic_motor_torque(theta, q), psi)
    assert np.array_equal(robot.joint_stiffness(theta, q), k)
    assert np.array_equal(robot.elastic_coupling(theta, q), -np.diag(k))
    assert np.array_equal(robot.motor_stiffness(theta, q), np.diag(k))
    assert robot.elastic_potential(theta, q) == float(np.sum(robot.spring_potential(theta - q)))
    assert np.array_equal(robot.position_coordinates(theta), theta)


# ---------------------------------------------------------------------------------------------------- the plant
def run_energy(plant: vsa_pin.Plant, steps: int) -> np.ndarray:
    """H after each of ``steps`` steps with no input."""
    zero = np.zeros(plant.m)
    out = [plant.energy()]
    for _ in range(steps):
        plant.step(zero)
        out.append(plant.energy())
    return np.array(out)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_without_damping_and_input_h_is_conserved(kind: str, backend: str):
    """With no damping and no input, H (every motor, U, the range stops) stays constant to integrator tolerance, on both backends' plants."""
    robot = KINDS[kind]()
    assert robot.backend == backend
    plant = vsa_pin.Plant(robot, 2e-3, atol=1e-11, rtol=1e-11)
    plant.reset(Q0 + [0.05, -0.05])
    energy = run_energy(plant, 60)
    assert np.ptp(energy) < 1e-7 * (1.0 + np.abs(energy).max())
    assert plant.state.theta.shape == (robot.nm,)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_with_damping_h_never_rises(kind: str, backend: str):
    """With link, motor, friction and stop damping and no input, H never rises from one step to the next, on both backends' plants."""
    robot = {"stiffness_motor": lambda: arm(stiffness_motor(True, motor_friction=0.05), stiffness_motor(True), damped=True),
             "pair_exponential": lambda: arm(pair(damped=True, motor_friction=0.05), pair(damped=True), damped=True),
             "pair_tension": lambda: arm(pair(TENSION, True), pair(TENSION, True), damped=True),
             "mixed": lambda: arm(stiffness_motor(True), pair(TENSION, True), damped=True)}[kind]()
    plant = vsa_pin.Plant(robot, 2e-3, atol=1e-11, rtol=1e-11)
    plant.reset(Q0 + [0.05, -0.05])
    energy = run_energy(plant, 60)
    assert np.all(np.diff(energy) <= 1e-9 * (1.0 + np.abs(energy).max()))
    assert energy[-1] < energy[0] - 1e-4


def test_the_exponential_pair_holds_its_preload_at_rest():
    """Without gravity at φ = 0 the pair's motors hold ±k sinh(aσ) and the plant stays at rest under those torques."""
    robot = arm(pair(), pair(), gravity=False)
    plant = vsa_pin.Plant(robot, 1e-3)
    state = plant.reset(Q0)
    u = robot.elastic_motor_torque(state.theta, state.q)
    hold = K * np.sinh(A * 0.1)
    assert u == pytest.approx([hold, -hold, hold, -hold], rel=1e-13)
    assert np.abs(plant.dynamics(plant.x, u)).max() < 1e-12


def test_under_gravity_each_motor_torque_balances_its_spring():
    """Under gravity at rest the pair's torques are k sinh(a(φ ± σ)) with 2k cosh(aσ) sinh(aφ) = g(q), and hold the arm."""
    robot = arm(pair(), pair())
    plant = vsa_pin.Plant(robot, 1e-3)
    state = plant.reset(Q0)
    g = robot.gravity(Q0)
    phi = np.arcsinh(g / (2 * K * np.cosh(A * 0.1))) / A
    u = robot.elastic_motor_torque(state.theta, state.q)
    assert u[[0, 2]] == pytest.approx(K * np.sinh(A * (phi + 0.1)), rel=1e-10)
    assert u[[1, 3]] == pytest.approx(K * np.sinh(A * (phi - 0.1)), rel=1e-10)
    assert u[[0, 2]] + u[[1, 3]] == pytest.approx(g, rel=1e-10)
    assert np.abs(plant.dynamics(plant.x, u)).max() < 1e-9


def test_the_stiffness_motor_holds_sigma_against_the_mechanism():
    """At rest the stiffness motor's torque is ∂U/∂σ = 2k sinh(aσ) cosh(aφ), and with it the plant stays at rest."""
    robot = arm(stiffness_motor(), stiffness_motor())
    plant = vsa_pin.Plant(robot, 1e-3)
    state = plant.reset(Q0)
    phi = state.theta[[0, 2]] - Q0
    u = robot.elastic_motor_torque(state.theta, state.q)
    assert u[[1, 3]] == pytest.approx(2 * K * np.sinh(A * 0.1) * np.cosh(A * phi), rel=1e-12)
    assert plant.joint_stiffness() == pytest.approx(2 * K * A * np.cosh(A * 0.1) * np.cosh(A * phi), rel=1e-12)
    assert u[[0, 2]] == pytest.approx(robot.gravity(Q0), rel=1e-10)
    assert np.abs(plant.dynamics(plant.x, u)).max() < 1e-9
    drift = vsa_pin.Plant(robot, 1e-3)
    drift.reset(Q0)
    drift.step(np.where([1, 0, 1, 0], u, 0.0))  # no torque on the σ motors: the mechanism pushes σ down
    assert np.all(drift.state.theta[[1, 3]] < 0.1)


def test_the_pair_moves_as_todays_antagonistic_spring():
    """Motors of B/2 each with τ_a,b = ½τ_m ± ½(ψ_a − ψ_b): q(t) is today's antagonistic joint's at that σ, σ̇ stays 0,
    and H differs by the preload 2k(cosh aσ − 1)/a per pair."""
    b, d = 0.15, 0.02
    today = arm(damped=True)
    paired = arm(pair(motor_inertia=b / 2, motor_damping=d / 2, range=[-9, 9]),
                 pair(motor_inertia=b / 2, motor_damping=d / 2, range=[-9, 9]), damped=True)
    p_today, p_pair = vsa_pin.Plant(today, 1e-3), vsa_pin.Plant(paired, 1e-3)
    p_today.reset(Q0)
    p_pair.reset(Q0)
    g0 = today.gravity(Q0)

    def tau_m(t: float) -> np.ndarray:
        return g0 + np.array([2.0, -1.0]) * np.sin(6.0 * t)

    def f_today(t: float, x: np.ndarray) -> np.ndarray:
        return p_today.dynamics(x, tau_m(t))

    def f_pair(t: float, x: np.ndarray) -> np.ndarray:
        psi = paired.elastic_motor_torque(x[4:8], x[:2])
        half = 0.5 * np.repeat(tau_m(t), 2) + 0.5 * np.array([1, -1, 1, -1]) * (psi[[0, 0, 2, 2]] - psi[[1, 1, 3, 3]])
        return p_pair.dynamics(x, half)

    times = np.linspace(0.0, 0.4, 9)
    a = solve_ivp(f_today, (0, 0.4), np.array(p_today.x), method="DOP853", rtol=1e-11, atol=1e-12, t_eval=times)
    c = solve_ivp(f_pair, (0, 0.4), np.array(p_pair.x), method="DOP853", rtol=1e-11, atol=1e-12, t_eval=times)
    assert np.ptp(a.y[0]) > 0.05  # it moved
    assert np.allclose(a.y[:2], c.y[:2], atol=1e-8)
    theta = c.y[4:8].T
    assert np.allclose(paired.position_coordinates(theta), a.y[4:6].T, atol=1e-8)
    assert np.allclose(paired.stiffness_coordinates(theta), 0.1, atol=1e-9)
    preload = 2 * 2 * K * (math.cosh(A * 0.1) - 1) / A
    for x_a, x_c in zip(a.y.T[::4], c.y.T[::4]):
        p_today.reset(x_a[:2], x_a[2:4], x_a[4:6], x_a[6:8])
        p_pair.reset(x_c[:2], x_c[2:4], x_c[4:8], x_c[8:12])
        assert p_pair.energy() - p_today.energy() == pytest.approx(preload, abs=1e-7)


def test_reset_puts_the_motors_where_they_hold_q_with_the_initial_sigma():
    """reset(q) solves the statics: −∂U/∂q(θ, q) = g(q) with s(θ) the initial σ, θ and θ̇ of m entries."""
    for make in KINDS.values():
        robot = make()
        state = vsa_pin.Plant(robot, 1e-3).reset(Q0)
        assert state.theta.shape == state.dtheta.shape == (robot.nm,)
        assert robot.elastic_link_torque(state.theta, Q0) == pytest.approx(robot.gravity(Q0), rel=1e-10)
        assert robot.stiffness_coordinates(state.theta) == pytest.approx([0.1, 0.1], rel=1e-12)
        assert np.array_equal(vsa_pin.Plant(robot, 1e-3).reset(Q0).theta, state.theta)


def test_the_plant_refuses_a_theta_of_the_wrong_length():
    """θ, θ̇ and τ_m need m entries with m motors, and name the motors when they do not fit."""
    plant = vsa_pin.Plant(KINDS["mixed"](), 1e-3)
    with pytest.raises(VsaPinError, match=r"theta needs 4 values, one per motor \(shoulder, shoulder_sigma, elbow_a, elbow_b\)"):
        plant.reset(Q0, theta=[0.0, 0.1])
    with pytest.raises(VsaPinError, match=r"tau_m: unknown motor 'elbow'"):
        plant.step({"elbow": 1.0})


# ---------------------------------------------------------------------------------------------------- q̄
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_qbar_solves_the_general_statics_and_its_jacobian_matches(kind: str, rng: np.random.Generator):
    """q̄(θ) solves g + ∂U/∂q = 0, and J_q̄ = −(∂g/∂q + ∂²U/∂q²)⁻¹ ∂²U/∂q∂θ matches differences of solve_qbar."""
    robot = KINDS[kind]()
    theta = robot.motors_for(Q0) + rng.uniform(-0.03, 0.03, robot.nm)
    result = solve_qbar(robot, theta, tol=1e-12)
    assert np.abs(robot.gravity(result.q) - robot.elastic_link_torque(theta, result.q)).max() < 1e-10
    J = qbar_jacobian(robot, theta, result.q)
    assert J.shape == (2, robot.nm) and np.allclose(result.jacobian, J, atol=1e-12)
    h = 1e-6
    fd = np.array([(solve_qbar(robot, theta + h * e, tol=1e-13).q - solve_qbar(robot, theta - h * e, tol=1e-13).q) / (2 * h)
                   for e in np.eye(robot.nm)]).T
    assert np.allclose(J, fd, atol=1e-6)
    v = rng.normal(size=2)
    assert result.jacobian_transpose_dot(v) == pytest.approx(J.T @ v, abs=1e-12)
    step = rng.uniform(-1e-4, 1e-4, robot.nm)
    assert np.abs(result.predict(theta + step) - solve_qbar(robot, theta + step, tol=1e-13).q).max() < 1e-6


def test_the_contraction_reaches_the_same_qbar():
    """The fixed-point method of (48) finds the Newton q̄ with m motors too."""
    robot = KINDS["mixed"]()
    theta = robot.motors_for(Q0 + 0.1)
    newton = solve_qbar(robot, theta, tol=1e-12)
    contraction = solve_qbar(robot, theta, method="fixed_point", tol=1e-10)
    assert np.allclose(newton.q, contraction.q, atol=1e-9)


# ---------------------------------------------------------------------------------------------------- σ, backend, conditions
def test_sigma_cannot_be_set_on_a_joint_a_motor_moves():
    """robot.sigma = … and at_sigma refuse a joint with a stiffness motor or pair, and still set the others."""
    robot = arm(stiffness_motor())
    message = ("sigma of joint 'shoulder' cannot be set: a stiffness motor or a motor pair sets it, so the motor must "
               "move there (give the controller a stiffness target, sigma_des=, or start the plant with the motors "
               "there); set sigma only on the joints without one")
    with pytest.raises(VsaPinError) as info:
        robot.sigma = 0.2
    assert str(info.value) == message
    with pytest.raises(VsaPinError, match="sigma of joint 'shoulder' cannot be set"):
        with robot.at_sigma({"shoulder": 0.2}):
            pass
    robot.sigma = {"elbow": 0.2}
    assert robot.sigma.tolist() == [0.1, 0.2]


def test_robots_with_more_motors_than_joints_run_compiled():
    """select_backend runs m > n on the compiled kernel where it is built (no refusal, no warning), and native=True asks for it."""
    if "native" not in vsa_pin.backends.available_backends():
        pytest.skip("vsa_pin._kernel was not built (pure-Python install)")
    spec = KINDS["mixed"]().spec
    robot = vsa_pin.VSARobot(spec, native=True)
    assert robot.backend == "native" and robot.native_reason == ""
    assert robot.kernel.nm == robot.nm > robot.nq
    with warnings.catch_warnings():
        warnings.simplefilter("error", PurePythonWarning)
        assert vsa_pin.VSARobot(spec, native=None).backend == ("native" if vsa_pin.backends.default_backend() != "python" else "python")


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_conditions_cover_the_sigma_range_and_the_diffeomorphism(kind: str):
    """check_conditions bounds the stiffness over σ's whole range, α₃/α₄ are the row norms of ∂²U/∂q∂θ, and
    [J_q̄; ∂s/∂θ] is nonsingular over the range and at a pose."""
    robot = KINDS[kind]()
    report = robot.check_conditions(samples=32, refine=1)
    assert report.ok and report.diffeomorphism and report.diffeomorphism_margin > 0
    assert report.stiffness_joints == ("shoulder", "elbow")
    for c, joint in enumerate(report.joints):
        lo, hi = robot.stiffness_lower[c], robot.stiffness_upper[c]
        spring = robot.joints[c].spring
        lo, hi = max(lo, 1e-3), min(hi, 3.0)
        assert joint.stiffness_min <= spring.stiffness_bounds(0.5, lo)[0] * (1 + 1e-9)
        assert joint.stiffness_max >= spring.stiffness_bounds(0.5, hi)[1] * (1 - 1e-9) or kind != "stiffness_motor"
    assert diffeomorphism_margin(robot, robot.motors_for(Q0)) > 0
    assert "Phi(theta) = (qbar, s) is a diffeomorphism over the range" in str(report)


def test_condition_7_fails_where_the_sigma_range_reaches_a_soft_joint():
    """A tension pair whose range lets σ reach 2 mrad (stiffness 4kσ = 4 N m/rad) fails (7) at the shoulder, though
    it holds at the initial σ."""
    robot = arm(pair(TENSION, range=[[0.002, 3.0], [-3.0, -0.002]]), pair(TENSION))
    report = robot.check_conditions(samples=32, refine=1)
    assert not report.condition7 and not report.ok
    assert report.joints[0].stiffness_min == pytest.approx(4 * 500.0 * 0.002, rel=1e-9)
    assert report.joints[0].message().startswith("shoulder: minimum stiffness 4 N m/rad is below the gravity stiffness")


def test_a_pairs_stiffness_range_is_bounded_by_its_springs_and_an_open_range_is_sampled_near_sigma():
    """A pair's s stays within ±max_deflection (each spring stretches φ ± s); an unbounded σ range is sampled 1 rad past σ₀, and said so."""
    robot = arm(pair(range=[-math.inf, math.inf]), pair())
    assert list(robot.stiffness_lower) == [-0.5, -0.5] and list(robot.stiffness_upper) == [0.5, 0.5]
    assert robot.check_conditions(samples=32, refine=1).unbounded == ()
    robot = arm(stiffness_motor(range=[0.0, math.inf]), stiffness_motor())
    report = robot.check_conditions(samples=32, refine=1)
    assert report.unbounded == ("shoulder",)
    assert "shoulder: the range of sigma is unbounded" in str(report)


def test_the_panda_with_one_stiffness_motor():
    """The Panda with a stiffness motor on joint 6 has 7 joints and 8 motors, and resets with θ of 8 entries."""
    import yaml

    spec = yaml.safe_load((ROBOTS / "panda.yaml").read_text())
    spec["joints"]["panda_joint6"] = {"sigma": 0.1, "spring": {"type": "antagonistic", "torque_scale": 6.0, "rate": 7.0},
                                      "stiffness_motor": {"motor_inertia": 0.01, "motor_damping": 0.01, "range": [0.0, 0.3],
                                                          "max_motor_torque": 20}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PurePythonWarning)
        via = vsa_pin.VSARobot.from_dict(spec)
    q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    assert via.nq == 7 and via.nm == 8 and via.motor_names.count("panda_joint6") == 1
    assert [m for m in via.motor_names if "panda_joint6" in m and "sigma" in m] == ["panda_joint6_sigma"]
    state = vsa_pin.Plant(via, 1e-3).reset(q0)
    assert state.theta.shape == (8,) and state.theta[6] == 0.1
    assert via.elastic_link_torque(state.theta, q0) == pytest.approx(via.gravity(q0), abs=1e-9)


# ---------------------------------------------------------------------------------------------------- stick–slip friction
def _held_arm(holding: float, friction: float = 0.0) -> vsa_pin.VSARobot:
    """The 2-DoF arm in a horizontal plane, stiffness motors at σ = 0.2 rad with static friction ``holding`` [N m]."""
    block = stiffness_motor(holding_torque=holding, motor_friction=friction)
    return arm(block, block, gravity=False, sigma=0.2)


@pytest.fixture
def sigma_motors() -> np.ndarray:
    """The two stiffness motors of the arm (θ = shoulder, shoulder_sigma, elbow, elbow_sigma)."""
    return np.array([1, 3])


def test_static_friction_holds_sigma_against_the_mechanism_for_ever(sigma_motors, backend):
    """A stiffness motor with no torque of its own and a holding torque above −∂U/∂σ keeps σ exactly; without it σ runs away."""
    for holding, holds in ((40.0, True), (0.0, False)):
        robot = _held_arm(holding)
        plant = vsa_pin.Plant(robot, 1e-3)
        theta = robot.motors_for(Q0, [0.2, 0.2])
        plant.reset(Q0, theta=theta)
        reaction = np.array(robot.elastic_motor_torque(theta, Q0))[sigma_motors]
        assert np.all(np.abs(reaction) > 15.0) and np.all(np.abs(reaction) < 40.0)  # the mechanism pushes σ back hard
        tau = np.array(robot.elastic_motor_torque(theta, Q0))
        tau[sigma_motors] = 0.0
        for _ in range(1000):
            plant.step(tau)
        s = plant.state
        if holds:
            assert np.array_equal(s.theta, theta) and np.array_equal(s.q, Q0) and plant.held[sigma_motors].all()
        else:
            assert np.all(np.abs(s.theta[sigma_motors] - 0.2) > 0.05)


def test_static_friction_lets_go_only_above_the_holding_torque(sigma_motors, backend):
    """Under a net torque just below the holding torque the motor stays; just above it, it breaks away and slides."""
    holding = 40.0
    robot = _held_arm(holding, friction=5.0)
    theta = robot.motors_for(Q0, [0.2, 0.2])
    reaction = np.array(robot.elastic_motor_torque(theta, Q0))[sigma_motors]
    for excess, moves in ((0.99, False), (1.01, True)):
        plant = vsa_pin.Plant(robot, 1e-3)
        plant.reset(Q0, theta=theta)
        tau = np.array(robot.elastic_motor_torque(theta, Q0))
        tau[sigma_motors] = reaction + excess * holding  # net torque on σ: excess × the holding torque
        plant.step(tau)
        assert bool(np.any(plant.state.theta[sigma_motors] != theta[sigma_motors])) == moves
        assert plant.held[sigma_motors].all() != moves


def test_a_sliding_motor_catches_and_the_energy_never_rises(sigma_motors, backend):
    """No input, no damping: a σ motor sent sliding slows under its friction and the reaction, sticks, and H never rises."""
    robot = _held_arm(40.0, friction=5.0)
    theta = robot.motors_for(Q0, [0.2, 0.2])
    plant = vsa_pin.Plant(robot, 1e-3, atol=1e-11, rtol=1e-11)
    dtheta = np.zeros(4)
    dtheta[sigma_motors] = [8.0, -6.0]  # faster than the holding torque stops in one step (40 N m · 1 ms / B = 4 rad/s)
    plant.reset(Q0, theta=theta, dtheta=dtheta)
    H, held = [plant.energy()], []
    for _ in range(600):
        plant.step(np.zeros(4))
        H.append(plant.energy())
        held.append(plant.held[sigma_motors].all())
    assert held[-1] and not held[0]  # it slid at first and is stuck at the end
    rise = np.max(np.diff(H)) / np.max(np.abs(H))
    assert rise < 1e-9, rise
    assert not np.array_equal(plant.state.theta, theta)  # σ moved before it caught


@pytest.mark.parametrize("kind", ["stiffness_motor", "ordinary"])
def test_stick_slip_runs_alike_in_the_compiled_loop_and_in_python(kind):
    """A run in which a motor catches and breaks away again (σ steps under (66), or (65) on one motor per joint) logs the same on both backends (1e-8)."""
    if "native" not in vsa_pin.backends.available_backends():
        pytest.skip("vsa_pin._kernel was not built")
    logs = []
    for native in (False, True):
        if kind == "stiffness_motor":
            block = stiffness_motor(damped=True, holding_torque=30.0, motor_friction=2.0, max_motor_torque=60.0)
            spec = {"urdf": "vsa_arm2.urdf", "defaults": {"motor_inertia": 0.15, "link_damping": 0.05, "motor_damping": 0.02,
                                                          "max_deflection": 0.5, "sigma": 0.2, "spring": EXP, **block}}
        else:
            spec = {"urdf": "vsa_arm2.urdf", "defaults": {"motor_inertia": 0.15, "link_damping": 0.5, "motor_damping": 0.02,
                                                          "max_deflection": 0.5, "holding_torque": 3.0, "motor_friction": 0.5,
                                                          "spring": {"type": "linear", "stiffness": 200.0}}}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PurePythonWarning)
            robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=native)
        plant = vsa_pin.Plant(robot, 1e-3)
        plant.reset(Q0)
        if kind == "stiffness_motor":
            ctrl: Any = vsa_pin.controllers.LinkSideController(robot, 50.0, 2.0, Q0, sigma_des=0.2, ks=200.0)
            events: list[Any] = [vsa_pin.SigmaChange(0.1, [0.3, 0.1])]
        else:
            ctrl = vsa_pin.controllers.MotorPDController(robot, 60.0, 1.0, Q0 + 0.2)
            events = [vsa_pin.TargetChange(0.5, Q0 - 0.1)]
        duration = 0.4 if kind == "stiffness_motor" else 1.0
        logs.append(vsa_pin.simulate(plant, ctrl, duration, 1000.0, events, progress=False, log_rate=None))
        logs[-1].meta["held_at_end"] = plant.held
    python, native = logs
    assert native.meta["backend"] == "native" and python.meta["backend"] == "python"
    for name in ("q", "dq", "theta", "dtheta", "u", "tau_m"):
        assert np.allclose(getattr(python, name), getattr(native, name), rtol=0, atol=1e-8), name
    still = np.diff(python.theta, axis=0) == 0.0  # per step and motor: it did not move, it was stuck
    changes = np.abs(np.diff(still.astype(int), axis=0)).sum(axis=0)  # per motor: how often it caught or broke away
    assert changes.max() >= 2  # some motor stuck, broke away and caught again (or slid, caught and broke away)
    assert np.array_equal(python.meta["held_at_end"], native.meta["held_at_end"])


def test_a_coasting_motor_without_kinetic_friction_is_not_caught(backend):
    """Static friction acts at rest only: a slow motor coasting with no Coulomb friction, damping or load keeps its speed."""
    spec = {"urdf": "pendulum.urdf", "gravity": [0.0, 0.0, 0.0],
            "defaults": {"motor_inertia": 0.05, "holding_torque": 5.0, "spring": {"type": "linear", "stiffness": 1e-9}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PurePythonWarning)
        robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], theta=[0.0], dtheta=[0.08])  # slower than F_s dt / B = 0.1 rad/s
    for _ in range(10):
        plant.step([0.0])
    assert not plant.held.any() and plant.state.dtheta[0] == pytest.approx(0.08, rel=1e-6)
