"""Elastic elements ψ(φ, σ) of VSA and SEA joints, and their vectorised bank."""

from .antagonistic import AntagonisticSpring
from .bank import PreparedBank, SpringBank
from .base import Spring, SpringGroup
from .linear import LinearSpring
from .passive import PassiveJoint
from .progressive import ProgressiveSpring
from .table import TableSpring
from .tension import TensionSpring

SPRING_TYPES: dict[str, type[Spring]] = {
    cls.kind: cls for cls in (AntagonisticSpring, LinearSpring, PassiveJoint, ProgressiveSpring, TableSpring, TensionSpring)
}
"""Spring classes by their ``type`` name in a spec file."""

__all__ = [
    "AntagonisticSpring",
    "LinearSpring",
    "PassiveJoint",
    "PreparedBank",
    "ProgressiveSpring",
    "SPRING_TYPES",
    "Spring",
    "SpringBank",
    "SpringGroup",
    "TableSpring",
    "TensionSpring",
]
