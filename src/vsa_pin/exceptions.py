"""Exceptions of vsa_pin: one root, :class:`VsaPinError`, and subclasses that keep context.

Every exception raised because of user input is a :class:`VsaPinError`, so a program
(or the command line) can catch them all at once and print one clear line. The warnings
vsa_pin issues are here too.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "ClosedLoopError",
    "ContactObjectError",
    "ConvergenceError",
    "DeflectionLimitError",
    "DeflectionLimitWarning",
    "GainBelowBoundWarning",
    "InitialContactWarning",
    "LogFileError",
    "NativeUnavailable",
    "NonFiniteStateError",
    "PurePythonWarning",
    "SampledDataWarning",
    "ScenarioError",
    "SimulationError",
    "SpecError",
    "StepBudgetError",
    "StiffnessMotorError",
    "TrajectoryError",
    "UnknownJointError",
    "UnknownNameError",
    "UrdfError",
    "ViewerUnavailable",
    "VsaPinError",
]


class VsaPinError(Exception):
    """Root of every error raised by vsa_pin."""


class SpecError(VsaPinError, ValueError):
    """A VSA spec (YAML file or dict) breaks a rule.

    The message reads ``FILE: joint 'NAME': KEY: RULE``, leaving out what is not known.

    Attributes:
        file: The spec file, or None for a spec given as a dict.
        joint: The joint the rule concerns, or None for a file-level rule.
        key: The offending key, dotted (``spring.stiffness``), or None.
        rule: The rule that is broken, in words.
    """

    def __init__(
        self,
        rule: str,
        *,
        file: str | Path | None = None,
        joint: str | None = None,
        key: str | None = None,
    ) -> None:
        self.file = None if file is None else str(file)
        self.joint = joint
        self.key = key
        self.rule = rule
        super().__init__(self._message())

    def _message(self) -> str:
        where = [] if self.file is None else [self.file]
        if self.joint is not None:
            where.append(f"joint '{self.joint}'")
        if self.key is not None:
            where.append(self.key)
        return f"{': '.join(where)}: {self.rule}" if where else self.rule

    def located(
        self, file: str | Path | None = None, joint: str | None = None, section: str | None = None
    ) -> SpecError:
        """A copy with ``file`` and ``joint`` filled in where unknown, and ``section.`` before the key."""
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        if new.file is None and file is not None:
            new.file = str(file)
        if new.joint is None and joint is not None:
            new.joint = joint
        if section is not None:
            new.key = section if new.key is None else f"{section}.{new.key}"
        new.args = (new._message(),)
        return new

    def __str__(self) -> str:  # KeyError (a base of UnknownNameError) would quote it
        return str(self.args[0]) if self.args else ""


class UnknownNameError(SpecError, KeyError):
    """A name (of a joint, a robot, a key, a spring type) that is not one of the valid ones.

    Attributes:
        name: The unknown name.
        valid: The names that would have been accepted.
        what: What kind of name it is (``"joint"``, ``"robot"``, ...).
    """

    def __init__(
        self,
        name: str,
        valid: Iterable[str],
        *,
        what: str = "name",
        file: str | Path | None = None,
        joint: str | None = None,
        key: str | None = None,
    ) -> None:
        self.name = name
        self.valid = tuple(valid)
        self.what = what
        choices = ", ".join(str(v) for v in self.valid) or "(none)"
        super().__init__(
            f"unknown {what} '{name}'; {what}s are: {choices}", file=file, joint=joint, key=key
        )


class UnknownJointError(UnknownNameError):
    """A joint name that the robot does not have (``valid`` lists the joints it has)."""

    def __init__(
        self,
        name: str,
        valid: Iterable[str],
        *,
        file: str | Path | None = None,
        key: str | None = None,
    ) -> None:
        super().__init__(name, valid, what="joint", file=file, key=key)


class ContactObjectError(SpecError):
    """An object of the environment (or the robot's ``base`` pose) breaks a rule.

    The message reads ``FILE: environment object 'NAME': KEY: RULE``, leaving out what is not known.

    Attributes:
        name: The object's name (None for the ``base`` pose or an object without a name yet).
    """

    def __init__(
        self, rule: str, *, name: str | None = None, file: str | Path | None = None, key: str | None = None
    ) -> None:
        self.name = name
        super().__init__(rule, file=file, key=key)

    def _message(self) -> str:
        where = [] if self.file is None else [self.file]
        if getattr(self, "name", None) is not None:
            where.append(f"environment object '{self.name}'")
        if self.key is not None:
            where.append(self.key)
        return f"{': '.join(where)}: {self.rule}" if where else self.rule


class UrdfError(VsaPinError):
    """The robot description cannot be found or loaded.

    Attributes:
        source: The URDF path or ``example-robot-data:NAME`` reference.
        rule: What went wrong.
        file: The spec file that named it, if any.
    """

    def __init__(self, source: str | Path, rule: str, *, file: str | Path | None = None) -> None:
        self.source = str(source)
        self.rule = rule
        self.file = None if file is None else str(file)
        prefix = f"{self.file}: " if self.file else ""
        super().__init__(f"{prefix}urdf '{self.source}': {rule}")


class ScenarioError(VsaPinError, ValueError):
    """A :class:`~vsa_pin.Scenario` or a sweep's parameters break a rule (the message names the field and lists the valid ones)."""


class TrajectoryError(VsaPinError, ValueError):
    """A reference trajectory, or its file, breaks a rule (the message names the file, row or joint)."""


class StiffnessMotorError(VsaPinError, ValueError):
    """A stiffness motor cannot do what is asked: its torque limit is below the mechanism's reaction on the way to a
    stiffness target, or below what holding the target takes (the message names the motor and both torques)."""


class LogFileError(VsaPinError, ValueError):
    """A saved :class:`~vsa_pin.SimLog` cannot be read, or a log (or its replay) cannot be written.

    The message reads ``FILE: FIELD: RULE`` (``FIELD`` left out for the file as a whole).

    Attributes:
        path: The file.
        field: The log's field the rule concerns (``q``, ``meta.format``), or None.
        rule: The rule that is broken, in words.
    """

    def __init__(self, path: str | Path, rule: str, *, field: str | None = None) -> None:
        self.path = str(path)
        self.field = field
        self.rule = rule
        super().__init__(f"{self.path}: {field}: {rule}" if field else f"{self.path}: {rule}")


class ConvergenceError(VsaPinError, RuntimeError):
    """An iterative solve (the equilibrium q̄ of (61)) did not converge.

    Attributes:
        result: The unconverged result, with its last iterate and residual.
    """

    def __init__(self, message: str, result: object = None) -> None:
        self.result = result
        super().__init__(message)


class SimulationError(VsaPinError, RuntimeError):
    """The simulation cannot continue."""


class NonFiniteStateError(SimulationError):
    """The plant state stopped being finite.

    Attributes:
        t: Simulated time [s] of the last finite state.
    """

    def __init__(self, message: str, t: float) -> None:
        self.t = t
        super().__init__(message)


class StepBudgetError(SimulationError):
    """An adaptive plant step used up its sub-steps (``Plant(max_substeps=...)``): the sub-step collapsed.

    Attributes:
        t: Simulated time [s] of the step's start (the plant's state stays there).
        substeps: The sub-steps taken (accepted and rejected).
        contact: The environment object the arm was deepest in, or None.
    """

    def __init__(self, message: str, t: float, substeps: int, contact: str | None) -> None:
        self.t = t
        self.substeps = substeps
        self.contact = contact
        super().__init__(message)


class ClosedLoopError(SimulationError, ConvergenceError):
    """The controller's q̄ solve failed inside a closed loop because the loop went unstable or a reading is not finite.

    Attributes:
        t: Simulated time [s] of the failing cycle.
        joint: The joint the message names (the non-finite reading, or the largest deflection), or None.
        state: The last finite true state (q, q̇, θ, θ̇) [rad, rad/s], or None.
        result: The controller's unconverged q̄ result, if it kept one.
        cause: ``"reading"`` (the controller read what it cannot use: a sensor or input problem) or
            ``"unstable"`` (the loop drove a spring past its range).
    """

    CAUSES = ("reading", "unstable")

    def __init__(
        self, message: str, t: float, joint: str | None, state: object = None, result: object = None, cause: str = "unstable"
    ) -> None:
        if cause not in self.CAUSES:
            raise ValueError(f"ClosedLoopError cause '{cause}' is unknown; causes are: {', '.join(self.CAUSES)}")
        self.t = t
        self.joint = joint
        self.state = state
        self.cause = cause
        ConvergenceError.__init__(self, message, result)


class DeflectionLimitError(SimulationError):
    """|θ − q| passed ``max_deflection`` and the plant was told to stop (``on_deflection="raise"``).

    Attributes:
        event: The :class:`~vsa_pin.PlantEvent` that stopped it.
    """

    def __init__(self, event: object) -> None:
        self.event = event
        super().__init__(str(event))


class NativeUnavailable(VsaPinError):
    """The compiled kernel cannot run this robot; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"the compiled kernel is not available: {reason}")


class ViewerUnavailable(VsaPinError):
    """The viewer cannot start (meshcat missing, no server): simulations run without it."""


class DeflectionLimitWarning(UserWarning):
    """|θ − q| passed ``max_deflection`` on a joint (the spring would hit its end stop)."""


class GainBelowBoundWarning(UserWarning):
    """K_P is below the lower bound above which the motor PD (65) is stable."""


class InitialContactWarning(UserWarning):
    """A plant is reset with the arm already deep in an object of its environment (it will be thrown out)."""


class SampledDataWarning(UserWarning):
    """A controller's gain is past the stability limit its control period allows (a sampled-data limit)."""


class PurePythonWarning(UserWarning):
    """vsa_pin runs in pure Python because the compiled kernel cannot (issued once per process)."""
