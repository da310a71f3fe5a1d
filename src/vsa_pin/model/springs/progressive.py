"""Progressive (hardening) spring with bounded stiffness, like the DLR curves of Fig. 5."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import SpecError
from .base import FloatArray, Spring, SpringGroup, finite, positive, require

__all__ = ["ProgressiveSpring"]


def _log_cosh(x: FloatArray) -> FloatArray:
    ax = np.abs(x)
    return ax + np.log1p(np.exp(-2.0 * ax)) - np.log(2.0)


@dataclass(frozen=True)
class ProgressiveSpring(Spring):
    """ψ(φ) = k_max φ − (k_max − k_min) φ_s tanh(φ/φ_s).

    The stiffness ∂ψ/∂φ = k_max − (k_max − k_min)/cosh²(φ/φ_s) equals ``stiffness_min``
    [N m/rad] at φ = 0 and approaches ``stiffness_max`` [N m/rad] once |φ| exceeds a few
    ``deflection_scale`` φ_s [rad]; its curvature is ∂²ψ/∂φ² = 2 (k_max − k_min) t (1 − t²)/φ_s,
    t = tanh(φ/φ_s).

    ``stiffness_min`` is a number, or a tuple of (σ [rad], k_min [N m/rad]) pairs with σ
    strictly increasing: k_min(σ) is then interpolated linearly and σ must stay inside.
    """

    stiffness_min: float | tuple[tuple[float, float], ...]
    stiffness_max: float
    deflection_scale: float
    kind: ClassVar[str] = "progressive"
    keys: ClassVar[dict[str, str]] = {
        "stiffness_min": "stiffness_min",
        "stiffness_max": "stiffness_max",
        "deflection_scale": "deflection_scale",
    }

    def scaled(self, factor: float) -> ProgressiveSpring:
        """The spring with its torque scaled by ``factor`` (both stiffnesses × factor)."""
        k_min = self.stiffness_min
        k_min = k_min * factor if isinstance(k_min, (int, float)) else tuple((s, k * factor) for s, k in k_min)
        return dataclasses.replace(self, stiffness_min=k_min, stiffness_max=self.stiffness_max * factor)

    def __post_init__(self) -> None:
        kmax = positive(self.stiffness_max, "spring.stiffness_max")
        object.__setattr__(self, "stiffness_max", kmax)
        object.__setattr__(self, "deflection_scale", positive(self.deflection_scale, "spring.deflection_scale"))
        kmin = self.stiffness_min
        if isinstance(kmin, (list, tuple)):
            pairs = []
            for i, pair in enumerate(kmin):
                if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                    raise SpecError(
                        f"entry {i} must be a [sigma, stiffness_min] pair (got {pair!r})",
                        key="spring.stiffness_min",
                    )
                pairs.append(
                    (finite(pair[0], "spring.stiffness_min"), positive(pair[1], "spring.stiffness_min"))
                )
            require(len(pairs) >= 1, "needs at least one [sigma, stiffness_min] pair", "spring.stiffness_min")
            sig = [p[0] for p in pairs]
            require(
                all(b > a for a, b in zip(sig, sig[1:])),
                f"sigma values must be strictly increasing (got {sig})",
                "spring.stiffness_min",
            )
            object.__setattr__(self, "stiffness_min", tuple(pairs))
            values = [p[1] for p in pairs]
        else:
            value = positive(kmin, "spring.stiffness_min")
            object.__setattr__(self, "stiffness_min", value)
            values = [value]
        require(
            max(values) <= kmax,
            f"stiffness_min ({max(values):g} N m/rad) must not exceed stiffness_max ({kmax:g} N m/rad)",
            "spring.stiffness_min",
        )

    def sigma_range(self) -> tuple[float, float]:
        if isinstance(self.stiffness_min, tuple):
            return (self.stiffness_min[0][0], self.stiffness_min[-1][0])
        return super().sigma_range()

    def stiffness_min_at(self, sigma: float) -> float:
        """k_min(σ) [N m/rad]."""
        if isinstance(self.stiffness_min, tuple):
            s, k = zip(*self.stiffness_min)
            return float(np.interp(sigma, s, k))
        return float(self.stiffness_min)

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        sigma = np.asarray(sigma, dtype=float)
        kmin = np.array([s.stiffness_min_at(si) for s, si in zip(springs, sigma)])  # type: ignore[attr-defined]
        kmax = np.array([s.stiffness_max for s in springs])  # type: ignore[attr-defined]
        scale = np.array([s.deflection_scale for s in springs])  # type: ignore[attr-defined]
        return _ProgressiveGroup(kmin, kmax, scale)


class _ProgressiveGroup(SpringGroup):
    def __init__(self, kmin: FloatArray, kmax: FloatArray, scale: FloatArray) -> None:
        self.kmin = kmin
        self.kmax = kmax
        self.scale = scale
        self.inv_scale = 1.0 / scale
        self.dk = kmax - kmin
        self.dk_scale2 = self.dk * scale * scale

    def torque(self, phi: FloatArray) -> FloatArray:
        return self.kmax * phi - self.scale * (self.dk * np.tanh(phi * self.inv_scale))

    def stiffness(self, phi: FloatArray) -> FloatArray:
        t = np.tanh(phi * self.inv_scale)
        return self.kmin + self.dk * t * t

    def curvature(self, phi: FloatArray) -> FloatArray:
        t = np.tanh(phi * self.inv_scale)
        return 2.0 * (self.dk * t) * (1.0 - t * t) * self.inv_scale

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.tanh(phi * self.inv_scale)
        dkt = self.dk * t
        return self.kmax * phi - self.scale * dkt, self.kmin + dkt * t

    def potential(self, phi: FloatArray) -> FloatArray:
        return 0.5 * self.kmax * phi * phi - self.dk_scale2 * _log_cosh(phi * self.inv_scale)

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.kmin.copy(), self.stiffness(np.asarray(max_deflection, dtype=float))

    def kernel_parameters(self) -> list[tuple[str, list[float]]]:
        return [("progressive", list(p)) for p in zip(self.kmin.tolist(), self.kmax.tolist(), self.scale.tolist())]
