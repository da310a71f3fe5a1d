"""Tension-only springs of a two-motor pair (tendons that only pull), valid only under ``pair:``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import SpecError
from .base import FloatArray, Spring, SpringGroup, positive

__all__ = ["TensionSpring"]


@dataclass(frozen=True)
class TensionSpring(Spring):
    """The two tendons of a motor pair: each pulls with k·max(stretch, 0)² and never pushes.

    ``stiffness`` is k [N m/rad²]. Under ``pair:`` the agonist (motor a) pulls with
    ψ_a(φ_a) = k max(φ_a, 0)², the antagonist (motor b) with ψ_b(φ_b) = −k max(−φ_b, 0)²,
    φ_{a,b} = θ_{a,b} − q [rad]; their potentials are k max(φ_a, 0)³/3 and k max(−φ_b, 0)³/3.
    As a joint spring ψ(φ, σ) it is the pair's link torque at θ_{a,b} = θ ± σ:
    ψ(φ, σ) = k [max(φ + σ, 0)² − max(σ − φ, 0)²] = 4kσφ for |φ| < σ [N m], C¹ where a tendon
    goes slack (|φ| = σ), C² elsewhere; σ > 0 is needed for stiffness at rest (condition (7)).
    """

    stiffness_value: float
    kind: ClassVar[str] = "tension"
    keys: ClassVar[dict[str, str]] = {"stiffness": "stiffness_value"}

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness_value", positive(self.stiffness_value, "spring.stiffness"))

    def scaled(self, factor: float) -> TensionSpring:
        """The spring with its torque scaled by ``factor`` (k × factor)."""
        return dataclasses.replace(self, stiffness_value=self.stiffness_value * factor)

    def sigma_range(self) -> tuple[float, float]:
        """σ > 0 [rad]: both tendons taut at rest (the closed interval's floor 0 is refused by :meth:`check_sigma`)."""
        return (0.0, math.inf)

    def check_sigma(self, sigma: float) -> float:
        """σ [rad] as a float; it must be > 0 (a slack pair has no stiffness at rest)."""
        sigma = super().check_sigma(sigma)
        if not sigma > 0.0:
            raise SpecError(
                f"sigma {sigma:g} rad must be > 0 for the tension spring: at sigma <= 0 both tendons are slack at rest "
                "and the joint has no stiffness", key="sigma",
            )
        return sigma

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        k = np.array([s.stiffness_value for s in springs])  # type: ignore[attr-defined]
        return _TensionGroup(k, np.asarray(sigma, dtype=float) + 0.0 * k)


def tendon(k: FloatArray, phi: FloatArray, sign: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """One tendon's torque [N m], stiffness [N m/rad], curvature [N m/rad²] and potential [J] at φ [rad].

    ``sign`` +1: the agonist ψ = k max(φ, 0)²; −1: the antagonist ψ = −k max(−φ, 0)².
    """
    x = np.maximum(sign * phi, 0.0)
    return sign * k * x * x, 2.0 * k * x, sign * 2.0 * k * (x > 0), k * x * x * x / 3.0


class _TensionGroup(SpringGroup):
    def __init__(self, k: FloatArray, sigma: FloatArray) -> None:
        self.k = k
        self.sigma = sigma

    def _parts(self, phi: FloatArray) -> tuple[tuple[FloatArray, ...], tuple[FloatArray, ...]]:
        return tendon(self.k, phi + self.sigma, 1.0), tendon(self.k, phi - self.sigma, -1.0)

    def torque(self, phi: FloatArray) -> FloatArray:
        a, b = self._parts(phi)
        return a[0] + b[0]

    def stiffness(self, phi: FloatArray) -> FloatArray:
        a, b = self._parts(phi)
        return a[1] + b[1]

    def curvature(self, phi: FloatArray) -> FloatArray:
        a, b = self._parts(phi)
        return a[2] + b[2]

    def potential(self, phi: FloatArray) -> FloatArray:
        """The pair's potential at θ ± σ less its preload 2kσ³/3 (zero at φ = 0) [J]."""
        a, b = self._parts(phi)
        s = np.maximum(self.sigma, 0.0)
        return a[3] + b[3] - 2.0 * self.k * s**3 / 3.0

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        d = np.asarray(max_deflection, dtype=float)
        s = self.sigma  # 2k (max(φ + σ, 0) + max(σ − φ, 0)) is convex and even in φ: least at 0, largest at ±d
        return 4.0 * self.k * np.maximum(s, 0.0), 2.0 * self.k * (np.maximum(d + s, 0.0) + np.maximum(s - d, 0.0))
