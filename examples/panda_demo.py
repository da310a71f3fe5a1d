"""The main job: a VSA Panda from its spec, its q̄ equilibrium, and a few seconds of simulation.

Loads robots/panda.yaml, checks conditions (7), (8), solves q̄(θ) at a pose, then
simulates the arm for a few seconds after a push on the links, the motors held at the
pose by a stiff motor-position loop (the motor PD of (65) with gravity feed-forward), and
prints a short report: the links swing on their springs, lightly damped. Writes
panda_demo.png (next to this script unless --out is given): each link's q − pose.

Run:  python examples/panda_demo.py [--spec robots/panda.yaml] [--duration 3.0] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]


def options(ap: argparse.ArgumentParser) -> None:
    """This script's own options."""
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (YAML)")
    ap.add_argument("--dt", type=float, default=1e-3, metavar="S", help="plant step [s] (default 0.001)")


def check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a plant step that is not in (0, --duration]."""
    if not 0 < args.dt <= args.duration:
        ap.error(f"--dt {args.dt:g}: must be > 0 s and at most --duration ({args.duration:g} s)")


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 3.0, argv, outputs=["panda_demo.png"], options=options, check=check)
    try:
        robot = vsa_pin.load_robot(args.spec)
    except vsa_pin.VsaPinError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{robot.spec.name or args.spec}: {robot.nq} elastic joints ({', '.join(robot.joint_names)})")
    print(robot.check_conditions())

    q_pose = np.clip(np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])[: robot.nq], robot.lower_limit, robot.upper_limit)
    theta = robot.motor_position_for(q_pose)
    t0 = time.perf_counter()
    res = vsa_pin.solve_qbar(robot, theta)
    us = (time.perf_counter() - t0) * 1e6
    print(
        f"\nq̄(θ) at the pose: {res.iterations} Newton iterations, residual {res.residual:.1e} N m, "
        f"max |q̄ − q| = {np.max(np.abs(res.q - q_pose)):.1e} rad ({us:.0f} µs, cold start)"
    )

    plant = vsa_pin.Plant(robot, args.dt, on_deflection="record")
    plant.reset(q_pose, dq=np.where(np.arange(robot.nq) % 2, 0.5, -0.5), theta=theta)  # a push: 0.5 rad/s
    hold = robot.gravity(q_pose)
    kp, kd = 5000.0, 100.0  # motor-position loop [N m/rad], [N m s/rad]
    n = int(round(args.duration / args.dt))
    peak, e0 = 0.0, plant.energy()
    times, swing = [plant.state.t], [plant.state.q - q_pose]
    t0 = time.perf_counter()
    for _ in range(n):
        s = plant.state
        plant.step(hold - kp * (s.theta - theta) - kd * s.dtheta)
        peak = max(peak, float(np.max(np.abs(s.q - q_pose))))
        times.append(plant.state.t)
        swing.append(plant.state.q - q_pose)
    wall = time.perf_counter() - t0
    s = plant.state
    print(f"\nsimulated {args.duration:g} s in {wall:.2f} s ({args.duration / wall:.1f}x real time, "
          f"{plant.substeps} RK4 sub-steps, {plant.rejected} rejected)")
    print(f"  links pushed at 0.5 rad/s, motors held by a position loop K_P = {kp:g} N m/rad")
    print(f"  peak link excursion {peak:.4f} rad, final |q − pose| {np.max(np.abs(s.q - q_pose)):.2e} rad")
    print(f"  energy {e0:.4f} J → {plant.energy():.4f} J (damping dissipates)")
    print(f"  deflection-limit events: {len(plant.events)}")
    plt = _cli.pyplot()
    _, ax = plt.subplots(figsize=(8, 4))
    for j, name in enumerate(robot.joint_names):
        ax.plot(times, np.asarray(swing)[:, j], label=name)
    _cli.finish(ax, "t [s]", "q − pose [rad]", f"{robot.spec.name or args.spec}: the links on their springs after a push, "
                f"motors held (K_P = {kp:g} N m/rad)", args.out / "panda_demo.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
