"""Contact with the environment: statics, energy, friction, culling, both backends, the spec and bad input."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

import vsa_pin
from vsa_pin import Environment
from vsa_pin.backends import available_backends
from vsa_pin.contact import DEPTH_NORM, SLIP_TIME, SLIP_VELOCITY
from vsa_pin.environment import ContactObject

from .helpers import DATA, MGL, ROBOTS, pendulum

pytestmark = pytest.mark.usefixtures("backend")

WALL = {"name": "wall", "shape": "plane", "normal": [1.0, 0.0, 0.0], "offset": -0.2}
"""Solid for x ≤ −0.2 m: the pendulum's bob (centre x = −0.5 sin q, radius 0.05 m) touches it at sin q = 0.3."""


def _hold(plant, torque, seconds, damping=0.0):  # type: ignore[no-untyped-def]
    """Step the plant with τ_m = torque − damping θ̇ [N m]; returns the energies after each step."""
    energies = []
    for _ in range(int(round(seconds / plant.dt))):
        plant.step(np.asarray(torque) - damping * plant.state.dtheta)
        energies.append(plant.energy())
    return np.array(energies)


LAWS = [({"stiffness": 1e4}, 1.0), ({"stiffness": 3e5, "law": "hunt_crossley", "exponent": 1.5}, 1.5)]
"""The linear law at 10⁴ N/m, and Hunt–Crossley δ^1.5 at 3·10⁵ N/m^1.5 (as stiff at 1.1 mm)."""


@pytest.mark.parametrize(("law", "e"), LAWS, ids=["linear", "hunt_crossley"])
def test_static_contact_force_is_the_statics(backend, law, e):
    """A motor torque T presses the bob on the wall: F = k δᵉ where T − mgl sin q = 0.5 cos q · k δᵉ, δ = 0.5 sin q − 0.15."""
    robot = pendulum(10.0, link_damping=0.05)
    robot.environment.add(**WALL, **law, damping=30.0 if e == 1.0 else 4e5)  # Hunt–Crossley: d δ^1.5 ≈ 30 N s/m at 1.7 mm
    T, k = 4.0, law["stiffness"]
    q_star = brentq(lambda q: T - MGL * math.sin(q) - 0.5 * math.cos(q) * k * (0.5 * math.sin(q) - 0.15) ** e, 0.3047, 0.5)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.3], theta=[0.3 + T / 10.0])
    _hold(plant, [T], 4.0, damping=0.5)
    force, point, depth, energy = robot.contact_model().per_object(robot.configuration(plant.state.q), np.zeros(1))
    q = plant.state.q[0]
    delta = 0.5 * math.sin(q) - 0.15
    assert abs(q - q_star) < 1e-7  # the statics
    assert np.allclose(force[0], [k * delta**e, 0.0, 0.0], rtol=1e-9, atol=1e-9)  # the law, at the pose reached
    assert np.allclose(point[0], [-0.5 * math.sin(q) - 0.05, 0.0, -0.5 * math.cos(q)], atol=1e-12)
    assert abs(depth[0] - delta) < 1e-9 and energy == pytest.approx(k * depth[0] ** (e + 1) / (e + 1), rel=1e-12)


@pytest.mark.parametrize(("law", "e"), LAWS, ids=["linear", "hunt_crossley"])
def test_contact_spring_conserves_energy(law, e):
    """Without damping anywhere and τ_m = 0, the bob bounces off a spring wall and H (with the contact spring's k δᵉ⁺¹/(e + 1))
    stays constant to 1e-5 J (the linear law's kink at first touch costs the integrator about 2e-6 J of the 2.3 J of motion)."""
    robot = pendulum(10.0)
    robot.environment.add(**WALL, **law)
    plant = vsa_pin.Plant(robot, 1e-3, atol=1e-10, rtol=1e-10)
    plant.reset([0.0], dq=[3.0], theta=[0.0])
    h0 = plant.energy()
    energies, deepest = [], 0.0
    for _ in range(1000):
        plant.step([0.0])
        energies.append(plant.energy())
        deepest = max(deepest, 0.5 * math.sin(plant.state.q[0]) - 0.15)
    assert deepest > 1e-3  # it did hit the wall, millimetres deep
    assert np.max(np.abs(np.array(energies) - h0)) < 1e-5


def test_contact_damping_only_dissipates():
    """With the contact's damping and friction the only losses, H never rises, and the impacts take energy out."""
    robot = pendulum(10.0)
    robot.environment.add(**WALL, stiffness=1e4, damping=40.0, friction=0.8)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], dq=[3.0], theta=[0.0])
    h0 = plant.energy()
    energies = np.concatenate([[h0], _hold(plant, [0.0], 1.5)])
    assert np.all(np.diff(energies) <= 1e-8)
    assert energies[-1] < h0 - 0.1


def _undamped_panda() -> vsa_pin.VSARobot:
    """The shipped Panda with every joint and motor damping set to zero."""
    import yaml

    data = yaml.safe_load((ROBOTS / "panda.yaml").read_text(encoding="utf-8"))
    for entry in (data["defaults"], *data["joints"].values()):
        entry["link_damping"] = entry["motor_damping"] = 0.0
    return vsa_pin.VSARobot.from_dict(data, base_dir=ROBOTS)


def test_panda_hitting_a_box_never_gains_energy():
    """The Panda without joint damping falls (τ_m = 0) onto a box under its hand: H never rises, with convex hulls against a box."""
    robot = _undamped_panda()
    q0 = robot.default_pose()
    robot.environment.add(name="box", shape="box", size=[0.4, 0.4, 0.1], xyz=[0.65, 0.0, 0.30], stiffness=5e3, damping=20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(q0)
    h0 = plant.energy()
    energies = np.concatenate([[h0], _hold(plant, np.zeros(7), 0.12)])
    force, *_ = robot.contact_model().per_object(robot.configuration(plant.state.q), plant.state.dq)
    assert np.linalg.norm(force) > 1.0  # it landed on the box
    assert np.all(np.diff(energies) <= 1e-6)


@pytest.fixture
def gantry():  # type: ignore[no-untyped-def]
    """A 1 kg ball (r = 2 cm) on x and z sliders, resting on a floor of μ = 0.5: μ F_n = 4.905 N."""
    robot = vsa_pin.VSARobot.from_dict(
        {"urdf": "gantry.urdf", "defaults": {"motor_inertia": 0.1, "motor": False, "spring": {"type": "passive"}}},
        base_dir=DATA,
    )
    robot.environment.add(name="floor", shape="plane", normal=[0, 0, 1], offset=0.0, stiffness=1e4, damping=100.0, friction=0.5)
    return robot


GANTRY_SLIP = math.hypot(SLIP_VELOCITY, 0.5 * 9.81 * SLIP_TIME / 1.0)
"""v_s [m/s] of the gantry's ball on its floor: √(v₀² + (μ F_n τ / m)²) with m = 1 kg, 5.0 mm/s."""


@pytest.mark.parametrize(("share", "slides"), [(0.5, False), (1.5, True)])
def test_friction_holds_below_its_limit_and_slides_above(gantry, share, slides):
    """A push of half μ F_n creeps less than v_s atanh(0.5) t (0.82 mm in 0.3 s); one of 1.5 μ F_n slides away."""
    plant = vsa_pin.Plant(gantry, 1e-3)
    plant.reset([0.0, 0.02 - 9.81 / 1e4], theta=[0.0, 0.0])
    push = share * 0.5 * 9.81
    for _ in range(300):
        plant.step([0.0, 0.0], tau_ext=[push, 0.0])
    moved = plant.state.q[0]
    if slides:
        assert moved > 0.02
    else:
        assert 0.0 <= moved < GANTRY_SLIP * math.atanh(0.5) * 0.3 + 1e-4


def test_a_link_shape_s_mass_is_its_lightest_direction(gantry):
    """The gantry's ball moves 2 kg along x and 1 kg along z: its effective mass for the friction is the 1 kg."""
    assert gantry.contact_model().masses == pytest.approx([1.0], rel=1e-12)


def test_friction_slope_at_rest_is_bounded_by_the_mass(gantry):
    """At rest on the floor, ∂F_t/∂v_t = −μ F_n / v_s with v_s = √(v₀² + (μ F_n τ / m)²): at most m / τ = 1000 N s/m, not μ F_n / v₀ = 4905 N s/m."""
    model = gantry.contact_model()
    depth = 9.81 / 1e4
    x = np.zeros((2, 8))
    x[:, 1] = 0.02 - depth  # the ball 0.98 mm into the floor: F_n = k δ = 9.81 N
    x[:, 2] = [-1e-6, 1e-6]  # ẋ [m/s], far below v_s
    force = gantry.engine.contact_rows(model, x)[0][:, 0]
    slope = (force[1, 0] - force[0, 0]) / 2e-6
    assert force[0, 2] == pytest.approx(9.81, rel=1e-12)
    assert slope == pytest.approx(-0.5 * 9.81 / GANTRY_SLIP, rel=1e-6) and -slope < 1.0 / SLIP_TIME


def _cube(tmp_path):  # type: ignore[no-untyped-def]
    """The gantry with a 10 cm cube for its tool, in place of the ball."""
    urdf = (DATA / "gantry.urdf").read_text(encoding="utf-8").replace('<sphere radius="0.02"/>', '<box size="0.1 0.1 0.1"/>')
    (tmp_path / "cube.urdf").write_text(urdf, encoding="utf-8")
    return vsa_pin.VSARobot.from_dict(
        {"urdf": "cube.urdf", "defaults": {"motor_inertia": 0.1, "motor": False, "spring": {"type": "passive"}}}, base_dir=tmp_path
    )


@pytest.mark.parametrize(("corners", "normal"), [
    (1, (math.sin(0.2) / math.sqrt(2.0), math.sin(0.2) / math.sqrt(2.0), math.cos(0.2))),
    (2, (math.sin(0.2), 0.0, math.cos(0.2))),
    (4, (0.0, 0.0, 1.0)),
], ids=["corner", "edge", "face"])
def test_a_face_pushes_the_same_on_one_two_or_four_corners(tmp_path, corners, normal):
    """A cube 1 mm into a floor on 1, 2 or 4 corners is pushed k δ n^(2/p) (1, 1.044, 1.090 × k δ) along the normal, and stores
    ½ k d̂², d̂ = δ n^(1/p): one spring per touching pair, where each corner's own spring pushed n k δ."""
    robot, k, delta, z = _cube(tmp_path), 1e4, 1e-3, 0.3
    n = np.array(normal)
    lowest = np.array([-0.05, -0.05, z - 0.05]) if corners == 1 else np.array([-0.05, 0.0, z - 0.05])
    robot.environment.add(name="floor", shape="plane", normal=list(n), offset=float(n @ lowest) + delta, stiffness=k)
    force, _, depth, energy = robot.contact_model().per_object(robot.configuration([0.0, z]), np.zeros(2))
    touching = robot.contact_model().contacts(robot.configuration([0.0, z]), np.zeros(2))
    assert len(touching) == corners and depth[0] == pytest.approx(delta, rel=1e-9)
    assert force[0] == pytest.approx(k * delta * corners ** (2.0 / DEPTH_NORM) * n, rel=1e-9, abs=1e-12)
    assert np.linalg.norm(force[0]) <= 1.1 * k * delta
    assert energy == pytest.approx(0.5 * k * (delta * corners ** (1.0 / DEPTH_NORM)) ** 2, rel=1e-9)


def test_starting_inside_an_object_warns():
    """A reset with the bob 67.5 mm into the wall warns, naming the object, the depth and the push; one 0.5 mm in does not."""
    robot = pendulum(10.0)
    robot.environment.add(**WALL, stiffness=1e4)
    plant = vsa_pin.Plant(robot, 1e-3)
    with pytest.warns(vsa_pin.InitialContactWarning, match=re.escape(
        "the arm starts 67.5 mm inside environment object 'wall' (it pushes with 674.8 N); check the start pose and the objects' poses"
    )):
        plant.reset([0.45])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plant.reset([math.asin(0.301)])


def test_nothing_out_of_reach_is_reported(panda):
    """A sphere 3 m away: the contact arrays are zero (points NaN), and the run is bit for bit the run with no environment."""
    q0 = panda.default_pose()
    ctrl = vsa_pin.controllers.LinkSideController(panda, kp=50.0, kd=2.0, q_des=q0 + 0.1)
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(q0)
    bare = vsa_pin.simulate(plant, ctrl, 0.05, progress=False)
    panda.environment.add(name="far", shape="sphere", radius=0.2, xyz=[3.0, 0.0, 0.5], stiffness=1e4)
    try:
        plant.reset(q0)
        ctrl.reset()
        log = vsa_pin.simulate(plant, ctrl, 0.05, progress=False)
    finally:
        panda.environment.remove("far")
    assert log.contact_force.shape == (len(log.t), 1, 3) and log.meta["contact_objects"] == ["far"]
    assert not np.any(log.contact_force) and np.all(np.isnan(log.contact_point)) and not np.any(log.contact_peak)
    assert np.array_equal(log.q, bare.q) and np.array_equal(log.H, bare.H)
    assert bare.contact_force.shape == (len(bare.t), 0, 3)


@pytest.mark.skipif("native" not in available_backends(), reason="the compiled kernel is not built")
def test_backends_agree_on_a_pressing_panda():
    """The Panda pressed onto a table under (66): the compiled and Python runs agree to 1e-8 (state and contact force)."""
    logs = []
    for native in (False, True):
        robot = vsa_pin.load_robot(ROBOTS / "panda.yaml", native=native)
        q0 = robot.default_pose()
        robot.environment.add(name="table", shape="box", size=[0.6, 0.6, 0.04], xyz=[0.65, 0, 0.36], stiffness=2e4,
                              damping=50.0, friction=0.5)
        ctrl = vsa_pin.controllers.LinkSideController(robot, kp=100.0, kd=5.0, q_des=q0 + [0, 0.1, 0, 0, 0, 0, 0])
        plant = vsa_pin.Plant(robot, 1 / 3330)
        plant.reset(q0)
        logs.append(vsa_pin.simulate(plant, ctrl, 0.15, progress=False))
    py, nat = logs
    assert nat.meta["backend"] == "native" and py.meta["backend"] == "python"
    assert np.max(np.linalg.norm(py.contact_force, axis=2)) > 1.0
    assert np.allclose(py.q, nat.q, atol=1e-8, rtol=0) and np.allclose(py.contact_force, nat.contact_force, atol=1e-6, rtol=1e-8)
    assert np.allclose(py.contact_peak, nat.contact_peak, atol=1e-6, rtol=1e-8)


@pytest.mark.parametrize("integrator", ["adaptive", "fixed"])
def test_the_compiled_loop_logs_the_contact_of_its_logged_states(integrator, monkeypatch):
    """The log's contact of every cycle (force, point, depth, and the energy in H) is contact_rows of the logged state, bit for bit, across buffer moves, a push and a moved base; the compiled loop fills it itself (the recorder evaluates only the cycles run in Python)."""
    from vsa_pin.simulation import recorder

    monkeypatch.setattr(recorder, "CHUNK", 150)  # several buffer moves in the run
    robot = vsa_pin.VSARobot.from_dict({
        "urdf": "pendulum.urdf", "base": {"xyz": [0.1, 0.2, 0.6], "rpy": [0.0, 0.0, 1.0]},
        "defaults": {"motor_inertia": 0.05, "spring": {"type": "linear", "stiffness": 20.0}},
        "environment": [  # the bob 3 cm into the floor hanging down, and a block beside it
            {"name": "floor", "shape": "plane", "normal": [0, 0, 1], "offset": 0.08, "stiffness": 5e3, "damping": 20.0, "friction": 0.4},
            {"name": "block", "shape": "box", "size": [0.2, 0.2, 0.2], "xyz": [0.1, 0.2, 0.0], "rpy": [0.0, 0.0, 1.0],
             "stiffness": 5e3, "damping": 20.0},
        ],
    }, base_dir=ROBOTS)
    plant = vsa_pin.Plant(robot, 1e-3, integrator=integrator)
    plant.reset([0.6])
    ctrl = vsa_pin.controllers.LinkSideController(robot, kp=30.0, kd=1.0, q_des=[0.0])
    push = vsa_pin.Impulse(0.35, 0.4, [3.0])  # off the floor, for a while
    evaluated = []  # the rows the recorder evaluates itself
    rows_of = robot.engine.contact_rows
    monkeypatch.setattr(robot.engine, "contact_rows", lambda model, x: evaluated.append(len(x)) or rows_of(model, x))
    log = vsa_pin.simulate(plant, ctrl, 0.7, 1000.0, events=[push], log_rate=1000.0, progress=False)  # every cycle
    if robot.backend == "python":
        assert sum(evaluated) == len(log.t)
    else:  # only the cycles that ran in Python: those at the push's two edges, and the last sample
        assert 0 < sum(evaluated) <= 5
    x = np.hstack([log.q, log.dq, log.theta, log.dtheta])
    force, point, depth, energy = rows_of(robot.contact_model(), x)
    assert energy.max() > 1e-4
    robot.environment = vsa_pin.Environment([])  # H less the contact springs' energy: the plant's energy with nothing to touch
    free = vsa_pin.Plant(robot, 1e-3)
    rest = []
    for row in x:
        free.reset(row[:1], row[1:2], row[2:3], row[3:4])
        rest.append(free.energy())
    assert np.allclose(log.H - energy, rest, atol=1e-12, rtol=0)
    touching = np.linalg.norm(force, axis=2) > 0
    assert np.all((touching.sum(axis=0) > 20) & (touching.sum(axis=0) < len(log.t) - 20))  # it touches each, and leaves
    assert np.array_equal(log.contact_force, force) and np.array_equal(log.contact_depth, depth)
    assert np.array_equal(log.contact_point, point, equal_nan=True)
    assert np.array_equal(log.contact_peak, np.linalg.norm(force, axis=2))  # a sample per cycle: its own force


def _contact_torque(robot, q):  # type: ignore[no-untyped-def]
    """τ_c [N m]: the joint torques of the contact forces at q, at rest (RNEA with and without them)."""
    import pinocchio as pin

    qc, zero = robot.configuration(q), np.zeros(robot.nq)
    fext = robot.contact_model().joint_forces(qc, zero)
    if fext is None:
        return zero
    data = robot.model.createData()
    return pin.rnea(robot.model, data, qc, zero, zero) - pin.rnea(robot.model, data, qc, zero, zero, fext)


@pytest.mark.parametrize("obj", [
    {"shape": "plane", "normal": [0, 0, 1], "offset": 0.37},
    {"shape": "box", "size": [0.5, 0.6, 0.04], "xyz": [0.6, 0.0, 0.35]},
    {"shape": "box", "size": [0.2, 0.2, 0.2], "xyz": [0.72, 0.05, 0.28], "rpy": [0.3, 0.2, 0.4]},
], ids=["plane", "box-face", "box-turned"])
def test_contact_torques_are_the_potentials_gradient(obj, rng):
    """At random poses of the Panda's hand in an object, τ_c = −∂(Σ ½ k δ²)/∂q by central differences: the corner forces are a potential's."""
    robot = vsa_pin.load_robot(ROBOTS / "panda.yaml", native=False)
    robot.environment.add(name="thing", stiffness=2e4, **obj)
    model = robot.contact_model()
    q0 = robot.default_pose() + [0, 0.03, 0, 0, 0, 0, 0]
    checked = 0
    for _ in range(8):
        q = q0 + rng.normal(scale=0.01, size=7)
        if model.potential(robot.configuration(q)) < 1e-4:
            continue
        h = 1e-7
        grad = np.array([(model.potential(robot.configuration(q + h * e)) - model.potential(robot.configuration(q - h * e))) / (2 * h)
                         for e in np.eye(7)])
        tau = _contact_torque(robot, q)
        assert np.allclose(tau, -grad, rtol=1e-5, atol=1e-5 * np.abs(tau).max())
        checked += 1
    assert checked >= 4


def test_a_box_face_gives_coal_s_depth(rng):
    """The fingertips pressed into a box table's face: the deepest corner's depth is coal's penetration depth (to coal's 1e-6 m)."""
    import coal
    import pinocchio as pin

    robot = vsa_pin.load_robot(ROBOTS / "panda.yaml", native=False)
    robot.environment.add(name="table", shape="box", size=[0.5, 0.6, 0.04], xyz=[0.6, 0.0, 0.36], stiffness=2e4)
    model = robot.contact_model()
    request = coal.CollisionRequest()
    request.enable_contact = True
    checked = 0
    for _ in range(10):
        q = robot.default_pose() + [0, 0.012, 0, 0, 0, 0, 0] + rng.normal(scale=0.003, size=7)
        data = model.data
        pin.forwardKinematics(robot.model, data, robot.configuration(q))
        for g, shape in enumerate(model.links):
            if shape.kind != "box":
                continue
            touching = model._touch(data, g, 0)
            if not touching:
                continue
            placement = data.oMi[shape.joint] * shape.placement
            result = coal.CollisionResult()
            table = model._prepared[0]
            coal.collide(shape.shape, coal.Transform3s(placement.rotation, placement.translation), table.shape,
                         coal.Transform3s(table.pose.rotation, table.pose.translation), request, result)
            assert result.isCollision()
            assert max(d for d, *_ in touching) == pytest.approx(-result.getContact(0).penetration_depth, abs=1e-6)
            checked += 1
    assert checked >= 8


def test_a_scenario_brings_its_own_world():
    """A Scenario's environment replaces the spec's for its runs only: a sweep over K_P reports the wall's peak force growing
    with K_P, and the same scenario without it (on the same cached robot) touches nothing."""
    from concurrent.futures import ThreadPoolExecutor

    walled = vsa_pin.Scenario("pendulum_stiff", kp=5.0, kd=0.5, q_des=[0.5], q0=[0.0], duration=1.5, environment=[{**WALL, "stiffness": 1e4}])
    with ThreadPoolExecutor(1) as pool:
        table = vsa_pin.sweep(walled, {"kp": [5.0, 20.0]}, executor=pool, progress=False)
    assert list(table["status"]) == ["ok", "ok"] and 0 < table["peak_contact_force"][0] < table["peak_contact_force"][1]
    bare = dataclasses.replace(walled, environment=None).run()
    assert bare.contact_force.shape[1] == 0 and vsa_pin.metrics.summary(bare)["peak_contact_force"] == 0.0
    with pytest.raises(vsa_pin.ContactObjectError, match="environment object 'wall': stiffness: must be positive"):
        vsa_pin.Scenario("pendulum_stiff", environment=[{**WALL, "stiffness": -1.0}])


def test_mesh_object_is_its_convex_hull(tmp_path):
    """A box given as an STL mesh pushes the bob exactly as the box primitive does (to 1e-9 N)."""
    import trimesh

    mesh = trimesh.creation.box(extents=[0.2, 0.4, 0.4])
    mesh.export(tmp_path / "block.stl")
    forces = []
    for shape in ({"shape": "box", "size": [0.2, 0.4, 0.4]}, {"shape": "mesh", "file": "block.stl"}):
        robot = pendulum(10.0)
        robot.environment = Environment([{"name": "block", **shape, "xyz": [-0.3, 0.0, -0.5], "stiffness": 1e4}], base_dir=tmp_path)
        q = [math.asin(0.31)]  # the bob 5 mm into the block's face at x = −0.2
        force, *_ = robot.contact_model().per_object(robot.configuration(q), np.zeros(1))
        forces.append(force[0])
    assert forces[0][0] == pytest.approx(1e4 * 0.005, rel=1e-6) and np.allclose(forces[0], forces[1], atol=1e-9)


def test_base_pose_moves_the_robot_not_the_world():
    """A pendulum based 0.6 m up and turned 90° about z meets a floor at z = 0.12 as the unmoved one meets z = −0.48."""
    floor = {"name": "floor", "shape": "plane", "normal": [0, 0, 1], "stiffness": 1e4}
    moved = vsa_pin.VSARobot.from_dict({
        "urdf": "pendulum.urdf", "base": {"xyz": [0.0, 0.0, 0.6], "rpy": [0.0, 0.0, math.pi / 2]},
        "defaults": {"motor_inertia": 0.05, "spring": {"type": "linear", "stiffness": 10.0}},
        "environment": [{**floor, "offset": 0.12}],
    }, base_dir=ROBOTS)
    still = pendulum(10.0)
    still.environment.add(**floor, offset=-0.48)
    q = np.array([0.2])
    f_moved, p_moved, *_ = moved.contact_model().per_object(moved.configuration(q), np.zeros(1))
    f_still, p_still, *_ = still.contact_model().per_object(still.configuration(q), np.zeros(1))
    assert np.allclose(moved.gravity(q), still.gravity(q)) and f_still[0, 2] > 0
    assert np.allclose(f_moved, f_still) and np.allclose(p_moved[0], [0.0, p_still[0, 0], p_still[0, 2] + 0.6])


def test_spec_reads_environment_and_a_log_keeps_contact(tmp_path):
    """``environment:`` and ``base:`` load from YAML; objects come back from ``to_list``; a saved log keeps the contact arrays."""
    spec = tmp_path / "arm.yaml"
    spec.write_text(
        f"urdf: {ROBOTS / 'pendulum.urdf'}\n"
        "defaults: {motor_inertia: 0.05, spring: {type: linear, stiffness: 10.0}}\n"
        "base: {xyz: [0, 0, 0]}\n"
        "environment:\n"
        "  - {name: wall, shape: plane, normal: [2, 0, 0], offset: -0.2, stiffness: 1.0e4, damping: 20}\n"
        "  - {name: ball, shape: sphere, radius: 0.1, xyz: [1, 1, 1], stiffness: 500, friction: 0.3, color: [1, 0, 0]}\n"
        "  - {name: post, shape: capsule, radius: 0.02, length: 0.3, xyz: [0.4, 0, -0.4], rpy: [0, 1.5708, 0], stiffness: 2.0e3}\n",
        encoding="utf-8",
    )
    robot = vsa_pin.load_robot(spec)
    env = robot.environment
    assert env.names == ("wall", "ball", "post") and env["wall"].normal == (1.0, 0.0, 0.0) and env["ball"].color == (1.0, 0.0, 0.0, 1.0)
    assert [ContactObject.from_dict(d) for d in env.to_list()] == list(env)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], dq=[3.0])
    log = vsa_pin.simulate(plant, vsa_pin.controllers.LinkSideController(robot, 5.0, 0.5, [0.0]), 0.4, control_rate=1000,
                           progress=False, log_rate=250)
    kept = np.linalg.norm(log.contact_force, axis=2)
    assert log.contact_force.shape == (len(log.t), 3, 3) and kept[:, 0].max() > 1.0
    assert np.all(log.contact_peak >= kept) and np.any(log.contact_peak > kept + 1e-3)  # the peaks between kept samples
    back = vsa_pin.SimLog.load(log.save(tmp_path / "run"))
    for name in ("contact_force", "contact_point", "contact_depth", "contact_peak"):
        assert np.array_equal(getattr(back, name), getattr(log, name), equal_nan=True)
    assert back.meta["contact_objects"] == ["wall", "ball", "post"]


GOOD = {"name": "table", "shape": "box", "size": [1.0, 1.0, 0.1], "stiffness": 1e4}


def test_hunt_crossley_starts_from_zero_force():
    """With damping, the linear law steps by d δ̇ at first touch; Hunt–Crossley starts from zero (the force on a bob arriving at 3 rad/s)."""
    peaks = []
    for law in ({"stiffness": 1e4}, {"stiffness": 3e5, "law": "hunt_crossley", "exponent": 1.5}):
        robot = pendulum(10.0)
        robot.environment.add(**WALL, **law, damping=50.0)
        model = robot.contact_model()
        q = math.asin(0.3 + 2e-6)  # 1 µm into the wall, moving in at 0.5 cos q · 3 rad/s
        force, *_ = model.per_object(robot.configuration([q]), np.array([3.0]))
        peaks.append(float(np.linalg.norm(force[0])))
    assert peaks[0] == pytest.approx(50.0 * 1.5 * math.cos(math.asin(0.3)), rel=1e-3) and peaks[1] < 1e-3


@pytest.mark.skipif("native" not in available_backends(), reason="the compiled kernel is not built")
def test_backends_agree_on_every_shape(tmp_path):
    """Objects of every shape at random poses around the Panda: the kernel's contact forces are the Python reference's,
    to 1e-11 relative on planes, boxes, spheres and capsules and to 1e-3 on cylinders and meshes (coal's EPA tolerance)."""
    import pinocchio as pin
    import trimesh

    trimesh.creation.icosphere(subdivisions=2, radius=0.08).export(tmp_path / "rock.stl")
    py, nat = (vsa_pin.load_robot(ROBOTS / "panda.yaml", native=native) for native in (False, True))
    rng = np.random.default_rng(7)
    worst: dict[str, float] = {}
    touched: dict[str, int] = {}
    for _ in range(6):
        q0 = py.default_pose() + rng.normal(scale=0.3, size=7)
        data = py.model.createData()
        pin.framesForwardKinematics(py.model, data, py.configuration(q0))
        frames = [data.oMf[i].translation for i in range(len(py.model.frames))]
        near = lambda: list(frames[rng.integers(len(frames))] + rng.normal(scale=0.04, size=3))  # noqa: E731
        turn = lambda: list(rng.normal(size=3))  # noqa: E731
        objects = [
            {"name": "plane", "shape": "plane", "normal": [0, 0.3, 1], "offset": float(near()[2]), "stiffness": 1e4, "damping": 5, "friction": 0.3},
            {"name": "box", "shape": "box", "size": [0.2, 0.1, 0.3], "xyz": near(), "rpy": turn(), "stiffness": 1e4, "damping": 2, "friction": 0.4},
            {"name": "sphere", "shape": "sphere", "radius": 0.08, "xyz": near(), "stiffness": 3e4, "damping": 1, "friction": 0.2},
            {"name": "capsule", "shape": "capsule", "radius": 0.04, "length": 0.2, "xyz": near(), "rpy": turn(), "stiffness": 1e4},
            {"name": "cylinder", "shape": "cylinder", "radius": 0.05, "length": 0.3, "xyz": near(), "rpy": turn(), "stiffness": 1e4},
            {"name": "mesh", "shape": "mesh", "file": str(tmp_path / "rock.stl"), "xyz": near(), "rpy": turn(), "stiffness": 1e4},
        ]
        py.environment, nat.environment = Environment(objects), Environment(objects)
        x = np.zeros((20, 28))
        x[:, :7] = q0 + rng.normal(scale=0.02, size=(20, 7))
        x[:, 7:14] = rng.normal(size=(20, 7))
        a = py.engine.contact_rows(py.contact_model(), x)
        b = nat.engine.contact_rows(nat.contact_model(), x)
        for k, name in enumerate(py.environment.names):
            size = np.maximum(np.linalg.norm(a[0][:, k], axis=1), 1e-3)
            worst[name] = max(worst.get(name, 0.0), float(np.max(np.linalg.norm(a[0][:, k] - b[0][:, k], axis=1) / size)))
            touched[name] = touched.get(name, 0) + int(np.sum(np.linalg.norm(a[0][:, k], axis=1) > 0))
    assert all(n > 10 for n in touched.values()), touched
    assert max(worst[n] for n in ("plane", "box", "sphere", "capsule")) < 1e-11 and max(worst["cylinder"], worst["mesh"]) < 1e-3, worst


@pytest.mark.skipif("native" not in available_backends(), reason="the compiled kernel is not built")
@pytest.mark.parametrize("shape", ["plane", "box"])
def test_a_corner_a_hair_inside_is_found_by_both_backends(shape):
    """A hull corner 1e-10 m inside a plane or a small box (the kernel culls corners by bounding spheres): both backends
    find it, with the same depth and force (to 1e-5 relative: the round-off of a depth of 1e-10 m)."""
    py, nat = (vsa_pin.load_robot(ROBOTS / "panda.yaml", native=native) for native in (False, True))
    q0 = py.default_pose()
    py.environment.add(name="probe", shape="plane", normal=[0, 0, 1], offset=2.0, stiffness=1.0)
    cm = py.contact_model()
    assert cm is not None
    points = [c for c in cm.contacts(py.configuration(q0), np.zeros(7)) if cm.links[c.link].kind == "convex"]
    if shape == "plane":  # under the arm's lowest point: only it inside
        lowest = min(c.point[2] for c in cm.contacts(py.configuration(q0), np.zeros(7)))
        obj = {"shape": "plane", "normal": [0, 0, 1], "offset": float(lowest) + 1e-10}
    else:  # a 1 cm cube under the lowest hull corner
        p = min(points, key=lambda c: c.point[2]).point
        obj = {"shape": "box", "size": [0.01, 0.01, 0.01], "xyz": [float(p[0]), float(p[1]), float(p[2]) + 1e-10 - 0.005]}
    for robot in (py, nat):
        robot.environment = Environment([{"name": "it", "stiffness": 1e4, "damping": 5.0, "friction": 0.3, **obj}])
    x = np.concatenate([q0, np.zeros(7), q0, np.zeros(7)])[None, :]
    a, b = py.engine.contact_rows(py.contact_model(), x), nat.engine.contact_rows(nat.contact_model(), x)
    assert 0.5e-10 < a[2][0, 0] < 1.5e-10 and b[2][0, 0] == pytest.approx(a[2][0, 0], rel=1e-5)
    assert np.allclose(a[0], b[0], rtol=1e-5, atol=1e-5 * np.abs(a[0]).max()) and np.abs(b[0]).max() > 0


def test_a_new_environment_is_never_taken_for_an_old_one():
    """Replacing the environment (even by one that reuses a freed one's id) gives the new objects; the fixed base's shapes never touch."""
    robot = vsa_pin.load_robot(ROBOTS / "panda.yaml")
    wall = {"name": "wall", "shape": "plane", "normal": [0, 0, 1], "offset": 0.001, "stiffness": 1e4}
    robot.environment = Environment([wall])
    assert robot.contact_model().names == ("wall",)
    for _ in range(20):
        robot.environment = Environment()
        robot.environment = Environment([{**wall, "name": "ball"}])
        assert robot.contact_model().names == ("ball",)
    assert all(shape.joint > 0 for shape in robot.contact_model().links)
    force, *_ = robot.contact_model().per_object(robot.configuration(robot.default_pose()), np.zeros(7))
    assert not np.any(force)  # the floor at z = 1 mm cuts the base link only: it cannot push anything


@pytest.mark.parametrize(("change", "message"), [
    ({"stiffness": -1.0}, "environment object 'table': stiffness: must be positive [N/m] (got -1)"),
    ({"stiffness": 0}, "environment object 'table': stiffness: must be positive [N/m] (got 0)"),
    ({"friction": -0.1}, "environment object 'table': friction: must be a non-negative Coulomb coefficient (got -0.1)"),
    ({"damping": -2.0}, "environment object 'table': damping: must be non-negative [N s/m] (got -2)"),
    ({"shape": "cone"}, "environment object 'table': shape: unknown shape 'cone'; shapes are: box, capsule, cylinder, mesh, plane, sphere"),
    ({"size": [1.0, 0.0, 1.0]}, "environment object 'table': size: must be positive edge lengths [m] (got [1.0, 0.0, 1.0])"),
    ({"radius": 0.1}, "environment object 'table': radius: is not a key of a box; its keys are: size"),
    ({"shape": "plane", "size": None, "normal": [0, 0, 1], "offset": 0.0, "xyz": [0, 0, 1]},
     "environment object 'table': xyz: a plane has no pose: its 'normal' and 'offset' place it"),
    ({"shape": "sphere", "size": None}, "environment object 'table': radius: a sphere needs 'radius'"),
    ({"mass": 3.0}, "environment object 'table': unknown key 'mass'; keys are: color, damping, exponent, file, friction, law, length, "
                    "name, normal, offset, radius, rpy, scale, shape, size, stiffness, xyz"),
    ({"law": "hertz"}, "environment object 'table': law: unknown law 'hertz'; laws are: hunt_crossley, linear"),
    ({"name": None}, "needs 'name': a name of its own"),
    ({"shape": None}, "environment object 'table': shape: needs 'shape': a shape: one of box, capsule, cylinder, mesh, plane, sphere"),
    ({"color": "red"}, "environment object 'table': color: must be RGB or RGBA in [0, 1] (got 'red')"),
    ({"color": [1, 2, 0]}, "environment object 'table': color: must be RGB or RGBA in [0, 1] (got [1, 2, 0])"),
    ({"law": "hunt_crossley", "exponent": 0.5}, "environment object 'table': exponent: must be at least 1 (got 0.5)"),
])
def test_bad_objects_are_refused(change, message):
    """Each broken rule of an object is a ContactObjectError naming the object, the key and the rule."""
    data = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(message) + "$"):
        Environment([data])


def test_bad_environment_in_a_spec_names_the_file(tmp_path):
    """A missing mesh file and a duplicate name are refused with the spec file, the object and the rule."""
    spec = tmp_path / "arm.yaml"
    spec.write_text(
        f"urdf: {ROBOTS / 'pendulum.urdf'}\ndefaults: {{motor_inertia: 0.05, spring: {{type: linear, stiffness: 10.0}}}}\n"
        "environment:\n  - {name: rock, shape: mesh, file: rock.stl, stiffness: 1.0e4}\n",
        encoding="utf-8",
    )
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(
        f"{spec}: environment object 'rock': file: mesh file 'rock.stl' not found (looked for {tmp_path / 'rock.stl'})"
    ) + "$"):
        vsa_pin.load_robot(spec)
    (tmp_path / "rock.stl").write_text("not a mesh", encoding="utf-8")
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(
        f"{spec}: environment object 'rock': file: cannot read mesh file '{tmp_path / 'rock.stl'}' as a mesh (no vertices in it)"
    ) + "$"):
        vsa_pin.load_robot(spec)
    env = Environment([GOOD])
    with pytest.raises(vsa_pin.ContactObjectError, match="^environment object 'table': name: is given twice; each object needs a name of its own$"):
        env.add(GOOD)
    with pytest.raises(vsa_pin.UnknownNameError, match="^unknown environment object 'chair'; environment objects are: table$"):
        env.remove("chair")


@pytest.mark.parametrize(("given", "unit"), [
    ([1e200, 0.0, 0.0], (1.0, 0.0, 0.0)),
    ([1e300, 1e300, 0.0], (math.sqrt(0.5), math.sqrt(0.5), 0.0)),
    ([5e-324, 0.0, 0.0], (1.0, 0.0, 0.0)),
    ([0.0, 3e-200, 4e-200], (0.0, 0.6, 0.8)),
], ids=["1e200", "1e300-pair", "subnormal", "tiny"])
def test_plane_normals_of_any_size_keep_their_direction(given, unit):
    """A normal whose norm overflows or underflows is the unit vector along it; such a wall pushes the bob as [1, 0, 0] does."""
    wall = ContactObject.from_dict({**WALL, "normal": given, "stiffness": 1e4})
    assert wall.normal == pytest.approx(unit, rel=1e-15, abs=0.0)
    if unit == (1.0, 0.0, 0.0):
        forces = []
        for normal in (given, [1.0, 0.0, 0.0]):
            robot = pendulum(10.0)
            robot.environment.add(**{**WALL, "normal": normal}, stiffness=1e4)
            forces.append(robot.contact_model().per_object(robot.configuration([math.asin(0.31)]), np.zeros(1))[0][0])
        assert forces[0][0] == pytest.approx(1e4 * 0.005, rel=1e-6) and np.array_equal(forces[0], forces[1])


@pytest.mark.parametrize(("change", "message"), [
    ({"shape": "plane", "size": None, "normal": [0, 0, 0], "offset": 0.0}, "normal: must not be zero (got [0, 0, 0])"),
    ({"shape": "plane", "size": None, "normal": [math.inf, 0, 0], "offset": 0.0}, "normal: must be finite (got inf)"),
    ({"shape": "plane", "size": None, "normal": [0, 0, 1], "offset": -1e9}, "offset: must be within ±1e6 m (got -1e+09)"),
    ({"size": [1e300] * 3}, "size: must be within [1e-6, 1e6] m (got 1e+300)"),
    ({"size": [1.0, 1e-7, 1.0]}, "size: must be within [1e-6, 1e6] m (got 1e-07)"),
    ({"xyz": [0.0, 0.0, 1e7]}, "xyz: must be within ±1e6 m (got 1e+07)"),
    ({"shape": "sphere", "size": None, "radius": 2e6}, "radius: must be within [1e-6, 1e6] m (got 2e+06)"),
    ({"shape": "capsule", "size": None, "radius": 0.1, "length": 1e80}, "length: must be within [1e-6, 1e6] m (got 1e+80)"),
], ids=["zero-normal", "inf-normal", "far-plane", "huge-box", "thin-box", "far-box", "huge-sphere", "long-capsule"])
def test_absurd_geometry_is_refused(change, message):
    """Zero or non-finite normals, and sizes, positions and offsets beyond SIZE_RANGE: a ContactObjectError naming the object, the field and the limit."""
    data = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(f"environment object 'table': {message}") + "$"):
        Environment([data])


def test_a_box_at_the_size_limit_still_works():
    """A box of 1e6 m edges (the largest allowed) under the bob 2 mm deep pushes k δ = 20 N up, and its spring stores ½ k δ²."""
    robot = pendulum(10.0)
    robot.environment.add(name="ground", shape="box", size=[1e6] * 3, xyz=[0.0, 0.0, -5e5 - 0.55 + 0.002], stiffness=1e4)
    force, _, depth, energy = robot.contact_model().per_object(robot.configuration([0.0]), np.zeros(1))
    assert force[0] == pytest.approx([0.0, 0.0, 20.0], abs=1e-6) and energy == pytest.approx(0.5 * 1e4 * depth[0] ** 2, rel=1e-9)


def test_absurd_mesh_scales_are_refused_not_crashed_on(tmp_path, backend):
    """Meshes scaled past 1e6 m (1e80 crashed the process building the hull), in the environment or the URDF, are refused in a child process that then runs a mesh at the limit."""
    import subprocess
    import sys

    import trimesh

    trimesh.creation.icosphere(subdivisions=1, radius=0.05).export(tmp_path / "rock.stl")
    trimesh.creation.icosphere(subdivisions=1, radius=1e30).export(tmp_path / "planet.stl")  # STL: float32
    urdf = (ROBOTS / "pendulum.urdf").read_text()
    start, end = urdf.index("<collision>"), urdf.index("</collision>") + len("</collision>")
    huge = f'<collision><geometry><mesh filename="{tmp_path / "rock.stl"}" scale="1e80 1e80 1e80"/></geometry></collision>'
    (tmp_path / "huge.urdf").write_text(urdf[:start] + huge + urdf[end:])
    code = f"""
import vsa_pin
from vsa_pin.backends import set_default_backend
set_default_backend({backend!r})
robot = vsa_pin.VSARobot.from_dict({{"urdf": "pendulum.urdf", "defaults": {{"motor_inertia": 0.05, "spring": {{"type": "linear", "stiffness": 10.0}}}}}},
                                   base_dir={str(ROBOTS)!r})
for file, scale in (("rock.stl", 1e80), ("planet.stl", 1.0)):
    try:
        robot.environment = vsa_pin.Environment([{{"name": "rock", "shape": "mesh", "file": file, "scale": scale, "stiffness": 1e4}}],
                                                base_dir={str(tmp_path)!r})
        robot.contact_model()
    except vsa_pin.ContactObjectError as e:
        print(e)
robot.environment = vsa_pin.Environment([{{"name": "rock", "shape": "mesh", "file": "rock.stl", "scale": 1e6, "xyz": [0, 0, -5e4], "stiffness": 1e4}}],
                                        base_dir={str(tmp_path)!r})
print(robot.contact_model().names, robot.backend)
arm = vsa_pin.VSARobot.from_dict({{"urdf": "huge.urdf", "defaults": {{"motor_inertia": 0.05, "spring": {{"type": "linear", "stiffness": 10.0}}}}}},
                                 base_dir={str(tmp_path)!r})
arm.environment.add(name="floor", shape="plane", normal=[0, 0, 1], offset=-2.0, stiffness=1e4)
try:
    arm.contact_model()
except vsa_pin.VsaPinError as e:
    print(e)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "environment object 'rock': scale: must be factors within [1e-6, 1e6] (got [1e+80, 1e+80, 1e+80])"
    assert lines[1] == (f"environment object 'rock': scale: mesh file '{tmp_path / 'planet.stl'}' scaled by [1.0, 1.0, 1.0] reaches 1e+30 m "
                        "from its origin; a mesh must lie within 1e6 m of it")
    assert lines[2] == f"('rock',) {backend}"
    assert lines[3] == ("collision geometry 'rod_0' of the arm reaches 5e+78 m from its frame; a link's collision shapes must lie within "
                        "1e6 m of it (a mesh scale or unit mistake in the URDF?)")


def test_the_environment_refuses_what_it_cannot_hold():
    """An index past the objects, a None or a single mapping for robot.environment: a ContactObjectError saying what would do."""
    robot = pendulum(10.0)
    robot.environment = Environment([GOOD, {**WALL, "stiffness": 1e4}])
    assert robot.environment[1].name == "wall" and robot.environment[-2].name == "table"
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(
        "no environment object at index 5; the environment holds 2 (table, wall): indices -2 to 1"
    ) + "$"):
        robot.environment[5]
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(
        "robot.environment must be an Environment or a list of objects (got None); "
        "for no objects assign Environment() or call robot.environment.clear()"
    ) + "$"):
        robot.environment = None  # type: ignore[assignment]
    with pytest.raises(vsa_pin.ContactObjectError, match="^" + re.escape(
        "an environment is a list of objects (ContactObjects or their mappings) (got dict); for no objects give an empty list"
    ) + "$"):
        robot.environment = GOOD  # type: ignore[assignment]
    assert robot.environment.names == ("table", "wall")  # a refused assignment leaves the world as it was


def test_the_simulate_report_names_only_objects_that_touched(tmp_path, capsys, backend):
    """`vsa-pin simulate` on a pendulum that presses a wall, with a floor 2 m below it: the contact line names the wall with its peak, not the floor."""
    from vsa_pin.cli import main

    spec = tmp_path / "arm.yaml"
    spec.write_text(
        f"urdf: {ROBOTS / 'pendulum.urdf'}\n"
        "defaults: {motor_inertia: 0.05, link_damping: 0.2, spring: {type: linear, stiffness: 10.0}}\n"
        "environment:\n"
        "  - {name: wall, shape: plane, normal: [1, 0, 0], offset: -0.2, stiffness: 1.0e4, damping: 20}\n"
        "  - {name: floor, shape: plane, normal: [0, 0, 1], offset: -2.0, stiffness: 1.0e4}\n",
        encoding="utf-8",
    )
    args = ["--no-view", "--duration", "0.2", "--q0", "0.29", "--q-des", "0.5", "--kp", "20", "--control-rate", "500"]
    assert main(["simulate", str(spec), *args]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if "peak contact force" in x]
    assert len(line) == 1 and "floor" not in line[0]
    total, wall = (float(v) for v in re.fullmatch(r"  peak contact force (\S+) N \(wall (\S+) N\)", line[0]).groups())  # type: ignore[union-attr]
    assert total == wall > 1.0
