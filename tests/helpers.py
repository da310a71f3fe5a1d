"""Helpers shared by the tests: paths, the pendulum of Fig. 1, random configurations."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import vsa_pin

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"
DATA = Path(__file__).resolve().parent / "data"
MGL = 1.0 * 9.81 * 0.5  # the pendulum of robots/pendulum.urdf [N m]
def pendulum(k: float, **overrides: float) -> vsa_pin.VSARobot:
    """The pendulum of Fig. 1 with a linear torsional spring of stiffness k [N m/rad]."""
    defaults = {
        "motor_inertia": 0.05,
        "link_damping": 0.0,
        "motor_damping": 0.0,
        "max_deflection": 3.2,
        "spring": {"type": "linear", "stiffness": k},
    }
    defaults.update(overrides)
    return vsa_pin.VSARobot.from_dict({"urdf": "pendulum.urdf", "defaults": defaults}, base_dir=ROBOTS)


def random_configurations(robot: vsa_pin.VSARobot, n: int, rng: np.random.Generator, margin: float = 0.1) -> np.ndarray:
    """n configurations inside the joint limits, ``margin`` [rad] away from them."""
    lo, hi = robot.sampling_range()
    return lo + margin + (hi - lo - 2 * margin) * rng.random((n, robot.nq))
