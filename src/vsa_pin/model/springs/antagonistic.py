"""Antagonistic exponential springs pre-loaded by σ, as in qbmove-type VSAs."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .base import FloatArray, Spring, SpringGroup, positive

__all__ = ["AntagonisticSpring"]


@dataclass(frozen=True)
class AntagonisticSpring(Spring):
    """ψ(φ, σ) = k [sinh(a(φ + σ)) + sinh(a(φ − σ))] = 2k cosh(aσ) sinh(aφ).

    ``torque_scale`` is k [N m], ``rate`` is a [1/rad]. The stiffness at rest,
    2ka cosh(aσ) [N m/rad], grows with the pre-load σ [rad].
    """

    torque_scale: float
    rate: float
    kind: ClassVar[str] = "antagonistic"
    keys: ClassVar[dict[str, str]] = {"torque_scale": "torque_scale", "rate": "rate"}

    def scaled(self, factor: float) -> AntagonisticSpring:
        """The spring with its torque scaled by ``factor`` (k × factor)."""
        return dataclasses.replace(self, torque_scale=self.torque_scale * factor)

    def __post_init__(self) -> None:
        object.__setattr__(self, "torque_scale", positive(self.torque_scale, "spring.torque_scale"))
        object.__setattr__(self, "rate", positive(self.rate, "spring.rate"))

    def preload(self, sigma: ArrayLike) -> FloatArray:
        """P(σ) = 2k (cosh aσ − 1)/a [J]: what the two exponential springs store at φ = 0 beyond V_ψ.

        Their physical potential is (k/a)[cosh(a(φ + σ)) + cosh(a(φ − σ)) − 2] = V_ψ(φ, σ) + P(σ).
        """
        k, a = self.torque_scale, self.rate
        return np.asarray(2.0 * k * (np.cosh(a * np.asarray(sigma, dtype=float)) - 1.0) / a)

    def preload_derivative(self, sigma: ArrayLike) -> FloatArray:
        """dP/dσ = 2k sinh(aσ) [N m]: the reaction the stiffness motor holds at φ = 0."""
        return np.asarray(2.0 * self.torque_scale * np.sinh(self.rate * np.asarray(sigma, dtype=float)))

    def sigma_reaction(self, phi: ArrayLike, sigma: ArrayLike) -> FloatArray:
        """∂U/∂σ = k [sinh(a(φ + σ)) − sinh(a(φ − σ))] = 2k sinh(aσ) cosh(aφ) [N m] of the physical potential
        (the stiffness motor feels −∂U/∂σ)."""
        k, a = self.torque_scale, self.rate
        phi, sigma = np.asarray(phi, dtype=float), np.asarray(sigma, dtype=float)
        return np.asarray(2.0 * k * np.sinh(a * sigma) * np.cosh(a * phi))

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        k = np.array([s.torque_scale for s in springs])  # type: ignore[attr-defined]
        a = np.array([s.rate for s in springs])  # type: ignore[attr-defined]
        return _AntagonisticGroup(2.0 * k * np.cosh(a * np.asarray(sigma, dtype=float)), a)


class _AntagonisticGroup(SpringGroup):
    def __init__(self, c: FloatArray, a: FloatArray) -> None:
        self.c = c  # 2 k cosh(a σ) [N m]
        self.a = a
        self.ca = c * a

    def torque(self, phi: FloatArray) -> FloatArray:
        return self.c * np.sinh(self.a * phi)

    def stiffness(self, phi: FloatArray) -> FloatArray:
        return self.ca * np.cosh(self.a * phi)

    def curvature(self, phi: FloatArray) -> FloatArray:
        return self.ca * self.a * np.sinh(self.a * phi)

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        x = self.a * phi
        return self.c * np.sinh(x), self.ca * np.cosh(x)

    def potential(self, phi: FloatArray) -> FloatArray:
        return self.c / self.a * (np.cosh(self.a * phi) - 1.0)

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.ca.copy(), self.stiffness(np.asarray(max_deflection, dtype=float))

    def kernel_parameters(self) -> list[tuple[str, list[float]]]:
        return [("antagonistic", [c, a]) for c, a in zip(self.c.tolist(), self.a.tolist())]
