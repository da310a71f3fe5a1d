"""The main job: a VSA Panda from its spec, its q̄ equilibrium, and a few seconds of simulation.

Loads robots/panda.yaml, checks conditions (7), (8), solves q̄(θ) at a pose, then
simulates the arm for a few seconds after a push on the links, the motors held at the
pose by a stiff motor-position loop (the motor PD of (65) with gravity feed-forward), and
prints a short report: the links swing on their springs, lightly damped.

Run:  python examples/panda_demo.py [--spec robots/panda.yaml] [--duration 3.0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (YAML)")
    ap.add_argument("--duration", type=float, default=3.0, help="simulated time [s]")
    ap.add_argument("--dt", type=float, default=1e-3, help="plant step [s]")
    args = ap.parse_args(argv)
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
    t0 = time.perf_counter()
    for _ in range(n):
        s = plant.state
        plant.step(hold - kp * (s.theta - theta) - kd * s.dtheta)
        peak = max(peak, float(np.max(np.abs(s.q - q_pose))))
    wall = time.perf_counter() - t0
    s = plant.state
    print(f"\nsimulated {args.duration:g} s in {wall:.2f} s ({args.duration / wall:.1f}x real time, "
          f"{plant.substeps} RK4 sub-steps, {plant.rejected} rejected)")
    print(f"  links pushed at 0.5 rad/s, motors held by a position loop K_P = {kp:g} N m/rad")
    print(f"  peak link excursion {peak:.4f} rad, final |q − pose| {np.max(np.abs(s.q - q_pose)):.2e} rad")
    print(f"  energy {e0:.4f} J → {plant.energy():.4f} J (damping dissipates)")
    print(f"  deflection-limit events: {len(plant.events)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
