"""A 2-DoF VSA arm swung into a padded wall at the same speed, soft and stiff: the soft springs give a lower peak force.

The arm is the links of the Fig. 6 examples (robots/vsa_arm2.urdf; collision shapes: two
cylinders and the hand's sphere) with antagonistic VSAs, ψ = 2k cosh(aσ) sinh(aφ) (k = 3.125
N m, a = 8/rad): 50 N m/rad at rest with σ = 0, 1365 N m/rad with σ = 0.5 rad; each drive
reflects 1 kg m² of rotor inertia. It swings its shoulder at 2 rad/s (1.9 m/s at the hand)
into a padded wall (a plane, 5·10³ N/m, of the order of a person's arm), starting 2 cm before
it with the links and motors at that speed, while (66) (K_P 200 N m/rad, K_D 5 N m s/rad)
goes on tracking the swing. With soft springs the impact force peaks lower: the spring
decouples the rotor's inertia from the link during the impact, with stiff springs the rotor
hits too. This is why variable stiffness makes a fast arm safer. Writes contact_collision.png
(next to this script unless --out is given) and prints the peaks.

Run:  python examples/contact_collision.py [--duration 0.25] [--out docs/]
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
SPEC = {
    "urdf": "vsa_arm2.urdf",
    "name": "vsa-arm2-antagonistic",
    "defaults": {"motor_inertia": 1.0, "link_damping": 0.05, "motor_damping": 0.02, "max_deflection": 0.8,
                 "spring": {"type": "antagonistic", "torque_scale": 3.125, "rate": 8.0}},
}
SIGMAS = {"soft, σ = 0": 0.0, "stiff, σ = 0.5 rad": 0.5}
WALL = {"name": "wall", "shape": "plane", "normal": [1.0, 0.0, 0.0], "offset": -0.5, "stiffness": 5e3, "damping": 20.0,
        "color": [0.85, 0.85, 0.6, 0.6]}
"""Solid for x ≤ −0.5 m: a positive shoulder angle swings the hand toward −x."""
SPEED = 2.0  # [rad/s] of the shoulder
KP, KD = 200.0, 5.0
IMPACT = 0.08  # [s] after first touch: the impact, before the tracking controller's push builds up


def swing(sigma: float, duration: float) -> tuple[vsa_pin.SimLog, float, float]:
    """(log, speed of the hand at first touch [m/s], time of first touch [s]) of the swing at σ."""
    robot = vsa_pin.VSARobot.from_dict(SPEC, base_dir=ROOT / "robots")
    robot.sigma = [sigma, sigma]
    robot.environment.add(WALL)
    q0 = np.array([np.arcsin(0.45 / 0.95) - 0.02, 0.0])  # the hand's sphere 2 cm (of shoulder angle) before the wall
    ctrl = controllers.LinkSideController(robot, kp=KP, kd=KD, q_des=lambda t: q0 + np.array([SPEED * t, 0.0]))
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
    plant.reset(q0, dq=[SPEED, 0.0], dtheta=[SPEED, 0.0])
    log = vsa_pin.simulate(plant, ctrl, duration, progress=False, log_rate=None)
    touching = np.flatnonzero(log.contact_peak[:, 0] > 0)
    first = int(touching[0]) if touching.size else len(log.t) - 1
    speed = 0.95 * abs(log.dq[max(first - 1, 0), 0])  # the hand at 0.95 m on the straight arm
    return log, speed, float(log.t[first] - log.t[0])


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, duration=0.25, argv=argv, outputs=["contact_collision.png"])
    plt = _cli.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    peaks = {}
    for label, sigma in SIGMAS.items():
        log, speed, t_hit = swing(sigma, args.duration)
        t = log.t - log.t[0]
        force = np.linalg.norm(log.contact_force[:, 0], axis=1)
        impact = (t >= t_hit) & (t <= t_hit + IMPACT)
        peaks[label] = float(force[impact].max()) if impact.any() else 0.0
        later = float(force[t > t_hit + IMPACT].max()) if np.any(t > t_hit + IMPACT) else 0.0
        print(f"{label}: the hand hits at {speed:.2f} m/s (t = {t_hit:.3f} s); impact peak {peaks[label]:.1f} N, "
              f"then the tracking controller pushes with up to {later:.1f} N; {args.duration / log.meta['wall_time']:.0f}x real time")
        ax.plot(t, force, label=f"{label}: impact peak {peaks[label]:.0f} N")
    soft, stiff = peaks.values()
    print(f"the soft springs lower the impact peak by {100 * (1 - soft / stiff):.0f} %")
    _cli.finish(ax, "t [s]", "wall force on the arm [N]", "A swing into a padded wall at 1.9 m/s: soft σ against stiff σ", args.out / "contact_collision.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
