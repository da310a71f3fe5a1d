"""metrics.summary on hand-built logs with known answers, and on real runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin import metrics

from .helpers import MGL, pendulum


def hand_log(t, q, q_des=0.0, theta=None, events=(), tau_ext=None, max_deflection=0.2, energy=None, V=None, stopped=None):  # type: ignore[no-untyped-def]
    """A one-joint SimLog whose link trajectory q(t) is given."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1, 1)
    z = np.zeros_like(q)
    n = len(t)
    return vsa_pin.SimLog(
        t=t, q=q, dq=z, theta=q if theta is None else np.asarray(theta, dtype=float).reshape(-1, 1), dtheta=z, u=z, tau_m=z,
        tau=z, tau_ext=z if tau_ext is None else np.asarray(tau_ext, dtype=float).reshape(-1, 1), qbar=q,
        q_des=np.broadcast_to(np.asarray(q_des, dtype=float).reshape(-1, 1), (n, 1)).copy(), sigma=z, kp=np.ones((n, 1, 1)), kd=np.ones((n, 1, 1)),
        H=np.zeros(n), V=np.zeros(n) if V is None else np.asarray(V, dtype=float), V1=np.full(n, np.nan),
        meta={"joint_names": ["j"], "events": list(events), "max_deflection": [max_deflection], "energy": energy, "stopped": stopped},
    )


T = np.linspace(0.0, 10.0, 1001)


def test_first_order_step():
    """q = 1 − e^(−t/τ) toward q_d = 1: no overshoot, settling when e^(−t/τ) = 2 %, converged."""
    tau = 0.5
    s = metrics.summary(hand_log(T, 1.0 - np.exp(-T / tau), q_des=1.0))
    assert s["overshoot"] == 0.0
    final = 1.0 - math.exp(-10.0 / tau)
    assert s["settling_time"] == pytest.approx(-tau * math.log(0.02 * final), abs=0.011)
    assert s["steady_state_error"] == pytest.approx(math.exp(-9.0 / tau), rel=1e-2)
    assert s["rms_error"] == pytest.approx(math.sqrt(np.mean(np.exp(-2 * T / tau))), rel=1e-12)
    assert s["verdict"] == "converged" and s["energy_decreasing"] is None


def test_damped_oscillation_overshoot():
    """q = 1 − e^(−ζωt)(cos ω_d t …): its first peak gives the overshoot; a constant offset is 'offset'."""
    zeta, wn = 0.2, 4.0
    wd = wn * math.sqrt(1 - zeta**2)
    q = 1.0 - np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T))
    s = metrics.summary(hand_log(T, q, q_des=1.0))
    assert s["overshoot"] == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=2e-3)
    assert s["verdict"] == "converged"
    assert metrics.summary(hand_log(T, q - 0.05, q_des=1.0))["verdict"] == "offset"


def test_oscillating_and_diverging():
    """A sustained oscillation is 'oscillating'; a growing one is 'diverged'; NaN is 'diverged'; an early stop is 'stopped'."""
    assert metrics.summary(hand_log(T, 0.1 * np.sin(3.0 * T)))["verdict"] == "oscillating"
    assert metrics.summary(hand_log(T, 0.01 * np.exp(0.5 * T) * np.sin(3.0 * T)))["verdict"] == "diverged"
    bad = np.zeros_like(T)
    bad[-1] = np.nan
    assert metrics.summary(hand_log(T, bad))["verdict"] == "diverged"
    assert metrics.summary(hand_log(T, np.zeros_like(T), stopped="interrupted"))["verdict"] == "stopped"


def test_settling_counts_from_the_last_input():
    """The settling time is measured from the end of the last push, and the peak deflection against max_deflection."""
    q = np.where(T < 5.0, 0.0, 0.3 * np.exp(-(T - 5.0) / 0.2))
    push = np.where((T >= 4.9) & (T < 5.0), 1.0, 0.0)
    theta = q + 0.05
    s = metrics.summary(hand_log(T, q, tau_ext=push, theta=theta, max_deflection=0.1))
    assert s["settling_time"] == pytest.approx(-0.2 * math.log(0.02), abs=0.011)  # 2 % of the 0.3 rad step
    assert s["peak_deflection_ratio"] == pytest.approx(0.5)
    assert s["saturation_fraction"] == 0.0


def test_energy_decreasing_between_inputs():
    """A V that only falls is decreasing; a rise away from any input is not; a rise during a push is allowed."""
    falling = np.exp(-T)
    assert metrics.summary(hand_log(T, np.zeros_like(T), energy="V", V=falling))["energy_decreasing"] is True
    bump = falling.copy()
    bump[600:] += 0.1
    assert metrics.summary(hand_log(T, np.zeros_like(T), energy="V", V=bump))["energy_decreasing"] is False
    push = np.zeros_like(T)
    push[599] = 1.0
    assert metrics.summary(hand_log(T, np.zeros_like(T), energy="V", V=bump, tau_ext=push))["energy_decreasing"] is True


def test_summary_of_real_runs():
    """(66) at low gain on the pendulum converges with V decreasing; (65) below its bound is not judged by V₁."""
    r = pendulum(3 * MGL, link_damping=0.5)
    plant = vsa_pin.Plant(r, 1e-3)
    plant.reset([0.3])
    log = vsa_pin.simulate(plant, C.LinkSideController(r, 3.0, 0.5, [0.6]), 8.0, 1000.0, progress=False)
    s = metrics.summary(log)
    assert s["verdict"] == "converged" and s["energy_decreasing"] is True and set(s) >= {"settling_time", "overshoot"}
    plant.reset([math.pi])
    with pytest.warns(vsa_pin.controllers.GainBelowBoundWarning):
        weak = C.MotorPDController(r, 0.1, 0.5, [math.pi])  # upright: gravity destabilises, the bound is > 0
    assert vsa_pin.simulate(plant, weak, 0.1, 1000.0, progress=False).meta["energy"] is None
    plant.reset([math.pi])
    strong = C.MotorPDController(r, 10 * weak.minimum_gain(), 0.5, [math.pi])
    assert vsa_pin.simulate(plant, strong, 0.1, 1000.0, progress=False).meta["energy"] == "V1"


def test_settling_counts_from_the_end_of_a_moving_reference():
    """With q_d ramping 0 → 1 until t = 2 s and q lagging as 1 − e^(−(t−2)/τ) after, settling counts from 2 s, and V may rise only while q_d moves."""
    tau = 0.3
    qd = np.clip(T / 2.0, 0.0, 1.0)
    q = np.where(T >= 2.0, 1.0 - 0.2 * np.exp(-(T - 2.0) / tau), 0.8 * qd)
    V = np.where(T < 2.0, T, 2.0 - (1.0 - np.exp(-(T - 2.0) / tau)))  # rises during the ramp, falls after
    log = hand_log(T, q, q_des=qd, energy="V", V=V)
    s = metrics.summary(log)
    assert s["settling_time"] == pytest.approx(tau * math.log(50.0), abs=0.011)  # 0.2 e^(−x/τ) = 2 % of the 0.2 step
    assert s["energy_decreasing"] is True and s["verdict"] == "converged"


def test_a_run_that_never_settles_has_no_settling_time():
    """A sustained oscillation has settling_time NaN (it leaves the band in the run's last 10 %)."""
    s = metrics.summary(hand_log(T, 0.1 * np.sin(3.0 * T)))
    assert math.isnan(s["settling_time"]) and s["verdict"] == "oscillating"


def test_piecewise_reads_like_an_array():
    """A log's gains and fixed target answer the ndarray methods a user reaches for."""
    log = hand_log(T, 1.0 - np.exp(-T), q_des=1.0)
    assert isinstance(log.q_des, vsa_pin.log.Piecewise)
    assert log.q_des.max(0).tolist() == [1.0] and log.q_des.T.shape == (1, len(T)) and log.kp.copy().shape == (len(T), 1, 1)


def _after_a_reference(end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, q_d, q of a run whose reference ramps 0 → 0.4 rad until 2.5 s; after it q swings about 0.4 with a 1 s period, dying slowly."""
    t = np.linspace(0.0, end, int(round(end * 500)) + 1)
    qd = 0.4 * np.clip(t / 2.5, 0.0, 1.0)
    s = np.clip(t - 2.5, 0.0, None)
    q = np.where(t < 2.5, qd - 0.01 * np.sin(2 * np.pi * t), 0.4 - 0.012 * np.exp(-0.3 * s) * np.sin(2 * np.pi * s))
    return t, qd, q


def test_too_little_time_after_the_last_input_is_too_short_to_tell():
    """0.5 s after the reference stops a 1 s swing is 'too short to tell', 5.5 s after it is 'oscillating'; a push to the end leaves no time."""
    for end, verdict in ((3.0, "too short to tell"), (8.0, "oscillating")):
        t, qd, q = _after_a_reference(end)
        assert metrics.summary(hand_log(t, q, q_des=qd))["verdict"] == verdict, end
    pushed = metrics.summary(hand_log(T, 0.01 * np.sin(3.0 * T), tau_ext=np.where(T > 9.0, 1.0, 0.0)))
    assert pushed["verdict"] == "too short to tell" and "too short to tell" in metrics.VERDICTS


def test_a_creeping_press_is_creeping_not_oscillating():
    """A press that lands (a 30 rad/s swing dying in 0.1 s), then creeps 1 mrad per 0.5 s: 'creeping'; a swing of that size is 'oscillating'."""
    t = np.linspace(0.0, 5.0, 2501)
    press = 0.05 + 0.01 * np.exp(-t / 0.1) * np.cos(30.0 * t) + 0.002 * t
    assert metrics.summary(hand_log(t, press, q_des=0.05))["verdict"] == "creeping"
    ripple = 0.05 + 0.002 * t + 1e-4 * np.sin(40.0 * t)  # ripples under a quarter of the drift between turns do not make a swing
    assert metrics.summary(hand_log(t, ripple, q_des=0.05))["verdict"] == "creeping"
    swing = 0.05 + 0.005 * np.sin(2.0 * np.pi * t / 1.5)
    assert metrics.summary(hand_log(t, swing, q_des=0.05))["verdict"] == "oscillating"


def test_growth_is_only_claimed_over_three_slowest_swings():
    """Joints trading a 1 s swing for 2.5 s oscillate (not diverge); e^0.6t over 3.3 swings and e^t diverge; half a slow swing or t³ is too short to tell."""
    t = np.linspace(0.0, 2.5, 1251)
    e = np.stack([0.012 * np.exp(-0.2 * t) * np.cos(2 * np.pi * t), 0.004 * np.sin(np.pi * t / 5.0) * np.sin(2 * np.pi * t)], axis=1)
    z = np.zeros_like(e)
    n = len(t)
    traded = vsa_pin.SimLog(
        t=t, q=e, dq=z, theta=e, dtheta=z, u=z, tau_m=z, tau=z, tau_ext=z, qbar=e, q_des=z.copy(), sigma=z, kp=np.ones((n, 2, 2)),
        kd=np.ones((n, 2, 2)), H=np.zeros(n), V=np.zeros(n), V1=np.full(n, np.nan),
        meta={"joint_names": ["a", "b"], "events": [], "max_deflection": [0.2, 0.2]},
    )
    assert metrics.summary(traded)["verdict"] == "oscillating"
    t = np.linspace(0.0, 5.0, 501)
    assert metrics.summary(hand_log(t, 0.01 * np.exp(0.6 * t) * np.sin(2 * np.pi * t / 1.5)))["verdict"] == "diverged"
    assert metrics.summary(hand_log(t, 0.001 * np.exp(t)))["verdict"] == "diverged"
    for start in (0.1 * np.cos(np.pi * t / 5.0), 1e-3 * t**3):  # half a slow swing; a start from rest, speeding up by a falling factor
        assert metrics.summary(hand_log(t, start))["verdict"] == "too short to tell"


def test_objects_touched_names_only_those_that_touched():
    """Of a table pushing up to 148 N and a floor never touched, objects_touched keeps the table with its peak."""
    log = hand_log(T, np.zeros_like(T))
    log.meta["contact_objects"] = ["table", "floor"]
    peak = np.zeros((len(T), 2))
    peak[500, 0] = 148.0
    log.contact_peak = peak
    assert metrics.objects_touched(log) == {"table": 148.0}
    log.contact_peak = np.zeros((len(T), 2))
    assert metrics.objects_touched(log) == {} and metrics.objects_touched(hand_log(T, np.zeros_like(T))) == {}


def test_the_command_line_panda_after_its_trajectory(tmp_path, capsys):
    """`vsa-pin simulate panda --kp 200 --kd 5 --trajectory traj.csv --duration 3`, the trajectory ending at 2.5 s: 'too short to tell'."""
    from vsa_pin.cli import main

    q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    q1 = q0 + np.array([0.4, -0.2, 0.3, 0.3, 0.0, -0.3, 0.2])
    names = ",".join(f"panda_joint{i}" for i in range(1, 8))
    traj = tmp_path / "traj.csv"
    traj.write_text(f"t,{names}\n0,{','.join(map(str, q0))}\n2.5,{','.join(map(str, q1))}\n")
    assert main(["simulate", "panda", "--kp", "200", "--kd", "5", "--trajectory", str(traj), "--duration", "3", "--no-view"]) == 0
    assert "metrics: verdict too short to tell\n" in capsys.readouterr().out
