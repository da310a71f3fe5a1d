"""Control of position and stiffness together on robots with stiffness motors or motor pairs (m > n motors):
the generalised (66) and (65), the loop, the log and the sensors with m motors."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .helpers import ROBOTS

Q_PAIR = np.array([0.3, -0.4])


def pair_arm(**defaults: object) -> vsa_pin.VSARobot:
    """robots/vsa_arm2.urdf with a two-motor exponential pair on each joint (qbmove-like)."""
    base = {
        "motor_inertia": 0.15, "link_damping": 3.0, "motor_damping": 0.02, "max_deflection": 0.4, "sigma": 0.1,
        "spring": {"type": "antagonistic", "torque_scale": 5.0, "rate": 8.0}, "pair": {"range": [-3.0, 3.0]},
    }
    base.update(defaults)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        return vsa_pin.VSARobot.from_dict({"urdf": "vsa_arm2.urdf", "defaults": base}, base_dir=ROBOTS)


def panda_with_stiffness_motors() -> vsa_pin.VSARobot:
    """The Panda with an exponential (antagonistic) spring and an FSJ-like stiffness motor on every joint (14 motors)."""
    motor = {"motor_inertia": 0.02, "motor_damping": 0.05, "range": [0.0, 0.4]}
    wrist = {"motor_inertia": 0.15, "link_damping": 0.5, "motor_damping": 0.05, "spring": {"type": "antagonistic", "torque_scale": 3.0, "rate": 6.0}}
    spec = {
        "urdf": "example-robot-data:panda", "locked_joints": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        "defaults": {
            "motor_inertia": 0.5, "link_damping": 2.0, "motor_damping": 0.1, "max_deflection": 0.3, "sigma": 0.1,
            "spring": {"type": "antagonistic", "torque_scale": 10.0, "rate": 6.0}, "stiffness_motor": motor,
        },
        "joints": {f"panda_joint{i}": wrist for i in (5, 6, 7)},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        return vsa_pin.VSARobot.from_dict(spec)


@pytest.fixture(scope="module")
def pair() -> vsa_pin.VSARobot:
    return pair_arm()


@pytest.fixture(scope="module")
def fsj_panda() -> vsa_pin.VSARobot:
    return panda_with_stiffness_motors()


def run(robot: vsa_pin.VSARobot, controller: object, q0: np.ndarray, duration: float, rate: float = 1000.0, **options: object) -> vsa_pin.SimLog:
    plant = vsa_pin.Plant(robot, 1.0 / rate)
    plant.reset(q0)
    return vsa_pin.simulate(plant, controller, duration, control_rate=rate, progress=False, **options)  # type: ignore[arg-type]


def never_rises(V: np.ndarray) -> float:
    """The largest rise of V between samples, relative to max |V|."""
    return float(np.max(np.diff(V)) / max(float(np.max(np.abs(V))), np.finfo(float).tiny))


@pytest.mark.parametrize("kp, kd, ks", [(20.0, 1.0, 10.0), (300.0, 15.0, 100.0)], ids=["low-gain", "high-gain"])
def test_generalised_66_regulates_position_and_stiffness_of_a_pair_driven_arm(pair, kp, kd, ks):
    """Proposition 1 generalised, two-motor pairs: from a seeded random start (66) reaches (q_d, s_d) and V never rises."""
    rng = np.random.default_rng(20)
    q0 = Q_PAIR + rng.uniform(-0.4, 0.4, 2)
    ctrl = C.LinkSideController(pair, kp=kp, kd=kd, q_des=Q_PAIR, sigma_des=0.2, ks=ks)
    log = run(pair, ctrl, q0, 2.0)
    assert not np.isnan(log.V).any()
    assert never_rises(log.V) <= 1e-9
    assert log.V[-1] <= 2e-2 * log.V[0]
    assert np.max(np.abs(log.q[-1] - Q_PAIR)) < 1.5e-2 and np.max(np.abs(log.sigma[-1] - 0.2)) < 5e-3
    assert np.allclose(np.asarray(log.sigma), pair.joint_sigma(np.asarray(log.theta)), atol=0, rtol=0)  # σ per sample is s(θ)


@pytest.mark.parametrize("kp, kd_position, ks", [(30.0, 6.0, 10.0), (300.0, 30.0, 50.0)], ids=["low-gain", "high-gain"])
def test_generalised_66_regulates_position_and_stiffness_of_a_panda_with_stiffness_motors(fsj_panda, kp, kd_position, ks):
    """Proposition 1 generalised, 7 stiffness motors: from a seeded random start (66) reaches (q_d, s_d) and V never rises."""
    r = fsj_panda
    q_d = r.default_pose()
    q0 = q_d + np.random.default_rng(3).uniform(-0.1, 0.1, 7)
    kd = {m: (0.2 if m.endswith("_sigma") else kd_position) for m in r.motor_names}  # K_D by motor name
    ctrl = C.LinkSideController(r, kp=kp, kd=kd, q_des=q_d, sigma_des=0.25, ks=ks)
    log = run(r, ctrl, q0, 1.5)
    assert log.theta.shape == (len(log.t), 14) and log.u.shape == (len(log.t), 14)
    assert never_rises(log.V) <= 1e-9
    assert log.V[-1] <= 1e-2 * log.V[0]
    assert np.max(np.abs(log.q[-1] - q_d)) < 2.5e-2 and np.max(np.abs(log.sigma[-1] - 0.25)) < 2e-2
    start, end = np.abs(log.sigma[0] - 0.25), np.abs(log.sigma[-1] - 0.25)
    assert np.all(end < 0.25 * start)


def test_generalised_66_with_one_motor_per_joint_is_66(backend):
    """With one motor per joint the generalised (66) on U(θ, q) gives today's (66) u to 1e-12 N m."""
    r = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    ctrl = C.LinkSideController(r, kp=[40.0, 25.0], kd=[2.0, 1.0], q_des=Q_PAIR)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = Q_PAIR + rng.uniform(-0.3, 0.3, 2)
        theta = r.motor_position_for(q) + rng.uniform(-0.02, 0.02, 2)
        state = vsa_pin.State(0.0, q, np.zeros(2), theta, rng.uniform(-1.0, 1.0, 2))
        today = ctrl.compute(state)
        general = ctrl.compute_general(state)
        assert np.max(np.abs(general - today)) <= 1e-12 * max(1.0, float(np.max(np.abs(today))))
    assert ctrl.loop_law() is not None  # the compiled loop still runs (66) there


def test_the_generalised_laws_state_their_loop_law_with_m_motors(pair):
    """With m > n both generalised laws state a loop law: (66) with s_d and K_S, (65) with θ_d, ∂U/∂θ(θ_d, q_d) and m × m gains."""
    law = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=0.2, ks=3.0).loop_law()
    assert law is not None and law.kind == "link_side" and law.setting["kd"].shape == (4, 4)
    assert law.setting["s_des"].tolist() == [0.2, 0.2] and law.setting["ks"].tolist() == [3.0, 3.0]
    pd = C.MotorPDController(pair, 200.0, 5.0, Q_PAIR, sigma_des=0.2)
    law = pd.loop_law()
    assert law is not None and law.kind == "motor_pd" and law.setting["kp"].shape == (4, 4)
    assert np.array_equal(law.setting["theta_des"], pd.theta_des) and np.array_equal(law.setting["g_des"], pd.g_des)


def test_generalised_65_holds_the_motor_pose_of_the_target(pair):
    """The generalised (65) is at rest exactly at θ_d = motors_for(q_d, s_d) and steers the arm there."""
    ctrl = C.MotorPDController(pair, kp=300.0, kd=15.0, q_des=Q_PAIR, sigma_des=0.2, ks=100.0)
    theta_d = pair.motors_for(Q_PAIR, [0.2, 0.2])
    rest = vsa_pin.State(0.0, Q_PAIR, np.zeros(2), theta_d, np.zeros(4))
    assert np.allclose(ctrl.compute(rest), pair.elastic_motor_torque(theta_d, Q_PAIR), rtol=0, atol=1e-12)
    log = run(pair, ctrl, Q_PAIR + np.array([0.2, -0.2]), 2.0)
    assert np.max(np.abs(log.q[-1] - Q_PAIR)) < 2e-2 and np.max(np.abs(log.sigma[-1] - 0.2)) < 5e-3


def _v_p1_hessian_min(robot: vsa_pin.VSARobot, ctrl: C.MotorPDController, kp: float) -> float:
    """The smallest eigenvalue of V_P1's Hessian at x_d (15) with m motors, scalar K_P = kp."""
    th, q = ctrl.theta_des, ctrl.q_des
    A = robot.gravity_jacobian(q) + np.diag(robot.joint_stiffness(th, q))
    Cq = np.asarray(robot.elastic_coupling(th, q)).T
    P = np.column_stack([robot.position_coordinates(e) for e in np.eye(robot.nm)])
    S = np.asarray(robot.stiffness_map)
    assert ctrl.goal is not None
    K_m = kp * P.T @ P + S.T @ np.diag(ctrl.goal.ks) @ S
    H = np.block([[robot.motor_stiffness(th, q) + K_m, Cq], [Cq.T, A]])
    return float(np.linalg.eigvalsh(0.5 * (H + H.T))[0])


def test_the_generalised_65_gain_bound_is_where_its_potential_stops_having_a_minimum(fsj_panda):
    """With stiffness motors, (65)'s K_P bound is where V_P1's Hessian at x_d loses positive definiteness."""
    q_d = np.full(7, 0.4)
    with pytest.warns(C.GainBelowBoundWarning, match=r"K_P = 1 N m/rad is below the bound 87\.5 N m/rad at q_d: the arm may sag"):
        ctrl = C.MotorPDController(fsj_panda, 1.0, 0.1, q_d, ks=0.5)
    bound = ctrl.minimum_gain()
    assert 0.0 < bound < np.inf
    assert _v_p1_hessian_min(fsj_panda, ctrl, 0.999 * bound) < 0.0 < _v_p1_hessian_min(fsj_panda, ctrl, 1.001 * bound)


def test_the_generalised_65_gain_bound_holds_for_pairs_whose_coordinates_mix_the_motors():
    """On pairs ((θ_a ± θ_b)/2 mix both motors), near upright, the bound is where V_P1's Hessian at x_d loses positive definiteness."""
    robot = pair_arm()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C.GainBelowBoundWarning)
        ctrl = C.MotorPDController(robot, 1.0, 0.1, [2.0, -0.5], sigma_des=0.1, ks=0.2)
    bound = ctrl.minimum_gain()
    assert 0.0 < bound < np.inf
    assert _v_p1_hessian_min(robot, ctrl, 0.999 * bound) < 0.0 < _v_p1_hessian_min(robot, ctrl, 1.001 * bound)


def test_v1_of_the_generalised_65_is_zero_at_its_target_and_never_rises(backend):
    """With m motors the log's V₁ (the generalised (65)'s Lyapunov function, named in meta) is finite, never rises after a push, and is 0 at rest at x_d."""
    robot = pair_arm()  # on the backend of the test
    ctrl = C.MotorPDController(robot, 300.0, 15.0, Q_PAIR, sigma_des=0.2, ks=100.0)
    log = run(robot, ctrl, Q_PAIR + np.array([0.1, -0.1]), 1.0, events=[vsa_pin.Impulse(0.1, 0.15, [1.0, -1.0])])
    assert log.meta["energy"] == "V1" and np.isfinite(log.V1).all()
    after = log.t > 0.15
    assert never_rises(log.V1[after]) < 1e-9
    theta_d = robot.motors_for(Q_PAIR, [0.2, 0.2])
    from vsa_pin.dynamics.energy import motor_pd_shaping_many, plant_energy

    rest = vsa_pin.State(0.0, Q_PAIR[None], np.zeros((1, 2)), theta_d[None], np.zeros((1, 4)))
    v1 = plant_energy(robot, rest) + motor_pd_shaping_many(robot, theta_d[None], 300.0 * np.eye(2)[None], Q_PAIR[None], [[0.2, 0.2]], [[100.0, 100.0]])
    assert abs(float(v1[0])) < 1e-12


def test_the_generalised_65_gain_bound_grows_as_the_stiffness_gain_falls(fsj_panda):
    """A softer K_S on the stiffness motors leaves more to K_P: the bound never falls as K_S does."""
    q_d = np.full(7, 0.4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C.GainBelowBoundWarning)
        bounds = [C.MotorPDController(fsj_panda, 1.0, 0.1, q_d, ks=ks).minimum_gain() for ks in (100.0, 1.0, 0.01)]
    assert bounds[0] <= bounds[1] <= bounds[2]


def test_a_stiffness_target_is_solved_from_the_joint_stiffness_wanted(pair):
    """stiffness_des k_d gives s_d with K(motors_for(q_d, s_d), q_d) = k_d on each joint."""
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, stiffness_des={"shoulder": 150.0, "elbow": 100.0}, ks=10.0)
    s_d = ctrl.sigma_des
    K = pair.joint_stiffness(pair.motors_for(Q_PAIR, s_d), Q_PAIR)
    assert np.allclose(K, [150.0, 100.0], rtol=1e-10, atol=0)
    assert np.all(s_d > 0)  # the root nearest the initial σ: the exponential pair's ±σ give the same stiffness


def test_stiffness_arguments_are_refused_without_stiffness_motors():
    """sigma_des, ks and stiffness_des on a robot whose σ no motor moves: refused, naming them and what to do."""
    r = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    with pytest.raises(vsa_pin.VsaPinError) as e:
        C.LinkSideController(r, 20.0, 1.0, Q_PAIR, sigma_des=0.1, ks=2.0)
    assert str(e.value) == (
        "LinkSideController: sigma_des, ks set the target of stiffness motors or motor pairs, and this robot has none "
        "(joints shoulder, elbow: σ is a parameter there): leave sigma_des and ks out, and set σ with robot.sigma or a "
        "SigmaChange; stiffness motors are the spec's stiffness_motor: and pair: blocks"
    )
    with pytest.raises(vsa_pin.VsaPinError, match=r"^MotorPDController: stiffness_des sets the target"):
        C.MotorPDController(r, 200.0, 1.0, Q_PAIR, stiffness_des=100.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"sigma_des": {"shoulder": 3.5}}, "LinkSideController: sigma_des is outside the range of the stiffness motors for: shoulder = 3.5 (range [-3, 3])"),
        ({"sigma_des": {"wrist": 0.1}}, "LinkSideController: sigma_des names joint 'wrist'; joints with a stiffness coordinate: shoulder, elbow"),
        ({"sigma_des": [0.1, 0.2, 0.3]}, "LinkSideController: sigma_des needs 2 values, one per joint with a stiffness coordinate (shoulder, elbow); got shape (3,)"),
        ({"ks": -1.0}, "LinkSideController: ks (K_S) must be ≥ 0 N m/rad; it is not for: shoulder = -1, elbow = -1"),
        ({"sigma_des": 0.1, "stiffness_des": 50.0}, "LinkSideController: give sigma_des (the stiffness coordinates' target s_d) or stiffness_des (k_d, from which s_d is solved), not both"),
    ],
    ids=["outside-range", "unknown-joint", "count", "negative-ks", "both"],
)
def test_bad_stiffness_targets_are_refused(pair, kwargs, message):
    """A σ target outside the motors' range, a wrong joint or count, a negative K_S: one clear error each."""
    with pytest.raises(vsa_pin.VsaPinError) as e:
        C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, **kwargs)
    assert str(e.value) == message


def test_a_stiffness_no_sigma_reaches_is_refused(pair):
    """stiffness_des beyond what any σ in the motors' range gives at q_d is refused with the reachable span."""
    with pytest.raises(vsa_pin.VsaPinError, match=r"stiffness_des 10 N m/rad on joint 'shoulder' is reached by no σ in the motor's range \[-3, 3\] at q_d: K there spans \["):
        C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, stiffness_des={"shoulder": 10.0, "elbow": 100.0})


def test_kd_addresses_motors(pair):
    """K_D is m×m: a scalar, m values, a mapping by motor name, or a matrix; a wrong shape names the motors."""
    by_name = C.LinkSideController(pair, 20.0, {"shoulder_a": 1.0, "shoulder_b": 2.0, "elbow_a": 3.0, "elbow_b": 4.0}, Q_PAIR)
    assert np.array_equal(by_name.kd.matrix, np.diag([1.0, 2.0, 3.0, 4.0]))
    assert C.LinkSideController(pair, 20.0, 0.5, Q_PAIR).kd.matrix.shape == (4, 4)
    with pytest.raises(vsa_pin.VsaPinError, match=r"^kd must be a scalar, 4 values \(one per motor\) or a 4x4 matrix \(got shape \(2, 2\)\)$"):
        C.LinkSideController(pair, 20.0, np.eye(2), Q_PAIR)
    with pytest.raises(vsa_pin.VsaPinError, match=r"^kd: unknown motor 'shoulder'; motors are: shoulder_a, shoulder_b, elbow_a, elbow_b$"):
        C.LinkSideController(pair, 20.0, {"shoulder": 1.0}, Q_PAIR)


def test_sigma_change_moves_the_stiffness_target(pair):
    """A SigmaChange on a pair sets the controller's s_d; the motors then take the stiffness there over time."""
    ctrl = C.LinkSideController(pair, 300.0, 15.0, Q_PAIR, sigma_des=0.1, ks=100.0)
    log = run(pair, ctrl, Q_PAIR, 1.0, events=[vsa_pin.SigmaChange(0.2, {"elbow": 0.25})])
    assert np.allclose(ctrl.sigma_des, [0.1, 0.25])
    at = np.searchsorted(log.t, 0.2)
    assert abs(log.sigma[at][1] - 0.1) < 1e-3  # not a jump: the motors were still at the old σ
    assert abs(log.sigma[-1][1] - 0.25) < 0.1 * 0.15 and abs(log.sigma[-1][0] - 0.1) < 5e-3  # within 10 % of the step
    assert never_rises(log.V[:at]) <= 1e-9 and never_rises(log.V[at + 1 :]) <= 1e-9  # V is the run's own on each side


def test_a_log_with_m_motors_saves_and_loads(pair, tmp_path):
    """A log of a pair-driven arm names its motors, keeps m columns and σ per sample, and loads back as written."""
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=0.15)
    log = run(pair, ctrl, Q_PAIR, 0.05, log_rate=None)
    assert log.meta["motor_names"] == ["shoulder_a", "shoulder_b", "elbow_a", "elbow_b"] and log.meta["format"] == 7
    for name in ("theta", "dtheta", "u", "tau_m", "theta_meas", "dtheta_meas", "tau_meas"):
        assert np.shape(getattr(log, name)) == (len(log.t), 4), name
    assert np.shape(log.tau) == np.shape(log.sigma) == (len(log.t), 2)
    back = vsa_pin.SimLog.load(log.save(tmp_path / "pair"))
    for name in ("theta", "u", "sigma", "tau_meas", "V", "H"):
        assert np.array_equal(np.asarray(getattr(back, name)), np.asarray(getattr(log, name)), equal_nan=True), name


def test_sensors_read_every_motor(pair):
    """Sensors with noise read m motor positions (per motor name) and the springs' torque on each motor."""
    sensors = vsa_pin.Sensors(noise={"theta": {"shoulder_a": 1e-3, "shoulder_b": 0.0, "elbow_a": 0.0, "elbow_b": 0.0}}, seed=4)
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=0.1)
    log = run(pair, ctrl, Q_PAIR, 0.02, sensors=sensors, log_rate=None)
    read = np.asarray(log.theta_meas) - np.asarray(log.theta)
    assert read.shape == (len(log.t), 4) and np.all(np.abs(read[:, 1:]) == 0.0) and 1e-4 < np.std(read[:, 0]) < 1e-2
    tau = np.array([pair.elastic_motor_torque(th, q) for th, q in zip(np.asarray(log.theta), np.asarray(log.q))])
    assert np.array_equal(np.asarray(log.tau_meas), tau)


def test_torque_feedback_scales_every_motor(pair):
    """The torque loop (56) on m motors: τ_m = B B_θ⁻¹ u + (I − B B_θ⁻¹) ∂U/∂θ per motor."""
    inner = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=0.1)
    fb = C.TorqueFeedback(inner, 0.5 * np.asarray(pair.motor_inertia))
    theta = pair.motors_for(Q_PAIR) + 0.01
    state = vsa_pin.State(0.0, Q_PAIR, np.zeros(2), theta, np.zeros(4))
    u = inner.compute(state)
    assert np.allclose(fb.torque(u, state), 2.0 * u - pair.elastic_motor_torque(theta, Q_PAIR), rtol=0, atol=1e-12)


def test_a_plot_shows_every_motor_and_the_stiffness(pair):
    """plot_log of a pair-driven arm draws each motor's torque in its joint's colour and a σ panel per sample."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=0.15)
    log = run(pair, ctrl, Q_PAIR, 0.05)
    fig = vsa_pin.plotting.plot_log(log, feedback="theta")
    axes = fig.axes
    torque, sigma = axes[2], axes[3]
    assert len([ln for ln in torque.get_lines() if ln.get_linestyle() == "-"]) == 4  # τ_m of the 4 motors
    assert sigma.get_ylabel() == "σ [rad]" and len(sigma.get_lines()) == 2
    mean = 0.5 * (np.asarray(log.theta)[:, 0] + np.asarray(log.theta)[:, 1])  # the shoulder pair's position coordinate
    assert np.allclose(axes[0].get_lines()[1].get_ydata(), mean)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_laws_for_one_motor_per_joint_refuse_m_motors(pair):
    """(67), the Cartesian impedance and LinkSideDamping refuse a robot with motor pairs, naming the laws that fit."""
    with pytest.raises(vsa_pin.VsaPinError) as e:
        C.LinkPDController(pair, 20.0, 1.0, Q_PAIR)
    assert str(e.value) == (
        "LinkPDController runs on robots with one motor per joint; this one has 4 motors on 2 joints (stiffness motors or "
        "motor pairs): use LinkSideController (66) or MotorPDController (65), which regulate position and stiffness"
    )
    with pytest.raises(vsa_pin.VsaPinError, match="^LinkSideDamping runs on robots with one motor per joint"):
        C.LinkSideDamping(C.LinkSideController(pair, 20.0, 1.0, Q_PAIR), 1.0)


def test_a_stiffness_reference_is_followed(pair):
    """sigma_des as a Trajectory s_d(t): the controller's target follows it as the run's clock moves."""
    ref = vsa_pin.Trajectory([0.0, 1.0], [[0.1, 0.1], [0.2, 0.3]])
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, sigma_des=ref, ks=10.0)
    assert np.allclose(ctrl.sigma_des, [0.1, 0.1])
    ctrl.track(0.5)
    assert np.allclose(ctrl.sigma_des, ref.position(0.5), rtol=0, atol=1e-15)
    ctrl.track(2.0)
    assert np.allclose(ctrl.sigma_des, [0.2, 0.3])


def test_a_sigma_change_outside_the_motors_range_is_refused_before_the_run(pair):
    """A SigmaChange beyond a pair's range is refused before the first cycle, naming the joint and the range."""
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR)
    with pytest.raises(vsa_pin.VsaPinError, match=r"sigma is outside the range of the stiffness motors for: elbow = 3.5 \(range \[-3, 3\]\)"):
        run(pair, ctrl, Q_PAIR, 0.01, events=[vsa_pin.SigmaChange(0.005, {"elbow": 3.5})])


def test_a_sigma_change_the_stiffness_motor_cannot_hold_at_q_d_is_refused_before_the_run():
    """A SigmaChange the stiffness motor can hold at q_d runs; after a TargetChange to where the spring's load raises the reaction past its limit it is refused before the first cycle."""
    block = {"motor_inertia": 0.01, "motor_damping": 0.01, "max_motor_torque": 30.0, "range": [0.0, 0.4]}
    spec = {"urdf": "vsa_arm2.urdf", "joints": {"shoulder": {"stiffness_motor": block}},
            "defaults": {"motor_inertia": 0.15, "link_damping": 0.05, "motor_damping": 0.02, "max_deflection": 0.5, "sigma": 0.1,
                         "spring": {"type": "antagonistic", "torque_scale": 2.0, "rate": 10.0}}}
    robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)  # holding σ = 0.25 takes 24.2 N m at q = 0, 40.8 N m at 1.5 rad
    ctrl = C.LinkSideController(robot, 20.0, 2.0, [0.0, 0.0], sigma_des={"shoulder": 0.1}, ks=10.0)
    stiffen = vsa_pin.SigmaChange(0.02, {"shoulder": 0.25})
    log = run(robot, ctrl, np.zeros(2), 0.03, events=[stiffen])
    assert np.allclose(ctrl.sigma_des, [0.25]) and log.t[-1] == pytest.approx(0.03) and log.meta["stopped"] is None
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0, 0.0])
    with pytest.raises(vsa_pin.StiffnessMotorError, match=re.escape(
            "SigmaChange(t=0.02, sigma={'shoulder': 0.25}): shoulder_sigma: its torque limit 30 N m cannot move sigma from 0.1 to 0.25 rad")):
        vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, [0.0, 0.0], ks=10.0), 0.03, 1000.0, progress=False,
                         events=[vsa_pin.TargetChange(0.01, [1.5, 0.0]), stiffen])
    assert plant.t == 0.0  # refused before the first cycle


def test_the_rest_pose_of_the_generalised_66_is_its_target(pair):
    """The statics of the generalised (66) on a pair-driven arm: the rest pose is q_d, with s(θ) = s_d."""
    ctrl = C.LinkSideController(pair, 50.0, 2.0, Q_PAIR, sigma_des=[0.15, 0.25], ks=10.0)
    q, theta = ctrl.rest_pose()
    assert np.allclose(q, Q_PAIR, rtol=0, atol=1e-9)
    assert np.allclose(pair.stiffness_coordinates(theta), [0.15, 0.25], rtol=0, atol=1e-9)


def test_a_stiffness_profile_is_solved_along_the_run(pair):
    """stiffness_des as a function k_d(t): s_d is solved again from K(θ, q_d) = k_d(t) as the clock moves."""
    ctrl = C.LinkSideController(pair, 20.0, 1.0, Q_PAIR, stiffness_des=lambda t: [120.0 + 100.0 * t, 100.0], ks=10.0)
    for t, want in ((0.0, 120.0), (0.5, 170.0)):
        ctrl.track(t)
        K = pair.joint_stiffness(pair.motors_for(Q_PAIR, ctrl.sigma_des), Q_PAIR)
        assert np.allclose(K, [want, 100.0], rtol=1e-10, atol=0)


def test_drive_limits_clip_every_motor(pair):
    """Each motor of a pair saturates at its own max_motor_torque: τ_m is u clipped per motor, and counted."""
    weak = pair_arm(pair={"range": [-3.0, 3.0], "max_motor_torque": [40.0, 2.0]})
    ctrl = C.LinkSideController(weak, 300.0, 15.0, Q_PAIR, sigma_des=0.2, ks=100.0)
    log = run(weak, ctrl, Q_PAIR + 0.3, 0.05, log_rate=None)
    limit = np.array([40.0, 2.0, 40.0, 2.0])
    assert np.array_equal(np.asarray(log.tau_m)[:-1], np.clip(np.asarray(log.u), -limit, limit)[:-1])
    assert log.meta["saturated_cycles"] > 0 and log.motor_names == ("shoulder_a", "shoulder_b", "elbow_a", "elbow_b")


def test_deflection_peaks_are_of_the_joints_position_coordinates(pair):
    """With motor pairs the deflection of a joint is its pair's mean minus q; a thinned log keeps its peaks."""
    ctrl = C.LinkSideController(pair, 300.0, 15.0, Q_PAIR, sigma_des=0.2, ks=100.0)
    every = run(pair, ctrl, Q_PAIR + 0.2, 0.1, log_rate=None)
    phi = np.abs(pair.position_coordinates(np.asarray(every.theta)) - np.asarray(every.q))
    assert np.array_equal(every.deflection_peak, phi)
    thinned = run(pair, C.LinkSideController(pair, 300.0, 15.0, Q_PAIR, sigma_des=0.2, ks=100.0), Q_PAIR + 0.2, 0.1, log_rate=100.0)
    assert np.allclose(thinned.deflection_peak[1], phi[10:20].max(axis=0), rtol=0, atol=1e-12)  # sample 1: cycles 10 … 19


def test_v_never_rises_while_a_motor_presses_on_its_range_stop():
    """The log's H holds the motors' range-stop springs: with a motor starting past its range, V = H + V_c still never rises."""
    spec = {"urdf": "vsa_arm2.urdf", "defaults": {"motor_inertia": 0.15, "link_damping": 0.05, "motor_damping": 0.02,
                                                  "max_deflection": 0.25},
            "joints": {"shoulder": {"sigma": 0.1, "spring": {"type": "antagonistic", "torque_scale": 2.0, "rate": 10.0},
                                    "pair": {"motor_inertia": 0.075, "motor_damping": 0.01, "range": [-3.5, 3.5]}},
                       "elbow": {"sigma": 0.15, "spring": {"type": "antagonistic", "torque_scale": 1.0, "rate": 10.0},
                                 "pair": {"motor_inertia": 0.04, "range": [[0.05, 3.0], [-3.0, -0.05]],
                                          "stops": {"stiffness": 100.0, "damping": 0.0}}}}}
    robot = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS, native=False)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset([0.3, -0.2])  # the elbow's motor a holds it at θ_a = −0.05 rad, below its range's 0.05 rad
    assert robot.motor_stop_potential(plant.state.theta) > 0
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, kp=50.0, kd=2.0, ks=20.0, q_des=[0.8, 0.2]), 0.05,
                           log_rate=3330.0, progress=False)
    assert np.max(np.diff(log.V)) <= 1e-9 * abs(log.V[0])
