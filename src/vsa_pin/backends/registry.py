"""Which backends exist, and the one choice per robot (the way qpsolvers registers its solvers)."""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any

from ..exceptions import NativeUnavailable, PurePythonWarning, VsaPinError
from .base import Backend
from .python import PythonBackend

__all__ = ["BACKENDS", "available_backends", "default_backend", "select_backend", "set_default_backend"]


def _compiled(robot: Any) -> Backend:
    from .compiled import CompiledBackend  # imports the kernel only when asked for

    return CompiledBackend(robot)


BACKENDS: dict[str, Callable[[Any], Backend]] = {"native": _compiled, "python": PythonBackend}
"""Backend name → factory ``f(robot) -> Backend``, fastest first."""

SLOWDOWN = "the compiled kernel runs (66) about 5x and the plant about 4x faster"

_default: list[str | None] = [os.environ.get("VSA_PIN_BACKEND") or None]
_warned: list[bool] = [False]


def set_default_backend(name: str | None) -> None:
    """The backend robots get when they do not ask for one: a name of :data:`BACKENDS`, or None
    (the fastest that can run the robot). ``VSA_PIN_BACKEND`` sets it for a process."""
    if name is not None and name not in BACKENDS:
        raise VsaPinError(f"unknown backend '{name}'; backends are: {', '.join(sorted(BACKENDS))}")
    _default[0] = name


def default_backend() -> str | None:
    """The name :func:`set_default_backend` set (None: the fastest available)."""
    return _default[0]


def available_backends() -> list[str]:
    """The names of the backends that can run here (the compiled one only if its kernel loads)."""
    from .native import load_kernel

    names = ["python"]
    try:
        load_kernel()
        names.insert(0, "native")
    except NativeUnavailable:
        pass
    return names


def select_backend(robot: Any, native: bool | None = None) -> tuple[Backend, str]:
    """The robot's backend, and why it is not the compiled one ("" when it is).

    ``native``: True requires the kernel (:class:`~vsa_pin.NativeUnavailable` says why
    not), False takes pure Python, None the default (:func:`set_default_backend`), and
    else the kernel where it can run the robot, with a one-time :class:`PurePythonWarning`
    where it cannot.
    """
    if native not in (True, False, None):
        raise VsaPinError(f"native must be True, False or None (got {native!r}); backends are: {', '.join(sorted(BACKENDS))}")
    name = {True: "native", False: "python", None: _default[0]}[native]
    if name == "python":
        return PythonBackend(robot), "pure Python was asked for"
    if name not in (None, "native"):
        set_default_backend(name)  # raises, naming the valid ones
    try:
        return BACKENDS["native"](robot), ""
    except NativeUnavailable as e:
        if name == "native":
            raise
        if not _warned[0]:
            _warned[0] = True
            warnings.warn(
                f"vsa_pin runs in pure Python: {e.reason}; {SLOWDOWN}", PurePythonWarning, stacklevel=4
            )
        return PythonBackend(robot), e.reason
