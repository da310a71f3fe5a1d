"""Stiffness motors in the closed loop: the Panda with 7 FSJ-like stiffness motors (14 motors) under the
generalised (66), against plain (66) on the plain Panda, in one run.

Both hold the Panda's ready pose at 3.33 kHz through a push (0.2–0.25 s, 3 N m on every joint), with
the default adaptive plant and ``simulate``'s defaults, K_P = 30 N m/rad. The plain Panda
(robots/panda.yaml) and the Panda of robots/panda_fsj.yaml (σ a motor's position, K_S = 20 N m/rad
holding σ = 0.1 rad) each run on the compiled kernel where it is built and in pure Python. Each figure is
the fastest of --repeat runs by the wall clock, taken in turns, with the process's CPU time of that
run beside it; the ratios are to plain (66) on the compiled kernel (target: the generalised (66)
compiled at ≥ 0.5).

Run:  python benchmarks/bench_via.py [--seconds 0.5] [--repeat 2]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import vsa_pin
from vsa_pin import controllers as C

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])  # [rad] the ready pose
KP = 30.0  # [N m/rad]


def run(robot: vsa_pin.VSARobot, seconds: float) -> tuple[float, float]:
    """Wall and CPU seconds of one closed-loop run of (66) holding Q0 through a push."""
    kd = 2.0 * np.sqrt(KP * np.asarray(robot.motor_inertia))  # [N m s/rad] per motor
    extra = {"sigma_des": 0.1, "ks": 20.0} if robot.nm > robot.nq else {}
    ctrl = C.LinkSideController(robot, kp=KP, kd=kd, q_des=Q0, **extra)
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
    plant.reset(Q0)
    push = [vsa_pin.Impulse(0.2, 0.25, np.full(7, 3.0))] if seconds > 0.25 else []
    t0, c0 = time.perf_counter(), time.process_time()
    vsa_pin.simulate(plant, ctrl, seconds, 3330.0, push, progress=False)
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=0.5, help="simulated time per run [s] (default 0.5)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, taken in turns; the fastest counts (default 2)")
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        robots = {"(66), plain Panda, compiled": vsa_pin.load_robot(ROOT / "robots" / "panda.yaml"),
                  "(66), plain Panda, pure Python": vsa_pin.load_robot(ROOT / "robots" / "panda.yaml", native=False),
                  "generalised (66), Panda FSJ (14 motors)": vsa_pin.load_robot(ROOT / "robots" / "panda_fsj.yaml"),
                  "generalised (66), Panda FSJ, pure Python": vsa_pin.load_robot(ROOT / "robots" / "panda_fsj.yaml", native=False)}
    best = {name: (np.inf, np.inf) for name in robots}
    for _ in range(args.repeat):
        for name, robot in robots.items():
            best[name] = min(best[name], run(robot, args.seconds))
    base_name = "(66), plain Panda, compiled"
    if robots[base_name].backend != "native":
        print(f"(no compiled kernel: {robots[base_name].native_reason}; ratios are to plain (66) in pure Python)")
        base_name = "(66), plain Panda, pure Python"
    base, base_cpu = args.seconds / best[base_name][0], args.seconds / best[base_name][1]
    print(f"Panda at 3.33 kHz, {args.seconds:g} s with a push, fastest of {args.repeat}")
    print(f"  {'run':42s} {'backend':8s} {'x real time':>11s} {'/ (66) compiled':>16s} {'by CPU time':>12s}")
    for name, robot in robots.items():
        speed, cpu = args.seconds / best[name][0], args.seconds / best[name][1]
        print(f"  {name:42s} {robot.backend:8s} {speed:11.2f} {speed / base:16.3f} {cpu / base_cpu:12.3f}")
    print("target: the generalised (66) on the Panda FSJ compiled at >= 0.5 of plain (66) compiled")


if __name__ == "__main__":
    main()
