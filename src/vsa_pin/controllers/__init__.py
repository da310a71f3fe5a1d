"""The controllers of the paper: (65) motor PD, (66) link-side equivalent, (67) link PD, (56) torque loop."""

from .base import Controller, Gain, Measurements
from .link_pd import LinkPDController
from .link_side import LinkSideController
from .motor_pd import GainBelowBoundWarning, MotorPDController
from .torque_feedback import TorqueFeedback

__all__ = [
    "Controller",
    "Gain",
    "GainBelowBoundWarning",
    "LinkPDController",
    "LinkSideController",
    "Measurements",
    "MotorPDController",
    "TorqueFeedback",
]
