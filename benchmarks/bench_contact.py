"""Contact benchmark: the Panda pressing on a table under (66), against the same run without the table.

Each figure is measured in one process, with the compiled kernel (where it was built) and in
pure Python (the reference):

* simulated seconds per wall second (``simulate`` with its logging and energies) of (66) at
  3.33 kHz, plant dt = 1/3330 s, adaptive integrator: the hand comes down onto a box table
  (2·10⁴ N/m, 40 N s/m, μ = 0.5) and presses on it (target ≥ 5× real time, compiled), and the
  same run with the table removed;
* the sub-steps the integrator took (contact is stiff: more of them);
* µs per contact evaluation (forward kinematics, broad phase, coal, the law) of one state
  in contact, against one state out of reach (the broad phase alone);
* the peak contact force of the run (the first impact; the two backends agree).

Run:  python benchmarks/bench_contact.py [--seconds 2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import vsa_pin
from vsa_pin import controllers as C

ROOT = Path(__file__).resolve().parents[1]
PRESS = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0])  # [rad] q_d − q0: the fingertips 6 cm lower, 2 cm into the table
TABLE = {"name": "table", "shape": "box", "size": [0.5, 0.6, 0.04], "xyz": [0.6, 0.0, 0.3587 - 0.02], "stiffness": 2e4,
         "damping": 40.0, "friction": 0.5}
"""Its top at z = 0.3587 m: 2.5 cm under the Panda's fingertips at its default pose."""


def run(robot: vsa_pin.VSARobot, seconds: float) -> tuple[float, int, vsa_pin.SimLog]:
    """(× real time, sub-steps, log) of (66) pressing from the default pose for ``seconds``."""
    q0 = robot.default_pose()
    ctrl = C.LinkSideController(robot, kp=100.0, kd=5.0, q_des=q0 + PRESS)
    plant = vsa_pin.Plant(robot, 1 / 3330)
    plant.reset(q0)
    wall = time.perf_counter()
    log = vsa_pin.simulate(plant, ctrl, seconds, progress=False)
    return seconds / (time.perf_counter() - wall), plant.substeps, log


def evaluation_cost(robot: vsa_pin.VSARobot, log: vsa_pin.SimLog, repeats: int = 2000) -> tuple[float, float]:
    """µs per contact evaluation of a logged state in contact, and of the default pose (out of reach)."""
    model = robot.contact_model()
    assert model is not None
    touching = np.flatnonzero(np.linalg.norm(log.contact_force[:, 0], axis=1) > 0)[-1]
    out = []
    for q, dq in ((log.q[touching], log.dq[touching]), (robot.default_pose() - PRESS, np.zeros(robot.nq))):
        x = np.tile(np.concatenate([q, dq, q, dq]), (repeats, 1))
        wall = time.perf_counter()
        robot.engine.contact_rows(model, x)
        out.append(1e6 * (time.perf_counter() - wall) / repeats)
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of the compiled runs [s] (pure Python: a quarter)")
    args = ap.parse_args()
    robots = [("native", vsa_pin.load_robot(ROOT / "robots" / "panda.yaml"))]
    if robots[0][1].backend != "native":
        print(f"(no compiled kernel: {robots[0][1].native_reason})")
        robots = []
    robots.append(("python", vsa_pin.load_robot(ROOT / "robots" / "panda.yaml", native=False)))
    print(f"{'backend':8s} {'run':12s} {'x real time':>12s} {'sub-steps/s':>12s} {'peak |F| [N]':>15s}")
    for name, robot in robots:
        seconds = args.seconds if name == "native" else args.seconds / 4
        robot.environment.add(TABLE)
        run(robot, 0.05)  # warm-up: the collision geometry and the kernel's first calls
        speed, substeps, log = run(robot, seconds)
        robot.environment.remove("table")
        free, free_substeps, _ = run(robot, seconds)
        fz = float(log.contact_peak.max())
        print(f"{name:8s} {'table':12s} {speed:12.1f} {substeps / seconds:12.0f} {fz:15.3f}")
        print(f"{name:8s} {'no table':12s} {free:12.1f} {free_substeps / seconds:12.0f} {'':>15s}")
        robot.environment.add(TABLE)
        touching, clear = evaluation_cost(robot, log, 2000 if name == "native" else 100)
        robot.environment.remove("table")
        print(f"{name:8s} contact evaluation: {touching:.1f} µs in contact, {clear:.1f} µs out of reach; "
              f"contact costs {100 * (free / speed - 1):.0f} % more wall time")


if __name__ == "__main__":
    main()
