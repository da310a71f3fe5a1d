"""vsa_pin: robot arms with variable stiffness and series elastic actuators, on Pinocchio.

URDF + YAML spec → :class:`VSARobot` (model (53)–(55)); the link-side equivalent position
q̄ (61) with :func:`solve_qbar`; conditions (7), (8) with :func:`check_conditions`; the
flexible-joint :class:`Plant`; the controllers (65), (66), (67) and the torque loop (56) in
:mod:`vsa_pin.controllers`; :func:`simulate` → :class:`SimLog`; energies (28), (11) in
:mod:`vsa_pin.energy`; the browser view :class:`Viewer` (optional, meshcat).
"""

from typing import Any

from . import backends, controllers, energy, metrics, sweeps
from .conditions import ConditionReport, JointCondition, check_conditions
from .environment import ContactObject, Environment
from .equilibrium import QbarResult, qbar_jacobian, solve_qbar
from .events import GainChange, Impulse, SigmaChange, TargetChange
from .exceptions import (
    ClosedLoopError,
    ContactObjectError,
    ConvergenceError,
    DeflectionLimitError,
    DeflectionLimitWarning,
    InitialContactWarning,
    LogFileError,
    NativeUnavailable,
    NonFiniteStateError,
    PurePythonWarning,
    SampledDataWarning,
    ScenarioError,
    SimulationError,
    SpecError,
    StepBudgetError,
    TrajectoryError,
    UnknownJointError,
    UnknownNameError,
    UrdfError,
    ViewerUnavailable,
    VsaPinError,
)
from .log import SimLog
from .perturbation import Payload
from .plant import Plant, PlantEvent, State
from .robot import VSARobot, load_robot
from .scenario import Scenario
from .sensors import Sensors
from .simulation import simulate
from .spec import JointSpec, VSASpec, load_spec
from .sweeps import sweep
from .trajectory import Trajectory
from .version import __version__ as __version__


def __getattr__(name: str) -> Any:
    """The viewer is optional (meshcat): imported on first use of ``vsa_pin.Viewer``."""
    if name == "Viewer":
        from .viewer import Viewer

        return Viewer
    raise AttributeError(f"module 'vsa_pin' has no attribute {name!r}")

__all__ = [
    "ClosedLoopError",
    "ConditionReport",
    "ContactObject",
    "ContactObjectError",
    "ConvergenceError",
    "DeflectionLimitError",
    "DeflectionLimitWarning",
    "Environment",
    "GainChange",
    "Impulse",
    "InitialContactWarning",
    "JointCondition",
    "JointSpec",
    "LogFileError",
    "NativeUnavailable",
    "NonFiniteStateError",
    "Payload",
    "Plant",
    "PlantEvent",
    "PurePythonWarning",
    "QbarResult",
    "SampledDataWarning",
    "Scenario",
    "ScenarioError",
    "Sensors",
    "SigmaChange",
    "SimLog",
    "SimulationError",
    "SpecError",
    "State",
    "StepBudgetError",
    "TargetChange",
    "Trajectory",
    "TrajectoryError",
    "UnknownJointError",
    "UnknownNameError",
    "UrdfError",
    "VSARobot",
    "VSASpec",
    "Viewer",
    "ViewerUnavailable",
    "VsaPinError",
    "backends",
    "check_conditions",
    "controllers",
    "energy",
    "load_robot",
    "load_spec",
    "metrics",
    "qbar_jacobian",
    "simulate",
    "solve_qbar",
    "sweep",
    "sweeps",
]
