"""What the controller reads: the plant's signals through noisy, biased, quantised and delayed sensors.

The sensors never change the physics: the plant integrates the true state, and the log keeps
both the true signals and the measured ones (``q_meas``, ``dq_meas``, ``theta_meas``,
``dtheta_meas``, ``tau_meas``).

For each signal x (q, q̇, θ, θ̇ [rad, rad/s] and the joint torque τ = ψ(θ − q) [N m] of the
true plant) the value read at control cycle i is

    Q(x[i − d] + bias + noise · N(0, 1))

with d the ``delay`` [cycles], Q the quantiser round(x / step) · step of the ``resolution``
step, and the noise drawn from a generator seeded by ``seed``. With
``velocity="difference"`` the velocities are instead derived from the measured positions,
as drives do: v[i] = α v[i − 1] + (1 − α)(p[i] − p[i − 1]) / T, a first-order low-pass of the
backward difference with α = exp(−2π f_c T), T the control period and the cut-off
f_c = 1 / (20 T) (167 Hz at 3.33 kHz).

Both backends carry the sensors: the compiled loop reads them inside the kernel, the same
model line by line (``Reading`` in kernel.cpp), with the same draws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controllers.base import motor_vector
from ..exceptions import VsaPinError
from ..dynamics.plant import State

__all__ = ["MIN_RESOLUTION", "SIGNALS", "SensorModel", "Sensors"]

FloatArray = NDArray[np.float64]

SIGNALS = ("q", "dq", "theta", "dtheta", "tau")
"""The signals a sensor model can corrupt."""

VELOCITIES = ("difference", "exact")


MIN_RESOLUTION = 1e-12
"""The finest quantisation step accepted [rad, rad/s, N m]: finer than any sensor, and far from the
steps (subnormal ones such as 1e-320) that turn round(x / step) into inf."""


def _check_signals(value: Any, what: str) -> None:
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise VsaPinError(f"Sensors {what} must be a mapping from signal to value; signals are: {', '.join(SIGNALS)}")
    for key, v in value.items():
        if key not in SIGNALS:
            raise VsaPinError(f"Sensors {what}: unknown signal '{key}'; signals are: {', '.join(SIGNALS)}")
        try:
            if isinstance(v, Mapping):
                values = [float(x) for x in v.values()]
            else:
                values = [float(x) for x in np.atleast_1d(np.asarray(v, dtype=float)).ravel()]
        except (TypeError, ValueError):  # not numbers, or ragged
            raise VsaPinError(
                f"Sensors {what}['{key}'] must be a number, one per joint, or a {{joint: number}} mapping (got {v!r})"
            ) from None
        if not all(math.isfinite(x) for x in values):
            raise VsaPinError(f"Sensors {what}['{key}'] must be finite (got {v!r})")
        if what == "noise" and any(x < 0 for x in values):
            raise VsaPinError(f"Sensors {what}['{key}'] must be ≥ 0 (got {v!r})")
        if what == "resolution" and any(not (x == 0 or x >= MIN_RESOLUTION) for x in values):
            raise VsaPinError(
                f"Sensors {what}['{key}'] must be 0 (no step) or ≥ {MIN_RESOLUTION:g} (got {v!r}): finer steps are no "
                "sensor's, and near the floating-point limit they turn readings into inf"
            )


@dataclass(frozen=True)
class Sensors:
    """The sensors between the plant and the controller (module doc: the measurement model).

    Args:
        noise: Signal → standard deviation of white noise [rad, rad/s, N m], a scalar or per joint (θ, θ̇ and τ:
            per motor, or a {motor: value} mapping, on a robot with stiffness motors or motor pairs, where τ is
            the springs' torque on each motor ∂U/∂θ).
        resolution: Signal → quantisation step, a scalar, per joint or a {joint: step} mapping (joints left
            out read without a step), each 0 (no step) or ≥ :data:`MIN_RESOLUTION` (e.g. 2π / 2¹⁷ for 17-bit encoders).
        bias: Signal → constant offset, a scalar or per joint.
        delay: Whole control cycles between sampling and reading (≥ 0).
        velocity: ``"exact"`` (the true velocities, with their own noise, bias and step) or
            ``"difference"`` (filtered differences of the measured positions).
        seed: Seed of the noise generator (each run with the same seed draws the same noise).
    """

    noise: Mapping[str, Any] | None = None
    resolution: Mapping[str, Any] | None = None
    bias: Mapping[str, Any] | None = None
    delay: int = 0
    velocity: str = "exact"
    seed: int | None = None

    def __post_init__(self) -> None:
        for what in ("noise", "resolution", "bias"):
            _check_signals(getattr(self, what), what)
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) or self.delay < 0:
            raise VsaPinError(f"Sensors delay must be a whole number of control cycles ≥ 0 (got {self.delay!r})")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0):
            raise VsaPinError(f"Sensors seed must be a whole number ≥ 0 or None (got {self.seed!r})")
        if self.velocity not in VELOCITIES:
            raise VsaPinError(f"Sensors velocity '{self.velocity}' is unknown; choices are: {', '.join(VELOCITIES)}")

    @property
    def ideal(self) -> bool:
        """Whether the controller reads the true signals (no noise, bias, step or delay, exact velocities)."""
        return not (self.noise or self.resolution or self.bias or self.delay or self.velocity != "exact")


class SensorModel:
    """One run's sensors, reading the run's logs: row i of what is read comes from row max(i − d, 0) of
    the true states and torques.

    Cycle i always draws the i-th block of standard normals (one (5, n) block per cycle, signals in
    :data:`SIGNALS` order), whichever backend loop reads it, so a seeded run is the same cycle by
    cycle and in the compiled loop.
    """

    def __init__(self, sensors: Sensors, robot: Any, period: float, rows: int) -> None:
        self.sensors = sensors
        self.period = float(period)
        # without a seed, one is drawn and kept (meta["seeds"]), so the run can be made again
        self.seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] % 2**63) if sensors.seed is None else int(sensors.seed)
        self.rng = np.random.default_rng(self.seed)
        n = self.n = robot.nq
        m = self.m = robot.nm
        self.widths = (n, n, m, m, m)  # q, q̇ per joint; θ, θ̇ and the springs' torque on the motors per motor
        w = self.width = max(self.widths)

        def per_joint(table: Mapping[str, Any] | None, signal: str, default: float) -> FloatArray:
            value = (table or {}).get(signal)
            size = self.widths[SIGNALS.index(signal)]
            if value is None:
                out = np.full(size, default)
            elif size == n:
                out = robot.vector(value, f"{signal}", fill=default)
            else:
                out = motor_vector(robot, value, f"{signal}", fill=default)
            return out if size == w else np.concatenate([out, np.zeros(w - size)])

        self.noise = np.stack([per_joint(sensors.noise, s, 0.0) for s in SIGNALS])
        self.step = np.stack([per_joint(sensors.resolution, s, 0.0) for s in SIGNALS])
        self.bias = np.stack([per_joint(sensors.bias, s, 0.0) for s in SIGNALS])
        self.noisy = bool(np.any(self.noise))
        self.alpha = math.exp(-2.0 * math.pi * (1.0 / (20.0 * self.period)) * self.period)
        self.tau = np.zeros((rows, m))  # the true τ of each buffer row (the run's Recorder moves them)
        self.rows = np.zeros((rows, 5, w))  # what was read: q, q̇, θ, θ̇, τ (each signal's first widths[k] entries)
        self.base = 0  # the cycle of buffer row 0
        self._normals = np.empty((0, 5, w))
        self._first = 0  # the cycle of _normals[0]

    def normals(self, i: int, count: int) -> FloatArray | None:
        """The standard normals of cycles i … i + count − 1, (count, 5, max(n, m)); None without noise."""
        if not self.noisy:
            return None
        end = self._first + len(self._normals)
        if i < self._first:
            raise VsaPinError("sensor noise was asked for a cycle already past")  # the loops only go forward
        if i + count > end:
            fresh = self.rng.standard_normal((i + count - end, 5, self.width))
            self._normals = np.concatenate([self._normals[i - self._first :], fresh])
            self._first = i
        lo = i - self._first
        return self._normals[lo : lo + count]

    def kernel_setting(self, row: int, count: int) -> tuple[Any, ...]:
        """The compiled loop's sensor argument for buffer rows row … row + count − 1 (kernel.cpp, ``Reading``)."""
        nrm = self.normals(self.base + row, count)
        return (
            self.noise, self.step, self.bias, int(self.sensors.delay), self.sensors.velocity == "difference", self.alpha,
            None if nrm is None else np.ascontiguousarray(nrm), self.tau, self.rows,
        )

    def _read(self, k: int, value: FloatArray, nrm: FloatArray | None) -> FloatArray:
        size = len(value)
        out = value + self.bias[k][:size]
        if nrm is not None:
            out = out + self.noise[k][:size] * nrm[k][:size]
        step = self.step[k][:size]
        if np.any(step):
            out = np.where(step > 0, np.round(out / np.where(step > 0, step, 1.0)) * step, out)
        return out

    def measure(self, i: int, r: int, t: float, x_log: FloatArray, tau: FloatArray) -> tuple[State, FloatArray]:
        """The state and the joint torque τ [N m] read at cycle i (buffer row r, time t [s]); ``x_log``
        holds the true x = (q, q̇, θ, θ̇) of the rows up to r and ``tau`` the true τ now (the springs' torque on
        each motor, ∂U/∂θ: ψ(θ − q) with one motor per joint)."""
        n, m = self.n, self.m
        self.tau[r] = tau
        src = max(r - self.sensors.delay, 0)  # d cycles ago, or the first sample while the delay fills
        x = x_log[src]
        truth = (x[:n], x[n : 2 * n], x[2 * n : 2 * n + m], x[2 * n + m :], self.tau[src])
        got = self.normals(i, 1)
        nrm = None if got is None else got[0]
        row = self.rows[r]
        w = self.widths
        for k in (0, 2, 4):
            row[k, : w[k]] = self._read(k, truth[k], nrm)
        if self.sensors.velocity == "difference":
            for pos in (0, 2):
                size = w[pos]
                if i == 0:
                    row[pos + 1] = 0.0
                else:
                    prev = self.rows[r - 1]
                    row[pos + 1, :size] = self.alpha * prev[pos + 1, :size] + (1.0 - self.alpha) * (
                        (row[pos, :size] - prev[pos, :size]) / self.period
                    )
        else:
            for k in (1, 3):
                row[k, : w[k]] = self._read(k, truth[k], nrm)
        return State(t, row[0, :n].copy(), row[1, :n].copy(), row[2, :m].copy(), row[3, :m].copy()), row[4, :m].copy()
