"""Robot descriptions: a URDF path or a shipped arm → a fixed-base Pinocchio model.

``example-robot-data:NAME`` names an arm shipped by example-robot-data; its URDF file is
read directly (never through the loader, which may add a free-flyer root), so every model
built here has a fixed base. Locked joints are removed with Pinocchio's reduced model.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import pinocchio as pin

from ..exceptions import UnknownJointError, UnknownNameError, UrdfError

__all__ = [
    "ERD_PREFIX",
    "JOINT_KINDS",
    "RobotDescription",
    "build_model",
    "check_urdf",
    "joint_kind",
    "package_description",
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
        package_dirs: Folders that ``package://NAME/...`` paths are looked up in (each
            holds a package folder NAME), as Pinocchio's loaders take them.
        missing_packages: Packages the URDF names that none of the searched places holds.
        searched: Where they were looked for (for the message of whoever needs the meshes).
    """

    source: str
    urdf_path: Path
    package_dirs: tuple[Path, ...]
    missing_packages: tuple[str, ...] = ()
    searched: tuple[Path, ...] = ()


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


PACKAGE_REF = re.compile(r"package://([^/\s\"'<>]+)/")
"""A ``package://NAME/`` reference in a URDF."""


def _package_name(folder: Path) -> str | None:
    """The name a ``package.xml`` in ``folder`` declares, if there is one."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    match = re.search(r"<name>\s*([^<\s]+)\s*</name>", manifest.read_text(encoding="utf-8", errors="replace"))
    return match.group(1) if match else None


def _holds_package(folder: Path, name: str) -> Path | None:
    """The package folder ``name`` if ``folder`` is it or holds it directly, else None."""
    if folder.name == name or _package_name(folder) == name:
        return folder
    if (folder / name).is_dir():
        return folder / name
    return None


def _find_package(name: str, urdf_path: Path, first: Sequence[Path], ros_path: Sequence[Path]) -> Path | None:
    """Where package ``name`` is, searched as ROS does: the given folders, ``ROS_PACKAGE_PATH``
    (each folder and the packages up to three levels below it), then upwards from the URDF."""
    for folder in first:
        found = _holds_package(folder, name)
        if found is not None:
            return found
    for root in ros_path:
        found = _holds_package(root, name)
        if found is not None:
            return found
        for manifest in sorted(root.glob("*/package.xml")) + sorted(root.glob("*/*/package.xml")) + sorted(root.glob("*/*/*/package.xml")):
            if _package_name(manifest.parent) == name:
                return manifest.parent
    for folder in urdf_path.parents:
        found = _holds_package(folder, name)
        if found is not None:
            return found
    return None


_links: dict[tuple[str, Path], Path] = {}


def _link_folder(name: str, package: Path) -> Path:
    """A folder holding a link ``name`` → ``package``: Pinocchio's loaders find a package by its
    folder name, so one whose folder is named otherwise is reached through the link."""
    key = (name, package)
    if key not in _links:
        folder = Path(tempfile.mkdtemp(prefix="vsa_pin-packages-"))
        (folder / name).symlink_to(package, target_is_directory=True)
        _links[key] = folder
    return _links[key]


def package_description(source: str, urdf_path: Path, extra_dirs: Sequence[Path] = ()) -> RobotDescription:
    """The :class:`RobotDescription` of a URDF file, its ``package://`` names resolved.

    ``extra_dirs`` (a spec's ``package_dirs``) are searched first, then ``ROS_PACKAGE_PATH``,
    then the URDF's own folder and every folder above it.
    """
    try:
        text = urdf_path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    ros_path = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    dirs: list[Path] = []
    missing: list[str] = []
    for name in sorted(set(PACKAGE_REF.findall(text))):
        found = _find_package(name, urdf_path, extra_dirs, ros_path)
        if found is None:
            missing.append(name)
            continue
        holder = found.parent if found.name == name else _link_folder(name, found)
        if holder not in dirs:
            dirs.append(holder)
    for folder in tuple(urdf_path.parents)[:4]:  # relative mesh paths, and loaders that want a root
        if folder not in dirs:
            dirs.append(folder)
    searched = (*extra_dirs, *ros_path, *urdf_path.parents)
    return RobotDescription(source, urdf_path, tuple(dirs), tuple(missing), tuple(searched))


def resolve_urdf(
    source: str, base_dir: str | Path, *, file: str | Path | None = None, package_dirs: Sequence[str | Path] = ()
) -> RobotDescription:
    """Find the URDF named by a spec's ``urdf`` value (a path relative to ``base_dir``, or a shipped arm).

    ``package_dirs`` (relative to ``base_dir``) are searched first for its ``package://`` names.
    """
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
    extra = [(Path(base_dir) / Path(d).expanduser()).resolve() for d in package_dirs]
    return package_description(source, path.resolve(), extra)


URDF_JOINT_TYPES = ("continuous", "fixed", "floating", "planar", "prismatic", "revolute")
"""The joint types of the URDF format."""


def _listed(names: Sequence[str], limit: int = 12) -> str:
    """Names for a message, the first ``limit`` of them."""
    shown = ", ".join(f"'{n}'" for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def check_urdf(path: Path, source: str, *, file: str | Path | None = None) -> None:
    """Refuse a URDF file that is not a robot description, saying what is missing or wrong.

    Checks what the URDF format requires and its parsers (urdfdom, yourdfpy) report
    poorly: well-formed XML with a ``<robot name="...">`` root, at least one named
    ``<link>``, and every ``<joint>`` named, of a URDF type, with ``<parent link>`` and
    ``<child link>`` naming links of the file (a tree: one root link, one parent per link),
    and a ``<limit effort velocity>`` on a revolute or prismatic joint.

    Raises:
        UrdfError: naming ``source`` (and ``file``, the spec that named it) and the rule broken.
    """
    import xml.etree.ElementTree as ET

    def fail(rule: str) -> NoReturn:
        raise UrdfError(source, rule, file=file)

    try:
        raw = path.read_bytes()
    except OSError as e:
        fail(f"cannot read the file ({e.strerror or e})")
    if not raw.strip():
        fail('the file is empty: a URDF is an XML file whose root element is <robot name="...">')
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as e:
        line, column = getattr(e, "position", (0, 0))
        reason = str(e).split(":")[0]
        fail(f"not well-formed XML: {reason} at line {line}, column {column + 1}")
    tag = root.tag.rpartition("}")[2]
    if tag != "robot":
        fail(f"its root element is <{tag}>, not <robot>: a URDF describes one robot inside <robot name=\"...\">")
    if not (root.get("name") or "").strip():
        fail('the <robot> element has no name attribute: write <robot name="my_arm">')
    def names(tag: str) -> list[str]:  # the elements' names, each given and given once
        seen: list[str] = []
        for i, element in enumerate(root.findall(tag), start=1):
            name = (element.get("name") or "").strip()
            if not name:
                after = f" (after {tag} '{seen[-1]}')" if seen else ""
                fail(f"<{tag}> number {i}{after} has no name attribute")
            if name in seen:
                fail(f"{tag} '{name}' is defined twice")
            seen.append(name)
        return seen

    links = names("link")
    if not links:
        fail("no <link> element: a URDF describes at least one link (and joints between links)")
    parent_of: dict[str, str] = {}
    for joint, name in zip(root.findall("joint"), names("joint")):
        kind = (joint.get("type") or "").strip()
        if not kind:
            fail(f"joint '{name}' has no type attribute; URDF joint types are: {', '.join(URDF_JOINT_TYPES)}")
        if kind not in URDF_JOINT_TYPES:
            fail(f"joint '{name}' has the type '{kind}'; URDF joint types are: {', '.join(URDF_JOINT_TYPES)}")
        ends = {}
        for end in ("parent", "child"):
            tag_of_end = joint.find(end)
            link = "" if tag_of_end is None else (tag_of_end.get("link") or "").strip()
            if not link:
                fail(f"joint '{name}' has no <{end} link=\"...\"> element")
            if link not in links:
                fail(f"joint '{name}': its {end} link '{link}' is not a <link> of the file; links are: {_listed(links)}")
            ends[end] = link
        child = ends["child"]
        if child in parent_of:
            fail(f"link '{child}' is the child of two joints ('{parent_of[child]}' and '{name}'): a URDF is a tree, one parent per link")
        parent_of[child] = name
        if kind in ("revolute", "prismatic"):
            limit = joint.find("limit")
            if limit is None:
                fail(f"joint '{name}' ({kind}) has no <limit> element: a {kind} joint needs "
                     '<limit lower="..." upper="..." effort="..." velocity="..."/>')
            for attribute in ("effort", "velocity"):
                if limit.get(attribute) is None:
                    fail(f"joint '{name}' ({kind}): its <limit> has no {attribute} attribute")
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        fail(f"the links form {'a loop' if not roots else 'no single tree'}: "
             f"{'no link is free of a parent joint' if not roots else 'links without a parent joint: ' + _listed(roots)}; "
             "a URDF is one tree of links from one root link")


def joint_kind(model: pin.Model, joint_id: int) -> str | None:
    """``"revolute"``, ``"continuous"`` or ``"prismatic"``; None for other joint models."""
    return JOINT_KINDS.get(model.joints[joint_id].shortname())


class _Captured:
    text = ""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[_Captured]:
    """What C++ code writes on the process's stderr (file descriptor 2) inside the block, kept, not shown."""
    said = _Captured()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            said.text = sink.read().decode("utf-8", errors="replace")


def build_model(
    description: RobotDescription,
    locked_joints: Mapping[str, float] | None = None,
    *,
    file: str | Path | None = None,
    edit: Callable[[pin.Model], None] | None = None,
) -> tuple[pin.Model, tuple[str, ...]]:
    """Check the URDF (:func:`check_urdf`), parse it (fixed base) and remove the locked joints.

    ``edit`` changes the full model in place before the locked joints are merged (model error).

    Returns:
        The reduced model, whose joints are the elastic joints, and the names of every
        movable joint of the full model (for messages).
    """
    locked = dict(locked_joints or {})
    check_urdf(description.urdf_path, description.source, file=file)  # what is missing, in words; Pinocchio would miss some
    try:
        with _captured_stderr() as said:  # urdfdom prints its own C++ errors on stderr: only ours should show
            model = pin.buildModelFromUrdf(str(description.urdf_path))
    except Exception as e:  # Pinocchio reports broken URDFs as ValueError or RuntimeError
        detail = " ".join(said.text.split())
        raise UrdfError(
            description.source, f"Pinocchio cannot parse it: {e}" + (f" ({detail})" if detail else ""), file=file
        ) from None
    if edit is not None:
        edit(model)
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
        rule = ("no movable joint is left after locking" if locked else
                "the URDF has no movable joint (revolute, continuous or prismatic): nothing to make elastic")
        raise UrdfError(description.source, rule, file=file)
    return model, movable

