"""The VSA spec: YAML (``yaml.safe_load`` only) → frozen, validated dataclasses.

Every rule a spec must follow, and its message, lives here (the spring parameters are
checked by the spring classes themselves). See ``docs/spec.md`` for the format.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from .environment import ContactObject, Pose, parse_environment
from ..exceptions import SpecError, UnknownJointError, UnknownNameError
from .springs import SPRING_TYPES, Spring

__all__ = [
    "JOINT_KEYS",
    "JointOverrides",
    "JointSpec",
    "SpecLoader",
    "TOP_KEYS",
    "VSASpec",
    "load_spec",
    "parse_spring",
]

TOP_KEYS = (
    "base", "defaults", "description", "environment", "gravity", "joints", "locked_joints", "name", "package_dirs", "urdf",
)
"""Keys accepted at the top level of a spec."""

JOINT_KEYS = (
    "end_stops", "link_damping", "max_deflection", "max_motor_torque", "motor", "motor_damping", "motor_friction",
    "motor_inertia", "sigma", "spring",
)
"""Per-joint keys, accepted under ``defaults`` and under each entry of ``joints``."""

DEFAULT_LINK_DAMPING = 0.0
DEFAULT_MOTOR_DAMPING = 0.0
DEFAULT_MAX_DEFLECTION = 0.5
DEFAULT_SIGMA = 0.0


def _number(value: object, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"must be a number (got {value!r})", key=key)
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"must be finite (got {value})", key=key)
    return value


def _mapping(value: object, key: str) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise SpecError(f"must be a mapping of keys to values (got {type(value).__name__})", key=key)
    for k in value:
        if not isinstance(k, str):
            raise SpecError(f"keys must be names (got {k!r})", key=key)
    return value


def _check_keys(data: Mapping[str, Any], valid: Sequence[str], key: str | None, what: str) -> None:
    for k in data:
        if k not in valid:
            raise UnknownNameError(k, sorted(valid), what=what, key=key)


def parse_spring(data: object) -> Spring:
    """Build a spring from its spec mapping ``{type: ..., <parameters>}``."""
    data = _mapping(data, "spring")
    if "type" not in data:
        raise SpecError(f"needs a 'type', one of: {', '.join(sorted(SPRING_TYPES))}", key="spring")
    kind = data["type"]
    cls = SPRING_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise UnknownNameError(str(kind), sorted(SPRING_TYPES), what="spring type", key="spring.type")
    keys: dict[str, str] = cls.keys  # type: ignore[attr-defined]
    _check_keys({k: v for k, v in data.items() if k != "type"}, sorted(keys), "spring", f"{kind} spring key")
    missing = [k for k in keys if k not in data]
    if missing:
        raise SpecError(f"the {kind} spring needs: {', '.join(missing)}", key="spring")
    return cls(**{attr: _plain(data[k]) for k, attr in keys.items()})


def _plain(value: Any) -> Any:
    """Lists (from YAML) as tuples, so that springs stay immutable and hashable."""
    if isinstance(value, list):
        return tuple(_plain(v) for v in value)
    return value


def _end_stops(value: object) -> tuple[float, float]:
    """(stiffness [N m/rad], damping [N m s/rad]) of compliant end stops, from ``{stiffness, damping}``."""
    if isinstance(value, tuple) and len(value) == 2:
        value = {"stiffness": value[0], "damping": value[1]}
    if not isinstance(value, Mapping) or not set(value) <= {"stiffness", "damping"} or "stiffness" not in value:
        raise SpecError(f"must be a mapping {{stiffness: N m/rad, damping: N m s/rad}} (got {value!r})", key="end_stops")
    k = _number(value["stiffness"], "end_stops.stiffness")
    d = _number(value.get("damping", 0.0), "end_stops.damping")
    if not k > 0:
        raise SpecError(f"must be > 0 N m/rad (got {k:g})", key="end_stops.stiffness")
    if d < 0:
        raise SpecError(f"must be >= 0 N m s/rad (got {d:g})", key="end_stops.damping")
    return (k, d)


@dataclass(frozen=True)
class JointOverrides:
    """Per-joint values as written under ``defaults`` or ``joints.NAME``; None = not given."""

    spring: Spring | None = None
    motor_inertia: float | None = None
    link_damping: float | None = None
    motor_damping: float | None = None
    max_deflection: float | None = None
    sigma: float | None = None
    motor: bool | None = None
    max_motor_torque: float | str | None = None
    motor_friction: float | None = None
    end_stops: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.motor is not None and not isinstance(self.motor, bool):
            raise SpecError(f"must be true or false (got {self.motor!r})", key="motor")
        if self.end_stops is not None:
            object.__setattr__(self, "end_stops", _end_stops(self.end_stops))
        limit = self.max_motor_torque
        if limit is not None and limit != "urdf" and not (isinstance(limit, float) and limit == math.inf):
            if isinstance(limit, str) and limit.strip().lower() in ("inf", ".inf", "none"):
                limit = math.inf
            limit = _number(limit, "max_motor_torque") if not isinstance(limit, str) else limit
            if isinstance(limit, str) or not limit > 0:
                raise SpecError(f"must be a torque > 0 N m, or 'urdf' for the URDF's effort limit (got {self.max_motor_torque!r})", key="max_motor_torque")
            object.__setattr__(self, "max_motor_torque", float(limit))
        rules = {
            "motor_inertia": (lambda v: v > 0, "must be > 0 kg m^2"),
            "link_damping": (lambda v: v >= 0, "must be >= 0 N m s/rad"),
            "motor_damping": (lambda v: v >= 0, "must be >= 0 N m s/rad"),
            "max_deflection": (lambda v: v > 0, "must be > 0 rad"),
            "sigma": (lambda v: True, ""),
            "motor_friction": (lambda v: v >= 0, "must be >= 0 N m"),
        }
        for name, (ok, rule) in rules.items():
            value = getattr(self, name)
            if value is None:
                continue
            value = _number(value, name)
            if not ok(value):
                raise SpecError(f"{rule} (got {value:g})", key=name)
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, data: object, key: str) -> JointOverrides:
        """Parse one ``defaults`` or ``joints.NAME`` mapping."""
        data = _mapping(data, key)
        _check_keys(data, JOINT_KEYS, None, "joint key")
        values = dict(data)
        if "spring" in values:
            values["spring"] = parse_spring(values["spring"])
        return cls(**values)

    def over(self, base: JointOverrides) -> JointOverrides:
        """These values where given, ``base`` elsewhere (a spring replaces a spring whole)."""
        return JointOverrides(
            **{f.name: getattr(base, f.name) if getattr(self, f.name) is None else getattr(self, f.name)
               for f in fields(self)}
        )


@dataclass(frozen=True)
class JointSpec:
    """The complete elastic actuator of one joint.

    Attributes:
        name: Joint name, as in the URDF.
        spring: The elastic element ψ(φ, σ) (55).
        motor_inertia: B [kg m^2] (or [kg] for a prismatic joint), reflected to the joint side.
        link_damping: D_q [N m s/rad].
        motor_damping: D_θ [N m s/rad].
        max_deflection: Mechanical limit of |θ − q| [rad].
        sigma: Stiffness-adjuster position σ [rad].
        motor: False for a joint without a motor: its spring ties the link to a fixed
            anchor (θ held at 0) and no input reaches it (Fig. 2 right).
        max_motor_torque: |τ_m| the drive can give [N m] (inf: no limit, the default; ``"urdf"``:
            the URDF's effort limit where it is > 0).
        motor_friction: Coulomb friction on the motor side [N m], regularised as
            f tanh(θ̇ / v), v = √((0.01 rad/s)² + (f · 1 ms / B)²) (0: none, the default).
        end_stops: (stiffness [N m/rad], damping [N m s/rad]) of compliant stops at the URDF's
            position limits, (0, 0) for none (the default): past a limit by δ the link meets
            max(0, k δ + d δ̇) against it.
    """

    name: str
    spring: Spring
    motor_inertia: float
    link_damping: float = DEFAULT_LINK_DAMPING
    motor_damping: float = DEFAULT_MOTOR_DAMPING
    max_deflection: float = DEFAULT_MAX_DEFLECTION
    sigma: float = DEFAULT_SIGMA
    motor: bool = True
    max_motor_torque: float | str = math.inf
    motor_friction: float = 0.0
    end_stops: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        try:
            if self.end_stops != (0.0, 0.0):
                object.__setattr__(self, "end_stops", _end_stops(self.end_stops))
            JointOverrides(
                max_motor_torque=self.max_motor_torque,
                motor_friction=self.motor_friction,
                motor=self.motor,
                motor_inertia=self.motor_inertia,
                link_damping=self.link_damping,
                motor_damping=self.motor_damping,
                max_deflection=self.max_deflection,
                sigma=self.sigma,
            )
            object.__setattr__(self, "sigma", self.spring.check_sigma(self.sigma))
        except SpecError as e:
            raise e.located(joint=self.name) from None
        for name in ("motor_inertia", "link_damping", "motor_damping", "max_deflection", "motor_friction"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if self.max_motor_torque != "urdf":
            object.__setattr__(self, "max_motor_torque", float(self.max_motor_torque))


@dataclass(frozen=True)
class VSASpec:
    """A parsed spec: the URDF, the locked joints, and the per-joint actuator values.

    Attributes:
        urdf: ``example-robot-data:NAME`` or a URDF path (relative to ``base_dir``).
        locked_joints: Joints frozen at the given position [rad or m].
        defaults: Values applied to every elastic joint.
        joints: Per-joint values overriding ``defaults``.
        base_dir: Directory relative paths are resolved against.
        file: The spec file, or None for a spec given as a dict.
        name: Optional name of the robot.
        description: Optional free text.
        gravity: Gravity vector [m/s^2] in the world frame (the base frame when ``base`` is the
            identity); None keeps (0, 0, −9.81).
        package_dirs: Folders searched first for the URDF's ``package://NAME/...`` paths
            (relative to ``base_dir``): a package folder itself, or a folder holding it.
        base: The robot's base pose in the world (:class:`~vsa_pin.environment.Pose`).
        environment: The objects the arm can touch (:class:`~vsa_pin.environment.ContactObject`).
        text: The spec as written (the file's text; YAML of the mapping for a dict spec).
    """

    urdf: str
    locked_joints: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    defaults: JointOverrides = field(default_factory=JointOverrides)
    joints: Mapping[str, JointOverrides] = field(default_factory=lambda: MappingProxyType({}))
    base_dir: Path = field(default_factory=Path.cwd)
    file: Path | None = None
    name: str | None = None
    description: str | None = None
    gravity: tuple[float, float, float] | None = None
    package_dirs: tuple[str, ...] = ()
    base: Pose = field(default_factory=Pose)
    environment: tuple[ContactObject, ...] = ()
    text: str = ""

    @property
    def sha256(self) -> str:
        """SHA-256 of :attr:`text` (hex): what a saved log records of the spec it ran."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    @classmethod
    def from_dict(
        cls, data: object, base_dir: str | Path | None = None, file: str | Path | None = None, text: str | None = None
    ) -> VSASpec:
        """Validate a spec mapping (as read from YAML). Errors name ``file`` when given.

        ``text`` is the spec as written, kept for provenance (default: the mapping as YAML).
        """
        try:
            spec = cls._from_dict(data, base_dir, file)
        except SpecError as e:
            raise e.located(file) from None
        if text is None:
            try:
                text = yaml.safe_dump(data, sort_keys=True, allow_unicode=True)
            except yaml.YAMLError:  # values YAML cannot write (NumPy scalars): their repr
                text = repr(data)
        return dataclasses.replace(spec, text=text)

    @classmethod
    def _from_dict(cls, data: object, base_dir: str | Path | None, file: str | Path | None) -> VSASpec:
        if not isinstance(data, Mapping):
            raise SpecError(f"a spec must be a mapping with the key 'urdf' (got {type(data).__name__})")
        _check_keys(data, TOP_KEYS, None, "top-level key")
        urdf = data.get("urdf")
        if not isinstance(urdf, str) or not urdf.strip():
            raise SpecError("needs 'urdf': a path to a URDF file or example-robot-data:NAME", key="urdf")
        locked = {}
        for name, value in _mapping(data.get("locked_joints"), "locked_joints").items():
            try:
                locked[name] = _number(value, "locked_joints")
            except SpecError as e:
                raise e.located(joint=name) from None
        try:
            defaults = JointOverrides.from_mapping(data.get("defaults"), "defaults")
        except SpecError as e:
            raise e.located(section="defaults") from None
        joints = {}
        for name, entry in _mapping(data.get("joints"), "joints").items():
            try:
                joints[name] = JointOverrides.from_mapping(entry, f"joints.{name}")
            except SpecError as e:
                raise e.located(joint=name) from None
        for key in ("name", "description"):
            if data.get(key) is not None and not isinstance(data[key], str):
                raise SpecError("must be text", key=key)
        gravity = data.get("gravity")
        if gravity is not None:
            if not isinstance(gravity, list) or len(gravity) != 3:
                raise SpecError(f"must be a list [gx, gy, gz] in m/s^2 (got {gravity!r})", key="gravity")
            gravity = tuple(_number(v, "gravity") for v in gravity)
        dirs = data.get("package_dirs", [])
        if isinstance(dirs, str):
            dirs = [dirs]
        if not isinstance(dirs, list) or not all(isinstance(d, str) and d.strip() for d in dirs):
            raise SpecError(f"must be a folder or a list of folders (got {dirs!r})", key="package_dirs")
        folder = Path(base_dir) if base_dir is not None else Path.cwd()
        base = Pose.from_dict(data.get("base"))
        environment = parse_environment(data.get("environment"), folder)
        return cls(
            urdf=urdf.strip(),
            base=base,
            environment=environment,
            locked_joints=MappingProxyType(locked),
            defaults=defaults,
            joints=MappingProxyType(joints),
            base_dir=folder,
            file=None if file is None else Path(file),
            name=data.get("name"),
            description=data.get("description"),
            gravity=gravity,
            package_dirs=tuple(d.strip() for d in dirs),
        )

    def resolve(self, elastic: Sequence[str], movable: Sequence[str]) -> tuple[JointSpec, ...]:
        """The complete :class:`JointSpec` of each elastic joint, in the order given.

        Args:
            elastic: The joints that get an actuator (movable and not locked), in order.
            movable: Every movable joint of the URDF (for messages and the lock check).
        """
        try:
            return self._resolve(elastic, movable)
        except SpecError as e:
            raise e.located(self.file) from None

    def _resolve(self, elastic: Sequence[str], movable: Sequence[str]) -> tuple[JointSpec, ...]:
        for name in self.locked_joints:
            if name not in movable:
                raise UnknownJointError(name, movable, key="locked_joints")
        for name in self.joints:
            if name not in movable:
                raise UnknownJointError(name, elastic, key="joints")
            if name in self.locked_joints:
                raise SpecError(
                    "is both locked and given an actuator; remove it from locked_joints or joints",
                    joint=name,
                )
        out = []
        for name in elastic:
            v = self.joints.get(name, JointOverrides()).over(self.defaults)
            if v.spring is None:
                raise SpecError(
                    "has no spring; give one under 'defaults' or 'joints', or lock the joint",
                    joint=name,
                    key="spring",
                )
            if v.motor_inertia is None:
                raise SpecError(
                    "has no motor_inertia [kg m^2]; give one under 'defaults' or 'joints'",
                    joint=name,
                    key="motor_inertia",
                )
            given = {f.name: getattr(v, f.name) for f in fields(v) if getattr(v, f.name) is not None}
            out.append(JointSpec(name=name, **given))
        return tuple(out)


class SpecLoader(yaml.SafeLoader):
    """PyYAML's safe loader, stricter where a spec needs it: a key given twice in one mapping
    is an error (naming the key and both lines), and numbers read as YAML 1.2 reads them
    (``1e7`` is a float, as in JSON; YAML 1.1 reads it as text)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            if key in seen:
                raise SpecError(f"duplicate key '{key}' at line {line} (first given at line {seen[key]}); give it once")
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


SpecLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _shipped_hint(file: Path) -> str:
    """For a missing spec file named like a shipped one (``robots/panda.yaml`` outside the clone): its name."""
    from ..robots import shipped

    if file.stem not in shipped() or file.suffix not in {".yaml", ".yml"}:
        return ""
    where = f" (looked for {file.resolve()})" if not file.is_absolute() else ""
    return (f"{where}; vsa_pin ships a spec of that name: give the name instead of the path "
            f"(load_robot(\"{file.stem}\"), vsa-pin check {file.stem})")


def load_spec(path: str | Path) -> VSASpec:
    """Read a spec file (YAML), or a shipped arm's by name (``"panda"``, :mod:`vsa_pin.robots`),
    and validate it; relative paths in it are relative to its folder."""
    from ..robots import resolve

    file = resolve(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError("spec file not found" + _shipped_hint(file), file=file) from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"cannot read the spec file ({e})", file=file) from None
    try:
        data = yaml.load(text, Loader=SpecLoader)  # a yaml.SafeLoader: no Python objects are built
    except SpecError as e:
        raise e.located(file) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise SpecError(f"YAML syntax error{where}: {problem}", file=file) from None
    return VSASpec.from_dict(data, base_dir=file.resolve().parent, file=file, text=text)
