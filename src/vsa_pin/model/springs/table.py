"""A measured curve family: torque tables over deflection, one row per σ value.

Each row is interpolated with a shape-preserving (monotone) cubic in φ, mirrored to an odd
function for φ < 0 and continued linearly past the last deflection with the end secant
slope; rows are blended linearly in σ. The potential is the exact integral of that
piecewise cubic, so torque, stiffness and potential stay consistent to rounding.
"""

from __future__ import annotations

import dataclasses
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ...exceptions import SpecError
from .base import FloatArray, Spring, SpringGroup, finite, require

__all__ = ["TableSpring"]


def _numbers(values: object, key: str) -> tuple[float, ...]:
    if not isinstance(values, (list, tuple)):
        raise SpecError(f"must be a list of numbers (got {values!r})", key=key)
    return tuple(finite(v, key) for v in values)


def _row_pieces(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Monotone cubic pieces of one row on φ ≥ 0: coefficients (4, n) ascending, potentials (n,)."""
    from scipy.interpolate import CubicHermiteSpline, PchipInterpolator  # here: importing it costs 0.4 s at start-up

    n = len(x)
    xf = np.concatenate([-x[:0:-1], x])
    yf = np.concatenate([-y[:0:-1], y])
    slope = PchipInterpolator(xf, yf)(xf, 1)
    end = (y[-1] - y[-2]) / (x[-1] - x[-2])
    slope[0] = slope[-1] = end
    c = CubicHermiteSpline(xf, yf, slope).c[:, n - 1 :]  # descending powers, φ ≥ 0 pieces
    coef = np.zeros((4, n))
    coef[:, : n - 1] = c[::-1]
    coef[:, n - 1] = (y[-1], end, 0.0, 0.0)  # linear continuation
    h = np.diff(x)
    c0, c1, c2, c3 = coef[:, : n - 1]
    area = h * (c0 + h * (c1 / 2 + h * (c2 / 3 + h * c3 / 4)))
    return coef, np.concatenate([[0.0], np.cumsum(area)])


@dataclass(frozen=True)
class TableSpring(Spring):
    """Measured ψ(φ, σ): ``torque[i][j]`` [N m] at ``sigma[i]`` [rad] and ``deflection[j]`` [rad].

    Rules: ``sigma`` strictly increasing; ``deflection`` starts at 0 and is strictly
    increasing; one torque row per σ, each as long as ``deflection``, starting at 0 and
    strictly increasing. σ must stay inside [sigma[0], sigma[-1]].
    """

    sigma_values: tuple[float, ...]
    deflection_values: tuple[float, ...]
    torque_values: tuple[tuple[float, ...], ...]
    kind: ClassVar[str] = "table"
    keys: ClassVar[dict[str, str]] = {
        "sigma": "sigma_values",
        "deflection": "deflection_values",
        "torque": "torque_values",
    }

    def scaled(self, factor: float) -> TableSpring:
        """The spring with its torque scaled by ``factor`` (every tabulated torque × factor)."""
        return dataclasses.replace(self, torque_values=tuple(tuple(t * factor for t in row) for row in self.torque_values))
    _coef: FloatArray = field(init=False, repr=False, compare=False)
    _pcum: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sig = _numbers(self.sigma_values, "spring.sigma")
        x = _numbers(self.deflection_values, "spring.deflection")
        require(len(sig) >= 1, "needs at least one sigma value", "spring.sigma")
        require(
            all(b > a for a, b in zip(sig, sig[1:])),
            f"must be strictly increasing (got {list(sig)})",
            "spring.sigma",
        )
        require(len(x) >= 2, "needs at least two deflection values", "spring.deflection")
        require(x[0] == 0.0, f"must start at 0 (got {x[0]:g})", "spring.deflection")
        require(
            all(b > a for a, b in zip(x, x[1:])),
            f"must be strictly increasing (got {list(x)})",
            "spring.deflection",
        )
        rows = self.torque_values
        if not isinstance(rows, (list, tuple)) or len(rows) != len(sig):
            n_rows = len(rows) if isinstance(rows, (list, tuple)) else "no"
            raise SpecError(
                f"needs one row per sigma value: {len(sig)} rows, got {n_rows}", key="spring.torque"
            )
        table = []
        for i, row in enumerate(rows):
            key = f"spring.torque[{i}]"
            y = _numbers(row, key)
            require(
                len(y) == len(x),
                f"has {len(y)} values but deflection has {len(x)}",
                key,
            )
            require(y[0] == 0.0, f"must start at 0 N m at zero deflection (got {y[0]:g})", key)
            require(
                all(b > a for a, b in zip(y, y[1:])),
                f"must be strictly increasing (got {list(y)})",
                key,
            )
            table.append(y)
        object.__setattr__(self, "sigma_values", sig)
        object.__setattr__(self, "deflection_values", x)
        object.__setattr__(self, "torque_values", tuple(table))
        xs = np.array(x)
        pieces = [_row_pieces(xs, np.array(y)) for y in table]
        object.__setattr__(self, "_coef", np.stack([p[0] for p in pieces]))
        object.__setattr__(self, "_pcum", np.stack([p[1] for p in pieces]))

    def sigma_range(self) -> tuple[float, float]:
        return (self.sigma_values[0], self.sigma_values[-1])

    def pieces_at(self, sigma: float) -> tuple[FloatArray, FloatArray]:
        """Cubic coefficients (4, n) and segment potentials (n,) blended linearly at σ [rad]."""
        sig = self.sigma_values
        if len(sig) == 1:
            return self._coef[0], self._pcum[0]
        r = int(np.clip(np.searchsorted(sig, sigma, side="right") - 1, 0, len(sig) - 2))
        w = (sigma - sig[r]) / (sig[r + 1] - sig[r])
        coef = (1.0 - w) * self._coef[r] + w * self._coef[r + 1]
        return coef, (1.0 - w) * self._pcum[r] + w * self._pcum[r + 1]

    @classmethod
    def group(cls, springs: Sequence[Spring], sigma: ArrayLike) -> SpringGroup:
        sigma = np.asarray(sigma, dtype=float)
        tables: list[TableSpring] = list(springs)  # type: ignore[arg-type]
        width = max(len(t.deflection_values) for t in tables)
        breaks = np.full((len(tables), width), np.inf)
        coef = np.zeros((len(tables), 4, width))
        pcum = np.zeros((len(tables), width))
        for j, (t, s) in enumerate(zip(tables, sigma)):
            n = len(t.deflection_values)
            c, p = t.pieces_at(float(s))
            breaks[j, :n] = t.deflection_values
            coef[j, :, :n] = c
            pcum[j, :n] = p
        return _TableGroup(breaks, coef, pcum)


class _TableGroup(SpringGroup):
    """Tables are evaluated joint by joint with Python floats: for the few joints a robot
    has, ``bisect`` and scalar Horner steps beat NumPy's per-call overhead."""

    def __init__(self, breaks: FloatArray, coef: FloatArray, pcum: FloatArray) -> None:
        self.breaks = breaks  # (n, width), padded with +inf
        self.coef = coef  # (n, 4, width)
        self.pcum = pcum  # (n, width)
        width = [int(np.isfinite(b).sum()) for b in breaks]
        self._rows = [
            (b[:w].tolist(), c[:, :w].T.tolist(), p[:w].tolist())
            for b, c, p, w in zip(breaks, coef, pcum, width)
        ]

    def _pieces(self, phi: FloatArray) -> Any:
        """(sign, s, c, P0) per deflection: joints along the last axis, or any shape for one joint."""
        phi = np.asarray(phi, dtype=float)
        if len(self._rows) == 1:
            rows = self._rows * phi.size
        elif phi.shape[-1:] == (len(self._rows),):
            rows = self._rows * (phi.size // len(self._rows))
        else:
            raise ValueError(f"deflections of shape {phi.shape} for {len(self._rows)} table springs")
        for (b, c, p), x in zip(rows, phi.ravel().tolist()):
            ax = -x if x < 0.0 else x
            i = bisect_right(b, ax) - 1
            yield (-1.0 if x < 0.0 else 1.0), ax - b[i], c[i], p[i]

    def _map(self, phi: FloatArray, fn: Any) -> FloatArray:
        out = np.array([fn(*piece) for piece in self._pieces(phi)])
        return out.reshape(np.shape(phi))

    def torque(self, phi: FloatArray) -> FloatArray:
        return self._map(phi, lambda sg, s, c, p: sg * (c[0] + s * (c[1] + s * (c[2] + s * c[3]))))

    def stiffness(self, phi: FloatArray) -> FloatArray:
        return self._map(phi, lambda sg, s, c, p: c[1] + s * (2.0 * c[2] + s * 3.0 * c[3]))

    def curvature(self, phi: FloatArray) -> FloatArray:
        """sign(φ) (2 c₂ + 6 c₃ s) on the piece holding |φ| (s its offset): odd as ψ, 0 past the table; at a knot, the
        piece that starts there (ψ'' jumps at the knots of a cubic Hermite spline)."""
        return self._map(phi, lambda sg, s, c, p: sg * (2.0 * c[2] + 6.0 * c[3] * s))

    def evaluate(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        tau, k = [], []
        for sg, s, c, _ in self._pieces(phi):
            tau.append(sg * (c[0] + s * (c[1] + s * (c[2] + s * c[3]))))
            k.append(c[1] + s * (2.0 * c[2] + s * 3.0 * c[3]))
        shape = np.shape(phi)
        return np.array(tau).reshape(shape), np.array(k).reshape(shape)

    def kernel_parameters(self) -> list[tuple[str, list[float]]]:
        """[w, the w piece starts, then the 4 ascending coefficients of each piece]."""
        return [("table", [float(len(b)), *b, *(x for piece in c for x in piece)]) for b, c, _ in self._rows]

    def potential(self, phi: FloatArray) -> FloatArray:
        return self._map(phi, lambda sg, s, c, p: p + s * (c[0] + s * (c[1] / 2 + s * (c[2] / 3 + s * c[3] / 4))))
