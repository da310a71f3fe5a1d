"""Fig. 6(b)'s low-gain response with and without link-side damping.

The 2-DoF VSA arm of robots/vsa_arm2.yaml holds Fig. 6's pose under (66) at its low gain
(K_P = 20 N m/rad, K_D = 3 N m s/rad) and is pushed at 0.5 s. Plain (66) runs in the torque
loop (56) with B_θ = B/3, as in Fig. 6. The damped run wraps (66) in
``LinkSideDamping(inner, D_L, motor_inertia=B/3)``, so the inner controller sees the same
motor. Writes link_damping.png (next to this script unless --out is given): the shoulder's
error in both runs, and prints each one's settling time to 2 % of the peak.

Run:  python examples/link_damping.py [--duration 16] [--damping 10] [--out docs/]
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
Q_DES = np.array([2.8, -0.3])  # [rad] Fig. 6's pose
PUSH = vsa_pin.Impulse(0.5, 0.55, [8.0, 3.0])


def run(damping: float | None, duration: float) -> vsa_pin.SimLog:
    """The low-gain response: plain (66) in the torque loop, or damped by ``damping`` [N m s/rad]."""
    robot = vsa_pin.load_robot(ROOT / "robots" / "vsa_arm2.yaml")
    b = np.asarray(robot.motor_inertia)
    inner = controllers.LinkSideController(robot, kp=20.0, kd=3.0, q_des=Q_DES)
    ctrl = controllers.TorqueFeedback(inner, b / 3) if damping is None else controllers.LinkSideDamping(inner, damping, motor_inertia=b / 3)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q_DES)
    return vsa_pin.simulate(plant, ctrl, duration, events=[PUSH], progress=False)


def settling(log: vsa_pin.SimLog) -> float:
    """Time [s] after the push until max |q − q_d| stays within 2 % of its peak."""
    err = np.max(np.abs(log.q - Q_DES), axis=1)
    peak = err[log.t > PUSH.t1].max()
    return float(log.t[err > 0.02 * peak][-1] - PUSH.t1)


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 16.0, argv, outputs=["link_damping.png"],
                      options=lambda ap: ap.add_argument("--damping", type=float, default=10.0, metavar="D_L",
                                                         help="D_L [N m s/rad] (default 10)"))
    plain, damped = run(None, args.duration), run(args.damping, args.duration)
    plt = _cli.pyplot()
    _, ax = plt.subplots(figsize=(8, 4))
    for log, name in ((plain, "(66) in the torque loop (56)"), (damped, f"with LinkSideDamping, D_L = {args.damping:g} N m s/rad")):
        ax.plot(log.t, log.q[:, 0] - Q_DES[0], label=f"{name}: settles in {settling(log):.2f} s")
        print(f"{name}: settles to 2 % in {settling(log):.2f} s after the push; rest |q − q_d| = {np.max(np.abs(log.q[-1] - Q_DES)):.1e} rad "
              f"(simulated in {log.meta['wall_time']:.1f} s)")
    ax.axvline(PUSH.t0, color="0.6", lw=1, ls=":")
    _cli.finish(ax, "t [s]  (dotted: the push)", "shoulder q − q_d [rad]",
                "Fig. 6(b) at K_P = 20 N m/rad: link-side damping keeps the pose and removes the swing", args.out / "link_damping.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
