"""simulate: zero-order hold at the control rate, scheduled events, the log and its files."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import vsa_pin
from vsa_pin import GainChange, Impulse, SigmaChange, SimLog, TargetChange
from vsa_pin import controllers as C

from .helpers import DATA, MGL, pendulum

pytestmark = pytest.mark.usefixtures("backend")  # each test runs on both backends

Q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def test_zero_order_hold_and_rates():
    """The command is held over each control period and logged once per cycle, whatever the plant dt."""
    r = pendulum(3 * MGL, link_damping=0.1)
    plant = vsa_pin.Plant(r, 1e-4)
    plant.reset([0.3])
    log = vsa_pin.simulate(plant, C.LinkSideController(r, 5.0, 0.2, [0.5]), 0.1, control_rate=300.0, progress=False)
    assert len(log.t) == 31
    np.testing.assert_allclose(np.diff(log.t), 1 / 300.0, rtol=1e-12)
    assert plant.t == pytest.approx(0.1, abs=1e-12)
    # the same run with the plant stepping exactly once per period: same trajectory to integration accuracy
    plant2 = vsa_pin.Plant(r, 1 / 300.0)
    plant2.reset([0.3])
    log2 = vsa_pin.simulate(plant2, C.LinkSideController(r, 5.0, 0.2, [0.5]), 0.1, control_rate=300.0, progress=False)
    np.testing.assert_allclose(log.q, log2.q, atol=1e-7)


def test_impulse_gain_and_target_events():
    """Impulses act exactly over [t0, t1) on the named joint, logged as their mean over each period; gain and target changes apply at their time."""
    r = pendulum(3 * MGL, link_damping=0.1)
    plant = vsa_pin.Plant(r, 1e-3)
    plant.reset([0.3])
    events = [Impulse(0.1005, 0.2, 2.0, "hinge"), GainChange(0.3, kp=9.0), TargetChange(0.4, [0.7])]
    log = vsa_pin.simulate(plant, C.LinkSideController(r, 3.0, 0.2, [0.3]), 0.5, 1000.0, events, progress=False, log_rate=None)
    on = log.tau_ext[:, 0] != 0
    assert log.t[on][0] == pytest.approx(0.100) and log.t[on][-1] == pytest.approx(0.199)
    assert log.tau_ext[on, 0][0] == pytest.approx(1.0)  # [0.100, 0.101): pushed over its second half
    np.testing.assert_array_equal(log.tau_ext[on, 0][1:], 2.0)
    assert np.sum(log.tau_ext[:-1, 0]) * 1e-3 == pytest.approx(2.0 * (0.2 - 0.1005))  # the impulse ∫τ dt is kept
    assert log.kp[log.t < 0.3 - 1e-9, 0, 0].max() == 3.0 and log.kp[log.t >= 0.3 - 1e-9, 0, 0].min() == 9.0
    assert log.q_des[log.t >= 0.4 - 1e-9, 0].min() == 0.7
    quiet = vsa_pin.simulate(vsa_pin.Plant(r, 1e-3), C.LinkSideController(r, 3.0, 0.2, [0.3]), 0.2, 1000.0, progress=False, log_rate=None)
    assert abs(log.q[200, 0] - quiet.q[200, 0]) > 1e-3  # the push moved the link


def test_push_shorter_than_a_period_is_logged():
    """A push that starts and ends between two control samples shows in tau_ext as its mean over that period."""
    r = pendulum(3 * MGL)
    plant = vsa_pin.Plant(r, 1e-3)
    plant.reset([0.3])
    log = vsa_pin.simulate(plant, C.LinkSideController(r, 3.0, 0.2, [0.3]), 0.01, 1000.0,
                           [Impulse(0.0052, 0.0057, 4.0, "hinge")], progress=False, log_rate=None)
    assert np.flatnonzero(log.tau_ext[:, 0]).tolist() == [5]
    assert log.tau_ext[5, 0] == pytest.approx(4.0 * 0.5)
    assert any("Impulse(t0=0.0052" in e for e in log.meta["events"])


def test_sigma_change_event(panda_mixed):
    """A SigmaChange sets the stiffness adjusters during the run; the log records σ."""
    r = panda_mixed
    saved = r.sigma.copy()
    try:
        plant = vsa_pin.Plant(r, 1e-3)
        plant.reset(Q)
        ctrl = C.LinkSideController(r, 50.0, 3.0, Q)
        log = vsa_pin.simulate(plant, ctrl, 0.05, 1000.0, [SigmaChange(0.02, {"panda_joint6": 0.2})], progress=False)
        assert log.sigma[0, 5] == pytest.approx(0.1) and log.sigma[-1, 5] == pytest.approx(0.2)
        np.testing.assert_allclose(log.tau[-1], r.spring_torque(log.theta[-1] - log.q[-1]), atol=1e-12)
    finally:
        r.sigma = saved


def test_log_holds_every_signal_and_round_trips(panda, tmp_path):
    """The log has t, q, dq, theta, dtheta, u, tau_m, tau, qbar and the energies; save/load keeps them all."""
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(Q + 0.02)
    ctrl = C.TorqueFeedback(C.LinkSideController(panda, 20.0, 3.0, Q), 0.1)
    log = vsa_pin.simulate(plant, ctrl, 0.03, progress=False)
    n = len(log.t)
    for name in ("q", "dq", "theta", "dtheta", "u", "tau_m", "tau", "qbar"):
        assert getattr(log, name).shape == (n, 7), name
    assert not np.allclose(log.u, log.tau_m)  # the torque loop changed the command
    np.testing.assert_allclose(log.tau, [panda.spring_torque(th - q) for th, q in zip(log.theta, log.q)], atol=1e-12)
    back = SimLog.load(log.save(tmp_path / "run.npz"))
    for name in ("t", "q", "u", "tau_m", "qbar", "V", "V1", "H", "kp"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.joint_names == panda.joint_names and back.meta["control_rate"] == 3330.0
    with pytest.raises(vsa_pin.VsaPinError, match="not a vsa_pin log"):
        SimLog.load(DATA / "panda_mixed.yaml")


def test_qbar_is_logged_for_every_controller(panda):
    """For (65), which does not compute q̄, the log still has q̄(θ), solved warm-started."""
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)
    log = vsa_pin.simulate(plant, C.MotorPDController(panda, 300.0, 3.0, Q), 0.02, 1000.0, progress=False)
    for th, qb in zip(log.theta, log.qbar):
        np.testing.assert_allclose(panda.spring_torque(th - qb), panda.gravity(qb), atol=1e-9)


def test_plot_writes_a_png(panda, tmp_path):
    """SimLog.plot writes a PNG; an unknown joint is refused listing the joints."""
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)
    log = vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.05, 1000.0, progress=False)
    out = log.plot(tmp_path / "run.png", joints=["panda_joint2", "panda_joint4"])
    assert (tmp_path / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(out.axes) == 4
    with pytest.raises(vsa_pin.VsaPinError, match="unknown joint 'j9'; joints are: panda_joint1"):
        log.plot(joints=["j9"])


def test_deflection_limit_can_end_the_run():
    """With on_deflection='raise' the run stops where a spring passes its range, and the log says so."""
    r = pendulum(3 * MGL, max_deflection=0.05)
    plant = vsa_pin.Plant(r, 1e-3, on_deflection="raise")
    plant.reset([0.0])
    log = vsa_pin.simulate(plant, C.LinkSideController(r, 5.0, 0.1, [0.0]), 1.0, 1000.0, [Impulse(0.01, 0.5, 3.0, "hinge")], progress=False)
    assert log.t[-1] < 0.5 and "passed max_deflection" in log.meta["stopped"]
    assert len(log.q) == len(log.t) == len(log.V)


def test_bad_arguments(panda):
    """Unknown events, a bad rate or a controller of another robot are refused."""
    plant = vsa_pin.Plant(panda, 1e-3)
    ctrl = C.LinkSideController(panda, 20.0, 3.0, Q)
    with pytest.raises(vsa_pin.VsaPinError, match="events are: GainChange, Impulse, SigmaChange, TargetChange"):
        vsa_pin.simulate(plant, ctrl, 0.01, events=["push"])
    with pytest.raises(vsa_pin.VsaPinError, match="control_rate must be a positive number of Hz"):
        vsa_pin.simulate(plant, ctrl, 0.01, control_rate=0)
    other = pendulum(3 * MGL)
    with pytest.raises(vsa_pin.VsaPinError, match=r"the controller.s robot has joints \(panda_joint1, .*\), the plant.s \(hinge\)"):
        vsa_pin.simulate(vsa_pin.Plant(other, 1e-3), ctrl, 0.01)


def test_plot_reads_well(panda, tmp_path):
    """Plot panels: legends beside the traces (one entry per joint plus two styles), the title above them, flat traces not magnified."""
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)
    log = vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.05, 1000.0, progress=False)
    fig = log.plot(tmp_path / "run.png")
    torque_ax = fig.axes[7]
    entries = [t.get_text() for t in torque_ax.get_legend().get_texts()]
    assert entries[:2] == ["τ_m (motor)", "τ = ψ(θ − q)"] and entries[2:] == list(panda.joint_names)
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:
            box = legend.get_window_extent(renderer)
            assert box.x0 >= ax.get_window_extent(renderer).x1 - 1  # beside the axes, never over the traces
            assert box.y1 <= title.y0 + 1
    lo, hi = fig.axes[0].get_ylim()  # joint 1 barely moves at rest: its axis still spans ≥ 1 mrad
    assert hi - lo >= 1e-3 - 1e-12


def test_prismatic_joints_are_labelled_in_metres(tmp_path):
    """A prismatic joint's position is plotted in m, a revolute one's in rad, and their efforts in N and N m."""
    robot = vsa_pin.VSARobot.from_dict(
        {"urdf": str(DATA / "slider.urdf"), "defaults": {"motor_inertia": 0.2, "spring": {"type": "linear", "stiffness": 400.0}}}
    )
    kinds = robot.joint_kinds
    assert "prismatic" in kinds and "revolute" in kinds
    plant = vsa_pin.Plant(robot, 1e-3)
    q = np.zeros(robot.nq)
    plant.reset(q)
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 500.0, 5.0, q), 0.05, 1000.0, progress=False)
    fig = log.plot()
    for ax, kind in zip(fig.axes, kinds):
        assert ax.get_ylabel().endswith("[m]" if kind == "prismatic" else "[rad]")
    assert fig.axes[robot.nq].get_ylabel() == "torque [N m] / force [N]"


def test_a_passive_joint_neither_warns_nor_counts_against_a_deflection_limit(tmp_path):
    """The acrobot's spring-less elbow swings past 1 rad (its max_deflection) from its anchor: no warning, its limit is inf, the peak ratio is the shoulder's."""
    robot = vsa_pin.load_robot("acrobot")
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset([0.3, 1.3], theta=[0.3, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", vsa_pin.DeflectionLimitWarning)
        log = vsa_pin.simulate(plant, C.MotorPDController(robot, 50.0, 2.0, [0.0, 0.0]), 0.2, progress=False, log_qbar=False)
    deflection = np.asarray(log.deflection_peak).max(axis=0)  # the largest |θ − q| of every cycle, thinned log or not
    assert deflection[1] > robot.max_deflection[1] and log.meta["plant_events"] == []
    log.save(tmp_path / "run.npz")
    saved = SimLog.load(tmp_path / "run.npz")
    assert saved.meta["max_deflection"] == [robot.max_deflection[0], np.inf]
    assert vsa_pin.metrics.summary(saved)["peak_deflection_ratio"] == pytest.approx(deflection[0] / robot.max_deflection[0])
