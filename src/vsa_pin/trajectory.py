"""Reference trajectories q_d(t): smooth paths through waypoints, for any controller's target."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BPoly

from .exceptions import VsaPinError

__all__ = ["Trajectory"]

FloatArray = NDArray[np.float64]


class Trajectory:
    """A smooth joint-space path q_d(t) [rad] through waypoints at given times [s].

    Between waypoints it is a quintic, the minimum-jerk one for its end conditions: the
    position, velocity and acceleration (zero) given at each waypoint. It starts and ends at
    rest (zero velocity and acceleration), and passes through interior waypoints without
    stopping: the velocity there is the mean slope of the two pieces around it, or zero where
    the path turns back on that joint (so it never overshoots a waypoint). With two waypoints
    it is the classical minimum-jerk move p₀ + (p₁ − p₀)(10s³ − 15s⁴ + 6s⁵). Before the first
    time it holds the first waypoint, after the last the last.

    ``t`` is the time since the start of the run, the clock of events.

    Args:
        times: Waypoint times [s], strictly increasing, at least two.
        positions: One row per waypoint, one column per joint [rad or m] (a mapping per row is
            not accepted here: give the robot's joint order).
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike) -> None:
        t = np.asarray(times, dtype=float).reshape(-1)
        p = np.asarray(positions, dtype=float)
        if p.ndim == 1:
            p = p.reshape(-1, 1)
        if t.size < 2:
            raise VsaPinError(f"a trajectory needs at least two waypoints (got {t.size})")
        if p.ndim != 2 or p.shape[0] != t.size:
            raise VsaPinError(f"a trajectory needs one row of positions per time: {t.size} times, positions of shape {p.shape}")
        if not np.all(np.isfinite(t)):
            raise VsaPinError(f"trajectory times must be finite (got {t.tolist()})")
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise VsaPinError(f"trajectory times must increase: t[{i + 1}] = {t[i + 1]:g} s is not after t[{i}] = {t[i]:g} s")
        if not np.all(np.isfinite(p)):
            i, j = (int(k) for k in np.argwhere(~np.isfinite(p))[0])
            raise VsaPinError(f"trajectory waypoint {i} is not finite for joint {j}")
        self.times = t
        self.positions = p
        slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
        v = np.zeros_like(p)
        if len(t) > 2:
            inner = 0.5 * (slopes[:-1] + slopes[1:])
            v[1:-1] = np.where(slopes[:-1] * slopes[1:] > 0, inner, 0.0)
        derivatives = np.stack([p, v, np.zeros_like(p)], axis=1)  # (waypoints, 3, joints)
        self._poly = BPoly.from_derivatives(t, derivatives)
        self._vel = self._poly.derivative(1)
        self._acc = self._poly.derivative(2)

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.positions.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first waypoint to the last [s]."""
        return float(self.times[-1] - self.times[0])

    def _at(self, f: Any, t: float | ArrayLike, hold: bool) -> FloatArray:
        tt = np.asarray(t, dtype=float)
        inside = np.clip(tt, self.times[0], self.times[-1])
        out = np.asarray(f(inside), dtype=float)
        if not hold:  # derivatives are zero outside the waypoints' span
            outside = (tt < self.times[0]) | (tt > self.times[-1])
            out = np.where(np.expand_dims(outside, -1), 0.0, out)
        return out

    def position(self, t: float | ArrayLike) -> FloatArray:
        """q_d(t) [rad]; an array of times gives one row per time."""
        return self._at(self._poly, t, True)

    def velocity(self, t: float | ArrayLike) -> FloatArray:
        """q̇_d(t) [rad/s]."""
        return self._at(self._vel, t, False)

    def acceleration(self, t: float | ArrayLike) -> FloatArray:
        """q̈_d(t) [rad/s²]."""
        return self._at(self._acc, t, False)

    __call__ = position

    def check(self, joint_names: Sequence[str], lower: ArrayLike, upper: ArrayLike) -> None:
        """Refuse a trajectory for another joint count, or with a waypoint outside the joint limits."""
        if self.nq != len(joint_names):
            raise VsaPinError(f"the trajectory has {self.nq} joints, the robot {len(joint_names)} ({', '.join(joint_names)})")
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        for i, row in enumerate(self.positions):
            bad = np.flatnonzero((row < lo - 1e-12) | (row > hi + 1e-12))
            if bad.size:
                j = int(bad[0])
                raise VsaPinError(
                    f"trajectory waypoint {i} (t = {self.times[i]:g} s): joint '{joint_names[j]}' at {row[j]:g} is "
                    f"outside its limits [{lo[j]:g}, {hi[j]:g}]"
                )

    def __repr__(self) -> str:
        return f"Trajectory({len(self.times)} waypoints, {self.times[0]:g}–{self.times[-1]:g} s, {self.nq} joints)"
