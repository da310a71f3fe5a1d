"""Safety: stiffness motors lower the stiffness before an impact on a padded wall, against staying stiff.

The arm is the 2-DoF arm of robots/vsa_arm2.urdf, its joints turning about the vertical (no
gravity along the swing), with an FSJ-like stiffness motor in each joint: the antagonistic
mechanism ψ = 2k cosh(aσ) sinh(aφ) (k = 3.125 N m, a = 8 /rad), 1365 N m/rad at rest with
σ = 0.5 rad and 50 N m/rad with σ = 0, as in examples/contact_collision.py; position motors of
1 kg m², stiffness motors of B_σ = 0.05 kg m² and 300 N m. The generalised link-side controller
(66) (K_P 200 N m/rad) drives the shoulder at 2 rad/s toward a padded wall (a box, 5·10³ N/m,
20 N s/m), aiming 0.1 rad past its face, from 0.15 rad before it with the links and the shoulder's
motor at that speed. It runs twice:

* stiff: σ stays at 0.5 rad;
* softened: the stiffness target s_d(t) steps both joints to σ = 0 three T_min before the
  expected contact, with T_min the fastest softening the stiffness motor can do from rest to
  rest (`vsa_pin.dynamics.stiffening_time`, exact for this arm at rest: its springs carry no load).

The run prints T_min and when the softening starts, then for each run the link speed just
before contact (the two agree within 2 %), σ and the joint stiffness at contact, and the two
force peaks: the impact (the links hit the pad) and the later peak (after the impact's force
has fallen to its first minimum: the springs push the links back into the wall). Beside the
impact peaks it prints what a mass on the pad's spring would give at the hand's speed, v √(k m),
with m the hand's effective mass along the pad's normal: of the links alone (1.9 kg: 161 and
164 N at the two runs' speeds) and with the motors rigidly attached (4.0 kg: 233 and 237 N).
What the run shows:

* the impact peak, softened, is a fifth lower (144 N against 181 N). It lies below the links'
  own estimate, where the stiff run's lies between the two: the stiff springs carry part of the
  motors' inertia into the impact, the soft ones hardly any, and the links' inertia sets it;
* the later peak, softened, is lower still (70 N against 124 N). The arm bounces off the pad
  in both runs. The stiff springs, wound up by the controller that goes on tracking, throw the
  links back into the wall 0.36 s after the impact's peak; the soft ones push them back 83 ms
  after it, and the arm then stays off the wall for the rest of the run.

Writes via_safety.png (next to this script unless --out is given).

About 3 s on the compiled kernel.

Run:  python examples/via_safety.py [--duration 0.5] [--out docs/]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers
from vsa_pin.dynamics import stiffening_time

ROOT = Path(__file__).resolve().parents[1]
STIFF, SOFT = 0.5, 0.0  # [rad] σ of the stiff run, and the softened target
SPEC = {
    "urdf": "vsa_arm2.urdf",
    "name": "vsa-arm2-fsj",
    "gravity": [0.0, -9.81, 0.0],  # along the joints' axes: the arm swings in a horizontal plane
    "defaults": {"motor_inertia": 1.0, "link_damping": 0.05, "motor_damping": 0.02, "max_deflection": 0.8, "sigma": STIFF,
                 "spring": {"type": "antagonistic", "torque_scale": 3.125, "rate": 8.0},
                 "stiffness_motor": {"motor_inertia": 0.05, "motor_damping": 0.05, "max_motor_torque": 300.0, "range": [0.0, 0.6]}},
}
PAD_STIFFNESS = 5e3  # [N/m]
WALL = {"name": "pad", "shape": "box", "size": [0.1, 1.0, 1.0], "xyz": [-0.55, 0.0, -0.5], "stiffness": PAD_STIFFNESS, "damping": 20.0,
        "color": [0.85, 0.85, 0.6, 0.6]}
"""Its face at x = −0.5 m: a positive shoulder angle swings the hand toward −x."""
UPPER, HAND, RADIUS = 0.5, 0.45, 0.05  # [m] shoulder to elbow, elbow to the hand's centre, the hand's sphere (the URDF)
FACE = 0.5  # [m] the pad's face from the shoulder along −x
Q_TOUCH = float(np.arcsin((FACE - RADIUS) / (UPPER + HAND)))  # [rad] where the straight arm's hand touches the face
SPEED, LEAD, PAST = 2.0, 0.15, 0.1  # [rad/s] the swing; [rad] start before the contact, aim past it
KP, KD = 200.0, 1.0  # K_P [N m/rad]; K_D [N m s/rad] on the position motors (it brakes them: keep it low)
KS = 1e3  # K_S [N m/rad]: high, so the softening step saturates the stiffness motors
MARGIN = 3.0  # the softening starts MARGIN T_min before the expected contact (a saturated step takes 1 to 3 T_min)
SHORTEST = 0.2  # [s] the shortest --duration: the contact (at 75 ms) and the impact (about 0.1 s)


def build() -> vsa_pin.VSARobot:
    """The arm with its stiffness motors, and the pad."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        robot = vsa_pin.VSARobot.from_dict(SPEC, base_dir=ROOT / "robots")
    robot.environment.add(WALL)
    return robot


def swing(robot: vsa_pin.VSARobot, s_des: float | vsa_pin.Trajectory, duration: float) -> vsa_pin.SimLog:
    """The swing into the pad under (66) with the stiffness target ``s_des``."""
    q0 = np.array([Q_TOUCH - LEAD, 0.0])
    q_end = Q_TOUCH + PAST
    kd = {m: (2.0 * np.sqrt(KS * b) if m.endswith("_sigma") else KD) for m, b in zip(robot.motor_names, robot.motor_inertia)}
    ctrl = controllers.LinkSideController(robot, kp=KP, kd=kd, q_des=lambda t: np.array([min(q0[0] + SPEED * t, q_end), 0.0]),
                                          sigma_des=s_des, ks=KS)
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
    dtheta = np.zeros(robot.nm)
    dtheta[robot.motor_names.index("shoulder")] = SPEED
    plant.reset(q0, dq=[SPEED, 0.0], theta=robot.motors_for(q0), dtheta=dtheta)
    return vsa_pin.simulate(plant, ctrl, duration, progress=False, log_rate=None)


def peaks(force: np.ndarray) -> tuple[int, int, int]:
    """(first contact, impact peak, later peak) sample indices of a force history [N]: the impact peak is the largest
    force before the force falls below half its running maximum, the later peak the largest after the first minimum
    that follows (the later index is −1 when the run ends before it)."""
    first = int(np.flatnonzero(force > 0)[0])
    f = force[first:]
    fallen = np.flatnonzero(f < 0.5 * np.maximum.accumulate(f))
    if fallen.size == 0:
        return first, first + int(np.argmax(f)), -1
    k = int(fallen[0])
    rising = np.flatnonzero(np.diff(f[k:]) >= 0)
    if rising.size == 0:
        return first, first + int(np.argmax(f[:k])), -1
    m = k + int(rising[0])
    return first, first + int(np.argmax(f[:k])), first + m + int(np.argmax(f[m:]))


def hand_row(q: np.ndarray) -> np.ndarray:
    """The hand's velocity toward the pad per joint velocity [m/rad] (its centre on the links of the URDF)."""
    return np.array([UPPER * np.cos(q[0]) + HAND * np.cos(q[0] + q[1]), HAND * np.cos(q[0] + q[1])])


def effective_mass(robot: vsa_pin.VSARobot, rigid: bool) -> float:
    """The hand's effective mass along the pad's normal at the contact [kg], 1 / (J M⁻¹ Jᵀ): of the links' M alone,
    or (``rigid``) with each joint's position motor inertia added, as if its spring were rigid."""
    q = np.array([Q_TOUCH, 0.0])
    row = hand_row(q)
    motors = [robot.motor_inertia[robot.motor_names.index(joint)] for joint in robot.joint_names]
    mass = robot.mass_matrix(q) + rigid * np.diag(motors)
    return float(1.0 / (row @ np.linalg.solve(mass, row)))


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """--duration must reach past the impact."""
    if args.duration < SHORTEST:
        ap.error(f"--duration {args.duration:g}: the arm reaches the pad at {LEAD / SPEED * 1e3:.0f} ms and the impact lasts "
                 f"about 0.1 s; give at least {SHORTEST:g} s")


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 0.5, argv, outputs=["via_safety.png"], check=_check)
    robot = build()
    t_contact = LEAD / SPEED
    t_min = max(stiffening_time(robot, joint, STIFF, SOFT, [Q_TOUCH, 0.0]).time for joint in robot.joint_names)
    t_soft = t_contact - MARGIN * t_min
    masses = {"the links alone": effective_mass(robot, False), "the motors rigidly attached": effective_mass(robot, True)}
    print(f"{robot.spec.name}: {robot.nq} joints, {robot.nm} motors ({', '.join(robot.motor_names)}), swinging at {SPEED:g} rad/s "
          f"into the pad, contact expected at t = {t_contact * 1e3:.0f} ms")
    print(f"softening sigma {STIFF:g} -> {SOFT:g} rad takes T_min = {t_min * 1e3:.1f} ms at the least (stiffening_time); "
          f"the softened run starts it {MARGIN:g} T_min before the contact, at t = {t_soft * 1e3:.1f} ms")
    stiff = [STIFF] * len(robot.stiffness_joints)
    soft = [SOFT] * len(robot.stiffness_joints)
    runs = {"stiff": STIFF, "softened": vsa_pin.Trajectory([0.0, t_soft - 1e-9, t_soft], [stiff, stiff, soft])}
    plt = _cli.pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    found = {}
    for k, (label, s_des) in enumerate(runs.items()):
        log = swing(robot, s_des, args.duration)
        t = log.t - log.t[0]
        force = np.linalg.norm(log.contact_force[:, 0], axis=1)
        first, impact, later = peaks(force)
        q, dq = log.q[first - 1], log.dq[first - 1]
        hand = float(hand_row(q) @ dq)  # toward the pad [m/s]
        s = np.asarray(robot.stiffness_coordinates(log.theta))
        stiffness = robot.joint_stiffness(log.theta[first], log.q[first])
        later_force = float(force[later]) if later >= 0 else 0.0
        found[label] = (dq[0], force[impact], later_force)
        print(f"{label}: the shoulder reaches the pad at {dq[0]:.3f} rad/s (the hand at {hand:.2f} m/s toward it) at t = {t[first] * 1e3:.1f} ms, "
              f"sigma {', '.join(f'{v:.4f}' for v in s[first])} rad, stiffness {', '.join(f'{v:.0f}' for v in stiffness)} N m/rad; "
              f"sigma within [{round(s.min(), 3) + 0.0:.3f}, {s.max():.3f}] rad over the run")
        print(f"  impact peak {force[impact]:.1f} N at t = {t[impact] * 1e3:.0f} ms; "
              + (f"later peak {later_force:.1f} N at t = {t[later] * 1e3:.0f} ms" if later >= 0 else "no later peak in the run")
              + f"; {args.duration / log.meta['wall_time']:.2f}x real time")
        print("  a mass on the pad's spring at that speed, v sqrt(k m): "
              + ", ".join(f"{hand * np.sqrt(PAD_STIFFNESS * m):.1f} N with {name} (m = {m:.2f} kg)" for name, m in masses.items()))
        ax[0].plot(t * 1e3, s[:, 0], color=f"C{k}", label=f"{label}: shoulder")
        ax[0].plot(t * 1e3, s[:, 1], "--", color=f"C{k}", label=f"{label}: elbow")
        ax[1].plot(t * 1e3, force, color=f"C{k}", label=f"{label}: impact {force[impact]:.0f} N, later {later_force:.0f} N")
        marks = [impact] + ([later] if later >= 0 else [])
        ax[1].plot(t[marks] * 1e3, force[marks], "o", color=f"C{k}")
    (v_stiff, i_stiff, l_stiff), (v_soft, i_soft, l_soft) = found.values()
    later_change = f"the later peak {100 * (1 - l_soft / l_stiff):.0f} % lower" if l_stiff > 0 else "no later peak in the stiff run"
    print(f"the same speed: {100 * abs(v_soft / v_stiff - 1):.1f} % apart; softened, the impact peak is "
          f"{100 * (1 - i_soft / i_stiff):.0f} % lower and {later_change}")
    ax[0].axvline(t_soft * 1e3, color="grey", lw=0.8, label=f"softening starts ({MARGIN:g} T_min before contact)")
    for a in ax:
        a.axvline(t_contact * 1e3, color="grey", ls=":", lw=0.8)
    _cli.label(ax[0], "sigma [rad]")
    _cli.finish(ax[1], "t [ms]", "pad force on the arm [N]", f"A swing into a padded wall at {SPEED:g} rad/s: stiff, and softened before the impact",
                args.out / "via_safety.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
