"""Position and stiffness regulated together: a reach while the stiffness goes from soft to stiff.

The 2-DoF arm of robots/qbmove_arm2.yaml has two motors in every joint, each pulling on the link
through one exponential spring (qbmove-like): 4 motors for 2 joints. The generalised link-side
controller (66) (docs/theory.md, "The general VIA model") moves the links along a reference
q_d(t) and, over the second half of the reach, the stiffness coordinates s = (θ_a − θ_b)/2 from
soft (s_d = 0.02 rad, about 60 / 30 N m/rad at rest) to stiff (s_d = 0.25 rad, about 7× that).
The stiffness is the motors' co-contraction: both motors of a joint move apart while their mean
moves the link.

Prints the final link and stiffness errors, the joint stiffness K = ∂²U/∂q² at the start and at the
end, the largest motor torques and the real-time factor. Writes via_reach.png (next to this
script unless --out is given): the links, the stiffness coordinates and K over time.

About 2 s on the compiled kernel.

Run:  python examples/via_reach.py [--duration 2.5] [--out docs/]
"""

from __future__ import annotations

import warnings
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
Q0, Q1 = np.array([0.0, 0.0]), np.array([0.8, -0.6])  # [rad] start and end of the reach
SOFT, STIFF = 0.02, 0.25  # [rad] the stiffness coordinates' targets before and after
REACH = (0.2, 1.7)  # [s] the reach's start and end; the stiffening runs over its second half
KP = 150.0  # [N m/rad] K_P on the links


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 2.5, argv, outputs=["via_reach.png"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        robot = vsa_pin.load_robot(ROOT / "robots" / "qbmove_arm2.yaml")
    t0, t1 = REACH
    q_ref = vsa_pin.Trajectory([0.0, t0, t1], [Q0, Q0, Q1])
    s_ref = vsa_pin.Trajectory([0.0, 0.5 * (t0 + t1), t1], [[SOFT, SOFT], [SOFT, SOFT], [STIFF, STIFF]])
    kd = 2.0 * np.sqrt(KP * np.asarray(robot.motor_inertia))  # [N m s/rad] per motor: a well-damped motor loop
    ctrl = controllers.LinkSideController(robot, kp=KP, kd=kd, q_des=q_ref, sigma_des=s_ref, ks=40.0)
    plant = vsa_pin.Plant(robot, 1 / 1000)
    plant.reset(Q0, theta=robot.motors_for(Q0, [SOFT, SOFT]))
    log = vsa_pin.simulate(plant, ctrl, args.duration, 1000.0, progress=False)
    s = np.asarray(robot.stiffness_coordinates(log.theta))
    K = np.array([robot.joint_stiffness(th, q) for th, q in zip(log.theta, log.q)])
    q_end, s_end = q_ref.position(args.duration), s_ref.position(args.duration)
    print(f"{robot.spec.name}: {robot.nq} joints, {robot.nm} motors ({', '.join(robot.motor_names)}), {log.meta['backend']}")
    print(f"final |q − q_d| {np.max(np.abs(log.q[-1] - q_end)):.2e} rad, final |s − s_d| {np.max(np.abs(s[-1] - s_end)):.2e} rad")
    for j, name in enumerate(robot.joint_names):
        print(f"  {name}: stiffness K {K[0, j]:.1f} N m/rad at the start, {K[-1, j]:.1f} N m/rad at the end ({K[-1, j] / K[0, j]:.1f}x)")
    print(f"largest |tau_m| per motor: {', '.join(f'{n} {v:.1f}' for n, v in zip(robot.motor_names, np.max(np.abs(log.tau_m), axis=0)))} N m")
    print(f"{args.duration / log.meta['wall_time']:.2f}x real time")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for j, name in enumerate(robot.joint_names):
        ax[0].plot(log.t, log.q[:, j], label=f"q {name}")
        ax[0].plot(log.t, log.q_des[:, j], "--", color=f"C{j}", lw=0.8)
        ax[1].plot(log.t, s[:, j], label=f"s {name}")
        ax[2].plot(log.t, K[:, j], label=f"K {name}")
    ax[1].plot(log.t, [s_ref.position(t)[0] for t in log.t], "k--", lw=0.8, label="s_d")
    ax[0].set_ylabel("q [rad]")
    ax[1].set_ylabel("s [rad]")
    ax[2].set_ylabel("K [N m/rad]")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.legend(fontsize=7)
    fig.tight_layout()
    out = args.out / "via_reach.png"
    fig.savefig(out, dpi=110)
    print(f"plot in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
