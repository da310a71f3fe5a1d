"""The example every shipped arm runs: the link-side controller (66) holding a pose through a push."""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import Impulse, controllers

ROOT = Path(__file__).resolve().parents[1]


def pose(robot: vsa_pin.VSARobot) -> np.ndarray:
    """A bent pose inside the joint limits [rad]."""
    lo, hi = robot.sampling_range()
    if robot.joint_names[0] == "panda_joint1":
        return np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
    q = np.clip(np.zeros(robot.nq), lo + 0.3, hi - 0.3) + 0.3 * (np.arange(robot.nq) % 2 == 1)
    return np.clip(q, lo + 0.05, hi - 0.05)


def main(name: str, doc: str, argv: list[str] | None = None) -> int:
    """Check the spec, run (66) at K_P = 20 N m/rad with a push at 1 s, print a summary, write NAME.png."""
    args = _cli.parse(doc, 4.0, argv, outputs=[f"{name}.png"], view=True)
    robot = vsa_pin.load_robot(ROOT / "robots" / f"{name}.yaml")
    report = robot.check_conditions()
    print(f"{robot.spec.name}: {robot.nq} joints; conditions (7), (8) {'hold' if report.ok else 'FAIL'}; "
          f"alpha1 = {report.alpha1:.4g} N m/rad")
    q_des = pose(robot)
    kd = 2.0 * np.sqrt(20.0 * np.asarray(robot.motor_inertia))  # a well-damped motor loop [N m s/rad]
    ctrl = controllers.LinkSideController(robot, kp=20.0, kd=kd, q_des=q_des)
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="record")
    plant.reset(q_des)
    push = 0.2 * np.maximum(1.0, np.abs(robot.gravity(q_des)))  # a push of a fifth of the gravity load [N m]
    viewer = None if args.no_view else vsa_pin.Viewer.try_start(robot)
    try:
        log = vsa_pin.simulate(plant, ctrl, args.duration, 3330.0, [Impulse(1.0, 1.1, push)] if args.duration > 1.0 else [],
                               viewer=viewer, realtime=viewer is not None)
    finally:
        if viewer is not None:
            viewer.close()
    peak = float(np.max(np.abs(log.q - q_des)))
    print(f"pushed at 1 s: peak |q - q_d| = {peak:.3g} rad, final {log.final_error():.2e} rad; "
          f"deflection-limit events {len(log.meta['plant_events'])}")
    png = args.out / f"{name}.png"
    log.plot(png, title=f"{robot.spec.name}: link-side controller (66), K_P = 20 N m/rad, a push at 1 s")
    print(f"plot in {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], __doc__, sys.argv[2:]))
