"""Every spec shipped in robots/: it loads, satisfies (7), (8), and (66) at K_P = 20 holds it at a pose."""

from __future__ import annotations

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .helpers import ROBOTS

FAILING = {"pendulum_soft"}  # the paper's k < mgl case, shipped to show (7) failing
SPECS = sorted(p.stem for p in ROBOTS.glob("*.yaml"))


def pose(robot: vsa_pin.VSARobot) -> np.ndarray:
    lo, hi = robot.sampling_range()
    q = np.clip(np.zeros(robot.nq), lo + 0.3, hi - 0.3)
    if robot.joint_names[0] == "panda_joint1":
        q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    return q + 0.3 * (np.arange(robot.nq) % 2 == 1) * np.sign(hi - lo)  # bent, not straight


@pytest.mark.parametrize("name", SPECS)
def test_spec_loads_and_checks(name):
    """The spec loads, and check_conditions reports (7), (8) as the spec's comment says."""
    robot = vsa_pin.load_robot(ROBOTS / f"{name}.yaml")
    rep = robot.check_conditions()
    assert rep.ok is (name not in FAILING), str(rep)


@pytest.mark.parametrize("name", [s for s in SPECS if s not in FAILING])
def test_link_side_controller_holds_a_pose(name):
    """(66) at K_P = 20 N m/rad brings the arm from 0.02 rad away to the pose and holds it (≤ 1e-3 rad)."""
    robot = vsa_pin.load_robot(ROBOTS / f"{name}.yaml")
    q_des = np.clip(pose(robot), *robot.sampling_range())
    kd = 2.0 * np.sqrt(np.asarray(robot.motor_inertia) * 20.0) + 0.5 * np.asarray(robot.motor_inertia)
    ctrl = C.LinkSideController(robot, kp=20.0, kd=kd, q_des=q_des)
    plant = vsa_pin.Plant(robot, 1e-3, on_deflection="record")
    plant.reset(q_des + 0.02)
    log = vsa_pin.simulate(plant, ctrl, 15.0, 1000.0, progress=False)
    assert np.max(np.abs(log.q[-1] - q_des)) <= 1e-3
    assert not log.meta["plant_events"]
