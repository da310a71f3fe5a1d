"""Control benchmark on the 7-DoF Panda spec: the link-side controller (66) and the closed loop.

Every figure is measured twice in one run: with the compiled kernel (``backend native``,
the default where it was built) and in pure Python (``native=False``), the baseline.

Prints:
* µs of one ``LinkSideController.compute`` (q̄ + J_q̄ᵀ K_P e + u) along a 3.33 kHz
  trajectory: median and p99 (the paper's hardware loop runs at 3.33 kHz: a 300 µs budget;
  target ≤ 20 µs), with one ``solve_qbar`` warm-started the same way;
* closed-loop simulation speed (simulated seconds per wall second, the whole ``simulate``
  call with its logging and energies) of (66) at 3.33 kHz, plant dt = 1/3330 s, per
  integrator (target ≥ 10×), and its largest link error against the same loop with a tight
  plant (adaptive, tol 1e-11);
* the cost per cycle on arms of 2, 7 and 15 joints;
* the same closed loop under reality: a controller on the nominal model of a plant with
  +20 % link mass and an unknown 1 kg payload, reading 17-bit encoders with noise and one
  cycle of delay (target >= 10x), against the ideal run in the same process.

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


def backends(spec: Path | str) -> list[tuple[str, vsa_pin.VSARobot]]:
    """The robot with the compiled kernel (if built) and in pure Python."""
    native = vsa_pin.load_robot(spec)
    out = [("native", native)] if native.backend == "native" else []
    if not out:
        print(f"(no compiled kernel: {native.native_reason})")
    return out + [("python", vsa_pin.load_robot(spec, native=False))]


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


def run_loop(robot: vsa_pin.VSARobot, seconds: float, q0: np.ndarray, events=(), **plant_options):  # type: ignore[no-untyped-def]
    """(simulated s per wall s, log) of (66) at 3.33 kHz, plant dt = 1/3330 s."""
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore", **plant_options)
    plant.reset(q0)
    ctrl = C.LinkSideController(robot, kp=20.0, kd=3.0, q_des=q0)
    t0 = time.perf_counter()
    log = vsa_pin.simulate(plant, ctrl, seconds, 3330.0, events, progress=False, log_qbar=False)
    return seconds / (time.perf_counter() - t0), log


def closed_loop(robots: list[tuple[str, vsa_pin.VSARobot]], seconds: float) -> list[tuple[str, str, float, float]]:
    """Per backend and integrator: × real time and max |q − q_ref| [rad] against a tight plant."""
    q0 = Q0[: robots[0][1].nq]
    events = [vsa_pin.Impulse(0.2, 0.25, np.full(len(q0), 3.0))]
    _, ref = run_loop(robots[0][1], seconds, q0, events, atol=1e-11, rtol=1e-11)
    out = []
    for backend, robot in robots:
        for name, kw in {"adaptive (default)": {}, "fixed (omega_max h <= 0.3)": {"integrator": "fixed"}}.items():
            speed, log = run_loop(robot, seconds, q0, events, **kw)
            out.append((backend, name, speed, float(np.max(np.abs(log.q - ref.q)))))
    return out


def scaling(native: bool | None, seconds: float = 0.3) -> list[tuple[str, int, float, float, float]]:
    """Per shipped arm of 2, 7 and 15 joints: µs per (66) compute, per plant step, per closed-loop cycle."""
    out = []
    poses = {"vsa_arm2": np.array([2.8, -0.3]), "panda": Q0, "baxter": np.zeros(15)}
    for name, q0 in poses.items():
        robot = vsa_pin.load_robot(ROOT / "robots" / f"{name}.yaml", native=native)
        step, _ = control_step(robot, seconds, q0)
        plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
        plant.reset(q0)
        hold = robot.gravity(q0)
        n = int(seconds * 3330)
        t0 = time.perf_counter()
        for _ in range(n):
            plant.step(hold)
        plant_us = (time.perf_counter() - t0) / n * 1e6
        speed, _ = run_loop(robot, seconds, q0)
        out.append((name, robot.nq, float(np.median(step)), plant_us, 300.3 / speed))
    return out


ENCODER = 2 * np.pi / 2**17
REAL_SENSORS = vsa_pin.Sensors(
    noise={"q": ENCODER, "theta": ENCODER, "tau": 0.02}, resolution={"q": ENCODER, "theta": ENCODER}, delay=1, seed=0,
)


def reality(robots: list[tuple[str, vsa_pin.VSARobot]], seconds: float) -> list[tuple[str, str, float]]:
    """Per backend: × real time of (66) ideal, and with model error and noisy, quantised, delayed sensors."""
    out = []
    for backend, nominal in robots:
        q0 = Q0[: nominal.nq]
        tip = nominal.model.frames[-1].name
        truth = nominal.perturbed(mass_scale=1.2, payload=vsa_pin.Payload(tip, 1.0))
        for name, plant_robot, sensors in (("ideal", nominal, None), ("model error + sensors", truth, REAL_SENSORS)):
            plant = vsa_pin.Plant(plant_robot, 1 / 3330, on_deflection="ignore")
            plant.reset(q0)
            ctrl = C.LinkSideController(nominal, kp=20.0, kd=3.0, q_des=q0)
            t0 = time.perf_counter()
            vsa_pin.simulate(plant, ctrl, seconds, 3330.0, progress=False, log_qbar=False, sensors=sensors)
            out.append((backend, name, seconds / (time.perf_counter() - t0)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (default: the Panda)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of each run [s]")
    args = ap.parse_args()
    robots = backends(args.spec)
    print(f"robot: {args.spec} ({robots[0][1].nq} elastic joints)")
    print("\n(66) LinkSideController.compute along a 3.33 kHz trajectory (budget at 3.33 kHz: 300 us; target 20 us)")
    print(f"  {'backend':8s} {'median us':>10s} {'p99 us':>8s} {'solve_qbar us':>14s}")
    medians = {}
    for backend, robot in robots:
        step, solve = control_step(robot, args.seconds, Q0[: robot.nq])
        medians[backend] = np.median(step)
        print(f"  {backend:8s} {np.median(step):10.1f} {np.percentile(step, 99):8.1f} {np.median(solve):14.1f}")
    if len(medians) == 2:
        print(f"  compiled / Python: {medians['python'] / medians['native']:.1f}x faster")
    print(f"\nclosed loop (66) at 3.33 kHz, plant dt = 1/3330 s, {args.seconds:g} s with a push (target >= 10x real time)")
    print(f"  {'backend':8s} {'plant integrator':28s} {'x real time':>12s} {'max |q - q_ref| [rad]':>22s}")
    for backend, name, speed, err in closed_loop(robots, args.seconds):
        print(f"  {backend:8s} {name:28s} {speed:12.2f} {err:22.2e}")
    print(f"\nreality: (66) on +20 % link mass and an unknown 1 kg payload, 17-bit encoders with noise, 1 cycle of delay "
          f"({args.seconds:g} s; target >= 10x real time)")
    print(f"  {'backend':8s} {'run':24s} {'x real time':>12s}")
    for backend, name, speed in reality(robots, args.seconds):
        print(f"  {backend:8s} {name:24s} {speed:12.2f}")
    print("\ncost per cycle by size (median (66) compute; adaptive plant step; closed-loop cycle incl. logging)")
    print(f"  {'backend':8s} {'arm':10s} {'joints':>6s} {'(66) us':>9s} {'plant us':>9s} {'cycle us':>9s} {'x real time':>12s}")
    for backend, robot in robots:
        for name, n, c, p, cyc in scaling(None if backend == "native" else False):
            print(f"  {backend:8s} {name:10s} {n:6d} {c:9.1f} {p:9.1f} {cyc:9.1f} {300.3 / cyc:12.2f}")


if __name__ == "__main__":
    main()
