"""The compiled kernel ``vsa_pin._kernel``: the q̄ solve (61), the controller (66) and RK4 plant steps in C++.

``pip install .`` compiles it when a C++17 compiler is there (against the Eigen, coal and
Pinocchio spatial headers that the ``libpinocchio`` wheel and its dependencies ship); without one vsa_pin installs and runs in
pure Python, only slower. :func:`build_kernel` rebuilds the robot's links inside the kernel,
as a tree of its own with Pinocchio's numbering, from the joint data of the Python model
(joint types, axes, placements, inertias, armature, gravity), checks its g and ABA against
Pinocchio's, and loads the springs prepared at the current σ; every spring
type of vsa_pin has its law there too. A spring type the kernel does not know (a user's own
:class:`~vsa_pin.springs.Spring`) keeps the robot in pure Python.

The C++ code repeats the Python algorithms step for step (same Newton globalisation, same
sub-step control); ``tests/test_native.py`` compares the two.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import NativeUnavailable
from ..model.springs import PreparedBank

__all__ = [
    "CHECK_TOLERANCE", "KERNEL_SPRINGS", "NativeUnavailable", "build_kernel", "cartesian_task", "check_kernel", "load_kernel",
    "set_contacts", "set_layout", "set_springs",
]

KERNEL_SPRINGS = {"linear": 0, "progressive": 1, "antagonistic": 2, "passive": 3, "table": 4}
"""Spring types the kernel evaluates, with their codes in ``cpp/kernel.cpp``."""

JOINT_CODES = {"revolute": 0, "continuous": 1, "prismatic": 2}

CHECK_TOLERANCE = 1e-9
"""Relative agreement with Pinocchio that a kernel built for a robot must show (g and ABA)."""

CHECK_CONFIGURATIONS = 3
"""Seeded configurations at which a new kernel is checked against Pinocchio."""

INSTALL_HINT = (
    "reinstall vsa_pin where a C++17 compiler is available (Debian: apt-get install g++), "
    "e.g. pip install --force-reinstall --no-deps ."
)

_loaded: list[ModuleType] = []


def load_kernel() -> ModuleType:
    """Import ``vsa_pin._kernel``, or raise :class:`NativeUnavailable` saying how to get it.

    The kernel must have been compiled against the Pinocchio that runs (``pin.__version__``),
    and against the coal it links (``coal.__version__``).
    """
    if _loaded:
        return _loaded[0]
    import coal  # its library first: the kernel links it (contact.cpp)

    try:
        import importlib

        _kernel: Any = importlib.import_module("vsa_pin._kernel")
    except ImportError as e:
        raise NativeUnavailable(f"vsa_pin._kernel was not built ({e}); {INSTALL_HINT}") from None
    if _kernel.PINOCCHIO_VERSION != pin.__version__:
        raise NativeUnavailable(
            f"vsa_pin._kernel was built against Pinocchio {_kernel.PINOCCHIO_VERSION}, but pin "
            f"{pin.__version__} runs; {INSTALL_HINT}"
        )
    if getattr(_kernel, "COAL_VERSION", None) != coal.__version__:
        raise NativeUnavailable(
            f"vsa_pin._kernel was built against coal {getattr(_kernel, 'COAL_VERSION', '?')}, but coal "
            f"{coal.__version__} runs; {INSTALL_HINT}"
        )
    _loaded.append(_kernel)
    return _kernel


def _axis(model: pin.Model, joint_id: int, kind: str) -> np.ndarray:
    """The joint axis in its frame: angular (revolute) or linear (prismatic) part of S at neutral."""
    joint = model.joints[joint_id]
    jdata = joint.createData()
    joint.calc(jdata, pin.neutral(model))
    s = np.asarray(jdata.S).reshape(6)
    return np.ascontiguousarray(s[:3] if kind == "prismatic" else s[3:])


def set_springs(kernel: Any, bank: PreparedBank, skip: Any = ()) -> None:
    """Load the springs of ``bank`` (prepared at some σ) into ``kernel``.

    ``skip``: joints whose springs the kernel takes from the motor layout instead (the joints with a stiffness motor or
    a motor pair, :func:`set_layout`); they get no ordinary spring.
    """
    skipped = {int(j) for j in np.asarray(skip, dtype=np.intp).ravel()}
    params: list[Any] = [None] * bank.n
    for g, idx in bank.groups:
        joints = np.arange(bank.n)[idx].tolist()
        if all(j in skipped for j in joints):
            continue
        got = g.kernel_parameters()
        if got is None:
            raise NativeUnavailable(f"a spring type it does not evaluate; it knows: {', '.join(sorted(KERNEL_SPRINGS))}")
        for j, p in zip(joints, got):
            params[j] = p
    for j, item in enumerate(params):
        kind, p = ("passive", []) if j in skipped or item is None else item
        kernel.set_spring(j, KERNEL_SPRINGS[kind], np.asarray(p, dtype=float))


def set_layout(kernel: Any, robot: Any) -> None:
    """Load the robot's motors (m of them) into ``kernel``: which joints have a stiffness motor or a motor pair, their
    springs (:class:`~vsa_pin.model.actuators.ElasticModel`: k, a, tension-only or not) and the motors' ranges."""
    layout, elastic = robot._layout, robot._elastic
    codes = {"ordinary": 0, "stiffness_motor": 1, "pair": 2}
    kernel.set_layout(
        np.array([codes[k] for k in layout.kinds], dtype=float), np.ascontiguousarray(elastic.k, dtype=float),
        np.ascontiguousarray(elastic.a, dtype=float), np.asarray(elastic.tension, dtype=float),
    )


def set_contacts(kernel: Any, model: Any) -> None:
    """Load a :class:`~vsa_pin.contact.ContactModel` (link shapes and objects, base frame) into ``kernel``; None clears it."""
    if model is None or model.empty:
        kernel.set_contacts([], [])
        return
    links, objects = model.kernel_setting()
    kernel.set_contacts(links, objects)


def cartesian_task(kernel: Any, setting: Mapping[str, Any]) -> Any:
    """A ``_kernel.CartesianTask`` on ``kernel`` from a :meth:`~vsa_pin.controllers.CartesianImpedanceController.task_setting`.

    The tool frame is added to the kernel's model once (by name; the model has no frames
    of its own); the kernel's model is the Python model's, in the base frame, with the
    same joint numbers, so ``setting``'s parent joint and placement hold there as they
    are. A new setting (a new target, new gains) goes to an existing task by its
    ``set(x_des, k_e, posture, q_n)``.
    """
    frame = kernel.add_frame(str(setting["frame"]), int(setting["joint"]), np.ascontiguousarray(setting["placement"], dtype=float))
    arrays = (np.ascontiguousarray(setting[key], dtype=float) for key in ("x_des", "k_e", "posture", "q_n"))
    return load_kernel().CartesianTask(kernel, frame, *arrays)


def build_kernel(robot: Any) -> Any:
    """A ``_kernel.Robot``: the robot's links rebuilt in C++, its springs at σ, 1/B, D_q, D_θ.

    The rebuilt model is checked against Pinocchio's at :data:`CHECK_CONFIGURATIONS`
    seeded configurations (g and ABA to :data:`CHECK_TOLERANCE`, relative).

    Raises:
        NativeUnavailable: No kernel was built, or the robot has what it does not handle,
            or the rebuilt model differs from Pinocchio's (naming the first joint that does).
    """
    kernel_module = load_kernel()
    model = robot.model
    kernel = kernel_module.Robot()
    for i in range(1, model.njoints):
        kind = robot.joint_kinds[i - 1]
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
    many = bool(getattr(robot, "has_stiffness_motors", False))
    if many:  # m > n motors: the layout first, it sets m
        set_layout(kernel, robot)
    kernel.set_motors(
        np.ascontiguousarray(robot.inverse_motor_inertia, dtype=float),
        np.ascontiguousarray(robot.link_damping, dtype=float),
        np.ascontiguousarray(robot.motor_damping, dtype=float),
    )
    kernel.set_limits(
        np.ascontiguousarray(robot.max_motor_torque, dtype=float), np.ascontiguousarray(robot.motor_friction, dtype=float)
    )
    kernel.set_speed_limits(np.ascontiguousarray(robot.max_motor_speed, dtype=float))
    kernel.set_holding(np.ascontiguousarray(robot.holding_torque, dtype=float))
    kernel.set_end_stops(*(np.ascontiguousarray(a, dtype=float) for a in (
        robot.lower_limit, robot.upper_limit, robot.end_stop_stiffness, robot.end_stop_damping
    )))
    if many:
        layout = robot._layout
        kernel.set_motor_stops(*(np.ascontiguousarray(a, dtype=float) for a in (
            layout.motor_lower, layout.motor_upper, layout.motor_stop_stiffness, layout.motor_stop_damping
        )))
    set_springs(kernel, robot.spring_bank(), robot.stiffness_joints if many else ())
    check_kernel(kernel, robot)
    return kernel


def check_kernel(kernel: Any, robot: Any, tolerance: float = CHECK_TOLERANCE) -> None:
    """Raise :class:`NativeUnavailable` unless the kernel's g(q) and ABA match Pinocchio's for ``robot``."""
    rng = np.random.default_rng(0)
    lo, hi = robot.sampling_range()
    for q in lo + (hi - lo) * rng.random((CHECK_CONFIGURATIONS, robot.nq)):
        dq = rng.normal(size=robot.nq)
        tau = rng.normal(size=robot.nq)
        pairs = (
            ("gravity", kernel.gravity(q), robot.gravity(q)),
            ("ABA", kernel.aba(q, dq, tau), robot.link_acceleration(q, dq, tau)),
        )
        for what, got, ref in pairs:
            bad = np.abs(got - ref) > tolerance * max(1.0, float(np.max(np.abs(ref))))
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise NativeUnavailable(
                    f"its model of the robot differs from Pinocchio's at joint '{robot.joint_names[j]}' "
                    f"({what}: {got[j]:.10g} against {ref[j]:.10g} at q = {np.array2string(q, precision=3)})"
                )
