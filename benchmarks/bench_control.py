"""Control benchmark on the 7-DoF Panda spec: the link-side controller (66) and the closed loop.

Prints, in one run on this machine:
* µs of one ``LinkSideController.compute`` (q̄ + J_q̄ᵀ K_P e + u) along a 3.33 kHz
  trajectory: median and p99 (the paper's hardware loop runs at 3.33 kHz: a 300 µs budget),
  with one ``solve_qbar`` warm-started the same way as the baseline part of it;
* closed-loop simulation speed (simulated seconds per wall second) of (66) at 3.33 kHz,
  plant dt = 1/3330 s, per integrator, and its largest link error against the same loop
  with a tight plant (adaptive, tol 1e-11);

Run:  python benchmarks/bench_control.py [--spec robots/panda.yaml] [--seconds 2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin.plant import State

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def control_step(robot: vsa_pin.VSARobot, seconds: float, q0: np.ndarray = Q0) -> tuple[np.ndarray, np.ndarray]:
    """Per-call µs of (66) compute and of a bare warm-started solve_qbar along a swing about q0."""
    t = np.arange(0.0, seconds, 1 / 3330)
    q = q0 + 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.linspace(1.0, 0.5, robot.nq)
    states = [State(0.0, qi, np.zeros(robot.nq), robot.motor_position_for(qi), np.full(robot.nq, 0.1)) for qi in q]
    ctrl = C.LinkSideController(robot, kp=20.0, kd=3.0, q_des=q0)
    times = np.empty(len(states))  # per call
    clock = time.perf_counter
    for i, s in enumerate(states):
        t0 = clock()
        ctrl.compute(s)
        times[i] = clock() - t0
    solve = np.empty(len(states))
    prev = None
    for i, s in enumerate(states):
        t0 = clock()
        prev = vsa_pin.solve_qbar(robot, s.theta, q0=prev)
        solve[i] = clock() - t0
    return times[1:] * 1e6, solve[1:] * 1e6


def closed_loop(robot: vsa_pin.VSARobot, seconds: float) -> dict[str, tuple[float, float]]:
    """Simulated s per wall s of (66) at 3.33 kHz, and max |q − q_ref| [rad] vs a tight plant."""
    events = [vsa_pin.Impulse(0.2, 0.25, np.full(robot.nq, 3.0))]

    def run(**kw):  # type: ignore[no-untyped-def]
        plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore", **kw)
        plant.reset(Q0[: robot.nq])
        ctrl = C.LinkSideController(robot, kp=20.0, kd=3.0, q_des=Q0[: robot.nq])
        t0 = time.perf_counter()
        log = vsa_pin.simulate(plant, ctrl, seconds, 3330.0, events, progress=False, log_qbar=False)
        return seconds / (time.perf_counter() - t0), log

    _, ref = run(atol=1e-11, rtol=1e-11)
    out = {}
    for name, kw in {"fixed (omega_max h <= 0.3)": {"integrator": "fixed"}, "adaptive (default)": {}}.items():
        speed, log = run(**kw)
        out[name] = (speed, float(np.max(np.abs(log.q - ref.q))))
    return out


def scaling(seconds: float = 0.3) -> list[tuple[str, int, float, float, float]]:
    """Per shipped arm of 2, 7 and 15 joints: µs per (66) compute, per plant step, per closed-loop cycle."""
    out = []
    poses = {"vsa_arm2": np.array([2.8, -0.3]), "panda": Q0, "baxter": np.zeros(15)}
    for name, q0 in poses.items():
        robot = vsa_pin.load_robot(ROOT / "robots" / f"{name}.yaml")
        step, _ = control_step(robot, seconds, q0)
        plant = vsa_pin.Plant(robot, 1 / 3330, "fixed", on_deflection="ignore")
        plant.reset(q0)
        hold = robot.gravity(q0)
        n = int(seconds * 3330)
        t0 = time.perf_counter()
        for _ in range(n):
            plant.step(hold)
        plant_us = (time.perf_counter() - t0) / n * 1e6
        plant.reset(q0)
        ctrl = C.LinkSideController(robot, kp=20.0, kd=3.0, q_des=q0)
        t0 = time.perf_counter()
        vsa_pin.simulate(plant, ctrl, seconds, 3330.0, progress=False, log_qbar=False)
        cycle_us = (time.perf_counter() - t0) / n * 1e6
        out.append((name, robot.nq, float(np.median(step)), plant_us, cycle_us))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (default: the Panda)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of each run [s]")
    args = ap.parse_args()
    robot = vsa_pin.load_robot(args.spec)
    print(f"robot: {args.spec} ({robot.nq} elastic joints)")
    step, solve = control_step(robot, args.seconds, Q0[: robot.nq])
    print(f"\n(66) LinkSideController.compute along a 3.33 kHz trajectory ({len(step)} calls)")
    print(f"  median {np.median(step):6.1f} us   p99 {np.percentile(step, 99):6.1f} us   (budget at 3.33 kHz: 300 us; target 20 us)")
    print(f"  of which solve_qbar: median {np.median(solve):6.1f} us")
    print(f"\nclosed loop (66) at 3.33 kHz, plant dt = 1/3330 s, {args.seconds:g} s with a push")
    print(f"  {'plant integrator':30s} {'x real time':>12s} {'max |q - q_ref| [rad]':>22s}")
    for name, (speed, err) in closed_loop(robot, args.seconds).items():
        print(f"  {name:30s} {speed:12.2f} {err:22.2e}")
    print("\ncost per cycle by size (median (66) compute; fixed-RK4 plant step; closed-loop cycle incl. logging)")
    print(f"  {'arm':10s} {'joints':>6s} {'(66) us':>9s} {'plant us':>9s} {'cycle us':>9s} {'x real time':>12s}")
    for name, n, c, p, cyc in scaling():
        print(f"  {name:10s} {n:6d} {c:9.1f} {p:9.1f} {cyc:9.1f} {300.3 / cyc:12.2f}")


if __name__ == "__main__":
    main()
