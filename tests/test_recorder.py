"""The log as kept while running: chunked buffers change nothing, a thinned log keeps the rows, peaks and means it stands for."""

from __future__ import annotations

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin import recorder

from .helpers import ROBOTS

pytestmark = pytest.mark.usefixtures("backend")

Q = np.array([2.0, -0.5])


RUNS = {"native": (3.0, (0.5003, 0.6, 1.3, 2.1, 2.5)), "python": (1.2, (0.2003, 0.3, 0.5, 0.8, 1.0))}
"""Per backend: the run's duration [s] and the times of its events (a push, a gain change, a target change, a 0.1 ms push
starting on a control cycle); the pure-Python twin runs 1.2 s, still across five buffer moves of 700 cycles."""


def _run(backend, log_rate=None, sensors=None):  # type: ignore[no-untyped-def]
    """(66) in the torque loop on the VSA arm (:data:`RUNS`): pushes, a gain and a target change, across many buffer moves."""
    duration, (a, b, gain, target, push) = RUNS[backend]
    robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml")
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q)
    ctrl = C.TorqueFeedback(C.LinkSideController(robot, 100.0, 3.0, Q), np.asarray(robot.motor_inertia) / 3)
    events = [vsa_pin.Impulse(a, b, [8.0, 3.0]), vsa_pin.GainChange(gain, kp=40.0), vsa_pin.TargetChange(target, Q + 0.1),
              vsa_pin.Impulse(push, push + 1e-4, [50.0, 0.0])]
    return vsa_pin.simulate(plant, ctrl, duration, events=events, sensors=sensors, log_rate=log_rate, progress=False)


SENSORS = vsa_pin.Sensors(noise={"theta": 1e-4, "tau": 0.05}, resolution={"q": 1e-5}, delay=3, velocity="difference", seed=2)


@pytest.mark.parametrize("sensors", [None, SENSORS])
def test_buffer_moves_change_nothing(monkeypatch, backend, sensors):
    """A run whose rows move through small buffers (delayed, noisy sensors reading back across the moves) logs what one big buffer logs."""
    monkeypatch.setattr(recorder, "CHUNK", 10**7)
    whole = _run(backend, sensors=sensors)
    monkeypatch.setattr(recorder, "CHUNK", 700)
    moved = _run(backend, sensors=sensors)
    for name in ("t", "q", "dq", "theta", "dtheta", "u", "tau_m", "qbar", "q_des", "tau_ext", "H", "V", "theta_meas", "dtheta_meas", "tau_meas"):
        assert np.array_equal(getattr(whole, name), getattr(moved, name), equal_nan=True), name
    assert np.array_equal(np.asarray(whole.kp), np.asarray(moved.kp))


def test_thinned_log_keeps_rows_peaks_and_means(monkeypatch, backend):
    """log_rate keeps every k-th cycle's row exactly, the largest deflection of each interval, and the mean push over it."""
    monkeypatch.setattr(recorder, "CHUNK", 700)
    full = _run(backend, sensors=SENSORS)
    thin = _run(backend, 500.0, sensors=SENSORS)
    k = round(3330 / 500)
    kept = np.append(np.arange(0, len(full.t), k), len(full.t) - 1) if (len(full.t) - 1) % k else np.arange(0, len(full.t), k)
    assert thin.meta["log_stride"] == k and len(thin.t) == len(kept)
    for name in ("t", "q", "theta", "u", "tau_m", "qbar", "q_des", "theta_meas", "H", "V"):
        assert np.array_equal(getattr(thin, name), getattr(full, name)[kept], equal_nan=True), name
    assert np.array_equal(np.asarray(thin.kp), np.asarray(full.kp)[kept])
    phi = np.abs(full.theta - full.q)
    peaks = np.maximum.reduceat(phi, kept, axis=0)
    assert np.array_equal(thin.deflection_peak, peaks) and np.all(thin.deflection_peak >= np.abs(thin.theta - thin.q))
    # the 0.1 ms push falls between samples: the thinned log shows its mean over the interval
    i = int(np.searchsorted(thin.t, RUNS[backend][1][-1], side="right")) - 1
    span = thin.t[i + 1] - thin.t[i]
    assert thin.tau_ext[i, 0] == pytest.approx(50.0 * 1e-4 / span, rel=1e-9)
    assert vsa_pin.metrics.summary(thin)["peak_deflection_ratio"] == pytest.approx(vsa_pin.metrics.summary(full)["peak_deflection_ratio"], rel=1e-12)


def test_objects_an_arm_cannot_touch_are_logged_untouched():
    """An arm without collision shapes beside an object logs one untouched column for it (zero force and depth, no point) on both backends."""
    robot = vsa_pin.load_robot(ROBOTS / "chain.yaml")
    assert len(robot.collision_geometry().geometryObjects) == 0
    robot.environment.add(name="wall", shape="plane", normal=[1.0, 0.0, 0.0], offset=-0.2, stiffness=1e4)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.5, 0.0])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, [0.0, 0.0]), 0.05, 1000.0, progress=False, log_rate=200.0)
    m = len(log.t)
    assert log.meta["contact_objects"] == ["wall"] and log.contact_force.shape == (m, 1, 3)
    assert not log.contact_force.any() and not log.contact_depth.any() and not log.contact_peak.any()
    assert np.isnan(log.contact_point).all()
