"""The equilibrium q̄(θ) of (61), its Jacobian (25), and the conditions (7), (8)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.optimize import brentq

import vsa_pin
from vsa_pin import ConvergenceError, qbar_jacobian, solve_qbar

from .helpers import MGL, pendulum, random_configurations

pytestmark = pytest.mark.usefixtures("backend")  # each test runs on both backends


@pytest.mark.parametrize("method", ["newton", "fixed_point"])
def test_pendulum_qbar_matches_scalar_root(method):
    """For k > mgl, q̄(θ) is the unique root of k(θ − q) = mgl sin q, found by bracketing."""
    k = 2.5 * MGL
    r = pendulum(k)
    for theta in np.linspace(-3.0, 3.0, 13):
        exact = brentq(lambda q: k * (theta - q) - MGL * np.sin(q), theta - 2.0, theta + 2.0, xtol=1e-15)
        res = solve_qbar(r, [theta], method=method, tol=1e-12)
        assert res.converged and res.residual <= 1e-12
        assert res.q[0] == pytest.approx(exact, abs=1e-11)


def test_pendulum_conditions():
    """check_conditions passes for k > mgl and fails for k < mgl with a message naming the joint."""
    stiff = pendulum(1.2 * MGL).check_conditions()
    assert stiff.ok and stiff.alpha1 == pytest.approx(1.2 * MGL - MGL, rel=1e-6)
    soft = pendulum(0.6 * MGL).check_conditions()
    assert not soft.ok and not soft.condition7
    assert soft.alpha1 == pytest.approx(0.6 * MGL - MGL, rel=1e-6)
    assert soft.messages()[0] == (
        "hinge: minimum stiffness 2.943 N m/rad is below the gravity stiffness 4.905 N m/rad"
    )
    assert "FAIL" in str(soft) and "none, (7) or (8) fails" in str(soft)


def test_panda_conditions_hold(panda, panda_mixed):
    """The shipped Panda spec and the mixed-spring Panda satisfy (7) and (8)."""
    for r in (panda, panda_mixed):
        rep = r.check_conditions()
        assert rep.ok, str(rep)
        assert rep.alpha2 >= rep.alpha3 > 0 and rep.alpha1 > 0
        assert rep.gain_bound == pytest.approx(rep.alpha3**2 / rep.alpha1 - rep.alpha4)


def test_coupled_failure_is_explained():
    """A Panda whose springs hold each joint alone but not the coupled arm reports the weak mode."""
    spec = {
        "urdf": "example-robot-data:panda",
        "locked_joints": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        "defaults": {"motor_inertia": 0.5, "spring": {"type": "linear", "stiffness": 58.0}},
    }
    rep = vsa_pin.VSARobot.from_dict(spec).check_conditions()
    assert all(j.ok for j in rep.joints) and not rep.ok
    assert rep.messages()[0].startswith("coupled gravity stiffness beats the springs at q = [")


@pytest.mark.parametrize("name", ["panda", "panda_mixed"])
def test_newton_and_contraction_agree(name, request, rng):
    """Newton and the contraction (48) give the same q̄ to 1e-9 rad, each with residual ≤ tol."""
    r = request.getfixturevalue(name)
    for q in random_configurations(r, 5, rng, margin=0.2):
        theta = r.motor_position_for(q) + rng.uniform(-0.02, 0.02, r.nq)
        a = solve_qbar(r, theta, method="newton")
        b = solve_qbar(r, theta, method="fixed_point")
        assert a.residual <= 1e-10 and b.residual <= 1e-10
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
        g = r.gravity(a.q)
        assert np.max(np.abs(r.spring_torque(theta - a.q) - g)) == pytest.approx(a.residual, abs=1e-13)


def test_motor_position_is_inverse_of_qbar(panda_mixed, rng):
    """q̄(θ(q)) = q for θ from motor_position_for."""
    for q in random_configurations(panda_mixed, 5, rng):
        res = solve_qbar(panda_mixed, panda_mixed.motor_position_for(q))
        np.testing.assert_allclose(res.q, q, atol=1e-10)


@pytest.mark.parametrize("name", ["panda", "panda_mixed"])
def test_qbar_jacobian_is_finite_difference(name, request, rng):
    """J_q̄ of (25) equals central finite differences of q̄(θ)."""
    r = request.getfixturevalue(name)
    q = random_configurations(r, 1, rng, margin=0.2)[0]
    theta = r.motor_position_for(q)
    J = qbar_jacobian(r, theta, q)
    h = 1e-6
    fd = np.column_stack(
        [
            (solve_qbar(r, theta + h * e, q, tol=1e-12).q - solve_qbar(r, theta - h * e, q, tol=1e-12).q) / (2 * h)
            for e in np.eye(r.nq)
        ]
    )
    np.testing.assert_allclose(J, fd, atol=1e-6)


def test_newton_converges_from_far_starts(panda_mixed, rng):
    """The globalised Newton method reaches q̄ from starts 1.5 rad away on every joint."""
    r = panda_mixed
    q = random_configurations(r, 1, rng, margin=0.3)[0]
    theta = r.motor_position_for(q)
    for _ in range(5):
        q0 = theta + rng.choice([-1.5, 1.5], r.nq)
        res = solve_qbar(r, theta, q0=q0)
        np.testing.assert_allclose(res.q, q, atol=1e-9)


def test_warm_start_needs_few_iterations(panda, rng):
    """Warm-started along a 3.33 kHz trajectory, Newton needs at most 3 iterations per solve (quadratic convergence)."""
    q0 = random_configurations(panda, 1, rng, margin=0.3)[0]
    t = np.arange(0, 0.3, 1 / 3330)
    qs = q0 + 0.3 * np.sin(2 * np.pi * 1.0 * t)[:, None]
    prev = qs[0]
    iters = []
    for q in qs:
        res = solve_qbar(panda, panda.motor_position_for(q), q0=prev)
        prev = res.q
        iters.append(res.iterations)
        np.testing.assert_allclose(res.q, q, atol=1e-9)
    assert max(iters) <= 3


def test_unconverged_result_is_never_silent(panda, rng):
    """Too few iterations raise ConvergenceError; with raise_on_failure=False, converged is False."""
    q = random_configurations(panda, 1, rng)[0]
    theta = panda.motor_position_for(q)
    with pytest.raises(ConvergenceError) as info:
        solve_qbar(panda, theta, method="fixed_point", max_iter=3)
    assert info.value.result.converged is False
    res = solve_qbar(panda, theta, method="fixed_point", max_iter=3, raise_on_failure=False)
    assert not res.converged and res.iterations == 3 and res.residual > 1e-10


def test_unknown_method(panda):
    """An unknown method is refused, listing the methods."""
    with pytest.raises(vsa_pin.VsaPinError, match="unknown method 'broyden'; methods are: fixed_point, newton"):
        solve_qbar(panda, np.zeros(7), method="broyden")


def test_condition_report_units_follow_the_joints():
    """The report gives N m/rad for revolute arms and says which unit applies where an arm mixes prismatic and revolute joints."""
    from .helpers import DATA

    mixed = vsa_pin.VSARobot.from_dict(
        {"urdf": "slider.urdf", "defaults": {"motor_inertia": 0.2, "spring": {"type": "linear", "stiffness": 400.0}}}, base_dir=DATA
    ).check_conditions(samples=32)
    assert mixed.unit == "SI" and "  units: N m/rad on revolute joints, N/m on prismatic ones" in str(mixed)
    assert " N m/rad  (7)" not in str(mixed)
    assert pendulum(20.0).check_conditions(samples=32).unit == "N m/rad"


STIFF_PANDA = {
    "urdf": "example-robot-data:panda",
    "locked_joints": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    "defaults": {"motor_inertia": 0.5, "link_damping": 0.2, "max_deflection": 0.2, "spring": {"type": "linear", "stiffness": 1e7}},
}


def test_stiff_springs_converge():
    """With 1e7 N m/rad springs q̄ converges (rtol covers round-off) and equals the pose to 1e-12 rad; a closed loop runs."""
    r = vsa_pin.VSARobot.from_dict(STIFF_PANDA)
    q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    res = vsa_pin.solve_qbar(r, r.motor_position_for(q), q0=q + 0.01)
    assert res.converged and res.residual <= res.threshold and np.max(np.abs(res.q - q)) < 1e-12
    plant = vsa_pin.Plant(r, 1 / 3330, "fixed")
    plant.reset(q)
    log = vsa_pin.simulate(plant, vsa_pin.controllers.LinkSideController(r, 20.0, 2.0, q), 0.05,
                           events=[vsa_pin.Impulse(0.01, 0.02, np.full(7, 3.0))], progress=False)
    assert log.meta["stopped"] is None and np.isfinite(log.qbar).all()


def test_stiff_springs_without_rtol_suggest_a_remedy_that_works():
    """rtol = 0 on 1e7 N m/rad springs fails at round-off; the message's suggested rtol then converges."""
    import re

    r = vsa_pin.VSARobot.from_dict(STIFF_PANDA)
    q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    theta = r.motor_position_for(q)
    with pytest.raises(vsa_pin.ConvergenceError, match=r"round-off leaves up to .* N m with springs this stiff: pass rtol=") as e:
        vsa_pin.solve_qbar(r, theta, q0=theta + 0.01, rtol=0.0)
    suggested = float(re.search(r"pass rtol=([0-9.e+-]+)", str(e.value)).group(1))
    assert vsa_pin.solve_qbar(r, theta, q0=theta + 0.01, rtol=suggested).converged


@pytest.mark.parametrize(("kw", "message"), [
    ({"tol": 0.0}, "tol must be a number > 0 N m (got 0.0)"),
    ({"tol": -1e-9}, "tol must be a number > 0 N m (got -1e-09)"),
    ({"max_iter": 0}, "max_iter must be a whole number ≥ 1 or None (got 0)"),
    ({"rtol": -1.0}, "rtol must be a number ≥ 0 (got -1.0)"),
])
def test_bad_tolerances_are_refused(panda, kw, message):
    """solve_qbar refuses tol ≤ 0, rtol < 0 and max_iter ≤ 0."""
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(message)):
        vsa_pin.solve_qbar(panda, np.zeros(7), **kw)
