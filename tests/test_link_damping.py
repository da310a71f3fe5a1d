"""LinkSideDamping: link damping that keeps the statics, settles the low-gain response fast, and keeps a storage function."""

from __future__ import annotations

import functools
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin import energy
from vsa_pin.backends import default_backend
from vsa_pin.plant import State

from .conftest import HAVE_KERNEL
from .helpers import ROBOTS

pytestmark = pytest.mark.usefixtures("backend")

Q_DES = np.array([2.8, -0.3])  # Fig. 6's pose
PUSH = vsa_pin.Impulse(0.5, 0.55, [8.0, 3.0])
D_L = 10.0  # [N m s/rad]


def _run(damped: bool, duration: float, kd: float = 3.0, native: bool | None = None) -> vsa_pin.SimLog:
    """Fig. 6(b) at its low gain (K_P = 20 N m/rad, K_D = 3 N m s/rad): (66) in the torque loop (56) with B_θ = B/3, or damped with B_η = B/3."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml", native=native)
    b = np.asarray(robot.motor_inertia)
    inner = C.LinkSideController(robot, 20.0, kd, Q_DES)
    ctrl = C.LinkSideDamping(inner, D_L, motor_inertia=b / 3) if damped else C.TorqueFeedback(inner, b / 3)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q_DES)
    return vsa_pin.simulate(plant, ctrl, duration, events=[PUSH], progress=False, log_rate=None)


@functools.lru_cache(maxsize=None)
def _first_second(damped: bool, kd: float, native: bool) -> vsa_pin.SimLog:
    """The first second of :func:`_run`, the push included, on one backend (kept: tests compare it)."""
    return _run(damped, 1.0, kd, native)


def _python_twin(kd: float) -> bool:
    """Where the compiled kernel runs, the pure-Python backend's long runs are replaced by their twin: its first second,
    plain and damped, equals the compiled backend's (1e-9; they agree to 1e-14), so the compiled runs' properties are its own.
    True when the twin stood in (the caller stops); False on the compiled backend, or where only pure Python runs."""
    if default_backend() != "python" or not HAVE_KERNEL:
        return False
    for damped in (False, True):
        python, compiled = _first_second(damped, kd, False), _first_second(damped, kd, True)
        for name in ("q", "dq", "theta", "dtheta"):
            assert np.allclose(getattr(python, name), getattr(compiled, name), rtol=0.0, atol=1e-9), (damped, name)
    return True


def _settling(log: vsa_pin.SimLog) -> float:
    """Time [s] after the push until |q − q_d| stays within 2 % of its peak."""
    err = np.max(np.abs(log.q - Q_DES), axis=1)
    peak = err[log.t > PUSH.t1].max()
    return float(log.t[err > 0.02 * peak][-1] - PUSH.t1)


@pytest.mark.parametrize(("kd", "periods"), [(3.0, 5), (1.0, 10)])
def test_settles_within_two_periods_with_the_same_rest(kd, periods):
    """Plain (66) swings at 0.42 Hz for more than 5 periods (K_D = 3 N m s/rad, Fig. 6's) or 10 (K_D = 1); damped it settles
    within 2, at the same pose (1e-5 rad; the plain arm swings about it)."""
    if _python_twin(kd):
        return
    plain, damped = _run(False, 8.0 + 3.0 * periods, kd), _run(True, 8.0, kd)
    e = plain.q[:, 0] - Q_DES[0]
    after = plain.t > PUSH.t1 + 0.1
    crossings = plain.t[after][1:][np.diff(np.sign(e[after])) != 0]
    period = 2.0 * float(np.median(np.diff(crossings)))
    assert 2.0 < period < 2.8
    assert _settling(plain) > periods * period and _settling(damped) < 2 * period
    swing = plain.q[plain.t > plain.t[-1] - 2 * period].mean(axis=0)  # the plain arm still swings: about where
    assert np.allclose(damped.q[-1], Q_DES, atol=1e-5) and np.allclose(swing, Q_DES, atol=2e-4)


def test_storage_function_never_rises_after_the_push():
    """V(q, q̇, η, η̇) = H with the virtual motor η and B_η, plus (66)'s V_C(η), never rises once the push is over."""
    if _python_twin(3.0):
        return
    log = _run(True, 3.0)
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    bank, data = robot.spring_bank(), robot.model.createData()
    b_eta = np.asarray(robot.motor_inertia) / 3
    values = []
    for i in range(int(np.searchsorted(log.t, PUSH.t1)) + 1, len(log.t), 7):
        q, dq, th, dth = log.q[i], log.dq[i], log.theta[i], log.dtheta[i]
        tau, k = bank.torque(th - q), bank.stiffness(th - q)
        ddq = pin.aba(robot.model, data, robot.configuration(q), dq, tau - np.asarray(robot.link_damping) * dq)
        phi_e = robot.deflection_for(tau + D_L * dq)
        eta, deta = q + phi_e, dq + (k * (dth - dq) + D_L * ddq) / bank.stiffness(phi_e)
        h = energy.plant_energy(robot, State(0.0, q, dq, eta, deta), b_eta)
        values.append(float(h + energy.link_side_shaping(robot, eta, log.qbar[i], 20.0 * np.eye(2), Q_DES)[0]))
    v = np.array(values)
    assert v[-1] < 1e-3 * v[0] and np.max(np.diff(v)) <= 1e-9 * v[0]


def test_damping_must_be_positive_semidefinite():
    """A negative damping, or wrapping a wrapper, is refused."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    inner = C.LinkSideController(robot, 20.0, 3.0, Q_DES)
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("damping must be positive semi-definite (got eigenvalues [-1. -1.])")):
        C.LinkSideDamping(inner, -1.0)
    with pytest.raises(vsa_pin.VsaPinError, match="LinkSideDamping wraps one controller"):
        C.LinkSideDamping(C.LinkSideDamping(inner, 1.0), 1.0)


def _light_run(d_l: float, duration: float) -> vsa_pin.SimLog:
    """(66) at K_P = 20 N m/rad, K_D = 3 N m s/rad with link damping D_L [N m s/rad] at 1 kHz, pushed at 0.1 s."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    ctrl = C.LinkSideDamping(C.LinkSideController(robot, 20.0, 3.0, Q_DES), d_l)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(Q_DES)
    return vsa_pin.simulate(plant, ctrl, duration, 1000, events=[vsa_pin.Impulse(0.1, 0.15, [8.0, 3.0])], progress=False)


def test_damping_below_the_sampled_data_limit_settles_without_a_warning():
    """D_L = 100 N m s/rad at 1 kHz is below 2 m / T everywhere in vsa_arm2's range (113 N m s/rad): no warning, the push dies away."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", vsa_pin.SampledDataWarning)
        log = _light_run(100.0, 1.0)
    late = log.t > 0.8
    assert np.max(np.abs(log.dq[late])) < 0.05 * np.max(np.abs(log.dq)) and np.max(np.abs(log.q[late] - Q_DES)) < 0.01


def test_damping_past_the_sampled_data_limit_warns_and_the_loop_error_says_so():
    """D_L = 200 N m s/rad at 1 kHz: T λ_max(M⁻¹ D_L) = 3.1 > 2 warns, and the run ends in an error saying the loop went unstable."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    number = C.LinkSideDamping(C.LinkSideController(robot, 20.0, 3.0, Q_DES), 200.0).sampled_data_number(1e-3, Q_DES)
    assert number == pytest.approx(1e-3 * 200.0 / np.linalg.eigvalsh(pin.crba(robot.model, robot.data, Q_DES))[0], rel=1e-9)
    message = (
        f"LinkSideDamping: T λ_max(M⁻¹ D_L) = {number:.3g} at the start pose, past the sampled-data limit 2 at the control "
        "period T = 1 ms (a scalar D_L must stay below 2 m / T, m the lightest link inertia): the damping, read once a "
        f"period and held, destabilises the links; lower D_L by a factor {number / 2:.3g} or more, or raise the control "
        f"rate above {number / 2e-3:.4g} Hz"
    )
    with pytest.warns(vsa_pin.SampledDataWarning, match=re.escape(message)), warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.DeflectionLimitWarning)
        with pytest.raises(vsa_pin.ClosedLoopError, match=r"^t = 0\.0\d+ s: the closed loop went unstable: joint '(shoulder|elbow)' "
                           r"is deflected .* rad, past its max_deflection 0\.25 rad, moving at up to .* rad/s, where q̄ \(61\) "
                           r"need not exist .*; the last finite state: q = \[") as caught:
            _light_run(200.0, 0.3)
    assert caught.value.joint in ("shoulder", "elbow") and np.all(np.isfinite(caught.value.state.q))


def test_damping_that_is_not_a_number_is_refused():
    """LinkSideDamping(inner, "x"): a clear error naming the damping and the forms it takes."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(
        "damping must be a number, 2 numbers (one per joint), a {joint: number} mapping or a 2x2 matrix (got 'x')"
    )):
        C.LinkSideDamping(C.LinkSideController(robot, 20.0, 3.0, Q_DES), "x")
