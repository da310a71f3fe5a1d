"""Core benchmark: q̄ solves and plant steps on the 7-DoF Panda spec (robots/panda.yaml).

Prints, in one run on this machine (each timing the best of ``--repeat`` runs):

* q̄ solves warm-started along a 3.33 kHz trajectory: µs per solve and iterations, for
  ``solve_qbar`` (Newton from the previous q̄, Newton from the previous result, i.e. the
  first-order prediction, and the contraction (48)), and the same sequence solved by
  ``scipy.optimize.root`` (MINPACK "hybr", the analytic Jacobian, tol 1e-12) as the
  baseline, started from the previous solution and, like-for-like, from our prediction;
* the passive plant (τ_m held at the gravity torque, started deflected by 0.05 rad,
  the spec's damping): µs per 1 ms step, times faster than real time, and the largest
  link error against a DOP853 reference (rtol = atol = 1e-12) over 2 s, per integrator.

Run:  python benchmarks/bench_core.py [--spec robots/panda.yaml] [--seconds 1.0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def best_of(repeat: int, run: Callable[[], object]) -> tuple[float, object]:
    """Smallest wall time [s] of ``repeat`` runs, and the last run's value."""
    best, value = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = run()
        best = min(best, time.perf_counter() - t0)
    return best, value


def trajectory(robot: vsa_pin.VSARobot, seconds: float, rate: float = 3330.0) -> np.ndarray:
    """Motor positions θ(t) of a smooth 0.5 Hz swing of every joint, sampled at ``rate``."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    q = Q0[: robot.nq] + 0.4 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.linspace(1.0, 0.5, robot.nq)
    return np.array([robot.motor_position_for(qi) for qi in q])


def bench_qbar(robots: dict[str, vsa_pin.VSARobot], thetas: np.ndarray, repeat: int) -> dict[str, tuple[float, float, float]]:
    """Per backend and method: µs per solve, mean and max iterations (function evaluations for scipy)."""
    out = {}
    for backend, robot in robots.items():
        out.update({f"{backend:6s} {k}": v for k, v in _ours(robot, thetas, repeat).items()})
    return out | _scipy(robots["python"], thetas, repeat)


def _ours(robot: vsa_pin.VSARobot, thetas: np.ndarray, repeat: int) -> dict[str, tuple[float, float, float]]:
    n = len(thetas)

    def ours(method: str, chain: bool) -> Callable[[], list[int]]:
        def run() -> list[int]:
            prev: object = thetas[0].copy()
            iters = []
            for th in thetas:
                res = vsa_pin.solve_qbar(robot, th, q0=prev, method=method)
                prev = res if chain else res.q
                iters.append(res.iterations)
            return iters

        return run

    out = {}
    for name, run in {
        "newton, q0 = previous q": ours("newton", False),
        "newton, q0 = previous result": ours("newton", True),
        "fixed_point, q0 = previous q": ours("fixed_point", False),
    }.items():
        wall, iters = best_of(1 if "fixed" in name else repeat, run)
        out[name] = (wall / n * 1e6, float(np.mean(iters)), float(np.max(iters)))
    return out


def _scipy(robot: vsa_pin.VSARobot, thetas: np.ndarray, repeat: int) -> dict[str, tuple[float, float, float]]:
    n = len(thetas)
    out = {}
    bank = robot.spring_bank()

    def fun(q: np.ndarray, th: np.ndarray) -> np.ndarray:
        return robot.gravity(q) - bank.torque(th - q)

    def jac(q: np.ndarray, th: np.ndarray) -> np.ndarray:
        J = robot.gravity_jacobian(q)
        J[np.diag_indices(robot.nq)] += bank.stiffness(th - q)
        return J

    starts, prev = [], None
    for th in thetas:  # the starts our warm start uses, for a like-for-like scipy row
        starts.append(th if prev is None else prev.predict(th))
        prev = vsa_pin.solve_qbar(robot, th, q0=prev)

    def scipy_chain() -> list[int]:
        prev, nfev = thetas[0].copy(), []
        for th in thetas:
            sol = root(fun, prev, args=(th,), jac=jac, method="hybr", tol=1e-12)
            prev = sol.x
            nfev.append(sol.nfev)
        return nfev

    def scipy_predicted() -> list[int]:
        return [root(fun, q0, args=(th,), jac=jac, method="hybr", tol=1e-12).nfev for th, q0 in zip(thetas, starts)]

    for name, run in {"scipy  root, q0 = previous x": scipy_chain, "scipy  root, q0 = our prediction": scipy_predicted}.items():
        wall, nfev = best_of(repeat, run)
        out[name] = (wall / n * 1e6, float(np.mean(nfev)), float(np.max(nfev)))
    return out


def bench_plant(robot: vsa_pin.VSARobot, repeat: int, seconds: float = 2.0, dt: float = 1e-3) -> dict[str, tuple[float, float, float]]:
    """Per integrator: µs per step, times real time, max |q − q_ref| [rad]."""
    tau_m = robot.gravity(Q0)
    theta0 = robot.motor_position_for(Q0) + 0.05 * np.where(np.arange(robot.nq) % 2, 1.0, -1.0)
    probe = vsa_pin.Plant(robot, dt, on_deflection="ignore")
    probe.reset(Q0, theta=theta0)
    x0 = probe.x
    ref_wall, ref = best_of(
        1,
        lambda: solve_ivp(lambda t, x: probe.dynamics(x, tau_m), (0.0, seconds), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True),
    )
    out = {"reference DOP853 1e-12": (ref_wall / (seconds / dt) * 1e6, seconds / ref_wall, 0.0)}
    n = int(round(seconds / dt))
    t = dt * np.arange(1, n + 1)
    q_ref = ref.sol(t)[: robot.nq].T
    for name, kwargs in {
        "adaptive (default, tol 1e-8)": {},
        "adaptive, tol 1e-6": {"atol": 1e-6, "rtol": 1e-6},
        "fixed (omega_max h <= 0.3)": {"integrator": "fixed"},
    }.items():
        def run() -> np.ndarray:
            p = vsa_pin.Plant(robot, dt, on_deflection="ignore", **kwargs)
            p.reset(Q0, theta=theta0)
            qs = np.empty((n, robot.nq))
            for i in range(n):
                p.step(tau_m)
                qs[i] = p.x[: robot.nq]
            return qs

        wall, qs = best_of(repeat, run)
        out[name] = (wall / n * 1e6, seconds / wall, float(np.max(np.abs(qs - q_ref))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default=str(ROOT / "robots" / "panda.yaml"), help="VSA spec (default: the Panda)")
    ap.add_argument("--seconds", type=float, default=1.0, help="length of the q̄ trajectory [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing; the best is kept")
    args = ap.parse_args()
    robots = {"python": vsa_pin.load_robot(args.spec, native=False)}
    native = vsa_pin.load_robot(args.spec)
    if native.backend == "native":
        robots = {"native": native, **robots}
    else:
        print(f"(no compiled kernel: {native.native_reason})")
    robot = robots["python"]
    print(f"robot: {args.spec} ({robot.nq} elastic joints)")
    thetas = trajectory(robot, args.seconds)
    print(f"\nq̄ solves warm-started along a 3.33 kHz trajectory ({len(thetas)} solves, tol 1e-10 N m)")
    q = bench_qbar(robots, thetas, args.repeat)
    base = q["scipy  root, q0 = previous x"][0]
    print(f"  {'backend method':41s} {'us/solve':>9s} {'mean it':>8s} {'max it':>7s} {'vs scipy':>9s}")
    for name, (us, mean, mx) in q.items():
        label = " (function evaluations)" if "scipy" in name else ""
        print(f"  {name:41s} {us:9.1f} {mean:8.2f} {mx:7.0f} {base / us:8.1f}x{label}")
    print("\npassive plant, dt = 1 ms, 2 s, started deflected by 0.05 rad, tau_m = g(q0)")
    print(f"  {'backend integrator':41s} {'us/step':>9s} {'x real time':>12s} {'max |q - q_ref| [rad]':>22s}")
    for backend, r in robots.items():
        for name, (us, rt, err) in bench_plant(r, args.repeat).items():
            if backend == "python" or "reference" not in name:
                print(f"  {backend:6s} {name:34s} {us:9.1f} {rt:12.1f} {err:22.2e}")


if __name__ == "__main__":
    main()
