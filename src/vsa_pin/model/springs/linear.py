"""Linear spring ψ = k φ: a series elastic actuator (SEA)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .base import FloatArray, Spring, SpringGroup, positive

__all__ = ["LinearSpring"]


@dataclass(frozen=True)
class LinearSpring(Spring):
    """ψ(φ) = k φ, constant stiffness k [N m/rad]; σ has no effect."""

    stiffness_value: float
    kind: ClassVar[str] = "linear"
    keys: ClassVar[dict[str, str]] = {"stiffness": "stiffness_value"}

    def scaled(self, factor: float) -> LinearSpring:
        """The spring with its torque scaled by ``factor`` (k × factor)."""
        return dataclasses.replace(self, stiffness_value=self.stiffness_value * factor)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness_value", positive(self.stiffness_value, "spring.stiffness"))

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        return _LinearGroup(np.array([s.stiffness_value for s in springs]))  # type: ignore[attr-defined]


class _LinearGroup(SpringGroup):
    def __init__(self, k: FloatArray) -> None:
        self.k = k

    def torque(self, phi: FloatArray) -> FloatArray:
        return self.k * phi

    def stiffness(self, phi: FloatArray) -> FloatArray:
        return self.k + 0.0 * phi

    def curvature(self, phi: FloatArray) -> FloatArray:
        return 0.0 * phi

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.k * phi, self.k.copy()

    def potential(self, phi: FloatArray) -> FloatArray:
        return 0.5 * self.k * phi * phi

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.k.copy(), self.k.copy()

    def kernel_parameters(self) -> list[tuple[str, list[float]]]:
        return [("linear", [k]) for k in self.k.tolist()]
