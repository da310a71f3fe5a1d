"""The controllers of the paper: (65) motor PD, (66) link-side equivalent, (67) link PD, (56) torque loop; Cartesian impedance on q̄; link-side damping."""

from .base import Controller, Gain, Measurements
from .cartesian import CartesianImpedanceController
from .link_damping import LinkSideDamping
from .link_pd import LinkPDController
from .link_side import LinkSideController
from .motor_pd import GainBelowBoundWarning, MotorPDController
from .torque_feedback import TorqueFeedback

BY_NAME: dict[str, type[Controller]] = {
    "link-pd": LinkPDController,
    "link-side": LinkSideController,
    "motor-pd": MotorPDController,
}
"""The controllers by their command-line and :class:`~vsa_pin.Scenario` names."""

__all__ = [
    "BY_NAME",
    "CartesianImpedanceController",
    "Controller",
    "Gain",
    "GainBelowBoundWarning",
    "LinkPDController",
    "LinkSideController",
    "LinkSideDamping",
    "Measurements",
    "MotorPDController",
    "TorqueFeedback",
]
