"""The Cartesian impedance controller holds the Panda's tool while a person pushes it: soft in x, stiff in z.

``CartesianImpedanceController`` puts a spring at the tool (panda_hand_tcp) of 100 N/m along
the world x axis, 5000 N/m along y and z and 100 N m/rad in rotation, with a joint-space
posture spring of 10 N m/rad (``posture_stiffness``), on the link-side equivalent pose x̄ = FK(q̄). A force
of 10 N pushes the tool along x from 1 s to 9 s, then the same force along z from 11 s to
19 s. The tool gives way twice as much in x as in z (the posture spring acts on every joint, so it stiffens x too;
``nullspace_stiffness`` instead would leave x at 100 N/m). Along z the joint springs in series, not the
controller, set the stiffness: that is how stiff the arm's VSAs make it. Each deflection is
what the statics predict (``Controller.rest_pose`` under the wrench), and after each push the
tool returns to x_d. Writes cartesian_push.png (next to this script
unless --out is given) and prints the deflections.

Run:  python examples/cartesian_push.py [--duration 22] [--out docs/]
"""

from __future__ import annotations

import sys
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np
import pinocchio as pin

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
TOOL = "panda_hand_tcp"
STIFFNESS = np.diag([100.0, 5000.0, 5000.0, 100.0, 100.0, 100.0])  # [N/m, N m/rad] along the world axes
FORCE = 10.0  # [N]
PUSHES = {"x": (1.0, 9.0, np.array([FORCE, 0.0, 0.0])), "z": (11.0, 19.0, np.array([0.0, 0.0, FORCE]))}
KD = 40.0  # [N m s/rad] on θ̇
POSTURE = 10.0  # [N m/rad] a joint-space spring toward the posture


def tool_jacobian(robot: vsa_pin.VSARobot, q: np.ndarray) -> np.ndarray:
    """The tool's 6×n Jacobian, world-aligned at the tool: a force F there acts on the joints as Jᵀ F."""
    data = robot.model.createData()
    config = robot.configuration(q)
    pin.computeJointJacobians(robot.model, data, config)
    pin.framesForwardKinematics(robot.model, data, config)
    return np.asarray(pin.getFrameJacobian(robot.model, data, robot.model.getFrameId(TOOL), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))


def setup() -> tuple[vsa_pin.VSARobot, controllers.CartesianImpedanceController, np.ndarray]:
    """The Panda, the controller holding the tool where the default pose puts it, and that pose."""
    robot = vsa_pin.load_robot(ROOT / "robots" / "panda.yaml")
    q0 = robot.default_pose()
    probe = controllers.CartesianImpedanceController(robot, TOOL, STIFFNESS, KD, np.eye(4))
    ctrl = controllers.CartesianImpedanceController(robot, TOOL, STIFFNESS, KD, probe.pose(q0), posture_stiffness=POSTURE, q_nullspace=q0)
    return robot, ctrl, q0


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 22.0, argv, outputs=["cartesian_push.png"])
    robot, ctrl, q0 = setup()
    q_rest, theta_rest = ctrl.rest_pose(q0=q0)
    x_rest = ctrl.pose(q_rest).translation
    predicted = {}
    for axis, (_, _, f) in PUSHES.items():
        wrench = np.concatenate([f, np.zeros(3)])
        q_f, _ = ctrl.rest_pose(q0=q_rest, tau_ext=lambda q, w=wrench: tool_jacobian(robot, q).T @ w)
        predicted[axis] = ctrl.pose(q_f).translation - x_rest
    # the pushes as joint torques Jᵀ F at the rest pose (the deflections are millimetres: J hardly changes)
    events = [vsa_pin.Impulse(t0, t1, tool_jacobian(robot, q_rest).T @ np.concatenate([f, np.zeros(3)])) for t0, t1, f in PUSHES.values()
              if t0 < args.duration]
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(q_rest, theta=theta_rest)
    log = vsa_pin.simulate(plant, ctrl, args.duration, events=events, progress=False)
    tool = np.array([ctrl.pose(q).translation for q in log.q]) - x_rest
    t = log.t - log.t[0]
    for axis, (t0, t1, _) in PUSHES.items():
        if t1 > args.duration:
            continue
        held = tool[(t > t1 - 0.5) & (t < t1)].mean(axis=0)
        k = "xyz".index(axis)
        print(f"{FORCE:g} N along {axis}: the tool moves {1e3 * held[k]:.2f} mm (statics predict {1e3 * predicted[axis][k]:.2f} mm), "
              f"stiffness {FORCE / held[k]:.0f} N/m at the tool")
    print(f"after the pushes: |x − x_d| = {1e3 * np.linalg.norm(tool[-1]):.3f} mm (simulated in {log.meta['wall_time']:.1f} s)")
    plt = _cli.pyplot()
    _, ax = plt.subplots(figsize=(8, 4))
    for k, name in enumerate("xyz"):
        ax.plot(t, 1e3 * tool[:, k], label=f"tool {name}")
    for axis, (t0, t1, _) in PUSHES.items():
        ax.axvspan(t0, min(t1, args.duration), color="0.9", zorder=0)
        ax.text(0.5 * (t0 + t1), ax.get_ylim()[1] * 0.9 if ax.get_ylim()[1] > 0 else 1, f"{FORCE:g} N along {axis}", ha="center", fontsize=8)
    _cli.finish(ax, "t [s]", "tool displacement [mm]", "Cartesian impedance on q̄: 100 N/m in x, 5000 N/m in z, the joint springs in series",
                args.out / "cartesian_push.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
