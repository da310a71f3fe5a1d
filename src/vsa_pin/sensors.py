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

A Python-only feature: with non-ideal sensors the compiled kernel still takes the plant's
steps and the q̄ solve, but the loop runs cycle by cycle in Python (about 3.5× real time on the
Panda under (66), against about 18× for ideal sensors).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import VsaPinError
from .plant import State

__all__ = ["SIGNALS", "SensorModel", "Sensors"]

FloatArray = NDArray[np.float64]

SIGNALS = ("q", "dq", "theta", "dtheta", "tau")
"""The signals a sensor model can corrupt."""

VELOCITIES = ("difference", "exact")


def _check_signals(value: Any, what: str) -> None:
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise VsaPinError(f"Sensors {what} must be a mapping from signal to value; signals are: {', '.join(SIGNALS)}")
    for key, v in value.items():
        if key not in SIGNALS:
            raise VsaPinError(f"Sensors {what}: unknown signal '{key}'; signals are: {', '.join(SIGNALS)}")
        if isinstance(v, Mapping):
            values = list(v.values())
        else:
            values = list(np.atleast_1d(np.asarray(v, dtype=float)))
        if not all(math.isfinite(float(x)) for x in values):
            raise VsaPinError(f"Sensors {what}['{key}'] must be finite (got {v!r})")
        if what != "bias" and any(float(x) < 0 for x in values):
            raise VsaPinError(f"Sensors {what}['{key}'] must be ≥ 0 (got {v!r})")


@dataclass(frozen=True)
class Sensors:
    """The sensors between the plant and the controller (module doc: the measurement model).

    Args:
        noise: Signal → standard deviation of white noise [rad, rad/s, N m], a scalar or per joint.
        resolution: Signal → quantisation step, a scalar or per joint (e.g. 2π / 2¹⁷ for 17-bit encoders).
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
        if self.velocity not in VELOCITIES:
            raise VsaPinError(f"Sensors velocity '{self.velocity}' is unknown; choices are: {', '.join(VELOCITIES)}")

    @property
    def ideal(self) -> bool:
        """Whether the controller reads the true signals (no noise, bias, step or delay, exact velocities)."""
        return not (self.noise or self.resolution or self.bias or self.delay or self.velocity != "exact")


class SensorModel:
    """One run's sensors: :meth:`measure` turns the true signals of a cycle into what is read."""

    def __init__(self, sensors: Sensors, robot: Any, period: float) -> None:
        self.sensors = sensors
        self.period = float(period)
        self.rng = np.random.default_rng(sensors.seed)
        n = robot.nq

        def per_joint(table: Mapping[str, Any] | None, signal: str, default: float) -> FloatArray:
            value = (table or {}).get(signal)
            return np.full(n, default) if value is None else robot.vector(value, f"{signal}", fill=default)

        self.noise = {s: per_joint(sensors.noise, s, 0.0) for s in SIGNALS}
        self.step = {s: per_joint(sensors.resolution, s, 0.0) for s in SIGNALS}
        self.bias = {s: per_joint(sensors.bias, s, 0.0) for s in SIGNALS}
        self.history: deque[dict[str, FloatArray]] = deque(maxlen=sensors.delay + 1)
        self.alpha = math.exp(-2.0 * math.pi * (1.0 / (20.0 * self.period)) * self.period)
        self._last: dict[str, FloatArray] | None = None

    def _read(self, signal: str, value: FloatArray) -> FloatArray:
        out = value + self.bias[signal]
        if np.any(self.noise[signal]):
            out = out + self.noise[signal] * self.rng.standard_normal(value.shape)
        step = self.step[signal]
        if np.any(step):
            out = np.where(step > 0, np.round(out / np.where(step > 0, step, 1.0)) * step, out)
        return out

    def measure(self, t: float, x: FloatArray, tau: FloatArray) -> tuple[State, FloatArray]:
        """The state and the joint torque τ [N m] read at time t [s], from the true x = (q, q̇, θ, θ̇) and τ."""
        n = tau.shape[0]
        self.history.append({"q": x[:n], "dq": x[n : 2 * n], "theta": x[2 * n : 3 * n], "dtheta": x[3 * n :], "tau": tau})
        true = self.history[0]  # d cycles ago (the oldest kept), or the first sample while the delay fills
        read = {s: self._read(s, np.asarray(true[s], dtype=float)) for s in ("q", "theta", "tau")}
        if self.sensors.velocity == "difference":
            for pos, vel in (("q", "dq"), ("theta", "dtheta")):
                if self._last is None:
                    read[vel] = np.zeros(n)
                else:
                    diff = (read[pos] - self._last[pos]) / self.period
                    read[vel] = self.alpha * self._last[vel] + (1.0 - self.alpha) * diff
        else:
            for vel in ("dq", "dtheta"):
                read[vel] = self._read(vel, np.asarray(true[vel], dtype=float))
        self._last = read
        return State(t, read["q"], read["dq"], read["theta"], read["dtheta"]), read["tau"]
