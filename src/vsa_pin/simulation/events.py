"""What happens during a run, and when: pushes, gain, target and σ changes.

Times are seconds from the start of the run (the clock of :func:`~vsa_pin.simulate`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controllers.base import Gain, stiffness_range
from ..exceptions import StiffnessMotorError, VsaPinError
from ..controllers.trajectory import Trajectory

__all__ = [
    "Event",
    "GainChange",
    "Impulse",
    "SigmaChange",
    "TargetChange",
    "apply_event",
    "check_events",
    "external_torque",
    "sort_events",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Impulse:
    """An external torque on the links, held over [t0, t1) [s]: a push by a person.

    ``torque`` [N m] is a scalar for ``joint`` (a name), or a per-joint vector/mapping
    when ``joint`` is None.
    """

    t0: float
    t1: float
    torque: float | Sequence[float] | Mapping[str, float]
    joint: str | None = None

    def vector(self, robot: Any) -> FloatArray:
        """The external torque as a per-joint vector [N m]."""
        if self.joint is None:
            return robot.vector(self.torque, "torque")
        return robot.vector({self.joint: float(self.torque)}, "torque", fill=0.0)  # type: ignore[arg-type]


@dataclass(frozen=True)
class GainChange:
    """Set K_P [N m/rad] and/or K_D [N m s/rad] at time ``t`` [s]."""

    t: float
    kp: Any = None
    kd: Any = None


@dataclass(frozen=True)
class TargetChange:
    """Set the target at time ``t`` [s]: q_d [rad], or a reference (a :class:`~vsa_pin.Trajectory` or callable)."""

    t: float
    q_des: Any


@dataclass(frozen=True)
class SigmaChange:
    """Set the stiffness adjusters σ [rad] at time ``t`` [s].

    On joints with a stiffness motor or a motor pair σ is a state the motors must move: there the
    change sets the controller's stiffness target s_d (``set_stiffness_target``, the controller with a
    stiffness target: :class:`~vsa_pin.controllers.LinkSideController`, :class:`~vsa_pin.controllers.MotorPDController`),
    and the motors take the time and torque to get there; σ of the other joints is set at once, as always.
    Before the run :func:`~vsa_pin.simulate` checks that the stiffness motors can reach and hold that target at
    the q_d in force then (:class:`~vsa_pin.StiffnessMotorError` otherwise).
    ``sigma`` is a mapping by joint name, or one value per joint.
    """

    t: float
    sigma: Any


Event = Impulse | GainChange | TargetChange | SigmaChange
"""Any event :func:`~vsa_pin.simulate` takes."""


def sort_events(events: Iterable[object]) -> tuple[list[GainChange | TargetChange | SigmaChange], list[Impulse]]:
    """The timed events in time order, and the impulses; an unknown event is refused."""
    timed, impulses = [], []
    for ev in events:
        if isinstance(ev, Impulse):
            if not ev.t1 > ev.t0:
                raise VsaPinError(f"impulse needs t1 > t0 (got {ev.t0}, {ev.t1})")
            impulses.append(ev)
        elif isinstance(ev, (GainChange, TargetChange, SigmaChange)):
            timed.append(ev)
        else:
            raise VsaPinError(
                f"unknown event {ev!r}; events are: GainChange, Impulse, SigmaChange, TargetChange"
            )
    timed.sort(key=lambda e: e.t)
    return timed, impulses


def check_events(
    timed: Sequence[Any], impulses: Sequence[Impulse], robot: Any, duration: float, controller: Any = None
) -> None:
    """Refuse, before the first cycle, an event whose values or time [s] a run of ``duration`` cannot apply.

    Gains must be valid gains (:class:`~vsa_pin.controllers.Gain`), targets finite, σ within
    the springs' range, torques finite, and times within [0, duration] (an impulse: t0 in it).
    With stiffness motors or motor pairs and the run's ``controller`` given, a ``SigmaChange`` there must
    also be a stiffness target the controller has, and one its stiffness motors can reach and hold at the
    q_d in force then, as the controller's constructor checks its ``sigma_des``
    (:class:`~vsa_pin.StiffnessMotorError` otherwise).
    """
    for ev in [*timed, *impulses]:
        t = ev.t0 if isinstance(ev, Impulse) else ev.t
        try:
            if not (math.isfinite(t) and 0.0 <= t <= duration + 1e-12):
                raise VsaPinError(f"its time {t!r} s is not within the run [0, {duration:g}] s")
            if isinstance(ev, Impulse):
                if not (math.isfinite(ev.t1) and ev.t1 > ev.t0):
                    raise VsaPinError(f"needs a finite t1 > t0 (got {ev.t0}, {ev.t1})")
                if not np.all(np.isfinite(ev.vector(robot))):
                    raise VsaPinError("its torque must be finite")
            elif isinstance(ev, GainChange):
                for name, value in (("kp", ev.kp), ("kd", ev.kd)):
                    if value is not None:
                        Gain(robot, value, name, motors=name == "kd")
            elif isinstance(ev, TargetChange):
                if isinstance(ev.q_des, Trajectory):
                    ev.q_des.check(robot.joint_names, robot.lower_limit, robot.upper_limit)
                elif not callable(ev.q_des) and not np.all(np.isfinite(robot.vector(ev.q_des, "q_des"))):
                    raise VsaPinError("q_des must be finite")
            elif robot.nm > robot.nq:  # σ of stiffness joints is a target there: within the motors' range
                sigma = robot.vector(ev.sigma, "sigma", fill=robot.sigma)
                if not np.all(np.isfinite(sigma)):
                    raise VsaPinError("sigma must be finite")
                joints = np.asarray(robot.stiffness_joints, dtype=np.intp)
                lower, upper = stiffness_range(robot)
                out = [
                    f"{robot.joint_names[j]} = {sigma[j]:.6g} (range [{a:.6g}, {b:.6g}])"
                    for j, a, b in zip(joints, lower, upper) if not a <= sigma[j] <= b
                ]
                if out:
                    raise VsaPinError(f"sigma is outside the range of the stiffness motors for: {', '.join(out)}")
            else:
                robot.springs.check_sigma(robot.vector(ev.sigma, "sigma", fill=robot.sigma))
        except VsaPinError as e:
            raise VsaPinError(f"{ev!r}: {e}") from None
    if controller is not None and robot.nm > robot.nq:
        _check_stiffness_changes(timed, controller, robot)


def _check_stiffness_changes(timed: Sequence[Any], controller: Any, robot: Any) -> None:
    """Each SigmaChange on the stiffness joints, in time order: the controller must have a stiffness target, and its
    stiffness motors must reach and hold the new s_d at the q_d in force at the change (its q_d, a later
    TargetChange's, or a reference's q_d(t))."""
    inner = getattr(controller, "inner", controller)
    goal = getattr(inner, "goal", None)
    model = inner.robot
    q_des = np.asarray(inner.q_des, dtype=float)
    reference = getattr(inner, "reference", None)
    s_des: FloatArray | None = None  # the stiffness target in force (the controller's own until a change)
    for ev in timed:
        if isinstance(ev, TargetChange):
            if callable(ev.q_des) and not isinstance(ev.q_des, Mapping):
                reference = ev.q_des
            else:
                reference, q_des = None, model.vector(ev.q_des, "q_des")
            continue
        if not isinstance(ev, SigmaChange):
            continue
        mine, _ = _split_sigma(ev, robot)
        if not mine:
            continue
        if goal is None or getattr(inner, "set_stiffness_target", None) is None:
            raise VsaPinError(_no_target(ev, inner, mine))
        s_des = goal.values({**dict(zip(goal.names, np.asarray(goal.s_des if s_des is None else s_des).tolist())), **mine}, "sigma")
        at = q_des if reference is None else model.vector(reference(float(ev.t)), "q_des")
        try:
            goal.check_motors(np.asarray(at, dtype=float), s_des)
        except StiffnessMotorError as e:
            raise StiffnessMotorError(f"{ev!r}: {e}") from None


def _split_sigma(event: SigmaChange, robot: Any) -> tuple[dict[str, float], dict[str, float]]:
    """A SigmaChange's values on the joints with a stiffness motor or a pair (a target for the motors) and on the
    others (σ set and held; only those it changes where it gives one value per joint)."""
    stiff = set(int(j) for j in robot.stiffness_joints)
    names = robot.joint_names
    if isinstance(event.sigma, Mapping):
        mine = {k: v for k, v in event.sigma.items() if k in names and names.index(k) in stiff}
        others = {k: v for k, v in event.sigma.items() if k not in mine}
    else:
        values = robot.vector(event.sigma, "sigma")
        mine = {names[j]: float(values[j]) for j in sorted(stiff)}
        others = {names[j]: float(values[j]) for j in range(len(names)) if j not in stiff and values[j] != robot.sigma[j]}
    return mine, others


def _no_target(event: SigmaChange, inner: Any, mine: Mapping[str, float]) -> str:
    """Why a SigmaChange on stiffness joints cannot apply: the controller has no stiffness target."""
    return (
        f"{event!r}: joints {', '.join(mine)} have stiffness motors or motor pairs, whose σ the motors move: "
        f"{type(inner).__name__} has no stiffness target to set (LinkSideController and MotorPDController have)"
    )


def apply_event(event: object, controller: Any, robot: Any) -> None:
    """Apply a timed event to the controller (gains, target) or the robots (σ: the plant's ``robot``
    and the controller's model, each with its own ``sigma_offset``)."""
    if isinstance(event, GainChange):
        controller.set_gains(event.kp, event.kd)
    elif isinstance(event, TargetChange):
        controller.set_target(event.q_des)
    elif isinstance(event, SigmaChange) and robot.nm > robot.nq:  # stiffness motors: the target moves, the motors follow
        _stiffness_change(event, controller, robot)
    elif isinstance(event, SigmaChange):  # the plant's physical σ and the controller's model of it
        command = robot.vector(event.sigma, "sigma", fill=robot.sigma - robot.sigma_offset)
        for r in {id(robot): robot, id(controller.robot): controller.robot}.values():
            r.sigma = command + r.sigma_offset
        controller.reset()


def external_torque(ext_of: Sequence[tuple[float, float, FloatArray]], t: float) -> FloatArray | None:
    """The external torque [N m] of the impulses acting at time t [s], or None."""
    tau_ext = None
    for a, b, vec in ext_of:
        if a <= t + 1e-12 and t + 1e-12 < b:
            tau_ext = vec if tau_ext is None else tau_ext + vec
    return tau_ext


def _stiffness_change(event: SigmaChange, controller: Any, robot: Any) -> None:
    """A SigmaChange on a robot with stiffness motors or motor pairs: the stiffness joints' σ becomes the
    controller's target s_d; the other joints' σ (set and held) is set on the robots as always."""
    inner = getattr(controller, "inner", controller)
    mine, others = _split_sigma(event, robot)
    if mine:
        setter = getattr(inner, "set_stiffness_target", None)
        if setter is None or getattr(inner, "goal", None) is None:
            raise VsaPinError(_no_target(event, inner, mine))
        setter(sigma_des={**dict(zip(inner.goal.names, inner.goal.s_des.tolist())), **mine})
    if others:
        command = robot.vector(others, "sigma", fill=robot.sigma - robot.sigma_offset)
        for r in {id(robot): robot, id(controller.robot): controller.robot}.values():
            r.sigma = command + r.sigma_offset
        controller.reset()
