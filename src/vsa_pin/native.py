"""The compiled kernel ``vsa_pin._kernel``: the q̄ solve (61), the controller (66) and RK4 plant steps in C++.

``pip install .`` compiles it when a C++17 compiler is there (against the header-only
Pinocchio that the ``libpinocchio`` wheel ships); without one vsa_pin installs and runs in
pure Python, only slower. :func:`build_kernel` rebuilds the robot's Pinocchio model inside
the kernel from the joint data of the Python model (joint types, axes, placements,
inertias, armature, gravity) and loads the springs prepared at the current σ; every spring
type of vsa_pin has its law there too. A spring type the kernel does not know (a user's own
:class:`~vsa_pin.springs.Spring`) keeps the robot in pure Python.

The C++ code repeats the Python algorithms step for step (same Newton globalisation, same
sub-step control); ``tests/test_native.py`` compares the two.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from .exceptions import VsaPinError
from .springs import PreparedBank

__all__ = ["KERNEL_SPRINGS", "NativeUnavailable", "build_kernel", "load_kernel", "set_springs"]

KERNEL_SPRINGS = {"linear": 0, "progressive": 1, "antagonistic": 2, "passive": 3, "table": 4}
"""Spring types the kernel evaluates, with their codes in ``_kernel.cpp``."""

JOINT_CODES = {"revolute": 0, "continuous": 1, "prismatic": 2}

INSTALL_HINT = (
    "reinstall vsa_pin where a C++17 compiler is available (Debian: apt-get install g++), "
    "e.g. pip install --force-reinstall --no-deps ."
)


class NativeUnavailable(VsaPinError):
    """The compiled kernel cannot run this robot; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"the compiled kernel is not available: {reason}")


def load_kernel() -> ModuleType:
    """Import ``vsa_pin._kernel``, or raise :class:`NativeUnavailable` saying how to get it."""
    try:
        from . import _kernel  # type: ignore[attr-defined]
    except ImportError as e:
        raise NativeUnavailable(f"vsa_pin._kernel was not built ({e}); {INSTALL_HINT}") from None
    return _kernel


def _axis(model: pin.Model, joint_id: int, kind: str) -> np.ndarray:
    """The joint axis in its frame: angular (revolute) or linear (prismatic) part of S at neutral."""
    joint = model.joints[joint_id]
    jdata = joint.createData()
    joint.calc(jdata, pin.neutral(model))
    s = np.asarray(jdata.S).reshape(6)
    return np.ascontiguousarray(s[:3] if kind == "prismatic" else s[3:])


def set_springs(kernel: Any, bank: PreparedBank) -> None:
    """Load the springs of ``bank`` (prepared at some σ) into ``kernel``."""
    params = bank.kernel_parameters()
    if params is None:
        raise NativeUnavailable(f"a spring type it does not evaluate; it knows: {', '.join(sorted(KERNEL_SPRINGS))}")
    for j, (kind, p) in enumerate(params):
        kernel.set_spring(j, KERNEL_SPRINGS[kind], np.asarray(p, dtype=float))


def build_kernel(
    model: pin.Model,
    joint_kinds: tuple[str, ...],
    bank: PreparedBank,
    inv_motor_inertia: np.ndarray,
    link_damping: np.ndarray,
    motor_damping: np.ndarray,
) -> Any:
    """A ``_kernel.Robot``: ``model``'s links rebuilt in C++, the springs of ``bank``, 1/B, D_q, D_θ.

    Raises:
        NativeUnavailable: No kernel was built, or the robot has what it does not handle.
    """
    kernel_module = load_kernel()
    kernel = kernel_module.Robot()
    for i in range(1, model.njoints):
        kind = joint_kinds[i - 1]
        if kind not in JOINT_CODES:
            raise NativeUnavailable(f"joint '{model.names[i]}' is {kind or 'of an unsupported type'}")
        inertia = model.inertias[i]
        kernel.add_joint(
            JOINT_CODES[kind],
            _axis(model, i, kind),
            int(model.parents[i]),
            np.ascontiguousarray(model.jointPlacements[i].homogeneous),
            float(inertia.mass),
            np.ascontiguousarray(inertia.lever),
            np.ascontiguousarray(inertia.inertia),
            float(model.armature[model.joints[i].idx_v]),
            model.names[i],
        )
    kernel.set_gravity(np.ascontiguousarray(model.gravity.linear))
    kernel.set_motors(
        np.ascontiguousarray(inv_motor_inertia, dtype=float),
        np.ascontiguousarray(link_damping, dtype=float),
        np.ascontiguousarray(motor_damping, dtype=float),
    )
    set_springs(kernel, bank)
    return kernel
