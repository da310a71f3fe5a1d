"""The abstract elastic element: ψ(φ, σ), its stiffness ∂ψ/∂φ, its curvature ∂²ψ/∂φ² and its potential V_ψ.

Conventions (see ``docs/theory.md``): the deflection is φ = θ − q [rad], the torque the
spring applies to the link is τ = ψ(φ, σ) [N m] (55), ψ is odd and strictly increasing in
φ with bounded stiffness, and V_ψ(0, σ) = 0 so that ∂V_ψ/∂φ = ψ.

A spring is a frozen dataclass validated at construction. Evaluation is vectorised over
joints: :meth:`Spring.group` turns the springs of one type, at given σ, into a
:class:`SpringGroup` whose methods take one deflection per joint. The per-spring methods
(:meth:`Spring.torque`, ...) are a group of one and accept deflections of any shape.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...exceptions import SpecError

__all__ = ["Spring", "SpringGroup"]

FloatArray = NDArray[np.float64]


class SpringGroup(ABC):
    """Springs of one type for n joints, prepared at fixed stiffness adjusters σ.

    Every method takes ``phi`` with one entry per joint (shape ``(n,)``); a group of one
    spring also accepts any shape.
    """

    @abstractmethod
    def torque(self, phi: FloatArray) -> FloatArray:
        """Spring torque ψ(φ, σ) [N m] (55)."""

    @abstractmethod
    def stiffness(self, phi: FloatArray) -> FloatArray:
        """Stiffness ∂ψ/∂φ [N m/rad]."""

    @abstractmethod
    def potential(self, phi: FloatArray) -> FloatArray:
        """Elastic potential V_ψ(φ, σ) [J], zero at φ = 0."""

    def curvature(self, phi: FloatArray) -> FloatArray:
        """Curvature ∂²ψ/∂φ² [N m/rad²].

        Every built-in type gives it in closed form. The default, for a spring type of one's own
        without it, is a central difference of :meth:`stiffness` with the step 10⁻⁶ max(1, |φ|) [rad].
        """
        h = 1e-6 * np.maximum(1.0, np.abs(phi))
        return np.asarray((self.stiffness(phi + h) - self.stiffness(phi - h)) / (2 * h))

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Torque [N m] and stiffness [N m/rad] in one pass (the hot path)."""
        return self.torque(phi), self.stiffness(phi)

    def kernel_parameters(self) -> list[tuple[str, list[float]]] | None:
        """Per joint, the spring type and the numbers the compiled kernel evaluates it from.

        None (the default) when the kernel does not know this type: the robot then runs in
        pure Python (see :mod:`vsa_pin.native`).
        """
        return None

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Minimum and maximum stiffness [N m/rad] over |φ| ≤ ``max_deflection`` [rad].

        The default samples the range densely (springs with a closed form override it).
        """
        max_deflection = np.asarray(max_deflection, dtype=float)
        s = np.linspace(0.0, 1.0, 2001)
        k = np.stack([self.stiffness(max_deflection * si) for si in s])
        return k.min(axis=0), k.max(axis=0)


class Spring(ABC):
    """One joint's elastic element ψ(φ, σ) (55): odd, strictly increasing, bounded stiffness."""

    kind: ClassVar[str]
    """The ``type`` name of the spring in a spec file."""

    def scaled(self, factor: float) -> Spring:
        """The spring with its torque ψ scaled by ``factor`` (a stiffer or softer copy); the
        default suits springs without a torque (passive)."""
        return self

    def sigma_range(self) -> tuple[float, float]:
        """The admissible stiffness-adjuster positions σ [rad] (closed interval)."""
        return (-math.inf, math.inf)

    def check_sigma(self, sigma: float) -> float:
        """Return σ as a float, or raise :class:`SpecError` if it is outside :meth:`sigma_range`."""
        sigma = float(sigma)
        lo, hi = self.sigma_range()
        if not math.isfinite(sigma):
            raise SpecError(f"sigma must be a finite number (got {sigma})", key="sigma")
        if not lo - 1e-12 <= sigma <= hi + 1e-12:
            raise SpecError(
                f"sigma {sigma:g} rad is outside the range [{lo:g}, {hi:g}] rad of the "
                f"{self.kind} spring",
                key="sigma",
            )
        return sigma

    @classmethod
    @abstractmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        """Prepare ``springs`` (all of this type) at stiffness adjusters ``sigma`` [rad]."""

    def _one(self, sigma: float) -> SpringGroup:
        return type(self).group([self], np.array([self.check_sigma(sigma)]))

    def torque(self, phi: ArrayLike, sigma: float = 0.0) -> FloatArray:
        """Spring torque ψ(φ, σ) [N m] for deflections φ [rad] of any shape (55)."""
        phi = np.asarray(phi, dtype=float)
        return np.reshape(self._one(sigma).torque(phi), phi.shape)

    def stiffness(self, phi: ArrayLike, sigma: float = 0.0) -> FloatArray:
        """Stiffness ∂ψ/∂φ [N m/rad] for deflections φ [rad] of any shape."""
        phi = np.asarray(phi, dtype=float)
        return np.reshape(self._one(sigma).stiffness(phi), phi.shape)

    def curvature(self, phi: ArrayLike, sigma: float = 0.0) -> FloatArray:
        """Curvature ∂²ψ/∂φ² [N m/rad²] for deflections φ [rad] of any shape (:meth:`SpringGroup.curvature`)."""
        phi = np.asarray(phi, dtype=float)
        return np.reshape(self._one(sigma).curvature(phi), phi.shape)

    def potential(self, phi: ArrayLike, sigma: float = 0.0) -> FloatArray:
        """Elastic potential V_ψ(φ, σ) [J] for deflections φ [rad] of any shape."""
        phi = np.asarray(phi, dtype=float)
        return np.reshape(self._one(sigma).potential(phi), phi.shape)

    def stiffness_bounds(self, max_deflection: float, sigma: float = 0.0) -> tuple[float, float]:
        """Minimum and maximum stiffness [N m/rad] over |φ| ≤ ``max_deflection`` [rad]."""
        lo, hi = self._one(sigma).stiffness_bounds(np.array([float(max_deflection)]))
        return float(lo[0]), float(hi[0])


def require(condition: bool, rule: str, key: str) -> None:
    """Raise :class:`SpecError` with ``rule`` about ``key`` unless ``condition`` holds."""
    if not condition:
        raise SpecError(rule, key=key)


def finite(value: object, key: str) -> float:
    """Return ``value`` as a float after checking it is a finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"must be a number (got {value!r})", key=key)
    value = float(value)
    require(math.isfinite(value), f"must be finite (got {value})", key)
    return value


def positive(value: object, key: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float after checking it is a finite positive number."""
    value = finite(value, key)
    ok = value >= 0.0 if allow_zero else value > 0.0
    bound = ">= 0" if allow_zero else "> 0"
    require(ok, f"must be finite and {bound} (got {value:g})", key)
    return value
