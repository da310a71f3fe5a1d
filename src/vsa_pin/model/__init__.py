"""What the arm and its world are: the spec (YAML → frozen dataclasses) and its template, the
URDF, the springs ψ(φ, σ), the world's objects and model error."""

from . import springs
from .actuators import ActuatorLayout, ElasticModel, motor_names_of
from .environment import ContactObject, Environment, OBJECT_KEYS, Pose, SHAPES, SIZE_RANGE, parse_environment
from .perturbation import Payload, Perturbation, as_payload, perturbation_offset
from .spec import (
    ACTUATOR_KEYS,
    ACTUATOR_KINDS,
    ActuatorBlock,
    DEFAULT_STOPS,
    JOINT_KEYS,
    JointOverrides,
    JointSpec,
    SpecLoader,
    TOP_KEYS,
    VSASpec,
    load_spec,
    parse_spring,
)
from .spec_template import spec_text
from .stops import stop_potential, stop_torque
from .urdf import (
    ERD_PREFIX,
    JOINT_KINDS,
    RobotDescription,
    build_model,
    check_urdf,
    joint_kind,
    package_description,
    resolve_urdf,
    shipped_arms,
)

__all__ = [
    "ACTUATOR_KEYS",
    "ACTUATOR_KINDS",
    "ActuatorBlock",
    "ActuatorLayout",
    "ContactObject",
    "DEFAULT_STOPS",
    "ERD_PREFIX",
    "ElasticModel",
    "Environment",
    "JOINT_KEYS",
    "JOINT_KINDS",
    "JointOverrides",
    "JointSpec",
    "OBJECT_KEYS",
    "Payload",
    "Perturbation",
    "Pose",
    "RobotDescription",
    "SHAPES",
    "SIZE_RANGE",
    "SpecLoader",
    "TOP_KEYS",
    "VSASpec",
    "as_payload",
    "build_model",
    "check_urdf",
    "joint_kind",
    "load_spec",
    "motor_names_of",
    "package_description",
    "parse_environment",
    "parse_spring",
    "perturbation_offset",
    "resolve_urdf",
    "shipped_arms",
    "spec_text",
    "stop_potential",
    "stop_torque",
]
