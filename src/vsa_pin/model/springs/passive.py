"""No spring at all: a passive joint, free of its motor (the acrobot's elbow, Fig. 3)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .base import FloatArray, Spring, SpringGroup

__all__ = ["PassiveJoint"]


@dataclass(frozen=True)
class PassiveJoint(Spring):
    """ψ ≡ 0: the joint moves freely and its motor acts on nothing.

    The one exception to "ψ strictly increasing": it describes an underactuated joint, so
    (7) and (8) fail (zero stiffness), q̄(θ) is not defined and no motor position holds the
    link against gravity. ``check_conditions`` reports that, as Sec. 5 says for the acrobot.
    """

    kind: ClassVar[str] = "passive"
    keys: ClassVar[dict[str, str]] = {}

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        return _PassiveGroup(len(springs))


class _PassiveGroup(SpringGroup):
    def __init__(self, n: int) -> None:
        self.n = n

    def torque(self, phi: FloatArray) -> FloatArray:
        return np.zeros(np.shape(phi))

    def stiffness(self, phi: FloatArray) -> FloatArray:
        return np.zeros(np.shape(phi))

    def curvature(self, phi: FloatArray) -> FloatArray:
        return np.zeros(np.shape(phi))

    def potential(self, phi: FloatArray) -> FloatArray:
        return np.zeros(np.shape(phi))

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        return np.zeros(np.shape(max_deflection)), np.zeros(np.shape(max_deflection))

    def kernel_parameters(self) -> list[tuple[str, list[float]]]:
        return [("passive", [])] * self.n
