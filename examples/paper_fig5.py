"""Fig. 5 of the paper: the stiffness family of a VSA joint, σ = 0 ... 0.175 rad.

Plots the torque ψ(φ, σ) and the stiffness ∂ψ/∂φ of the shoulder's `table` spring of
robots/vsa_arm2.yaml for several σ (the tabulated rows and values between them, blended
linearly), symmetric about φ = 0, and writes fig5.png.

Run:  python examples/paper_fig5.py [--out DIR]  (it simulates nothing: --duration has no effect)
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, argv=argv, outputs=["fig5.png"])
    robot = vsa_pin.load_robot(ROOT / "robots" / "vsa_arm2.yaml")
    spring = robot.springs.springs[0]
    plt = _cli.pyplot()

    phi = np.linspace(-0.2, 0.2, 401)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for sigma in np.linspace(0.0, 0.175, 5):
        a.plot(phi, spring.torque(phi, sigma), label=f"σ = {sigma:.4g} rad")
        b.plot(phi, spring.stiffness(phi, sigma))
        print(f"σ = {sigma:.4g} rad: stiffness {spring.stiffness(0.0, sigma):.4g} N m/rad at rest, "
              f"{spring.stiffness(0.2, sigma):.4g} at 0.2 rad")
    a.set_xlabel("deflection φ = θ − q [rad]")
    a.set_ylabel("torque ψ [N m]")
    b.set_xlabel("deflection φ [rad]")
    b.set_ylabel("stiffness ∂ψ/∂φ [N m/rad]")
    a.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.suptitle("Fig. 5: a VSA stiffness family (table spring of robots/vsa_arm2.yaml)")
    _cli.save(fig, args.out / "fig5.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
