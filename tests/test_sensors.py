"""Sensors between plant and controller: ideal is exact, quantisation, delay, noise, filtered differences, the torque loop."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

pytestmark = pytest.mark.usefixtures("backend")

Q = np.array([0.8, 0.6])


def _run(sensors=None, controller=None, duration=0.1, push=True):  # type: ignore[no-untyped-def]
    robot = vsa_pin.load_robot("vsa_arm2")
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q)
    ctrl = controller(robot) if controller else C.LinkSideController(robot, 20.0, 2.0, Q)
    events = [vsa_pin.Impulse(0.01, 0.03, [3.0, -2.0])] if push else []
    return vsa_pin.simulate(plant, ctrl, duration, events=events, sensors=sensors, progress=False, log_rate=None)  # every cycle


def test_ideal_sensors_change_nothing():
    """Sensors() reproduces the run without sensors bit for bit, and the log's measured signals are the true ones."""
    a, b = _run(), _run(vsa_pin.Sensors())
    for name in ("q", "dq", "theta", "dtheta", "u", "tau_m", "qbar", "H", "V"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert np.array_equal(b.theta_meas, b.theta) and np.array_equal(b.tau_meas, b.tau)


def test_quantisation_and_delay():
    """theta_meas sits on the resolution grid; a delay of d cycles shifts the reading by exactly d samples."""
    step = 2 * math.pi / 2**17
    log = _run(vsa_pin.Sensors(resolution={"theta": step}))
    k = log.theta_meas / step
    assert np.allclose(k, np.round(k), atol=1e-6) and np.max(np.abs(log.theta_meas - log.theta)) <= 0.5 * step + 1e-15
    d = 3
    late = _run(vsa_pin.Sensors(delay=d))
    assert np.array_equal(late.q_meas[d:], late.q[:-d]) and np.array_equal(late.tau_meas[d:], late.tau[:-d])


def test_a_zero_resolution_reads_without_a_step():
    """A step of 0 on one joint reads that joint exactly, while the other sits on its grid."""
    step = 1e-3
    log = _run(vsa_pin.Sensors(resolution={"theta": [0.0, step]}))
    assert np.array_equal(log.theta_meas[:, 0], log.theta[:, 0])
    k = log.theta_meas[:, 1] / step
    assert np.allclose(k, np.round(k), atol=1e-9) and not np.array_equal(log.theta_meas[:, 1], log.theta[:, 1])


def test_noise_bias_and_seed():
    """Noise has the asked standard deviation, bias shifts the mean, and a seed repeats the draw."""
    sens = vsa_pin.Sensors(noise={"q": 1e-3}, bias={"q": [2e-3, 0.0]}, seed=7)
    a, b = _run(sens), _run(sens)
    err = a.q_meas - a.q
    assert np.array_equal(a.q_meas, b.q_meas)
    assert np.std(err[:, 1]) == pytest.approx(1e-3, rel=0.1) and np.mean(err[:, 0]) == pytest.approx(2e-3, abs=2e-4)
    assert a.meta["seeds"] == {"sensors": 7}


def test_velocity_by_filtered_difference():
    """velocity='difference' gives v[i] = α v[i−1] + (1 − α)(p[i] − p[i−1])/T from the read positions, α = exp(−2π T/(20T))."""
    log = _run(vsa_pin.Sensors(resolution={"theta": 1e-5}, velocity="difference"))
    T = 1 / 3330
    alpha = math.exp(-2 * math.pi / 20)
    v = np.zeros(2)
    for i in range(1, len(log.t)):
        v = alpha * v + (1 - alpha) * (log.theta_meas[i] - log.theta_meas[i - 1]) / T
        assert np.allclose(log.dtheta_meas[i], v, rtol=1e-9, atol=1e-9)


def test_torque_loop_reads_the_measured_torque():
    """Under (56) the motor torque uses the measured τ: τ_m = B B_θ⁻¹ u + (I − B B_θ⁻¹) τ_meas."""
    def ctrl(robot):  # type: ignore[no-untyped-def]
        return C.TorqueFeedback(C.LinkSideController(robot, 20.0, 2.0, Q), 0.05)

    log = _run(vsa_pin.Sensors(bias={"tau": 0.5}, noise={"tau": 0.1}, seed=1), ctrl)
    ratio = np.asarray(vsa_pin.load_robot("vsa_arm2").motor_inertia) / 0.05
    assert np.allclose(log.tau_m, ratio * log.u + (1 - ratio) * log.tau_meas, rtol=1e-12, atol=1e-12)
    assert not np.allclose(log.tau_meas, log.tau)


def test_measured_signals_are_saved(tmp_path):
    """A saved log keeps the measured signals."""
    log = _run(vsa_pin.Sensors(noise={"theta": 1e-4}, seed=3))
    back = vsa_pin.SimLog.load(log.save(tmp_path / "run"))
    assert np.array_equal(back.theta_meas, log.theta_meas) and not np.array_equal(back.theta_meas, back.theta)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"noise": {"q": -1.0}}, "Sensors noise['q'] must be ≥ 0 (got -1.0)"),
    ({"resolution": {"theta": -1e-5}}, "Sensors resolution['theta'] must be 0 (no step) or ≥ 1e-12 (got -1e-05)"),
    ({"resolution": {"q": 1e-320}}, "Sensors resolution['q'] must be 0 (no step) or ≥ 1e-12 (got 1e-320): finer steps are "
                                    "no sensor's, and near the floating-point limit they turn readings into inf"),
    ({"resolution": {"tau": math.inf}}, "Sensors resolution['tau'] must be finite (got inf)"),
    ({"noise": {"q": "abc"}}, "Sensors noise['q'] must be a number, one per joint, or a {joint: number} mapping (got 'abc')"),
    ({"bias": {"q": [1.0, [2.0]]}}, "Sensors bias['q'] must be a number, one per joint, or a {joint: number} mapping (got [1.0, [2.0]])"),
    ({"delay": 1.5}, "Sensors delay must be a whole number of control cycles ≥ 0 (got 1.5)"),
    ({"delay": -1}, "Sensors delay must be a whole number of control cycles ≥ 0 (got -1)"),
    ({"noise": {"speed": 1.0}}, "Sensors noise: unknown signal 'speed'; signals are: q, dq, theta, dtheta, tau"),
    ({"velocity": "kalman"}, "Sensors velocity 'kalman' is unknown; choices are: difference, exact"),
])
def test_bad_sensors_are_refused(kwargs, message):
    """Bad noise, resolution (< 0, subnormal, inf), values that are not numbers, delay, signal or velocity: a clear error."""
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(message)):
        vsa_pin.Sensors(**kwargs)


@pytest.mark.parametrize("velocity", ["exact", "difference"])
def test_compiled_loop_reads_as_the_cycle_loop(backend, monkeypatch, velocity):
    """The fused (66) loop and the cycle-by-cycle loop read the same sensors: same draws, same state, to 1e-12."""
    sens = vsa_pin.Sensors(noise={"q": 1e-4, "theta": 2e-4, "tau": 0.05, "dtheta": 1e-3}, resolution={"theta": 2 * math.pi / 2**17},
                           bias={"tau": [0.1, -0.1]}, delay=2, velocity=velocity, seed=11)

    def ctrl(robot):  # type: ignore[no-untyped-def]
        return C.TorqueFeedback(C.LinkSideController(robot, 20.0, 2.0, Q), 0.05)

    fused = _run(sens, ctrl, duration=0.2)
    monkeypatch.setattr(vsa_pin.simulation.loop, "_stretches", lambda *a: None)
    slow = _run(sens, ctrl, duration=0.2)
    for name in ("q", "theta", "u", "tau_m", "q_meas", "theta_meas", "dtheta_meas", "tau_meas"):
        assert np.allclose(getattr(fused, name), getattr(slow, name), rtol=0, atol=1e-12), name


def test_a_reading_the_controller_cannot_use_is_named_not_the_springs():
    """A θ reading that noise made inf ends the run with an error naming the reading, the joint and the state, not the springs."""
    message = (
        "t = 0 s: the controller read a non-finite θ on joint 'shoulder' (inf), so its q̄ solve (61) failed; the plant's "
        "state is finite: check the sensors (noise, bias, resolution) or the controller's inputs; the last finite state: "
        "q = [0.8, 0.6], q̇ = [0.0, 0.0], θ = ["
    )
    with pytest.raises(vsa_pin.ClosedLoopError, match=re.escape(message)) as caught, np.errstate(over="ignore", invalid="ignore"):
        _run(vsa_pin.Sensors(noise={"theta": 1e308}, seed=155))  # the first draws are 1.8 and −2.7: both θ read ±inf
    assert caught.value.t == 0.0 and caught.value.joint == "shoulder"
