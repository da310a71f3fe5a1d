"""Fig. 7 of the paper in simulation: the zero-torque mode, q̄ tracking q.

The link-side controller (66) with K_P = K_D = 0 (gravity compensation on q̄ only, inside
the torque loop (56)) on the 2-DoF VSA arm of robots/vsa_arm2.yaml; a person pushes the
links (external torques at t = 1 s and t = 4 s). The motor follows the link by the gravity
offset and q̄(θ), solved every 0.3 ms cycle, tracks the measured q. Writes fig7.png and
prints the tracking error.

Run:  python examples/paper_fig7.py [--duration 8] [--out docs/]
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import Impulse, controllers

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([2.2, -0.6])  # [rad]


def run(duration: float = 8.0) -> vsa_pin.SimLog:
    """Simulate Fig. 7 and return the log."""
    robot = vsa_pin.load_robot(ROOT / "robots" / "vsa_arm2.yaml")
    inner = controllers.LinkSideController(robot, kp=0.0, kd=0.0, q_des=Q0)
    ctrl = controllers.TorqueFeedback(inner, np.asarray(robot.motor_inertia) / 3.0)
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="record")
    plant.reset(Q0)
    pushes = [Impulse(1.0, 1.3, [3.0, 1.0]), Impulse(4.0, 4.3, [-3.0, -1.0])]
    return vsa_pin.simulate(plant, ctrl, duration, 3330.0, [p for p in pushes if p.t0 < duration])


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 8.0, argv, outputs=["fig7.png"])
    log = run(args.duration)
    log.plot(args.out / "fig7.png", title="Fig. 7 in simulation: zero-torque mode of (66), q̄ tracks q", feedback="qbar", energies=False)
    err = np.abs(log.qbar - log.q)
    moved = float(np.max(np.abs(log.q - log.q[0])))
    print(f"links moved by up to {moved:.3f} rad; |q̄ − q| max {err.max():.2e} rad, "
          f"in the last 0.5 s {err[log.t > log.t[-1] - 0.5].max():.2e} rad")
    print(f"plot in {args.out / 'fig7.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
