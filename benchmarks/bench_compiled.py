"""What a compiled path would gain: measured on the Panda spec (progressive springs).

Pure Python stops at about 25 µs per (66) control step and 3-4x real time for the
closed loop at 3.33 kHz. This script measures, in one run:

1. the floor: the Pinocchio calls one control cycle needs (two gravity derivatives for the
   q̄ Newton step, four ABA for the RK4 plant step), called from Python, nothing else;
2. a numba prototype (if numba is installed: ``pip install numba``) of the NumPy glue
   around those calls: the spring law, the residual, the Cholesky step and the RK4 stage
   arithmetic compiled, Pinocchio still called from Python. It is a measurement, not part
   of vsa_pin: it covers the progressive spring only;
3. vsa_pin's own solve_qbar and plant step in the same run, as the baseline.

Run:  python benchmarks/bench_compiled.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]
Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def per_call(fn, n: int = 20000) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def trajectory(robot: vsa_pin.VSARobot, seconds: float = 0.5) -> np.ndarray:
    t = np.arange(0.0, seconds, 1 / 3330)
    q = Q0 + 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.linspace(1.0, 0.5, 7)
    return np.array([robot.motor_position_for(qi) for qi in q])


def numba_prototype(robot: vsa_pin.VSARobot, thetas: np.ndarray):  # type: ignore[no-untyped-def]
    """µs per warm-started q̄ solve and per RK4 plant step with compiled glue (None without numba)."""
    try:
        from numba import njit
    except ImportError:
        return None
    g0 = robot.spring_bank().single
    kmin, kmax, dk, scale, inv_s = g0.kmin, g0.kmax, g0.dk, g0.scale, g0.inv_scale

    @njit(cache=False)
    def newton_step(G, g, theta, q, tol):  # spring, residual, Cholesky solve, step: one call
        phi = theta - q
        t = np.tanh(phi * inv_s)
        dkt = dk * t
        F = g - (kmax * phi - scale * dkt)
        res = np.max(np.abs(F))
        if res <= tol:
            return q, res, True
        J = G.copy()
        for i in range(q.shape[0]):
            J[i, i] += kmin[i] + dkt[i] * t[i]
        return q - np.linalg.solve(J, F), res, False

    @njit(cache=False)
    def predictor(q, G, theta, theta_prev):  # q̄ + (G + K)⁻¹ K Δθ at the previous solution
        phi = theta_prev - q
        t = np.tanh(phi * inv_s)
        k = kmin + dk * t * t
        J = G.copy()
        for i in range(q.shape[0]):
            J[i, i] += k[i]
        return q + np.linalg.solve(J, k * (theta - theta_prev))

    model, data = robot.model, robot.data
    gder = pin.computeGeneralizedGravityDerivatives

    def solve(theta, q, G_prev, theta_prev):  # type: ignore[no-untyped-def]
        q = predictor(q, G_prev, theta, theta_prev)
        for _ in range(50):
            G = gder(model, data, q)
            q, res, done = newton_step(G, data.g, theta, q, 1e-10)
            if done:
                return q, G
        raise RuntimeError("no convergence")

    q, G = robot.motor_position_for(np.zeros(7)) * 0 + Q0, gder(model, data, Q0)
    q, G = solve(thetas[0], q, G, thetas[0])  # compiles
    t0 = time.perf_counter()
    prev = thetas[0]
    worst = 0.0
    for th in thetas[1:]:
        q, G = solve(th, q, G, prev)
        prev = th
    solve_us = (time.perf_counter() - t0) / (len(thetas) - 1) * 1e6
    worst = float(np.max(np.abs(q - vsa_pin.solve_qbar(robot, thetas[-1]).q)))

    b_inv = 1.0 / np.asarray(robot.motor_inertia)
    d_q, d_th = np.asarray(robot.link_damping), np.asarray(robot.motor_damping)

    @njit(cache=False)
    def pre(x):  # spring torque and the link's torque input
        n = x.shape[0] // 4
        q, dq, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
        phi = th - q
        tau = kmax * phi - scale * (dk * np.tanh(phi * inv_s))
        return q, dq, tau, tau - d_q * dq

    @njit(cache=False)
    def post(x, ddq, tau, tm_b):
        n = x.shape[0] // 4
        out = np.empty_like(x)
        out[:n] = x[n : 2 * n]
        out[n : 2 * n] = ddq
        out[2 * n : 3 * n] = x[3 * n :]
        out[3 * n :] = tm_b - (tau + d_th * x[3 * n :]) * b_inv
        return out

    @njit(cache=False)
    def axpy(x, a, k):
        return x + a * k

    @njit(cache=False)
    def combine(x, h6, k1, k2, k3, k4):
        return x + h6 * (k1 + 2.0 * (k2 + k3) + k4)

    aba = pin.aba

    def f(x, tm_b):  # type: ignore[no-untyped-def]
        q, dq, tau, link = pre(x)
        return post(x, aba(model, data, q, dq, link), tau, tm_b)

    def rk4(x, tm_b, h):  # type: ignore[no-untyped-def]
        k1 = f(x, tm_b)
        k2 = f(axpy(x, 0.5 * h, k1), tm_b)
        k3 = f(axpy(x, 0.5 * h, k2), tm_b)
        k4 = f(axpy(x, h, k3), tm_b)
        return combine(x, h / 6.0, k1, k2, k3, k4)

    p = vsa_pin.Plant(robot, 1 / 3330, "fixed")
    p.reset(Q0)
    x = np.array(p.x)
    tm_b = robot.gravity(Q0) * b_inv
    rk4(x, tm_b, 1 / 3330)  # compiles
    step_us = per_call(lambda: rk4(x, tm_b, 1 / 3330), 5000)
    return solve_us, worst, step_us


def main() -> None:
    robot = vsa_pin.load_robot(ROOT / "robots" / "panda.yaml")
    model, data = robot.model, robot.data
    q, v, tau = Q0.copy(), np.full(7, 0.1), robot.gravity(Q0)
    gder_us = per_call(lambda: pin.computeGeneralizedGravityDerivatives(model, data, q))
    aba_us = per_call(lambda: pin.aba(model, data, q, v, tau))
    floor = 2 * gder_us + 4 * aba_us
    print("Pinocchio calls of one control cycle, from Python (the floor of any Python-driven loop):")
    print(f"  gravity derivative {gder_us:.2f} us x 2 + ABA {aba_us:.2f} us x 4 = {floor:.1f} us per 300 us cycle"
          f" -> at most {300.3 / floor:.0f}x real time")

    thetas = trajectory(robot)
    prev = None
    t0 = time.perf_counter()
    for th in thetas:
        prev = vsa_pin.solve_qbar(robot, th, q0=prev)
    ours = (time.perf_counter() - t0) / len(thetas) * 1e6
    p = vsa_pin.Plant(robot, 1 / 3330, "fixed")
    p.reset(Q0)
    step = per_call(lambda: p.step(tau), 5000)
    print("\nvsa_pin, pure Python (same run):")
    print(f"  solve_qbar warm-started {ours:.1f} us; plant RK4 step {step:.1f} us; cycle ~ {ours + 3 + step:.0f} us"
          f" -> ~{300.3 / (ours + 3 + step):.1f}x real time before logging")

    proto = numba_prototype(robot, thetas)
    if proto is None:
        print("\nnumba prototype: numba is not installed (pip install numba) - skipped")
        return
    solve_us, worst, step_us = proto
    print("\nnumba prototype (compiled glue, Pinocchio called from Python):")
    print(f"  q̄ solve {solve_us:.1f} us ({ours / solve_us:.1f}x faster; max |q̄ - solve_qbar| {worst:.1e} rad); "
          f"RK4 step {step_us:.1f} us ({step / step_us:.1f}x faster)")
    cycle = solve_us + 3 + step_us
    print(f"  cycle ~ {cycle:.0f} us -> ~{300.3 / cycle:.1f}x real time before logging; a C++ loop around Pinocchio "
          f"would approach the floor ({300.3 / floor:.0f}x)")


if __name__ == "__main__":
    main()
