"""Reference trajectories: the minimum-jerk profile, derivatives, checks, and tracking on both backends."""

from __future__ import annotations

import re

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

pytestmark = pytest.mark.usefixtures("backend")  # the tracking runs go through both backends

Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def test_two_waypoints_are_the_minimum_jerk_move():
    """Between two waypoints q_d = p₀ + Δ(10s³ − 15s⁴ + 6s⁵), at rest at both ends, held outside."""
    tr = vsa_pin.Trajectory([1.0, 3.0], [[0.0, 1.0], [2.0, -1.0]])
    for t in np.linspace(1.0, 3.0, 9):
        s = (t - 1.0) / 2.0
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        assert np.allclose(tr(t), [2.0 * shape, 1.0 - 2.0 * shape], atol=1e-12)
    for t in (1.0, 3.0):
        assert np.allclose(tr.velocity(t), 0.0, atol=1e-12) and np.allclose(tr.acceleration(t), 0.0, atol=1e-9)
    assert np.array_equal(tr(0.0), [0.0, 1.0]) and np.array_equal(tr(5.0), [2.0, -1.0])
    assert np.array_equal(tr.velocity(5.0), [0.0, 0.0])


def test_derivatives_are_finite_differences(rng):
    """velocity and acceleration equal central differences of position and velocity (seeded times)."""
    tr = vsa_pin.Trajectory([0.0, 0.7, 1.5, 2.0], [[0.0], [0.5], [0.2], [0.9]])
    h = 1e-6
    for t in rng.uniform(0.01, 1.99, 20):
        assert tr.velocity(t) == pytest.approx((tr(t + h) - tr(t - h)) / (2 * h), rel=1e-6, abs=1e-7)
        assert tr.acceleration(t) == pytest.approx((tr.velocity(t + h) - tr.velocity(t - h)) / (2 * h), rel=1e-5, abs=1e-5)


def test_passes_interior_waypoints_without_stopping():
    """An interior waypoint on a monotone path is passed with a non-zero velocity; a turning point stops, with no overshoot."""
    tr = vsa_pin.Trajectory([0.0, 1.0, 2.0, 3.0], [[0.0], [1.0], [2.0], [1.5]])
    assert np.allclose(tr([0.0, 1.0, 2.0, 3.0])[:, 0], [0.0, 1.0, 2.0, 1.5])
    assert tr.velocity(1.0)[0] == pytest.approx(1.0) and tr.velocity(2.0)[0] == 0.0
    assert tr(np.linspace(0, 3, 301))[:, 0].max() <= 2.0 + 1e-12


@pytest.mark.parametrize(("times", "positions", "message"), [
    (["a", "b"], [[0.0], [1.0]], "trajectory times must be numbers [s] (got ['a', 'b'])"),
    ([0.0, 1.0], [[0.0, 1.0], [1.0]], "trajectory waypoint 1 has 1 position, waypoint 0 has 2: every waypoint needs one per joint"),
    ([0.0, 1.0], [[0.0], ["x"]],
     "trajectory positions must be numbers [rad or m], one row per waypoint and one column per joint (got [[0.0], ['x']])"),
    ([0.0, 1.0], None, "trajectory positions must be numbers [rad or m], one row per waypoint and one column per joint (got None)"),
], ids=["text-times", "ragged", "text-position", "none"])
def test_trajectories_of_anything_but_numbers_are_refused(times, positions, message):
    """Text for times or positions, ragged rows, None: a TrajectoryError stating the rule, never a raw ValueError."""
    with pytest.raises(vsa_pin.TrajectoryError, match="^" + re.escape(message) + "$"):
        vsa_pin.Trajectory(times, positions)


@pytest.mark.parametrize(("times", "positions", "message"), [
    ([0.0, np.nan], [[0.0], [1.0]], "trajectory times must be finite"),
    ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]], "trajectory times must increase: t[2] = 1 s is not after t[1] = 1 s"),
    ([0.0], [[0.0]], "a trajectory needs at least two waypoints (got 1)"),
    ([0.0, 1.0], [[0.0], [np.nan]], "trajectory waypoint 1 is not finite for joint 0"),
])
def test_bad_trajectories_are_refused(times, positions, message):
    """NaN or non-increasing times, too few or non-finite waypoints: a clear VsaPinError."""
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape(message)):
        vsa_pin.Trajectory(times, positions)


def test_controller_checks_the_trajectory(panda):
    """A trajectory for another joint count, or with a waypoint outside the limits, is refused when given."""
    with pytest.raises(vsa_pin.VsaPinError, match=r"the trajectory has 2 joints, the robot 7"):
        C.LinkSideController(panda, 20.0, 2.0, vsa_pin.Trajectory([0, 1], [[0, 0], [1, 1]]))
    far = Q0.copy()
    far[3] = 1.0  # panda_joint4 reaches at most about -0.07 rad
    with pytest.raises(vsa_pin.VsaPinError, match=r"trajectory waypoint 1 \(t = 1 s\): joint 'panda_joint4' at 1 is outside its limits"):
        C.LinkSideController(panda, 20.0, 2.0, vsa_pin.Trajectory([0, 1], [Q0, far]))


def _reach(panda, kp):  # type: ignore[no-untyped-def]
    goal = Q0 + np.array([0.4, -0.2, 0.3, 0.3, 0.0, -0.3, 0.2])
    tr = vsa_pin.Trajectory([0.0, 1.0], [Q0, goal])
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(Q0)
    return vsa_pin.simulate(plant, C.LinkSideController(panda, kp, 5.0, tr), 1.5, progress=False), tr


def test_tracking_error_falls_as_kp_rises(panda):
    """Along a minimum-jerk reach the Panda under (66) tracks closer at K_P = 200 than at 20; the log's q_des is the reference."""
    low, tr = _reach(panda, 20.0)
    high, _ = _reach(panda, 200.0)
    assert np.allclose(high.q_des, tr(high.t - high.t[0]), atol=1e-12)
    err = [float(np.sqrt(np.mean((log.q - log.q_des) ** 2))) for log in (low, high)]
    assert err[1] < 0.75 * err[0]  # measured: 0.056 against 0.102 rad


def test_any_callable_is_a_reference(panda):
    """A plain function of t is followed like a Trajectory, on the motor PD too."""
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(Q0)
    ctrl = C.MotorPDController(panda, 3e4, 50.0, lambda t: Q0 + 0.05 * np.sin(2.0 * t))
    log = vsa_pin.simulate(plant, ctrl, 0.3, progress=False)
    assert np.allclose(log.q_des, Q0 + 0.05 * np.sin(2.0 * (log.t - log.t[0]))[:, None], atol=1e-12)


def test_target_change_to_a_trajectory(panda):
    """A TargetChange may hand over a Trajectory mid-run; the log's q_des follows it from then on, in run time."""
    tr = vsa_pin.Trajectory([0.5, 1.0], [Q0, Q0 + 0.1])
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(Q0)
    log = vsa_pin.simulate(plant, C.LinkSideController(panda, 200.0, 5.0, Q0), 1.2, events=[vsa_pin.TargetChange(0.5, tr)], progress=False)
    after = log.t - log.t[0] >= 0.5 - 1e-9
    assert np.array_equal(log.q_des[~after], np.broadcast_to(Q0, log.q_des[~after].shape))
    assert np.allclose(log.q_des[after], tr(log.t[after] - log.t[0]), atol=1e-12)


def test_trajectory_files(tmp_path, panda):
    """CSV without a header is in joint order, with one in any order; YAML takes rows or a joint mapping: all give the same path."""
    names = list(panda.joint_names)
    a = np.zeros(7)
    b = np.linspace(0.1, 0.7, 7)
    (tmp_path / "plain.csv").write_text("0," + ",".join(map(str, a)) + "\n2," + ",".join(map(str, b)) + "\n")
    rev = names[::-1]
    (tmp_path / "named.csv").write_text("t," + ",".join(rev) + "\n0," + ",".join(map(str, a[::-1])) + "\n2," + ",".join(map(str, b[::-1])) + "\n")
    (tmp_path / "rows.yaml").write_text(f"times: [0, 2]\npositions: [{a.tolist()}, {b.tolist()}]\n")
    (tmp_path / "map.yaml").write_text("times: [0, 2]\npositions:\n" + "".join(f"  {n}: [{x}, {y}]\n" for n, x, y in zip(names, a, b)))
    for f in ("plain.csv", "named.csv", "rows.yaml", "map.yaml"):
        tr = vsa_pin.Trajectory.load(tmp_path / f, names)
        assert np.allclose(tr.position(2.0), b) and np.allclose(tr.position(1.0), 0.5 * (a + b)), f


@pytest.mark.parametrize(("name", "text", "message"), [
    ("a.csv", "t,j1,j2\n0,0,0\n", "line 1: unknown joint 'j1'; joints are: panda_joint1"),
    ("a.csv", "0,0,0\n", "line 1: expected the time and 7 joint positions, got 3 values"),
    ("a.csv", "0,0,0,0,0,0,0,x\n", "line 1: 'x' is not a number"),
    ("a.yaml", "times: [0, 1]\n", "a YAML trajectory needs the keys 'times' and 'positions'"),
    ("a.yaml", "times: [0, 0]\npositions: [[0,0,0,0,0,0,0],[0,0,0,0,0,0,0]]\n", "trajectory times must increase"),
    ("a.yaml", "times: [0, 1]\npositions: {panda_joint1: [0, 1]}\n", "positions: missing joint 'panda_joint2'"),
    ("a.txt", "", "unsupported trajectory file type '.txt'; choices are: .csv, .yaml, .yml"),
])
def test_bad_trajectory_files_name_file_and_line(tmp_path, panda, name, text, message):
    """A trajectory file breaking a rule: a TrajectoryError naming the file and the line, row or joint."""
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(vsa_pin.TrajectoryError) as e:
        vsa_pin.Trajectory.load(f, panda.joint_names)
    assert str(e.value).startswith(f"{f}: ") and message in str(e.value)


def test_uneven_waypoints_never_overshoot():
    """Waypoints 0 → 1 in 0.1 s then → 1.1 in 9.9 s: the path stays within [0, 1.1] and rises monotonically."""
    tr = vsa_pin.Trajectory([0.0, 0.1, 10.0], [[0.0], [1.0], [1.1]])
    t = np.linspace(0.0, 10.0, 20001)
    p = tr.position(t)[:, 0]
    assert p.min() >= -1e-12 and p.max() <= 1.1 + 1e-12 and np.all(np.diff(p) >= -1e-12)


def test_a_file_that_is_not_utf8_is_named(tmp_path, panda, capsys):
    """A Latin-1 CSV: Trajectory.load and `vsa-pin simulate --trajectory` say which line holds which byte, one line and no traceback."""
    from vsa_pin.cli import main

    f = tmp_path / "latin.csv"
    f.write_bytes("t,panda_joint1\n0,0\n# réglé\n".encode("latin-1"))
    message = f"{f}: line 3: not UTF-8 text (byte 0xe9 at offset 22); save the file as UTF-8"
    with pytest.raises(vsa_pin.TrajectoryError, match="^" + re.escape(message) + "$"):
        vsa_pin.Trajectory.load(f, panda.joint_names)
    assert main(["simulate", "panda", "--trajectory", str(f), "--no-view", "--duration", "0.01"]) == 1
    out, err = capsys.readouterr()
    assert err == f"vsa-pin: error: {message}\n"
