"""Compliant stops: the one law of the links' end stops and the motors' range stops.

Past the upper end by δ a coordinate x meets −max(0, k δ + d ẋ), below the lower end by δ
+max(0, k δ − d ẋ): a spring that only pushes and a damper that never pulls. Its spring stores
½ k δ². Entries with k = 0 have no stop (their ends may be infinite and are never touched).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["stop_potential", "stop_torque"]

FloatArray = NDArray[np.float64]


def stop_torque(x: ArrayLike, dx: ArrayLike, lower: ArrayLike, upper: ArrayLike, k: ArrayLike, d: ArrayLike) -> FloatArray:
    """τ [N m] (or [N]) of the stops at positions x [rad] moving at ẋ [rad/s]; k [N m/rad], d [N m s/rad]."""
    x, dx, k, d = np.asarray(x), np.asarray(dx), np.asarray(k), np.asarray(d)
    on = k > 0
    past = np.where(on, x - np.where(on, upper, 0.0), 0.0)
    short = np.where(on, np.where(on, lower, 0.0) - x, 0.0)
    over = np.maximum(0.0, k * past + d * dx) * (past > 0)
    under = np.maximum(0.0, k * short - d * dx) * (short > 0)
    return np.where(on, under - over, 0.0)


def stop_potential(x: ArrayLike, lower: ArrayLike, upper: ArrayLike, k: ArrayLike) -> FloatArray:
    """Σ ½ k δ² [J] of the stops' springs, δ how far x is past an end; one value per row of x."""
    x, k = np.asarray(x), np.asarray(k)
    on = k > 0
    past = np.where(on, np.maximum(x - np.where(on, upper, 0.0), 0.0) + np.maximum(np.where(on, lower, 0.0) - x, 0.0), 0.0)
    return np.asarray(0.5 * np.sum(k * past**2, axis=-1))
