"""Fig. 6 of the paper in simulation: the controllers (65), (66), (67) on a VSA arm.

Each controller runs inside the torque loop (56) (B_θ = B/3) on the 2-DoF VSA arm of
robots/vsa_arm2.yaml (σ = 0.0875 rad, springs satisfying (7)), regulating a fixed q_d
with K_P = 200 N m/rad until t = 8 s and 20 N m/rad after; the links are pushed (an
impulsive external torque) at t = 3 s and t = 11 s. Writes fig6a.png, fig6b.png,
fig6c.png (next to this script unless --out is given) and prints a summary.

Run:  python examples/paper_fig6.py [--duration 16] [--out docs/]
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import GainChange, Impulse, controllers

ROOT = Path(__file__).resolve().parents[1]
Q_DES = np.array([2.8, -0.3])  # shoulder 20° short of upright, elbow bent [rad]
KD = 3.0  # [N m s/rad]
CASES = {
    "a": ("(65) motor PD, feedback of θ", controllers.MotorPDController, "theta"),
    "b": ("(66) link-side equivalent, feedback of q̄", controllers.LinkSideController, "qbar"),
    "c": ("(67) link PD, feedback of q", controllers.LinkPDController, "q"),
}


def run(case: str, duration: float = 16.0, switch: float = 8.0, pushes=(3.0, 11.0)) -> vsa_pin.SimLog:
    """Simulate one panel of Fig. 6 and return its log."""
    robot = vsa_pin.load_robot(ROOT / "robots" / "vsa_arm2.yaml")
    _, cls, _ = CASES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.GainBelowBoundWarning)  # the bound is the point of (a)
        inner = cls(robot, kp=200.0, kd=KD, q_des=Q_DES)
    ctrl = controllers.TorqueFeedback(inner, np.asarray(robot.motor_inertia) / 3.0)
    # a spring passing its 0.25 rad range ends the run: the real joint would be switched off
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="raise")
    plant.reset(Q_DES)
    events = [GainChange(switch, kp=20.0)] if switch <= duration else []
    events += [Impulse(t, t + 0.05, [8.0, 3.0]) for t in pushes if t < duration]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.GainBelowBoundWarning)
        return vsa_pin.simulate(plant, ctrl, duration, 3330.0, events)


def summary(case: str, log: vsa_pin.SimLog, switch: float = 8.0) -> str:
    """Static error before the first push and at the end, and the oscillation left after the last push."""
    t = log.t - log.t[0]
    before = np.max(np.abs(log.q[(t > 2.5) & (t < 3.0)] - log.q_des[0]))
    text = f"({case}) {CASES[case][0]}: |q − q_d| {before:.2e} rad at K_P = 200 before the push"
    if log.meta.get("stopped"):
        return text + f"; switched off at t = {t[-1]:.2f} s ({log.meta['stopped']})"
    end = np.max(np.abs(log.q[t > t[-1] - 0.5] - log.q_des[-1]))
    swing = float(np.max(np.ptp(log.q[t > t[-1] - 2.0], axis=0)))
    return text + f", {end:.2e} rad at the end (K_P = 20); peak-to-peak in the last 2 s {swing:.2e} rad"


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 16.0, argv, outputs=[f"fig6{case}.png" for case in CASES])
    for case, (title, _, fb) in CASES.items():
        log = run(case, args.duration)
        log.plot(args.out / f"fig6{case}.png", title=f"Fig. 6({case}) in simulation: {title}", feedback=fb)
        print(summary(case, log))
    print(f"plots in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
