"""Robot descriptions: a URDF path or a shipped arm → a fixed-base Pinocchio model.

``example-robot-data:NAME`` names an arm shipped by example-robot-data; its URDF file is
read directly (never through the loader, which may add a free-flyer root), so every model
built here has a fixed base. Locked joints are removed with Pinocchio's reduced model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pinocchio as pin

from .exceptions import UnknownJointError, UnknownNameError, UrdfError

__all__ = [
    "ERD_PREFIX",
    "JOINT_KINDS",
    "RobotDescription",
    "build_model",
    "joint_kind",
    "resolve_urdf",
    "shipped_arms",
]

ERD_PREFIX = "example-robot-data:"
"""Prefix of a spec's ``urdf`` value naming an arm shipped by example-robot-data."""

JOINT_KINDS: dict[str, str] = {
    **{f"JointModelR{a}": "revolute" for a in "XYZ"},
    "JointModelRevoluteUnaligned": "revolute",
    **{f"JointModelRUB{a}": "continuous" for a in "XYZ"},
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    **{f"JointModelP{a}": "prismatic" for a in "XYZ"},
    "JointModelPrismaticUnaligned": "prismatic",
}
"""Pinocchio joint models an elastic joint may have, and what they are called here."""


@dataclass(frozen=True)
class RobotDescription:
    """Where a robot's URDF is and how its ``package://`` paths resolve.

    Attributes:
        source: What the spec said (a path or ``example-robot-data:NAME``).
        urdf_path: The URDF file.
        package_dirs: Folders that ``package://NAME/...`` paths are looked up in.
    """

    source: str
    urdf_path: Path
    package_dirs: tuple[Path, ...]


def _erd_loaders() -> dict[str, type]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise UrdfError(
            "example-robot-data", f"cannot import example_robot_data ({e}); pip install example-robot-data-loaders"
        ) from None
    return {name: cls for name, cls in ROBOTS.items() if getattr(cls, "urdf_filename", "")}


def shipped_arms() -> tuple[str, ...]:
    """Names accepted after ``example-robot-data:`` (robots shipped with a URDF file)."""
    return tuple(sorted(_erd_loaders()))


def resolve_urdf(source: str, base_dir: str | Path, *, file: str | Path | None = None) -> RobotDescription:
    """Find the URDF named by a spec's ``urdf`` value (a path relative to ``base_dir``, or a shipped arm)."""
    if source.startswith(ERD_PREFIX):
        name = source[len(ERD_PREFIX):].strip()
        loaders = _erd_loaders()
        if name not in loaders:
            raise UnknownNameError(name, sorted(loaders), what="robot", key="urdf", file=file)
        from example_robot_data.robots_loader import getModelPath

        cls: Any = loaders[name]
        sub = str(Path(cls.path) / cls.urdf_subpath / cls.urdf_filename)
        try:
            root = Path(getModelPath(sub))
        except OSError:
            raise UrdfError(source, f"the file {sub} is not installed", file=file) from None
        # package://example-robot-data/robots/... resolves against <prefix>/share
        return RobotDescription(source, root / sub, (root.parent.parent, root.parent, root))
    path = Path(source).expanduser()
    if not path.is_absolute():
        path = Path(base_dir) / path
    if not path.is_file():
        hint = f"; or use {ERD_PREFIX}NAME for a shipped arm" if "/" not in source else ""
        raise UrdfError(source, f"file not found (looked for {path}){hint}", file=file)
    path = path.resolve()
    return RobotDescription(source, path, tuple(path.parents)[:4])


def joint_kind(model: pin.Model, joint_id: int) -> str | None:
    """``"revolute"``, ``"continuous"`` or ``"prismatic"``; None for other joint models."""
    return JOINT_KINDS.get(model.joints[joint_id].shortname())


def build_model(
    description: RobotDescription,
    locked_joints: Mapping[str, float] | None = None,
    *,
    file: str | Path | None = None,
) -> tuple[pin.Model, tuple[str, ...]]:
    """Parse the URDF (fixed base) and remove the locked joints.

    Returns:
        The reduced model, whose joints are the elastic joints, and the names of every
        movable joint of the full model (for messages).
    """
    locked = dict(locked_joints or {})
    try:
        model = pin.buildModelFromUrdf(str(description.urdf_path))
    except Exception as e:  # Pinocchio reports broken URDFs as ValueError or RuntimeError
        raise UrdfError(description.source, f"Pinocchio cannot parse it: {e}", file=file) from None
    movable = tuple(model.names[i] for i in range(1, model.njoints) if model.joints[i].nv > 0)
    for name in locked:
        if name not in movable:
            raise UnknownJointError(name, movable, file=file, key="locked_joints")
    q_ref = pin.neutral(model)
    lock_ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        joint = model.joints[jid]
        kind = joint_kind(model, jid)
        if kind == "continuous":
            q_ref[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        elif kind is not None:
            q_ref[joint.idx_q] = value
        else:
            raise UrdfError(
                description.source,
                f"joint '{name}' ({joint.shortname()}) cannot be locked at a single value",
                file=file,
            )
        lock_ids.append(jid)
    if lock_ids:
        model = pin.buildReducedModel(model, sorted(lock_ids), q_ref)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint_kind(model, jid) is None:
            what = "a floating base" if joint.nv == 6 else f"a {joint.nv}-DoF joint"
            raise UrdfError(
                description.source,
                f"joint '{model.names[jid]}' is {what} ({joint.shortname()}); vsa_pin models "
                "fixed-base arms whose elastic joints are revolute, continuous or prismatic: "
                "lock it or remove it from the URDF",
                file=file,
            )
    if model.nv == 0:
        raise UrdfError(description.source, "no movable joint is left after locking", file=file)
    return model, movable

