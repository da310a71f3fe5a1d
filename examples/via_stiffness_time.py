"""Stiffness takes time: the same stiffening step with a strong and a weak stiffness motor.

The Panda of robots/panda_fsj.yaml has an FSJ-like stiffness motor in every joint (14 motors for 7
joints). Its shoulder joint panda_joint1 turns about the vertical, so its spring carries no
gravity torque: the stiffness motor meets only the mechanism's reaction ∂U/∂σ = 2k sinh(aσ)
(k = 10 N m, a = 8 /rad). The generalised link-side controller (66) holds the arm's pose and asks
for σ: 0.05 → 0.25 rad on that joint at t = 0.02 s, with a high gain K_S that saturates the motor.
It runs twice: with the shipped stiffness motor (150 N m) and with a weak one (80 N m, just above
the 72.5 N m the mechanism pushes back with at σ = 0.25 rad).

For each run it prints the time the step takes to settle within 1 % and T_min, the fastest any
input within the torque limit can do it from rest to rest (bang-bang, found by shooting:
`vsa_pin.dynamics.stiffening_time`); the run's time lies between T_min and 3 T_min. A motor below
72.5 N m could not hold σ = 0.25 rad at all: the controller refuses that target before the run
(shown last). Writes via_stiffness_time.png (next to this script unless --out is given).

About 4 s on the compiled kernel.

Run:  python examples/via_stiffness_time.py [--duration 0.1] [--out docs/]
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np
import yaml

import vsa_pin
from vsa_pin import controllers
from vsa_pin.dynamics import stiffening_time

ROOT = Path(__file__).resolve().parents[1]
Q_DES = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])  # [rad] the Panda's ready pose
JOINT, S0, S1, STEP = "panda_joint1", 0.05, 0.25, 0.02  # the step: joint, σ before and after [rad], when [s]
KS = 1e4  # [N m/rad] K_S: high, so the motor saturates


def robot_with(max_torque: float) -> vsa_pin.VSARobot:
    """robots/panda_fsj.yaml with the shoulder's stiffness motor limited to ``max_torque`` [N m]."""
    path = ROOT / "robots" / "panda_fsj.yaml"
    spec = copy.deepcopy(yaml.safe_load(path.read_text()))
    spec["joints"][JOINT] = {"stiffness_motor": {"max_motor_torque": max_torque}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        return vsa_pin.VSARobot.from_dict(spec, base_dir=path.parent)


def run(robot: vsa_pin.VSARobot, duration: float) -> tuple[vsa_pin.SimLog, float, float]:
    """The step under (66): (log, settling time within 1 % [s] after the step, T_min [s])."""
    sigma = {name: 0.1 for name in robot.joint_names}
    sigma[JOINT] = S0
    before = dict(sigma)
    sigma[JOINT] = S1
    s_ref = vsa_pin.Trajectory([0.0, STEP - 1e-9, STEP], [list(before.values()), list(before.values()), list(sigma.values())])
    kd = {m: (2.0 * np.sqrt(KS * b) if m.endswith("_sigma") else 2.0 * np.sqrt(30.0 * b))
          for m, b in zip(robot.motor_names, robot.motor_inertia)}
    ctrl = controllers.LinkSideController(robot, kp=30.0, kd=kd, q_des=Q_DES, sigma_des=s_ref, ks=KS)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(Q_DES, theta=robot.motors_for(Q_DES, list(before.values())))
    log = vsa_pin.simulate(plant, ctrl, duration, 3330.0, log_rate=None, progress=False)
    row = list(robot.joint_names[j] for j in robot.stiffness_joints).index(JOINT)
    s = np.asarray(robot.stiffness_coordinates(log.theta))[:, row]
    outside = np.flatnonzero(np.abs(s - S1) > 0.01 * abs(S1 - S0))
    settled = float(log.t[outside[-1] + 1]) - STEP
    return log, settled, stiffening_time(robot, JOINT, S0, S1, Q_DES).time


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 0.1, argv, outputs=["via_stiffness_time.png"])
    runs = {}
    for label, torque in (("strong", 150.0), ("weak", 80.0)):
        robot = robot_with(torque)
        log, settled, t_min = run(robot, args.duration)
        runs[label] = (robot, log)
        print(f"{label} stiffness motor ({torque:g} N m): sigma {S0:g} -> {S1:g} rad settles in {settled * 1e3:.1f} ms; "
              f"T_min {t_min * 1e3:.1f} ms ({settled / t_min:.2f} T_min); {args.duration / log.meta['wall_time']:.2f}x real time")
    try:
        run(robot_with(60.0), args.duration)
    except vsa_pin.StiffnessMotorError as e:
        print(f"a 60 N m stiffness motor: refused before the run: {e}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for k, (label, (robot, log)) in enumerate(runs.items()):
        row = list(robot.joint_names[j] for j in robot.stiffness_joints).index(JOINT)
        motor = robot.motor_names.index(f"{JOINT}_sigma")
        ax[0].plot(log.t * 1e3, np.asarray(robot.stiffness_coordinates(log.theta))[:, row], color=f"C{k}", label=label)
        ax[1].plot(log.t * 1e3, log.tau_m[:, motor], color=f"C{k}", label=label)
    ax[0].set_ylabel(f"sigma of {JOINT} [rad]")
    ax[1].set_ylabel("stiffness motor torque [N m]")
    ax[1].set_xlabel("t [ms]")
    for a in ax:
        a.legend()
    fig.tight_layout()
    out = args.out / "via_stiffness_time.png"
    fig.savefig(out, dpi=110)
    print(f"plot in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
