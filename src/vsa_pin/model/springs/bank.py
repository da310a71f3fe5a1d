"""All the springs of a robot, one per elastic joint, evaluated as vectors over joints."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import SpecError
from .base import FloatArray, Spring, SpringGroup

__all__ = ["PreparedBank", "SpringBank"]


def _index(idx: list[int]) -> slice | np.ndarray:
    """A slice where the joints are contiguous (cheaper to gather and scatter), else an index array."""
    if idx == list(range(idx[0], idx[-1] + 1)):
        return slice(idx[0], idx[-1] + 1)
    return np.array(idx, dtype=np.intp)


class SpringBank:
    """The springs of n joints (Pinocchio order), grouped by type for vectorised evaluation."""

    def __init__(self, springs: Sequence[Spring], names: Sequence[str]) -> None:
        if len(springs) != len(names):
            raise ValueError("one spring per joint name is needed")
        self.springs = tuple(springs)
        self.names = tuple(names)
        kinds: dict[type[Spring], list[int]] = {}
        for i, s in enumerate(self.springs):
            kinds.setdefault(type(s), []).append(i)
        self.layout = tuple((cls, _index(idx)) for cls, idx in kinds.items())

    def check_sigma(self, sigma: ArrayLike) -> FloatArray:
        """Validate σ [rad] for every joint; raise :class:`SpecError` naming the joint."""
        sigma = np.asarray(sigma, dtype=float).reshape(-1)
        if sigma.shape != (len(self.springs),):
            raise SpecError(
                f"sigma needs {len(self.springs)} values, one per joint (got {sigma.size})",
                key="sigma",
            )
        for name, spring, s in zip(self.names, self.springs, sigma):
            try:
                spring.check_sigma(s)
            except SpecError as e:
                raise SpecError(e.rule, joint=name, key="sigma") from None
        return sigma

    def prepare(self, sigma: ArrayLike) -> PreparedBank:
        """Evaluate the σ-dependent parts once; the result evaluates deflections fast."""
        sigma = self.check_sigma(sigma)
        groups = [
            (cls.group([self.springs[i] for i in np.arange(len(self.springs))[idx]], sigma[idx]), idx)
            for cls, idx in self.layout
        ]
        return PreparedBank(groups, len(self.springs), sigma)


class PreparedBank:
    """A :class:`SpringBank` at fixed σ: vector torque, stiffness, curvature and potential over joints.

    ``torque``, ``stiffness``, ``curvature`` and ``potential`` also take a (samples, n) array of deflections.
    """

    def __init__(self, groups: list[tuple[SpringGroup, slice | np.ndarray]], n: int, sigma: FloatArray) -> None:
        self.n = n
        self.sigma = sigma
        self.groups = groups
        self.single = groups[0][0] if len(groups) == 1 else None

    def _per_group(self, method: str, phi: FloatArray) -> FloatArray:
        """``method`` of each group on its joints; ``phi`` is (n,) or (samples, n)."""
        if self.single is not None:
            return getattr(self.single, method)(phi) + 0.0 * phi  # a fresh array of phi's shape
        out = np.empty(np.shape(phi))
        for g, idx in self.groups:
            out[..., idx] = getattr(g, method)(phi[..., idx])
        return out

    def torque(self, phi: FloatArray) -> FloatArray:
        """ψ(φ, σ) [N m] (55)."""
        if self.single is not None:
            return self.single.torque(phi)
        return self._per_group("torque", phi)

    def stiffness(self, phi: FloatArray) -> FloatArray:
        """∂ψ/∂φ [N m/rad]."""
        return self._per_group("stiffness", phi)

    def curvature(self, phi: FloatArray) -> FloatArray:
        """∂²ψ/∂φ² [N m/rad²] (:meth:`SpringGroup.curvature`: closed forms, a central difference for a type without)."""
        return self._per_group("curvature", phi)

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Torque [N m] and stiffness [N m/rad] together."""
        if self.single is not None:
            tau, k = self.single.evaluate(phi)
            return tau, k
        tau = np.empty(self.n)
        k = np.empty(self.n)
        for g, idx in self.groups:
            tau[idx], k[idx] = g.evaluate(phi[idx])
        return tau, k

    def potential(self, phi: FloatArray) -> FloatArray:
        """V_ψ(φ, σ) [J] per joint."""
        return self._per_group("potential", phi)

    def kernel_parameters(self) -> list[tuple[str, list[float]]] | None:
        """Per joint in order, the spring type and its numbers for the compiled kernel (None: a type it lacks)."""
        out: list[tuple[str, list[float]] | None] = [None] * self.n
        for g, idx in self.groups:
            params = g.kernel_parameters()
            if params is None:
                return None
            for j, p in zip(np.arange(self.n)[idx].tolist(), params):
                out[j] = p
        return out  # type: ignore[return-value]

    def stiffness_bounds(self, max_deflection: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per-joint minimum and maximum stiffness [N m/rad] over |φ| ≤ ``max_deflection``."""
        lo = np.empty(self.n)
        hi = np.empty(self.n)
        for g, idx in self.groups:
            lo[idx], hi[idx] = g.stiffness_bounds(max_deflection[idx])
        return lo, hi
