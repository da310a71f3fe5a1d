"""Figs. 1-3 of the paper: which systems the conditions (7), (8) admit, and why.

Prints the condition report of the pendulum of Fig. 1 with k > mgl and k < mgl, the
spring-mass chains of Fig. 2 (left: both masses driven; right: the second mass hangs on
an undriven spring) and the acrobot of Fig. 3 (passive elbow). Writes fig1.png: the
static map θ(q) = q + mgl sin(q)/k of the pendulum, one-to-one (q̄(θ) exists) only for
k > mgl.

Run:  python examples/paper_fig1_3.py [--out DIR]  (it simulates nothing: --duration has no effect)
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = {
    "pendulum_stiff": "Fig. 1, k = 10 N m/rad > mgl",
    "pendulum_soft": "Fig. 1, k = 3 N m/rad < mgl",
    "chain": "Fig. 2 (left), both masses driven",
    "chain_right": "Fig. 2 (right), second mass undriven",
    "acrobot": "Fig. 3, the acrobot (passive elbow)",
}


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, argv=argv, outputs=["fig1.png"])
    for name, title in SYSTEMS.items():
        report = vsa_pin.load_robot(ROOT / "robots" / f"{name}.yaml").check_conditions()
        verdict = "hold" if report.ok else ("(7) holds, (8) fails" if report.condition7 else "(7) fails")
        print(f"{title}: conditions {verdict}")
        for line in report.messages()[:2]:
            print(f"    {line}")
    plt = _cli.pyplot()

    q = np.linspace(-np.pi, np.pi, 721)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in ("pendulum_stiff", "pendulum_soft"):
        robot = vsa_pin.load_robot(ROOT / "robots" / f"{name}.yaml")
        theta = np.array([robot.motor_position_for([qi])[0] for qi in q])
        k = robot.joints[0].spring.stiffness_value
        ax.plot(theta, q, label=f"k = {k:g} N m/rad")
    ax.set_xlabel("motor position θ [rad]")
    ax.set_ylabel("static link position q [rad]")
    ax.set_title("Fig. 1: q̄(θ) is a function only for k > mgl = 4.905 N m")
    ax.grid(alpha=0.3)
    ax.legend()
    _cli.save(fig, args.out / "fig1.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
