"""Model error: a robot whose masses, payload, springs, motors, damping or σ differ from its spec.

:meth:`vsa_pin.VSARobot.perturbed` builds such a robot, never changing the original. Masses
and a payload change the links before locked joints are merged, so a payload on a locked
gripper, or a scaled locked link, reaches the joint that carries it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import UnknownJointError, UnknownNameError, VsaPinError
from .actuators import motor_names_of

__all__ = ["Payload", "Perturbation", "as_payload", "perturbation_offset"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Payload:
    """A rigid mass added at a frame: ``mass`` [kg], centre of mass ``com`` [m] in the frame,
    rotational ``inertia`` [kg m²] about the centre of mass (3×3; None: a point mass)."""

    frame: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise VsaPinError(f"payload: frame must be the name of a frame of the robot (got {self.frame!r})")
        if not (_is_number(self.mass) and math.isfinite(self.mass) and self.mass >= 0):
            raise VsaPinError(f"payload at '{self.frame}': mass must be a finite number ≥ 0 kg (got {self.mass!r})")
        com = _floats(self.com)
        if com is None or com.shape != (3,) or not np.all(np.isfinite(com)):
            raise VsaPinError(f"payload at '{self.frame}': com must be 3 finite numbers [m] (got {self.com!r})")
        if self.inertia is not None:
            inertia = _floats(self.inertia)
            if (inertia is None or inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T)
                    or np.linalg.eigvalsh(inertia)[0] < 0):
                raise VsaPinError(
                    f"payload at '{self.frame}': inertia must be a symmetric positive semi-definite 3x3 matrix [kg m^2] "
                    f"(got {self.inertia!r})"
                )

    def spatial_inertia(self) -> pin.Inertia:
        """The payload's spatial inertia in its frame."""
        inertia = np.zeros((3, 3)) if self.inertia is None else np.asarray(self.inertia, dtype=float)
        return pin.Inertia(float(self.mass), np.asarray(self.com, dtype=float), inertia)


def _is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (not a bool, not a string)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _floats(value: Any) -> FloatArray | None:
    """``value`` as a float array, or None when it is not numbers (a string, a ragged list, a bool)."""
    if isinstance(value, (str, bytes)):
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if np.asarray(value).dtype.kind not in "iuf":  # bools, objects and strings that float() happens to read
        return None
    return arr


def _per_joint(value: Any, names: Sequence[str], what: str) -> FloatArray:
    """A scalar, one value per joint, or a {joint: value} mapping (others 1 for scales, 0 for offsets)."""
    n = len(names)
    if isinstance(value, Mapping):
        out = np.full(n, 0.0 if what == "sigma_offset" else 1.0)
        for key, v in value.items():
            if key not in names:
                raise UnknownJointError(str(key), names, key=what)
            if not _is_number(v):
                raise VsaPinError(f"{what} of joint '{key}' must be a number (got {v!r})")
            out[list(names).index(key)] = float(v)
    else:
        arr = _floats(value)
        if arr is None:
            raise VsaPinError(f"{what} needs a number, {n} numbers or a {{joint: value}} mapping (got {value!r})")
        out = np.full(n, float(arr)) if arr.ndim == 0 else arr
        if out.shape != (n,):
            raise VsaPinError(f"{what} needs a scalar, {n} values or a {{joint: value}} mapping (got shape {arr.shape})")
    if not np.all(np.isfinite(out)):
        raise VsaPinError(f"{what} must be finite (got {out.tolist()})")
    if what != "sigma_offset" and np.any(out <= 0):
        raise VsaPinError(f"{what} must be > 0 (got {out.tolist()})")
    return out


def per_motor(value: Any, joints: Sequence[Any], what: str) -> FloatArray:
    """A scale per motor (m, in the order of θ) from a scalar, one value per joint (each for all of the joint's
    motors), one per motor, or a mapping: a joint's name scales all its motors, a motor's own name
    (``<joint>_sigma``, ``<joint>_a``, ``<joint>_b``) that motor alone, over its joint's entry; others 1."""
    joint_names = [j.name for j in joints]
    motors = motor_names_of(joints)
    owner = [i for i, j in enumerate(joints) for _ in range(1 if j.actuator is None else 2)]
    n, m = len(joints), len(motors)
    if isinstance(value, Mapping):
        if m == n:
            return _per_joint(value, joint_names, what)
        for key in value:
            if key not in motors and key not in joint_names:
                extra = [name for name in motors if name not in joint_names]
                raise UnknownNameError(str(key), [*joint_names, *extra], what="joint or motor name", key=what)
        own = {key: v for key, v in value.items() if key not in joint_names}
        out = _per_joint({key: v for key, v in value.items() if key not in own}, joint_names, what)[owner]
        for key, v in own.items():
            if not _is_number(v):
                raise VsaPinError(f"{what} of motor '{key}' must be a number (got {v!r})")
            out[motors.index(key)] = float(v)
    else:
        arr = _floats(value)
        if m > n and arr is not None and arr.shape == (m,):
            out = arr.astype(float)
        else:
            try:
                out = _per_joint(value, joint_names, what)[owner]
            except VsaPinError:
                if m == n:
                    raise
                raise VsaPinError(
                    f"{what} needs a scalar, {n} values (one per joint), {m} values (one per motor: {', '.join(motors)}) "
                    f"or a {{joint or motor: value}} mapping (got {value!r})"
                ) from None
    if not np.all(np.isfinite(out)) or np.any(out <= 0):
        raise VsaPinError(f"{what} must be finite and > 0 (got {out.tolist()})")
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class Perturbation:
    """What :meth:`~vsa_pin.VSARobot.perturbed` changes (its arguments, kept for the log's record)."""

    mass_scale: Any = 1.0
    payload: Payload | None = None
    stiffness_scale: Any = 1.0
    motor_inertia_scale: Any = 1.0
    damping_scale: Any = 1.0
    sigma_offset: Any = 0.0

    def __post_init__(self) -> None:
        scale = self.mass_scale
        if isinstance(scale, np.ndarray) and scale.ndim == 0:
            scale = scale.item()
            object.__setattr__(self, "mass_scale", scale)
        if isinstance(scale, Mapping):
            for link, s in scale.items():
                if not (_is_number(s) and math.isfinite(s) and s > 0):
                    raise VsaPinError(f"mass_scale of link '{link}' must be a finite number > 0 (got {s!r})")
        elif not (_is_number(scale) and math.isfinite(scale) and scale > 0):
            raise VsaPinError(
                f"mass_scale must be one finite factor > 0 for every link, or a {{link: factor}} mapping (got {scale!r})"
            )
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise VsaPinError(f"payload must be a Payload or its fields as a mapping (got {self.payload!r})")
        for name in ("stiffness_scale", "motor_inertia_scale", "damping_scale", "sigma_offset"):
            value = getattr(self, name)
            if name == "damping_scale" and isinstance(value, Mapping):
                parts = [v for v in value.values()]
            elif isinstance(value, Mapping):
                continue  # {joint: value}: checked against the joints' names when applied
            else:
                parts = [value]
            for part in parts:
                if not isinstance(part, Mapping) and _floats(part) is None:
                    raise VsaPinError(f"{name} needs a number, one number per joint or a {{joint: value}} mapping (got {part!r})")

    def describe(self) -> str:
        """The changes in words: ``mass x1.2, payload 1 kg at 'panda_link7'`` (``unchanged`` if none)."""
        words = []
        defaults = {"mass_scale": 1.0, "stiffness_scale": 1.0, "motor_inertia_scale": 1.0, "damping_scale": 1.0, "sigma_offset": 0.0}
        labels = {"mass_scale": "mass x", "stiffness_scale": "stiffness x", "motor_inertia_scale": "motor inertia x",
                  "damping_scale": "damping x", "sigma_offset": "sigma + "}
        for name, default in defaults.items():
            v = getattr(self, name)
            if isinstance(v, Mapping):
                words.append(f"{labels[name].rstrip(' x+')} " + ", ".join(f"{k} {labels[name][-1]}{x:g}" for k, x in v.items()))
            elif not np.all(np.asarray(v, dtype=float) == default):
                arr = np.asarray(v, dtype=float)
                one = arr.ndim == 0 or bool(np.all(arr == arr.flat[0]))
                words.append(labels[name] + (f"{float(arr.flat[0]):g}" if one else "[" + ", ".join(f"{x:g}" for x in arr) + "]"))
        if self.payload is not None:
            words.append(f"payload {self.payload.mass:g} kg at '{self.payload.frame}'")
        return ", ".join(words) or "unchanged"

    def record(self) -> dict[str, Any]:
        """A JSON-friendly description."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = dataclasses.asdict(v) if isinstance(v, Payload) else (np.asarray(v).tolist() if not isinstance(v, Mapping) else dict(v))
        return out

    # ------------------------------------------------------------------ links
    def edit_model(self, model: pin.Model, urdf_path: Any) -> None:
        """Scale link masses and add the payload on the full (unreduced) model, in place."""
        scale = self.mass_scale
        if isinstance(scale, Mapping):
            self._scale_links(model, urdf_path, scale)
        elif float(scale) != 1.0:
            s = float(scale)
            if not (math.isfinite(s) and s > 0):
                raise VsaPinError(f"mass_scale must be > 0 (got {scale!r})")
            for i in range(1, model.njoints):
                inertia = model.inertias[i]
                model.inertias[i] = pin.Inertia(inertia.mass * s, inertia.lever, inertia.inertia * s)
        if self.payload is not None:
            frame_id = _frame(model, self.payload.frame)
            frame = model.frames[frame_id]
            joint = frame.parentJoint
            model.inertias[joint] = model.inertias[joint] + frame.placement.act(self.payload.spatial_inertia())

    @staticmethod
    def _scale_links(model: pin.Model, urdf_path: Any, scales: Mapping[str, float]) -> None:
        import yourdfpy

        urdf = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=False)
        links = {name: link for name, link in urdf.link_map.items()}
        for name, s in scales.items():
            if name not in links:
                raise UnknownNameError(str(name), sorted(links), what="link", key="mass_scale")
            s = float(s)
            if not (math.isfinite(s) and s > 0):
                raise VsaPinError(f"mass_scale of link '{name}' must be > 0 (got {s!r})")
            inertial = links[name].inertial
            if inertial is None or s == 1.0:
                continue
            origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin)
            rot = origin[:3, :3]
            own = pin.Inertia(float(inertial.mass) * (s - 1.0), origin[:3, 3], rot @ np.asarray(inertial.inertia) @ rot.T * (s - 1.0))
            frame = model.frames[_frame(model, name)]
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(own)

    # ------------------------------------------------------------------ actuators
    def edit_joints(self, joints: Sequence[Any], names: Sequence[str]) -> tuple[Any, ...]:
        """The joints' actuators with springs, motor inertia and damping scaled and σ shifted.

        The motor scales reach every motor, those a ``pair:`` or ``stiffness_motor:`` block adds included
        (:func:`per_motor`); the stiffness scale reaches the springs a pair's motors pull through.
        """
        k = _per_joint(self.stiffness_scale, names, "stiffness_scale")
        b = per_motor(self.motor_inertia_scale, joints, "motor_inertia_scale")
        damping = self.damping_scale
        if isinstance(damping, Mapping) and set(damping) <= {"link", "motor"} and not set(damping) & set(names):
            d_link = _per_joint(damping.get("link", 1.0), names, "damping_scale.link")
            d_motor = per_motor(damping.get("motor", 1.0), joints, "damping_scale.motor")
        else:
            all_motors = motor_names_of(joints)
            motors = set(all_motors) - set(names)
            if motors and not isinstance(damping, Mapping) and np.shape(damping) == (len(all_motors),):
                raise VsaPinError(
                    f"damping_scale: {len(all_motors)} values are one per motor, and D_q is per joint: give "
                    "{'link': one value or one per joint, 'motor': one value per motor}"
                )
            joint_part = {key: v for key, v in damping.items() if key not in motors} if isinstance(damping, Mapping) else damping
            d_link = _per_joint(joint_part, names, "damping_scale")  # a motor's name scales that motor alone
            d_motor = per_motor(damping, joints, "damping_scale")
        offset = _per_joint(self.sigma_offset, names, "sigma_offset")
        moved = [j.name for j, o in zip(joints, offset) if o != 0.0 and j.actuator is not None]
        if moved:  # there σ is a motor's position, a state: no adjuster sits off a command
            raise VsaPinError(
                f"sigma_offset on joint{'s' if len(moved) > 1 else ''} {', '.join(repr(m) for m in moved)}: σ there is the "
                "position of a stiffness motor or of a pair's motors, a state the motors move, not an adjuster's setting "
                "that can sit off its command; give sigma_offset only for ordinary joints (0 for these), and stiffness_scale "
                "for a stiffness that is off"
            )
        out = []
        first = 0
        for i, j in enumerate(joints):
            count = 1 if j.actuator is None else 2
            own = b[first], d_motor[first]  # the joint's own motor: an ordinary one, or a stiffness motor's position motor
            block = j.actuator
            if block is not None:
                added = slice(first + count - block.motors, first + count)  # a pair: both motors; a stiffness motor: σ's
                block = dataclasses.replace(
                    block, motor_inertia=tuple(float(x) * float(s) for x, s in zip(block.motor_inertia, b[added])),
                    motor_damping=tuple(float(x) * float(s) for x, s in zip(block.motor_damping, d_motor[added])),
                )
            out.append(dataclasses.replace(
                j, spring=j.spring.scaled(float(k[i])), motor_inertia=j.motor_inertia * float(own[0]),
                link_damping=j.link_damping * float(d_link[i]), motor_damping=j.motor_damping * float(own[1]),
                sigma=j.sigma + float(offset[i]), actuator=block,
            ))
            first += count
        return tuple(out)


def _frame(model: pin.Model, name: str) -> int:
    """The id of frame ``name``, or an error listing the frames."""
    names = [f.name for f in model.frames]
    if name not in names:
        raise UnknownNameError(name, names, what="frame")
    return names.index(name)


def perturbation_offset(p: Perturbation, names: Sequence[str]) -> FloatArray:
    """The σ offset [rad] per joint that a perturbation applies."""
    return _per_joint(p.sigma_offset, names, "sigma_offset")


def as_payload(value: Payload | Mapping[str, Any] | None) -> Payload | None:
    """A :class:`Payload` from itself or from its fields as a mapping."""
    if value is None or isinstance(value, Payload):
        return value
    keys = [f.name for f in dataclasses.fields(Payload)]
    if not isinstance(value, Mapping):
        raise VsaPinError(f"payload must be a Payload or a mapping with {', '.join(keys)} (got {value!r})")
    extra = sorted(str(k) for k in value if k not in keys)
    if extra:
        raise VsaPinError(f"payload: unknown key '{extra[0]}'; keys are: {', '.join(sorted(keys))}")
    if "frame" not in value or "mass" not in value:
        raise VsaPinError(f"payload needs 'frame' and 'mass' [kg] (got {dict(value)!r})")
    return Payload(**dict(value))

