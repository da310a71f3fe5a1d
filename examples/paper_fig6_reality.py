"""Fig. 6 under reality: the same experiment on an arm the controllers do not know exactly.

The plant is the 2-DoF VSA arm of robots/vsa_arm2.yaml with every link 20 % heavier and a
1 kg payload at the forearm; the controllers (65), (66), (67) are built on the spec as
written (the nominal model), inside the torque loop (56) (B_θ = B/3), and read 17-bit
encoders on q and θ (2π/2¹⁷ rad steps), a torque sensor with 0.01 N m of noise, all one
control cycle late. The timeline is Fig. 6's: K_P = 200 N m/rad until 8 s, 20 after, pushes
at 3 s and 11 s; each run is set beside the ideal one (exact model, exact sensors).

What it shows:
* (66) still holds a static pose, offset from q_d by what the model error predicts: the
  statics of the true arm under the nominal law (``Controller.rest_pose``), printed and drawn
  dashed. The heavier arm also lowers the closed loop's stiffness, so it swings slowly about
  that pose before it settles;
* (65) still falls at the low gain;
* (67) goes unstable sooner: its springs pass their range earlier.

Writes fig6_reality.png (next to this script unless --out is given) and prints a summary.

Run:  python examples/paper_fig6_reality.py [--duration 16] [--out docs/]
"""

from __future__ import annotations

import sys
import warnings

import _cli  # examples/_cli.py: the options every example shares
import numpy as np
import paper_fig6 as fig6

import vsa_pin
from vsa_pin import GainChange, Impulse, controllers

ENCODER = 2 * np.pi / 2**17  # [rad] one count of a 17-bit encoder
SENSORS = vsa_pin.Sensors(resolution={"q": ENCODER, "theta": ENCODER}, noise={"tau": 0.01}, delay=1, seed=0)
SWITCH, PUSHES = 8.0, (3.0, 11.0)


def robots() -> tuple[vsa_pin.VSARobot, vsa_pin.VSARobot]:
    """The nominal arm (the controllers' model) and the true one (+20 % link mass, 1 kg at the forearm)."""
    nominal = vsa_pin.load_robot(fig6.ROOT / "robots" / "vsa_arm2.yaml")
    return nominal, nominal.perturbed(mass_scale=1.2, payload=vsa_pin.Payload("forearm", 1.0))


def run(case: str, real: bool, duration: float) -> vsa_pin.SimLog:
    """One panel's run: ideal (the nominal arm, exact sensors) or real (the true arm, the sensors above)."""
    nominal, true = robots()
    _, cls, _ = fig6.CASES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.GainBelowBoundWarning)  # the bound is the point of (a)
        inner = cls(nominal, kp=200.0, kd=fig6.KD, q_des=fig6.Q_DES)
    ctrl = controllers.TorqueFeedback(inner, np.asarray(nominal.motor_inertia) / 3.0)
    plant = vsa_pin.Plant(true if real else nominal, 1 / 3330, on_deflection="raise")  # switched off past the range
    plant.reset(fig6.Q_DES)
    events = [GainChange(SWITCH, kp=20.0)] if SWITCH <= duration else []
    events += [Impulse(t, t + 0.05, [8.0, 3.0]) for t in PUSHES if t < duration]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.GainBelowBoundWarning)
        return vsa_pin.simulate(plant, ctrl, duration, 3330.0, events, sensors=SENSORS if real else None, progress=False)


def predicted_offsets() -> dict[float, np.ndarray]:
    """Per K_P [N m/rad]: q − q_d [rad] where (66) on the nominal model holds the true arm at rest."""
    nominal, true = robots()
    out = {}
    for kp in (200.0, 20.0):
        q, _ = controllers.LinkSideController(nominal, kp, fig6.KD, fig6.Q_DES).rest_pose(true)
        out[kp] = q - fig6.Q_DES
    return out


def describe(case: str, ideal: vsa_pin.SimLog, real: vsa_pin.SimLog, offsets: dict[float, np.ndarray]) -> list[str]:
    """The panel's summary lines."""
    lines = [f"({case}) {fig6.CASES[case][0]}"]
    for name, log in (("ideal", ideal), ("real ", real)):
        t = log.t - log.t[0]
        if log.meta.get("stopped"):
            lines.append(f"  {name}: switched off at t = {t[-1]:.2f} s ({log.meta['stopped']})")
            continue
        parts = []
        for kp, (a, b) in ((200.0, (SWITCH - 2.0, SWITCH)), (20.0, (t[-1] - 2.0, t[-1]))):
            window = (t > a) & (t <= b)
            if window.any():
                mean = np.mean(log.q[window] - fig6.Q_DES, axis=0)
                swing = np.ptp(log.q[window], axis=0).max()
                parts.append(f"K_P {kp:g}: mean q − q_d {np.round(mean, 4).tolist()} rad (swing {swing:.3f})")
        lines.append(f"  {name}: " + "; ".join(parts))
    if case == "b":
        for kp, off in offsets.items():
            lines.append(f"  predicted by the statics of the true arm under (66) at K_P {kp:g}: q − q_d = {np.round(off, 4).tolist()} rad")
    return lines


def plot(logs: dict[str, tuple[vsa_pin.SimLog, vsa_pin.SimLog]], offsets: dict[float, np.ndarray], path) -> None:  # type: ignore[no-untyped-def]
    plt = _cli.pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for ax, (case, (ideal, real)) in zip(axes, logs.items()):
        for log, style, name in ((ideal, "-", "ideal"), (real, "-", "real")):
            t = log.t - log.t[0]
            for j, colour in enumerate(("C0", "C1")):
                ax.plot(t, log.q[:, j] - fig6.Q_DES[j], style, color=colour, alpha=0.35 if name == "ideal" else 1.0,
                        label=f"{name}: {log.meta['joint_names'][j]}")
            if log.meta.get("stopped"):
                ax.axvline(t[-1], color="k" if name == "real" else "0.6", ls=":", lw=1)
        if case == "b":
            for kp, (a, b) in ((200.0, (0.0, SWITCH)), (20.0, (SWITCH, float(real.t[-1] - real.t[0])))):
                for j, colour in enumerate(("C0", "C1")):
                    ax.hlines(offsets[kp][j], a, b, colors=colour, linestyles="--", lw=1)
        ax.set_title(f"({case}) {fig6.CASES[case][0]}", fontsize=10)
        ax.set_ylabel("q − q_d [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]  (K_P 200 → 20 N m/rad at 8 s; pushes at 3 s and 11 s; dotted: switched off)")
    fig.suptitle("Fig. 6 under +20 % link mass, an unknown 1 kg payload, 17-bit encoders, one cycle of delay\n"
                 "(faint: the ideal run; dashed: the offset the statics predict for (66))", fontsize=10)
    _cli.save(fig, path)


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 16.0, argv, outputs=["fig6_reality.png"])
    offsets = predicted_offsets()
    logs = {case: (run(case, False, args.duration), run(case, True, args.duration)) for case in fig6.CASES}
    for case, (ideal, real) in logs.items():
        print("\n".join(describe(case, ideal, real, offsets)))
    plot(logs, offsets, args.out / "fig6_reality.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
