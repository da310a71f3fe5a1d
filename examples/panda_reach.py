"""A minimum-jerk reach on the VSA Panda under the link-side controller (66), at K_P = 20 and 200.

The reference is a ``vsa_pin.Trajectory`` through two poses, 2 s apart: the classical
minimum-jerk move, at rest at both ends. (66) regulates q̄ to q_d(t) each cycle, so it tracks
with an error that the dynamics it ignores (the links' inertia while they accelerate) and
its gain set: the stiffer K_P, the smaller the error. K_D = 5 N m s/rad on the motor
velocity in both runs. Writes panda_reach.png (next to this script unless --out is given):
joint 1's reference and response, and the tracking error |q − q_d| of both runs.

Run:  python examples/panda_reach.py [--duration 4] [--out docs/]
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
READY = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])  # [rad]
REACH = np.array([0.6, 0.6, -0.3, -1.1, 0.3, 2.0, 0.8])  # [rad]
MOVE = 2.0  # [s]
GAINS = (20.0, 200.0)  # K_P [N m/rad]
KD = 5.0  # [N m s/rad]


def run(kp: float, duration: float) -> vsa_pin.SimLog:
    """The reach at gain ``kp``: from READY at rest, along the minimum-jerk path to REACH."""
    robot = vsa_pin.load_robot(ROOT / "robots" / "panda.yaml")
    path = vsa_pin.Trajectory([0.0, MOVE], [READY, REACH])
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(READY)
    ctrl = controllers.LinkSideController(robot, kp=kp, kd=KD, q_des=path)
    return vsa_pin.simulate(plant, ctrl, duration, 3330.0, progress=False)


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 4.0, argv, outputs=["panda_reach.png"])
    logs = {kp: run(kp, args.duration) for kp in GAINS}
    plt = _cli.pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    first = logs[GAINS[0]]
    top.plot(first.t, first.q_des[:, 0], "k--", lw=1, label="q_d(t), minimum jerk")
    for kp, log in logs.items():
        err = np.linalg.norm(log.q - log.q_des, axis=1)
        moving = log.t <= MOVE
        m = vsa_pin.metrics.summary(log)
        print(
            f"K_P {kp:5g} N m/rad: tracking error max {err[moving].max():.3g} rad during the move, rms {m['rms_error']:.3g} rad "
            f"over the run; |q − q_d| = {err[-1]:.3g} rad at t = {log.t[-1]:g} s; verdict {m['verdict']} "
            f"(simulated in {log.meta['wall_time']:.2f} s)"
        )
        top.plot(log.t, log.q[:, 0], label=f"q, K_P = {kp:g}")
        bottom.semilogy(log.t, np.maximum(err, 1e-6), label=f"K_P = {kp:g} N m/rad")
    top.set_ylabel("panda_joint1 [rad]")
    top.legend(fontsize=8)
    top.set_title(f"(66) on the VSA Panda: a {MOVE:g} s minimum-jerk reach, K_D = {KD:g} N m s/rad", fontsize=10)
    bottom.axvline(MOVE, color="0.6", lw=1, ls=":")
    bottom.set_ylabel("tracking error |q − q_d| [rad]")
    bottom.set_xlabel("t [s]  (dotted: the reference stops)")
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    _cli.save(fig, args.out / "panda_reach.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
