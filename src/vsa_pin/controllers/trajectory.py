"""Reference trajectories q_d(t): smooth paths through waypoints, for any controller's target."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from ..exceptions import TrajectoryError

__all__ = ["Trajectory"]

FloatArray = NDArray[np.float64]


class Trajectory:
    """A smooth joint-space path q_d(t) [rad] through waypoints at given times [s].

    Between waypoints it is a quintic, the minimum-jerk one for its end conditions: the
    position, velocity and acceleration (zero) given at each waypoint. It starts and ends at
    rest (zero velocity and acceleration), and passes through interior waypoints without
    stopping: the velocity there is the smaller of the two pieces' slopes, or zero where the
    path turns back on that joint. With end velocities between 0 and its slope a quintic
    piece of zero end accelerations is monotone, so the path never overshoots a waypoint and
    stays within the waypoints' range. With two waypoints
    it is the classical minimum-jerk move p₀ + (p₁ − p₀)(10s³ − 15s⁴ + 6s⁵). Before the first
    time it holds the first waypoint, after the last the last.

    ``t`` is the time since the start of the run, the clock of events.

    Args:
        times: Waypoint times [s], strictly increasing, at least two.
        positions: One row per waypoint, one column per joint [rad or m] (a mapping per row is
            not accepted here: give the robot's joint order).
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike) -> None:
        t = _array(times, "trajectory times must be numbers [s]").reshape(-1)
        if isinstance(positions, (list, tuple)):
            sizes = [len(row) if isinstance(row, (Sequence, np.ndarray)) and not isinstance(row, str) else 1 for row in positions]
            if len(set(sizes)) > 1:
                i = next(k for k, n in enumerate(sizes) if n != sizes[0])
                raise TrajectoryError(
                    f"trajectory waypoint {i} has {sizes[i]} position{'s' * (sizes[i] != 1)}, waypoint 0 has {sizes[0]}: "
                    "every waypoint needs one per joint"
                )
        p = _array(positions, "trajectory positions must be numbers [rad or m], one row per waypoint and one column per joint")
        if p.ndim == 1:
            p = p.reshape(-1, 1)
        if t.size < 2:
            raise TrajectoryError(f"a trajectory needs at least two waypoints (got {t.size})")
        if p.ndim != 2 or p.shape[0] != t.size:
            raise TrajectoryError(f"a trajectory needs one row of positions per time: {t.size} times, positions of shape {p.shape}")
        if not np.all(np.isfinite(t)):
            raise TrajectoryError(f"trajectory times must be finite (got {t.tolist()})")
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise TrajectoryError(f"trajectory times must increase: t[{i + 1}] = {t[i + 1]:g} s is not after t[{i}] = {t[i]:g} s")
        if not np.all(np.isfinite(p)):
            i, j = (int(k) for k in np.argwhere(~np.isfinite(p))[0])
            raise TrajectoryError(f"trajectory waypoint {i} is not finite for joint {j}")
        self.times = t
        self.positions = p
        slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
        v = np.zeros_like(p)
        if len(t) > 2:
            inner = np.sign(slopes[1:]) * np.minimum(np.abs(slopes[:-1]), np.abs(slopes[1:]))
            v[1:-1] = np.where(slopes[:-1] * slopes[1:] > 0, inner, 0.0)
        derivatives = np.stack([p, v, np.zeros_like(p)], axis=1)  # (waypoints, 3, joints)
        from scipy.interpolate import BPoly  # here: importing it costs 0.4 s at start-up

        self._poly = BPoly.from_derivatives(t, derivatives)
        self._vel = self._poly.derivative(1)
        self._acc = self._poly.derivative(2)

    @classmethod
    def load(cls, path: str | Path, joint_names: Sequence[str]) -> Trajectory:
        """A trajectory from a file of times [s] and waypoints [rad], for a robot with ``joint_names``.

        * CSV (``.csv``): one waypoint per line, the time first, then one column per joint. A
          header line ``t, <joint>, …`` names the columns (any order, every joint once);
          without one the columns are in the robot's joint order. ``#`` starts a comment.
        * YAML (``.yaml``, ``.yml``): ``times: [t₀, t₁, …]`` and ``positions:``, either a list
          of rows in joint order or a mapping ``{joint: [q at t₀, q at t₁, …]}``.
        """
        path = Path(path)
        if not path.is_file():
            raise TrajectoryError(f"{path}: no such trajectory file")
        try:
            text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's byte-order mark is not data
        except UnicodeDecodeError as e:
            line = path.read_bytes()[: e.start].count(b"\n") + 1
            raise TrajectoryError(
                f"{path}: line {line}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start}); save the file as UTF-8"
            ) from None
        except OSError as e:
            raise TrajectoryError(f"{path}: cannot read it ({e.strerror or e})") from None
        suffix = path.suffix.lower()
        if suffix == ".csv":
            times, rows = _read_csv(path, text, list(joint_names))
        elif suffix in (".yaml", ".yml"):
            times, rows = _read_yaml(path, text, list(joint_names))
        else:
            raise TrajectoryError(f"{path}: unsupported trajectory file type '{path.suffix}'; choices are: .csv, .yaml, .yml")
        try:
            return cls(times, rows)
        except TrajectoryError as e:
            raise TrajectoryError(f"{path}: {e}") from None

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
            raise TrajectoryError(f"the trajectory has {self.nq} joints, the robot {len(joint_names)} ({', '.join(joint_names)})")
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        for i, row in enumerate(self.positions):
            bad = np.flatnonzero((row < lo - 1e-12) | (row > hi + 1e-12))
            if bad.size:
                j = int(bad[0])
                raise TrajectoryError(
                    f"trajectory waypoint {i} (t = {self.times[i]:g} s): joint '{joint_names[j]}' at {row[j]:g} is "
                    f"outside its limits [{lo[j]:g}, {hi[j]:g}]"
                )

    def __repr__(self) -> str:
        return f"Trajectory({len(self.times)} waypoints, {self.times[0]:g}–{self.times[-1]:g} s, {self.nq} joints)"


def _array(values: ArrayLike, rule: str) -> FloatArray:
    """``values`` as a float array, or a TrajectoryError stating ``rule`` (strings, ragged rows, bools, None)."""
    try:
        raw = np.asarray(values)
        if raw.dtype.kind not in "iuf":
            raise ValueError
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        shown = repr(values)
        raise TrajectoryError(f"{rule} (got {shown if len(shown) <= 80 else shown[:77] + '...'})") from None


def _numbers(path: Path, where: str, values: Sequence[Any]) -> list[float]:
    out = []
    for v in values:
        try:
            if isinstance(v, bool):
                raise ValueError
            out.append(float(v))
        except (TypeError, ValueError):
            raise TrajectoryError(f"{path}: {where}: {v!r} is not a number") from None
    return out


def _read_csv(path: Path, text: str, joints: list[str]) -> tuple[list[float], list[list[float]]]:
    """Times and rows (in joint order) of a CSV trajectory."""
    text = "\n".join(line.split("#", 1)[0] for line in text.splitlines())  # '#' starts a comment anywhere
    lines = [(k + 1, row) for k, row in enumerate(csv.reader(io.StringIO(text)))]
    lines = [(k, [c.strip() for c in row]) for k, row in lines if row and row[0].strip() and not row[0].strip().startswith("#")]
    if not lines:
        raise TrajectoryError(f"{path}: no waypoints")
    order = list(range(len(joints)))
    first = lines[0][1]
    try:
        float(first[0])
    except ValueError:  # a header
        names = first[1:]
        unknown = [c for c in names if c not in joints]
        if unknown:
            raise TrajectoryError(f"{path}: line {lines[0][0]}: unknown joint '{unknown[0]}'; joints are: {', '.join(joints)}")
        missing = [j for j in joints if j not in names]
        if missing or len(set(names)) != len(names):
            raise TrajectoryError(
                f"{path}: line {lines[0][0]}: the header must name every joint once after the time; "
                f"{'missing: ' + ', '.join(missing) if missing else 'a joint is named twice'}"
            )
        order = [names.index(j) for j in joints]
        lines = lines[1:]
    times, rows = [], []
    for k, row in lines:
        if len(row) != len(joints) + 1:
            raise TrajectoryError(f"{path}: line {k}: expected the time and {len(joints)} joint positions, got {len(row)} values")
        values = _numbers(path, f"line {k}", row)
        times.append(values[0])
        rows.append([values[1 + c] for c in order])
    return times, rows


def _read_yaml(path: Path, text: str, joints: list[str]) -> tuple[list[float], list[list[float]]]:
    """Times and rows (in joint order) of a YAML trajectory."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise TrajectoryError(f"{path}: not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(data, Mapping) or "times" not in data or "positions" not in data:
        raise TrajectoryError(f"{path}: a YAML trajectory needs the keys 'times' and 'positions'")
    extra = sorted(set(data) - {"times", "positions"})
    if extra:
        raise TrajectoryError(f"{path}: unknown key '{extra[0]}'; keys are: positions, times")
    if not isinstance(data["times"], list):
        raise TrajectoryError(f"{path}: times: must be a list of times [s]")
    times = _numbers(path, "times", data["times"])
    pos = data["positions"]
    if isinstance(pos, Mapping):
        unknown = [str(k) for k in pos if k not in joints]
        if unknown:
            raise TrajectoryError(f"{path}: positions: unknown joint '{unknown[0]}'; joints are: {', '.join(joints)}")
        missing = [j for j in joints if j not in pos]
        if missing:
            raise TrajectoryError(f"{path}: positions: missing joint '{missing[0]}' (every joint needs its positions)")
        columns = []
        for j in joints:
            if not isinstance(pos[j], list) or len(pos[j]) != len(times):
                raise TrajectoryError(f"{path}: positions: joint '{j}' needs one position per time ({len(times)})")
            columns.append(_numbers(path, f"positions: joint '{j}'", pos[j]))
        return times, [list(r) for r in zip(*columns)]
    if not isinstance(pos, list):
        raise TrajectoryError(f"{path}: positions: must be a list of rows or a mapping from joint to positions")
    rows = []
    for i, row in enumerate(pos):
        if not isinstance(row, list) or len(row) != len(joints):
            raise TrajectoryError(f"{path}: positions: row {i} needs {len(joints)} values, one per joint ({', '.join(joints)})")
        rows.append(_numbers(path, f"positions: row {i}", row))
    return times, rows
