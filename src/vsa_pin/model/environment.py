"""The world around the arm: objects it can touch, their poses and contact parameters.

A spec's ``environment:`` key is a list of objects, each a mapping (``docs/contact.md``)::

    environment:
      - {name: table, shape: box, size: [0.8, 0.8, 0.04], xyz: [0.5, 0, 0.2],
         stiffness: 2.0e4, damping: 20, friction: 0.5}
      - {name: floor, shape: plane, normal: [0, 0, 1], offset: 0, stiffness: 1.0e5}

Shapes: ``plane`` (``normal``, ``offset``: the solid side is n·x ≤ offset, a half-space,
no pose), ``box`` (``size`` [m], full edge lengths), ``sphere`` (``radius``), ``capsule``
and ``cylinder`` (``radius``, ``length`` [m] of the axis, along the object's z), and ``mesh``
(``file``, optional ``scale``; contact uses its convex hull). Every object but the plane has
a pose ``xyz`` [m], ``rpy`` [rad] in the world frame. ``stiffness`` k [N/m] > 0, ``damping``
d [N s/m] ≥ 0 and ``friction`` μ ≥ 0 set the contact law (:mod:`vsa_pin.contact`);
``law: hunt_crossley`` with an ``exponent`` e makes it k δᵉ + d δᵉ δ̇ (k in N/mᵉ).
Sizes and mesh scales lie within :data:`SIZE_RANGE` ([1e-6, 1e6] m), positions and plane
offsets within ±1e6 m; a plane's normal may have any length (it is normalised here).

``base:`` (``xyz``, ``rpy``) places the robot's root link in the world; gravity stays the
world's. Objects are values (frozen, validated when made); an :class:`Environment` holds
them, and objects may be added or removed between runs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ContactObjectError, UnknownNameError

__all__ = ["ContactObject", "Environment", "OBJECT_KEYS", "Pose", "SHAPES", "SIZE_RANGE", "parse_environment"]

SHAPES = ("box", "capsule", "cylinder", "mesh", "plane", "sphere")
"""The shapes an environment object may have."""

SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "plane": ("normal", "offset"),
    "box": ("size",),
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "cylinder": ("radius", "length"),
    "mesh": ("file",),
}
"""The geometry keys each shape needs (``mesh`` also takes ``scale``)."""

COMMON_KEYS = ("color", "damping", "exponent", "friction", "law", "name", "shape", "stiffness")
LAWS = ("hunt_crossley", "linear")
"""The contact laws: ``linear`` F_n = max(0, k δ + d δ̇); ``hunt_crossley`` F_n = max(0, k δᵉ + d δᵉ δ̇)."""
POSE_KEYS = ("rpy", "xyz")
FloatArray = NDArray[np.float64]

OBJECT_KEYS = tuple(sorted({*COMMON_KEYS, *POSE_KEYS, "scale", *(k for ks in SHAPE_KEYS.values() for k in ks)}))
"""Every key an environment object may have."""


def _number(value: object, key: str, name: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ContactObjectError(f"must be a number (got {value!r})", name=name, key=key)
    v = float(value)
    if not math.isfinite(v):
        raise ContactObjectError(f"must be finite (got {v})", name=name, key=key)
    return v


SIZE_RANGE = (1e-6, 1e6)
"""Sizes [m] (box edges, radii, lengths) and mesh scale factors lie within these; positions and plane offsets
within ±the upper one [m], and a scaled mesh within it of its origin: beyond, a world is a typing mistake, and
squares of its numbers overflow in the contact model."""


def _power(x: float) -> str:
    """A power of ten as written in the docs: ``1e-6``, ``1e6``."""
    return f"1e{round(math.log10(x))}"


def _within(value: float, key: str, name: str | None, signed: bool = False) -> float:
    """``value`` if it is within :data:`SIZE_RANGE` (``signed``: within ±its upper bound [m]), else an error naming the field."""
    lo, hi = SIZE_RANGE
    if signed and abs(value) > hi:
        raise ContactObjectError(f"must be within ±{_power(hi)} m (got {value:g})", name=name, key=key)
    if not signed and not lo <= value <= hi:
        raise ContactObjectError(f"must be within [{_power(lo)}, {_power(hi)}] m (got {value:g})", name=name, key=key)
    return value


def _vector(value: object, size: int, key: str, name: str | None, unit: str) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) != size:
        raise ContactObjectError(f"must be a list of {size} numbers{' ' + unit if unit else ''} (got {value!r})", name=name, key=key)
    return tuple(_number(v, key, name) for v in value)


def _mesh_vertices(path: Path, scale: Sequence[float], name: str) -> FloatArray:
    """The vertices [m] of a mesh file, scaled (its convex hull is what touches); read-only."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds for files it cannot read
        raise ContactObjectError(f"cannot read mesh file '{path}' ({e})", name=name, key="file") from None
    points = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    if len(points) == 0:
        raise ContactObjectError(f"cannot read mesh file '{path}' as a mesh (no vertices in it)", name=name, key="file")
    if not np.all(np.isfinite(points)):
        raise ContactObjectError(f"mesh file '{path}' has vertices that are not finite", name=name, key="file")
    reach = float(np.max(np.abs(points) * np.asarray(scale)))  # scaled, without squaring: no overflow on the way
    if reach > SIZE_RANGE[1]:
        raise ContactObjectError(
            f"mesh file '{path}' scaled by {list(scale)} reaches {reach:.3g} m from its origin; "
            f"a mesh must lie within {_power(SIZE_RANGE[1])} m of it",
            name=name, key="scale",
        )
    points = points * np.asarray(scale)
    if len(points) < 4 or np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-9) < 3:
        raise ContactObjectError(f"mesh file '{path}' has no volume (needs 4 points not in a plane)", name=name, key="file")
    points.flags.writeable = False
    return points


@dataclass(frozen=True)
class Pose:
    """A rigid placement in the world: translation ``xyz`` [m] and roll-pitch-yaw ``rpy`` [rad] (R = Rz(y) Ry(p) Rx(r))."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "xyz", tuple(_within(v, "xyz", None, signed=True) for v in _vector(self.xyz, 3, "xyz", None, "[m]")))
        object.__setattr__(self, "rpy", _vector(self.rpy, 3, "rpy", None, "[rad]"))

    @property
    def se3(self) -> pin.SE3:
        """The placement as a Pinocchio ``SE3``."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.xyz))

    @property
    def is_identity(self) -> bool:
        """Whether the pose is the world frame itself."""
        return not any(self.xyz) and not any(self.rpy)

    @classmethod
    def from_dict(cls, data: object, key: str = "base") -> Pose:
        """``{xyz: [...], rpy: [...]}`` (either may be left out)."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ContactObjectError(f"must be a mapping with 'xyz' [m] and 'rpy' [rad] (got {data!r})", key=key)
        extra = sorted(set(data) - set(POSE_KEYS))
        if extra:
            raise ContactObjectError(f"unknown key '{extra[0]}'; keys are: {', '.join(POSE_KEYS)}", key=key)
        try:
            return cls(data.get("xyz", (0.0, 0.0, 0.0)), data.get("rpy", (0.0, 0.0, 0.0)))
        except ContactObjectError as e:
            raise ContactObjectError(e.rule, key=f"{key}.{e.key}") from None


@dataclass(frozen=True)
class ContactObject:
    """One object of the environment (module doc), validated when made.

    Attributes:
        name: Unique within its environment.
        shape: One of :data:`SHAPES`.
        stiffness: Contact stiffness k [N/m] (> 0).
        damping: Contact damping d [N s/m] (≥ 0).
        friction: Coulomb coefficient μ (≥ 0).
        law: ``"linear"`` (F_n = max(0, k δ + d δ̇); k [N/m], d [N s/m]) or ``"hunt_crossley"``
            (F_n = max(0, k δᵉ + d δᵉ δ̇); k [N/mᵉ], d [N s/mᵉ⁺¹], zero at first touch).
        exponent: e of ``hunt_crossley`` (≥ 1; 1.5 is Hertz's for a sphere on a plane).
        size: ``box``: edge lengths [m].
        radius: ``sphere``, ``capsule``, ``cylinder`` [m].
        length: ``capsule``, ``cylinder``: axis length [m] (the capsule's straight part).
        normal: ``plane``: unit outward normal (normalised here).
        offset: ``plane``: the surface is n·x = offset [m]; the solid side n·x ≤ offset.
        file: ``mesh``: the mesh file (absolute once made).
        scale: ``mesh``: scale per axis.
        xyz, rpy: The pose [m], [rad] (not for ``plane``).
        color: RGBA in [0, 1] for the viewer (None: a grey).
    """

    name: str
    shape: str
    stiffness: float
    damping: float = 0.0
    friction: float = 0.0
    law: str = "linear"
    exponent: float = 1.5
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    normal: tuple[float, float, float] | None = None
    offset: float | None = None
    file: Path | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float, float] | None = None
    base_dir: Path = field(default_factory=Path.cwd, compare=False, repr=False)

    def __post_init__(self) -> None:
        name = self.name
        if not isinstance(name, str) or not name.strip():
            raise ContactObjectError(f"every object needs a 'name' (got {name!r})", key="name")
        if self.shape not in SHAPES:
            raise ContactObjectError(
                f"unknown shape '{self.shape}'; shapes are: {', '.join(SHAPES)}", name=name, key="shape"
            )
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  # frozen: normalised values
        k = _number(self.stiffness, "stiffness", name)
        if k <= 0:
            raise ContactObjectError(f"must be positive [N/m] (got {k:g})", name=name, key="stiffness")
        put("stiffness", k)
        d = _number(self.damping, "damping", name)
        if d < 0:
            raise ContactObjectError(f"must be non-negative [N s/m] (got {d:g})", name=name, key="damping")
        put("damping", d)
        mu = _number(self.friction, "friction", name)
        if mu < 0:
            raise ContactObjectError(f"must be a non-negative Coulomb coefficient (got {mu:g})", name=name, key="friction")
        put("friction", mu)
        if self.law not in LAWS:
            raise ContactObjectError(f"unknown law '{self.law}'; laws are: {', '.join(LAWS)}", name=name, key="law")
        e = _number(self.exponent, "exponent", name)
        if e < 1.0:
            raise ContactObjectError(f"must be at least 1 (got {e:g})", name=name, key="exponent")
        put("exponent", e)
        shape = self.shape
        for key in ("size", "radius", "length", "normal", "offset", "file"):
            if key not in SHAPE_KEYS[shape] and getattr(self, key) is not None:
                raise ContactObjectError(
                    f"is not a key of a {shape}; its keys are: {', '.join(SHAPE_KEYS[shape])}", name=name, key=key
                )
        for key in SHAPE_KEYS[shape]:
            if getattr(self, key) is None:
                raise ContactObjectError(f"a {shape} needs '{key}'", name=name, key=key)
        if shape == "plane":
            n = np.array(_vector(self.normal, 3, "normal", name, ""))
            largest = float(np.max(np.abs(n)))
            if largest == 0.0:
                raise ContactObjectError(f"must not be zero (got {list(self.normal or ())})", name=name, key="normal")
            n = n / largest  # first to the largest component, so the norm neither overflows nor underflows
            put("normal", tuple(float(v) for v in n / float(np.linalg.norm(n))))
            put("offset", _within(_number(self.offset, "offset", name), "offset", name, signed=True))
            if any(self.xyz) or any(self.rpy):
                raise ContactObjectError(
                    "a plane has no pose: its 'normal' and 'offset' place it", name=name, key="xyz" if any(self.xyz) else "rpy"
                )
        if shape == "box":
            size = _vector(self.size, 3, "size", name, "[m]")
            if min(size) <= 0:
                raise ContactObjectError(f"must be positive edge lengths [m] (got {list(size)})", name=name, key="size")
            put("size", tuple(_within(v, "size", name) for v in size))
        for key in ("radius", "length"):
            if key in SHAPE_KEYS[shape]:
                v = _number(getattr(self, key), key, name)
                if v <= 0:
                    raise ContactObjectError(f"must be positive [m] (got {v:g})", name=name, key=key)
                put(key, _within(v, key, name))
        if shape == "mesh":
            if not isinstance(self.file, (str, Path)) or not str(self.file).strip():
                raise ContactObjectError(f"must be a mesh file's path (got {self.file!r})", name=name, key="file")
            path = Path(self.file).expanduser()
            if not path.is_absolute():
                path = Path(self.base_dir) / path
            if not path.is_file():
                raise ContactObjectError(f"mesh file '{self.file}' not found (looked for {path})", name=name, key="file")
            put("file", path.resolve())
            scale = self.scale
            if isinstance(scale, (int, float)) and not isinstance(scale, bool):
                scale = (scale, scale, scale)
            factors = _vector(scale, 3, "scale", name, "")
            if min(factors) <= 0:
                raise ContactObjectError(f"must be positive (got {list(factors)})", name=name, key="scale")
            for f in factors:
                if not SIZE_RANGE[0] <= f <= SIZE_RANGE[1]:
                    raise ContactObjectError(
                        f"must be factors within [{_power(SIZE_RANGE[0])}, {_power(SIZE_RANGE[1])}] (got {list(factors)})",
                        name=name, key="scale",
                    )
            put("scale", factors)
            put("_vertices", _mesh_vertices(path, factors, name))
        put("xyz", tuple(_within(v, "xyz", name, signed=True) for v in _vector(self.xyz, 3, "xyz", name, "[m]")))
        put("rpy", _vector(self.rpy, 3, "rpy", name, "[rad]"))
        if self.color is not None:
            if isinstance(self.color, (str, bytes)) or not isinstance(self.color, (Sequence, np.ndarray)) or len(self.color) not in (3, 4):
                raise ContactObjectError(f"must be RGB or RGBA in [0, 1] (got {self.color!r})", name=name, key="color")
            values = _vector(self.color, len(self.color), "color", name, "in [0, 1]")
            rgba = values if len(values) == 4 else (*values, 1.0)
            if min(rgba) < 0 or max(rgba) > 1:
                raise ContactObjectError(f"must be RGB or RGBA in [0, 1] (got {list(self.color)})", name=name, key="color")
            put("color", rgba)

    @property
    def vertices(self) -> FloatArray:
        """A mesh's vertices [m], scaled, in its own frame (read when the object is made); (0, 3) for other shapes."""
        return getattr(self, "_vertices", np.zeros((0, 3)))

    @property
    def pose(self) -> pin.SE3:
        """The object's placement in the world (a plane: identity; its normal and offset place it)."""
        return Pose(self.xyz, self.rpy).se3

    @classmethod
    def from_dict(cls, data: object, base_dir: str | Path | None = None, index: int | None = None) -> ContactObject:
        """An object from its spec mapping; a relative mesh ``file`` is relative to ``base_dir``."""
        if not isinstance(data, Mapping):
            raise ContactObjectError(
                f"each environment entry must be a mapping with 'name', 'shape' and 'stiffness' (got {data!r})",
                key=None if index is None else f"environment[{index}]",
            )
        name = data.get("name")
        extra = sorted(set(data) - set(OBJECT_KEYS))
        if extra:
            raise ContactObjectError(
                f"unknown key '{extra[0]}'; keys are: {', '.join(OBJECT_KEYS)}", name=name if isinstance(name, str) else None
            )
        where = None if index is None else f"environment[{index}]"
        for key, what in (("name", "a name of its own"), ("shape", f"a shape: one of {', '.join(SHAPES)}"), ("stiffness", "a stiffness [N/m]")):
            if key not in data:
                known = isinstance(name, str)
                raise ContactObjectError(f"needs '{key}': {what}", name=name if known else None, key=key if known else where)
        given = {k: v for k, v in data.items() if k not in ("xyz", "rpy", "scale")}
        for key, default in (("xyz", (0.0, 0.0, 0.0)), ("rpy", (0.0, 0.0, 0.0)), ("scale", (1.0, 1.0, 1.0))):
            given[key] = data.get(key, default)
        return cls(base_dir=Path(base_dir) if base_dir is not None else Path.cwd(), **given)

    def to_dict(self) -> dict[str, Any]:
        """The spec mapping of this object (what :meth:`from_dict` reads back)."""
        out: dict[str, Any] = {"name": self.name, "shape": self.shape}
        for f in fields(self):
            if f.name in ("name", "shape", "base_dir"):
                continue
            value = getattr(self, f.name)
            if value is None or (f.name in ("xyz", "rpy") and not any(value)) or (f.name == "scale" and value == (1.0, 1.0, 1.0)) or (
                f.name == "exponent" and self.law == "linear"
            ):
                continue
            out[f.name] = str(value) if isinstance(value, Path) else (list(value) if isinstance(value, tuple) else value)
        return out


class Environment:
    """The objects around one robot (``robot.environment``): add or remove them between runs.

    Args:
        objects: :class:`ContactObject` s, or their spec mappings.
        base_dir: Folder that relative mesh files of mappings are relative to.

    Attributes:
        version: Changes whenever an object is added or removed (what the contact model follows).
    """

    def __init__(self, objects: Iterable[ContactObject | Mapping[str, Any]] = (), base_dir: str | Path | None = None) -> None:
        if isinstance(objects, (str, bytes, Mapping, ContactObject)) or not isinstance(objects, Iterable):
            raise ContactObjectError(
                f"an environment is a list of objects (ContactObjects or their mappings) (got {type(objects).__name__}); "
                "for no objects give an empty list"
            )
        self._objects: dict[str, ContactObject] = {}
        self.version = 0
        self._base_dir = base_dir
        for obj in objects:
            self.add(obj)

    def add(self, obj: ContactObject | Mapping[str, Any] | None = None, **fields_: Any) -> ContactObject:
        """Add an object (a :class:`ContactObject`, its mapping, or its fields as keywords); returns it."""
        if obj is None:
            obj = ContactObject.from_dict(fields_, self._base_dir)
        elif isinstance(obj, Mapping):
            obj = ContactObject.from_dict(obj, self._base_dir)
        elif not isinstance(obj, ContactObject):
            raise ContactObjectError(f"an environment holds ContactObjects or their mappings (got {type(obj).__name__})")
        if obj.name in self._objects:
            raise ContactObjectError("is given twice; each object needs a name of its own", name=obj.name, key="name")
        self._objects[obj.name] = obj
        self.version += 1
        return obj

    def remove(self, name: str) -> ContactObject:
        """Remove the object ``name``; returns it."""
        obj = self[name]
        del self._objects[obj.name]
        self.version += 1
        return obj

    def clear(self) -> None:
        """Remove every object."""
        if self._objects:
            self._objects.clear()
            self.version += 1

    @property
    def names(self) -> tuple[str, ...]:
        """The objects' names, in the order they were added (the order of ``SimLog.contact_force``)."""
        return tuple(self._objects)

    def __getitem__(self, key: str | int) -> ContactObject:
        """The object named ``key``, or the ``key``-th one in the order they were added (negative: from the end)."""
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            objects = tuple(self._objects.values())
            if not -len(objects) <= int(key) < len(objects):
                held = (f"holds {len(objects)} ({', '.join(self.names)}): indices {-len(objects)} to {len(objects) - 1}"
                        if objects else "is empty")
                raise ContactObjectError(f"no environment object at index {int(key)}; the environment {held}")
            return objects[int(key)]
        if not isinstance(key, str) or key not in self._objects:
            raise UnknownNameError(str(key), self.names, what="environment object")
        return self._objects[key]

    def __contains__(self, name: object) -> bool:
        return name in self._objects

    def __iter__(self) -> Iterator[ContactObject]:
        return iter(tuple(self._objects.values()))

    def __len__(self) -> int:
        return len(self._objects)

    def __repr__(self) -> str:
        return f"Environment({', '.join(f'{o.name}: {o.shape}' for o in self) or 'empty'})"

    def to_list(self) -> list[dict[str, Any]]:
        """The spec list of the objects (``environment:``)."""
        return [o.to_dict() for o in self]


def parse_environment(data: object, base_dir: str | Path | None = None) -> tuple[ContactObject, ...]:
    """The objects of a spec's ``environment:`` list (names unique)."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ContactObjectError(f"must be a list of objects (got {type(data).__name__})", key="environment")
    env = Environment(base_dir=base_dir)
    for i, item in enumerate(data):
        if not isinstance(item, Mapping):
            ContactObject.from_dict(item, base_dir, index=i)
        env.add(ContactObject.from_dict(item, base_dir, index=i))
    return tuple(env)
