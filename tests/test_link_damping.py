"""LinkSideDamping: link damping that keeps the statics, settles the low-gain response fast, and keeps a storage function."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin import energy
from vsa_pin.plant import State

from .helpers import ROBOTS

pytestmark = pytest.mark.usefixtures("backend")

Q_DES = np.array([2.8, -0.3])  # Fig. 6's pose
PUSH = vsa_pin.Impulse(0.5, 0.55, [8.0, 3.0])
D_L = 10.0  # [N m s/rad]


def _run(damped: bool, duration: float, kd: float = 3.0) -> vsa_pin.SimLog:
    """Fig. 6(b) at its low gain (K_P = 20 N m/rad, K_D = 3 N m s/rad): (66) in the torque loop (56) with B_θ = B/3, or damped with B_η = B/3."""
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    b = np.asarray(robot.motor_inertia)
    inner = C.LinkSideController(robot, 20.0, kd, Q_DES)
    ctrl = C.LinkSideDamping(inner, D_L, motor_inertia=b / 3) if damped else C.TorqueFeedback(inner, b / 3)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q_DES)
    return vsa_pin.simulate(plant, ctrl, duration, events=[PUSH], progress=False, log_rate=None)


def _settling(log: vsa_pin.SimLog) -> float:
    """Time [s] after the push until |q − q_d| stays within 2 % of its peak."""
    err = np.max(np.abs(log.q - Q_DES), axis=1)
    peak = err[log.t > PUSH.t1].max()
    return float(log.t[err > 0.02 * peak][-1] - PUSH.t1)


@pytest.mark.parametrize(("kd", "periods"), [(3.0, 5), (1.0, 10)])
def test_settles_within_two_periods_with_the_same_rest(kd, periods):
    """Plain (66) swings at 0.42 Hz for more than 5 periods (K_D = 3 N m s/rad, Fig. 6's) or 10 (K_D = 1); damped it settles
    within 2, at the same pose (1e-5 rad; the plain arm swings about it)."""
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
