"""vsa_pin: robot arms with variable stiffness and series elastic actuators, on Pinocchio.

URDF + YAML spec → :class:`VSARobot` (model (53)–(55)); the link-side equivalent position
q̄ (61) with :func:`solve_qbar`; conditions (7), (8) with :func:`check_conditions`; the
flexible-joint :class:`Plant`; the controllers (65), (66), (67) and the torque loop (56) in
:mod:`vsa_pin.controllers`; :func:`simulate` → :class:`SimLog`; energies (28), (11) in
:mod:`vsa_pin.energy`; the browser view :class:`Viewer` (optional, meshcat).
"""

from typing import Any

from . import _moved

_moved.install()  # the flat layout's module paths (vsa_pin.robot, vsa_pin.plant, ...) keep working

from . import backends, controllers  # noqa: E402
from .controllers.trajectory import Trajectory  # noqa: E402
from .dynamics import energy  # noqa: E402
from .dynamics.conditions import ConditionReport, JointCondition, check_conditions  # noqa: E402
from .dynamics.equilibrium import QbarResult, qbar_jacobian, solve_qbar  # noqa: E402
from .dynamics.plant import Plant, PlantEvent, State  # noqa: E402
from .dynamics.robot import VSARobot, load_robot  # noqa: E402
from .exceptions import (  # noqa: E402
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
    StiffnessMotorError,
    TrajectoryError,
    UnknownJointError,
    UnknownNameError,
    UrdfError,
    ViewerUnavailable,
    VsaPinError,
)
from .model.environment import ContactObject, Environment  # noqa: E402
from .model.perturbation import Payload  # noqa: E402
from .model.spec import JointSpec, VSASpec, load_spec  # noqa: E402
from .simulation.events import GainChange, Impulse, SigmaChange, TargetChange  # noqa: E402
from .simulation.log import SimLog  # noqa: E402
from .simulation.loop import simulate  # noqa: E402
from .simulation.sensors import Sensors  # noqa: E402
from .studies import metrics, sweeps  # noqa: E402
from .studies.scenario import Scenario  # noqa: E402
from .studies.sweeps import sweep  # noqa: E402
from .version import __version__ as __version__  # noqa: E402


def __getattr__(name: str) -> Any:
    """The viewer is optional (meshcat): imported on first use of ``vsa_pin.Viewer``."""
    if name == "Viewer":
        from .view.viewer import Viewer

        return Viewer
    module = _moved.old_attribute(name)
    if module is not None:
        return module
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
    "StiffnessMotorError",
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
