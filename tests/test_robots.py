"""Every spec shipped in robots/: it loads, satisfies (7), (8), and (66) at K_P = 20 holds it at a pose."""

from __future__ import annotations

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .helpers import ROBOTS

pytestmark = pytest.mark.usefixtures("backend")  # each test runs on both backends

FAILING = {"pendulum_soft", "acrobot", "chain_right"}  # the paper's k < mgl pendulum and acrobot, shipped to show (7) failing
SPECS = sorted(p.stem for p in ROBOTS.glob("*.yaml"))
MANY_MOTORS = {p.stem for p in ROBOTS.glob("*.yaml") if "pair:" in p.read_text() or "stiffness_motor:" in p.read_text()}
"""Specs with stiffness motors or motor pairs (m > n)."""


def pose(robot: vsa_pin.VSARobot) -> np.ndarray:
    lo, hi = robot.sampling_range()
    q = np.clip(np.zeros(robot.nq), lo + 0.3, hi - 0.3)
    if robot.joint_names[0] == "panda_joint1":
        q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    return q + 0.3 * (np.arange(robot.nq) % 2 == 1) * np.sign(hi - lo)  # bent, not straight


@pytest.mark.parametrize("name", SPECS)
def test_spec_loads_and_checks(name, backend):
    """The spec loads, and check_conditions reports (7), (8) as the spec's comment says."""
    robot = vsa_pin.load_robot(ROBOTS / f"{name}.yaml")
    rep = robot.check_conditions()
    assert rep.ok is (name not in FAILING), str(rep)


def _hold(name: str, seconds: float, native: bool | None = None) -> tuple[vsa_pin.SimLog, np.ndarray]:
    """(66) at K_P = 20 N m/rad from 0.02 rad off a pose, for ``seconds``: the log and the pose."""
    robot = vsa_pin.load_robot(ROBOTS / f"{name}.yaml", native=native)
    q_des = np.clip(pose(robot), *robot.sampling_range())
    kd = 2.0 * np.sqrt(np.asarray(robot.motor_inertia) * 20.0) + 0.5 * np.asarray(robot.motor_inertia)
    ctrl = C.LinkSideController(robot, kp=20.0, kd=kd, q_des=q_des)
    plant = vsa_pin.Plant(robot, 1e-3, on_deflection="record")
    plant.reset(q_des + 0.02)
    return vsa_pin.simulate(plant, ctrl, seconds, 1000.0, progress=False), q_des


@pytest.mark.parametrize("name", [s for s in SPECS if s not in FAILING])
def test_link_side_controller_holds_a_pose(name, backend):
    """(66) at K_P = 20 N m/rad brings the arm from 0.02 rad away to the pose and holds it (≤ 1e-3 rad); where the kernel is built, the pure-Python run is its first second, equal to the compiled run's to 1e-8."""
    seconds = 5.0 if name in MANY_MOTORS else 12.0  # those are within 1e-3 rad by 4 s; the slowest, ur10, by 10.7 s
    if backend == "python" and "native" in vsa_pin.backends.available_backends():  # the compiled run holds it (its own case)
        log, _ = _hold(name, 1.0)
        reference, _ = _hold(name, 1.0, native=True)
        assert reference.meta["backend"] == "native" and log.meta["backend"] == "python"
        assert np.allclose(log.q, reference.q, atol=1e-8, rtol=0) and np.allclose(log.theta, reference.theta, atol=1e-8, rtol=0)
        return
    log, q_des = _hold(name, seconds)
    assert np.max(np.abs(log.q[-1] - q_des)) <= 1e-3
    assert not log.meta["plant_events"]


def test_the_papers_examples_report_as_the_paper_says():
    """Fig. 1: k > mgl holds, k < mgl fails (7); Fig. 2: left holds (7), (8), right (7) only; Fig. 3 fails (7), (8)."""
    report = {name: vsa_pin.load_robot(ROBOTS / f"{name}.yaml").check_conditions() for name in
              ("pendulum_stiff", "pendulum_soft", "chain", "chain_right", "acrobot")}
    assert report["pendulum_stiff"].ok and not report["pendulum_soft"].condition7
    assert report["chain"].condition7 and report["chain"].condition8
    right = report["chain_right"]
    assert right.condition7 and not right.condition8 and right.unactuated == ("slide2",)
    assert right.messages()[0].startswith("slide2: no motor: θ cannot move this spring")
    acrobot = report["acrobot"]
    assert not acrobot.condition7 and not acrobot.condition8
    assert acrobot.messages()[0] == "elbow: minimum stiffness 0 N m/rad is below the gravity stiffness 4.905 N m/rad"


def test_passive_joint_has_no_holding_motor_position():
    """The acrobot's passive elbow: no motor position holds it off the vertical; hanging down, θ = q."""
    r = vsa_pin.load_robot(ROBOTS / "acrobot.yaml")
    with pytest.raises(vsa_pin.ConvergenceError, match="joint 'elbow' is passive: no motor position holds it"):
        r.motor_position_for([0.5, 0.3])
    np.testing.assert_allclose(r.motor_position_for([0.0, 0.0]), 0.0, atol=1e-12)


def test_acrobot_swings_with_a_free_elbow():
    """The acrobot simulates: the passive elbow swings freely while the total energy is conserved."""
    import yaml

    spec = yaml.safe_load((ROBOTS / "acrobot.yaml").read_text())
    spec["defaults"]["link_damping"] = 0.0
    r = vsa_pin.VSARobot.from_dict(spec, base_dir=ROBOTS)
    plant = vsa_pin.Plant(r, 1e-3)
    plant.reset([0.0, 0.8], theta=[0.0, 0.0])
    e0 = plant.energy()
    for _ in range(2000):
        plant.step([0.0, 0.0])
    assert abs(plant.energy() - e0) < 1e-5
    assert abs(plant.state.q[1]) > 0.1 and abs(plant.spring_torque()[1]) == 0.0


def test_unactuated_joint_ignores_its_motor_torque():
    """A joint with motor: false keeps its spring's anchor at θ = 0 whatever torque is commanded."""
    r = vsa_pin.load_robot(ROBOTS / "chain_right.yaml")
    plant = vsa_pin.Plant(r, 1e-3)
    s = plant.reset([0.1, 0.05])
    assert s.theta[1] == 0.0
    for _ in range(200):
        plant.step([5.0, 100.0])
    assert plant.state.theta[1] == 0.0 and plant.state.dtheta[1] == 0.0
    assert plant.state.theta[0] != s.theta[0]


def test_simulate_an_underactuated_arm():
    """simulate runs on the acrobot; V₁, undefined without a θ_d holding q_d, is logged as NaN."""
    from vsa_pin import controllers as C

    r = vsa_pin.load_robot(ROBOTS / "acrobot.yaml")
    plant = vsa_pin.Plant(r, 1e-3, on_deflection="record")
    plant.reset([0.3, 0.2], theta=[0.35, 0.0])
    log = vsa_pin.simulate(plant, C.LinkPDController(r, 50.0, 1.0, [0.3, 0.2]), 0.1, 1000.0, progress=False)
    assert np.isnan(log.V1).all() and np.isfinite(log.H).all()
