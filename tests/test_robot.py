"""Rigid-body terms of VSARobot cross-checked against other Pinocchio algorithms and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vsa_pin

from .helpers import DATA, random_configurations

SEA = {"motor_inertia": 0.2, "spring": {"type": "linear", "stiffness": 400.0}}


@pytest.fixture(scope="module", params=["panda", "kinova", "slider"])
def robot(request):
    """A Panda (revolute), a Kinova (continuous joints) and a prismatic + revolute chain."""
    if request.param == "panda":
        return vsa_pin.load_robot(DATA.parent.parent / "robots" / "panda.yaml")
    if request.param == "kinova":
        return vsa_pin.VSARobot.from_dict({"urdf": "example-robot-data:kinova", "defaults": SEA})
    return vsa_pin.VSARobot.from_dict({"urdf": "slider.urdf", "defaults": SEA}, base_dir=DATA)


def test_joint_kinds():
    """Continuous joints are angles (nq = nv) while Pinocchio stores them as cos/sin pairs."""
    r = vsa_pin.VSARobot.from_dict({"urdf": "example-robot-data:kinova", "defaults": SEA})
    assert r.nq == 6 and r.model.nq == 9
    assert r.joint_kinds == ("continuous", "revolute", "revolute", "continuous", "revolute", "continuous")
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(r.gravity(q + 2 * np.pi * np.array([1, 0, 0, -1, 0, 2])), r.gravity(q), atol=1e-10)


def test_locked_joints_are_removed(panda):
    """The Panda fingers, locked in the spec, are not joints of the model."""
    assert panda.nq == 7 and panda.model.nv == 7
    assert "panda_finger_joint1" not in panda.joint_names


def test_gravity_equals_rnea_at_rest(robot, rng):
    """g(q) equals RNEA with zero velocity and acceleration."""
    for q in random_configurations(robot, 5, rng):
        qp = robot.configuration(q)
        z = np.zeros(robot.nq)
        np.testing.assert_allclose(robot.gravity(q), pin.rnea(robot.model, robot.data, qp, z, z), atol=1e-12)


def test_mass_matrix_columns_equal_rnea(robot, rng):
    """M(q) is symmetric positive definite and M e_i = RNEA(q, 0, e_i) − g(q)."""
    q = random_configurations(robot, 1, rng)[0]
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    qp, z, g = robot.configuration(q), np.zeros(robot.nq), robot.gravity(q)
    for i in range(robot.nq):
        e = np.eye(robot.nq)[i]
        np.testing.assert_allclose(M[:, i], pin.rnea(robot.model, robot.data, qp, z, e) - g, atol=1e-10)


def test_nonlinear_effects_and_aba_agree(robot, rng):
    """C q̇ + g from nonlinear_effects equals RNEA(q, q̇, 0), and ABA solves M q̈ = τ − C q̇ − g."""
    q = random_configurations(robot, 1, rng)[0]
    dq, tau = rng.normal(size=robot.nq), rng.normal(size=robot.nq)
    qp = robot.configuration(q)
    h = robot.nonlinear_effects(q, dq)
    np.testing.assert_allclose(h, pin.rnea(robot.model, robot.data, qp, dq, np.zeros(robot.nq)), atol=1e-10)
    ddq = robot.link_acceleration(q, dq, tau)
    np.testing.assert_allclose(ddq, np.linalg.solve(robot.mass_matrix(q), tau - h), rtol=1e-8, atol=1e-8)


def test_gravity_jacobian_is_finite_difference_of_gravity(robot, rng):
    """∂g/∂q equals central finite differences of g(q) at seeded random configurations."""
    h = 1e-6
    for q in random_configurations(robot, 3, rng):
        fd = np.column_stack(
            [(robot.gravity(q + h * e) - robot.gravity(q - h * e)) / (2 * h) for e in np.eye(robot.nq)]
        )
        np.testing.assert_allclose(robot.gravity_jacobian(q), fd, atol=1e-5)


def test_gravity_is_gradient_of_gravity_potential(robot, rng):
    """g(q) = ∂V_g/∂q by central finite differences of gravity_potential."""
    h = 1e-6
    q = random_configurations(robot, 1, rng)[0]
    fd = [(robot.gravity_potential(q + h * e) - robot.gravity_potential(q - h * e)) / (2 * h) for e in np.eye(robot.nq)]
    np.testing.assert_allclose(robot.gravity(q), fd, atol=1e-6)


def test_motor_position_holds_the_links(robot, rng):
    """θ from motor_position_for(q) satisfies ψ(θ − q, σ) = g(q) (61)."""
    for q in random_configurations(robot, 3, rng):
        theta = robot.motor_position_for(q)
        np.testing.assert_allclose(robot.spring_torque(theta - q), robot.gravity(q), atol=1e-10)


def test_potential_energy_gradient(panda_mixed, rng):
    """U(θ, q) of (59) has ∂U/∂q = g(q) − ψ(θ − q) and ∂U/∂θ = ψ(θ − q) (60), (61)."""
    r = panda_mixed
    q = random_configurations(r, 1, rng)[0]
    theta = q + rng.uniform(-0.1, 0.1, r.nq)
    h = 1e-6
    E = np.eye(r.nq)
    dUdq = [(r.potential_energy(q + h * e, theta) - r.potential_energy(q - h * e, theta)) / (2 * h) for e in E]
    dUdth = [(r.potential_energy(q, theta + h * e) - r.potential_energy(q, theta - h * e)) / (2 * h) for e in E]
    tau = r.spring_torque(theta - q)
    np.testing.assert_allclose(dUdq, r.gravity(q) - tau, atol=1e-5)
    np.testing.assert_allclose(dUdth, tau, atol=1e-5)


def test_motor_positions_for_many_rows_equal_one_by_one(panda_mixed, rng):
    """motor_position_for on a (samples, n) array equals the row-by-row results (every spring type)."""
    Q = random_configurations(panda_mixed, 6, rng, margin=0.3)
    rows = panda_mixed.motor_position_for(Q)
    assert rows.shape == Q.shape
    assert np.allclose(rows, [panda_mixed.motor_position_for(q) for q in Q], rtol=0, atol=1e-12)
