"""Helpers shared by the tests: paths, the pendulum of Fig. 1, random configurations, a pseudo-terminal to read a program by."""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable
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


def open_terminal(columns: int = 120) -> tuple[int, int]:
    """A pseudo-terminal ``(master, slave)`` of 24 × ``columns``: a program writing to ``slave`` sees a terminal (a
    progress bar needs its width), the test reads ``master`` with :func:`read_terminal`."""
    import fcntl  # POSIX only, as pseudo-terminals are
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    return master, slave


def read_terminal(fd: int, done: Callable[[str], bool], limit: float = 900.0) -> str:
    """What programs wrote to the terminal ``fd`` (a pty's master side) until ``done`` holds on it or every writer closed it.

    ``limit`` [s] only guards against a hang: callers wait for what the program prints, never for time.
    """
    text, end = "", time.monotonic() + limit
    while not done(text) and time.monotonic() < end:
        if select.select([fd], [], [], 1.0)[0]:
            try:
                chunk = os.read(fd, 4096)
            except OSError:  # EIO: the last writer closed the terminal
                break
            if not chunk:
                break
            text += chunk.decode(errors="replace")
    return text
