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


def control_step(robot: vsa_pin.VSARobot, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-call µs of (66) compute and of a bare warm-started solve_qbar along a swing."""
    t = np.arange(0.0, seconds, 1 / 3330)
    q = Q0[: robot.nq] + 0.4 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.linspace(1.0, 0.5, robot.nq)
    states = [State(0.0, qi, np.zeros(robot.nq), robot.motor_position_for(qi), np.full(robot.nq, 0.1)) for qi in q]
    ctrl = C.LinkSideController(robot, kp=20.0, kd=3.0, q_des=Q0[: robot.nq])
    times = np.empty(len(states))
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (default: the Panda)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of each run [s]")
    args = ap.parse_args()
    robot = vsa_pin.load_robot(args.spec)
    print(f"robot: {args.spec} ({robot.nq} elastic joints)")
    step, solve = control_step(robot, args.seconds)
    print(f"\n(66) LinkSideController.compute along a 3.33 kHz trajectory ({len(step)} calls)")
    print(f"  median {np.median(step):6.1f} us   p99 {np.percentile(step, 99):6.1f} us   (budget at 3.33 kHz: 300 us; target 20 us)")
    print(f"  of which solve_qbar: median {np.median(solve):6.1f} us")
    print(f"\nclosed loop (66) at 3.33 kHz, plant dt = 1/3330 s, {args.seconds:g} s with a push")
    print(f"  {'plant integrator':30s} {'x real time':>12s} {'max |q - q_ref| [rad]':>22s}")
    for name, (speed, err) in closed_loop(robot, args.seconds).items():
        print(f"  {name:30s} {speed:12.2f} {err:22.2e}")


if __name__ == "__main__":
    main()
