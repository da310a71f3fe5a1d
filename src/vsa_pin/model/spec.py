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
    "ACTUATOR_KEYS",
    "ACTUATOR_KINDS",
    "ActuatorBlock",
    "DEFAULT_STOPS",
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
    "end_stops", "holding_torque", "link_damping", "max_deflection", "max_motor_speed", "max_motor_torque", "motor",
    "motor_damping", "motor_friction", "motor_inertia", "pair", "sigma", "spring", "stiffness_motor",
)
"""Per-joint keys, accepted under ``defaults`` and under each entry of ``joints``."""

DEFAULT_LINK_DAMPING = 0.0
DEFAULT_MOTOR_DAMPING = 0.0
DEFAULT_MAX_DEFLECTION = 0.5
DEFAULT_SIGMA = 0.0

ACTUATOR_KINDS = ("pair", "stiffness_motor")
"""The joint keys that give a joint more than one motor: a two-motor antagonistic pair, or a stiffness motor."""

ACTUATOR_KEYS = (
    "holding_torque", "max_motor_speed", "max_motor_torque", "motor_damping", "motor_friction", "motor_inertia", "range", "stops",
)
"""Keys of a ``pair:`` or ``stiffness_motor:`` block."""

DEFAULT_STOPS = (100.0, 1.0)
"""(stiffness [N m/rad], damping [N m s/rad]) of the compliant stops at a motor's ``range`` when ``stops`` is not given."""

ALLOWED_SPRINGS = {"pair": ("antagonistic", "tension"), "stiffness_motor": ("antagonistic",)}
"""The spring families each kind accepts."""

REFUSED_WHY = {
    ("stiffness_motor", "progressive"): "it interpolates its stiffness linearly in sigma, so the mechanism's reaction "
    "dU/dsigma jumps at the knots and a controller would chatter",
    ("stiffness_motor", "table"): "it blends its rows linearly in sigma, so the mechanism's reaction dU/dsigma jumps "
    "at the knots and a controller would chatter",
    ("stiffness_motor", "linear"): "its stiffness does not depend on sigma: a stiffness motor would move nothing",
    ("stiffness_motor", "passive"): "a passive joint has no spring for a stiffness motor to move",
    ("stiffness_motor", "tension"): "the tension spring is the tendons of a two-motor pair: give it under 'pair:'",
    ("pair", "linear"): "two linear springs give the stiffness 2k at any sigma: not a variable stiffness actuator",
    ("pair", "progressive"): "give each motor of the pair an exponential (antagonistic) or a tension spring",
    ("pair", "table"): "give each motor of the pair an exponential (antagonistic) or a tension spring",
    ("pair", "passive"): "a passive joint has no springs for a pair of motors to pull through",
}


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


def _actuator_block(value: object, key: str) -> tuple[tuple[str, Any], ...] | bool:
    """A ``pair:`` / ``stiffness_motor:`` block as written: its (key, value) items, sorted and hashable; ``false`` to
    opt a joint out of a block given under ``defaults``."""
    if value is False:
        return False
    if value is True or value is None:
        return ()
    if not isinstance(value, Mapping):
        raise SpecError(
            f"must be a mapping of {', '.join(ACTUATOR_KEYS)} (or false to opt out of the defaults' block; "
            f"got {type(value).__name__})", key=key,
        )
    for k in value:
        if not isinstance(k, str):
            raise SpecError(f"keys must be names (got {k!r})", key=key)
    _check_keys(value, ACTUATOR_KEYS, key, f"{key} key")
    return tuple(sorted((k, _Items.of(v) if isinstance(v, Mapping) else _plain(v)) for k, v in value.items()))


@dataclass(frozen=True)
class _Items:
    """A mapping inside a block (``stops: {stiffness, damping}``), kept hashable as its sorted items."""

    items: tuple[tuple[str, Any], ...]

    @classmethod
    def of(cls, value: Mapping[Any, Any]) -> _Items:
        return cls(tuple(sorted((str(k), _plain(v)) for k, v in value.items())))


def _per_motor(value: Any, count: int, key: str, what: str) -> tuple[Any, ...]:
    """``count`` per-motor values from a scalar (every motor) or, for a pair, a list of two (motor a, motor b)."""
    if isinstance(value, tuple):
        if count == 1 or len(value) != 2:
            n = "one value" if count == 1 else "one value (both motors) or a list of two (motor a, motor b)"
            raise SpecError(f"needs {n}, {what} (got {len(value)} values)", key=key)
        return tuple(value)
    return (value,) * count


def _motor_range(value: Any, count: int, key: str) -> tuple[tuple[float, float], ...]:
    """Per motor (lo, hi) [rad] from [lo, hi] (every motor) or, for a pair, [[lo_a, hi_a], [lo_b, hi_b]]."""
    rule = "a list [lo, hi] in rad" + ("" if count == 1 else " (both motors) or [[lo_a, hi_a], [lo_b, hi_b]]")
    if not isinstance(value, tuple):
        raise SpecError(f"must be {rule} (got {value!r})", key=key)
    pairs: tuple[Any, ...]
    if count == 2 and len(value) == 2 and all(isinstance(v, tuple) for v in value):
        pairs = value
    elif len(value) == 2 and not any(isinstance(v, tuple) for v in value):
        pairs = (value,) * count
    else:
        raise SpecError(f"must be {rule} (got {len(value)} values)", key=key)
    out = []
    for lo_hi in pairs:
        if len(lo_hi) != 2:
            raise SpecError(f"must be {rule} (got {len(lo_hi)} values)", key=key)
        lo, hi = (_number_or_inf(v, key) for v in lo_hi)
        if not lo < hi:
            raise SpecError(f"its lower end {lo:g} rad must be below its upper end {hi:g} rad", key=key)
        out.append((lo, hi))
    return tuple(out)


def _number_or_inf(value: object, key: str) -> float:
    if isinstance(value, str) and value.strip().lower() in ("inf", ".inf", "+inf", "-inf", "-.inf"):
        return -math.inf if value.strip().startswith("-") else math.inf
    if isinstance(value, float) and math.isinf(value):
        return value
    return _number(value, key)


def _motor_speed(value: object, torque: object) -> float:
    """A ``max_motor_speed`` [rad/s]: > 0 or inf; finite only with a finite stall torque ``torque`` [N m] (None: not
    known yet; ``"urdf"``: checked where the URDF's effort is read)."""
    if isinstance(value, str) and value.strip().lower() in ("inf", ".inf", "none"):
        value = math.inf
    speed = value if isinstance(value, float) and value == math.inf else _number(value, "max_motor_speed")
    if not speed > 0:
        raise SpecError(f"must be a motor speed > 0 rad/s (got {speed:g})", key="max_motor_speed")
    if math.isfinite(speed) and isinstance(torque, float) and not math.isfinite(torque):
        raise SpecError(
            f"{speed:g} rad/s needs a finite max_motor_torque (the drive's torque-speed line falls from the stall "
            "torque at rest to 0 at max_motor_speed): give max_motor_torque", key="max_motor_speed",
        )
    return float(speed)


@dataclass(frozen=True)
class ActuatorBlock:
    """The motors of a joint with a ``pair:`` (two-motor antagonistic) or ``stiffness_motor:`` block, resolved.

    Every tuple has one entry per extra motor block's motor: two for a pair (motor a, motor b), one for a stiffness
    motor (the joint's own keys give its position motor).

    Attributes:
        kind: ``"pair"`` or ``"stiffness_motor"``.
        motor_inertia: B [kg m^2] per motor.
        motor_damping: D_θ [N m s/rad] per motor.
        max_motor_torque: |τ| each drive can give [N m] (inf: no limit), or ``"urdf"``.
        max_motor_speed: |θ̇| [rad/s] at which each drive's torque–speed line reaches zero torque (inf: no limit).
        motor_friction: Coulomb friction [N m] per motor.
        holding_torque: Static friction [N m] per motor: at rest it holds against up to this much (0: none).
        range: (lo, hi) [rad] per motor (±inf: no bound).
        stops: (stiffness [N m/rad], damping [N m s/rad]) of the compliant stops past ``range``, per motor.
    """

    kind: str
    motor_inertia: tuple[float, ...]
    motor_damping: tuple[float, ...]
    max_motor_torque: tuple[float | str, ...]
    motor_friction: tuple[float, ...]
    range: tuple[tuple[float, float], ...]
    stops: tuple[tuple[float, float], ...]
    max_motor_speed: tuple[float, ...] = ()
    holding_torque: tuple[float, ...] = ()

    @property
    def motors(self) -> int:
        """Motors the block adds to the joint's θ: 2 for a pair, 1 for a stiffness motor (besides the position motor)."""
        return len(self.motor_inertia)

    def sigma_range(self) -> tuple[float, float]:
        """The range [rad] of the joint's stiffness coordinate: the stiffness motor's range, or for a pair the
        half difference (θ_a − θ_b)/2 its motors' ranges allow."""
        if self.kind == "stiffness_motor":
            return self.range[0]
        (lo_a, hi_a), (lo_b, hi_b) = self.range
        return (0.5 * (lo_a - hi_b), 0.5 * (hi_a - lo_b))

    @classmethod
    def resolve(cls, kind: str, items: tuple[tuple[str, Any], ...], joint: Mapping[str, Any]) -> ActuatorBlock:
        """The block from its written items; keys left out take the documented defaults (``joint``: the joint's values)."""
        given = dict(items)
        count = 2 if kind == "pair" else 1
        if kind == "stiffness_motor":
            for need, unit in (("motor_inertia", "kg m^2"), ("range", "rad")):
                if need not in given:
                    raise SpecError(f"needs '{need}' [{unit}] (the stiffness motor's own)", key=f"{kind}.{need}")
            fallback: dict[str, Any] = {"motor_damping": 0.0, "max_motor_torque": math.inf, "motor_friction": 0.0,
                                        "max_motor_speed": math.inf, "holding_torque": 0.0}
        else:
            fallback = {
                "motor_inertia": 0.5 * joint["motor_inertia"], "motor_damping": 0.5 * joint["motor_damping"],
                "max_motor_torque": joint["max_motor_torque"], "motor_friction": joint["motor_friction"],
                "max_motor_speed": joint.get("max_motor_speed", math.inf),
                "holding_torque": joint.get("holding_torque", 0.0),
            }
        values: dict[str, Any] = {}
        checks = {
            "motor_inertia": (lambda v: v > 0, "must be > 0 kg m^2"),
            "motor_damping": (lambda v: v >= 0, "must be >= 0 N m s/rad"),
            "motor_friction": (lambda v: v >= 0, "must be >= 0 N m"),
            "holding_torque": (lambda v: v >= 0, "must be >= 0 N m"),
        }
        for name, (ok, rule) in checks.items():
            key = f"{kind}.{name}"
            raw = _per_motor(given.get(name, fallback.get(name)), count, key, "one per motor")
            out = []
            for v in raw:
                v = _number(v, key)
                if not ok(v):
                    raise SpecError(f"{rule} (got {v:g})", key=key)
                out.append(v)
            values[name] = tuple(out)
        limits = []
        for v in _per_motor(given.get("max_motor_torque", fallback["max_motor_torque"]), count,
                            f"{kind}.max_motor_torque", "one per motor"):
            try:
                limits.append(JointOverrides(max_motor_torque=v).max_motor_torque)
            except SpecError as e:
                raise SpecError(e.rule, key=f"{kind}.max_motor_torque") from None
        values["max_motor_torque"] = tuple(limits)
        speeds = []
        for v, limit in zip(_per_motor(given.get("max_motor_speed", fallback["max_motor_speed"]), count,
                                       f"{kind}.max_motor_speed", "one per motor"), limits):
            try:
                speeds.append(_motor_speed(v, limit))
            except SpecError as e:
                raise SpecError(e.rule, key=f"{kind}.max_motor_speed") from None
        values["max_motor_speed"] = tuple(speeds)
        values["range"] = (
            _motor_range(given["range"], count, f"{kind}.range") if "range" in given
            else ((-math.inf, math.inf),) * count
        )
        stops = given.get("stops", None)
        if isinstance(stops, _Items):
            stops = dict(stops.items)
        if stops is None:
            values["stops"] = (DEFAULT_STOPS,) * count
        else:
            if not isinstance(stops, Mapping) or not set(stops) <= {"stiffness", "damping"} or "stiffness" not in stops:
                raise SpecError(f"must be a mapping {{stiffness: N m/rad, damping: N m s/rad}} (got {stops!r})",
                                key=f"{kind}.stops")
            ks = _per_motor(stops["stiffness"], count, f"{kind}.stops.stiffness", "one per motor")
            ds = _per_motor(stops.get("damping", 0.0), count, f"{kind}.stops.damping", "one per motor")
            pairs = []
            for k, d in zip(ks, ds):
                k, d = _number(k, f"{kind}.stops.stiffness"), _number(d, f"{kind}.stops.damping")
                if not k > 0:
                    raise SpecError(f"must be > 0 N m/rad (got {k:g})", key=f"{kind}.stops.stiffness")
                if d < 0:
                    raise SpecError(f"must be >= 0 N m s/rad (got {d:g})", key=f"{kind}.stops.damping")
                pairs.append((k, d))
            values["stops"] = tuple(pairs)
        return cls(kind=kind, **values)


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
    max_motor_speed: float | None = None
    holding_torque: float | None = None
    pair: tuple[tuple[str, Any], ...] | bool | None = None
    stiffness_motor: tuple[tuple[str, Any], ...] | bool | None = None

    def __post_init__(self) -> None:
        for kind in ACTUATOR_KINDS:
            block = getattr(self, kind)
            if block is not None and not (block is False or isinstance(block, tuple)):
                object.__setattr__(self, kind, _actuator_block(block, kind))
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
        if self.max_motor_speed is not None:
            object.__setattr__(self, "max_motor_speed", _motor_speed(self.max_motor_speed, None))
        rules = {
            "motor_inertia": (lambda v: v > 0, "must be > 0 kg m^2"),
            "link_damping": (lambda v: v >= 0, "must be >= 0 N m s/rad"),
            "motor_damping": (lambda v: v >= 0, "must be >= 0 N m s/rad"),
            "max_deflection": (lambda v: v > 0, "must be > 0 rad"),
            "sigma": (lambda v: True, ""),
            "motor_friction": (lambda v: v >= 0, "must be >= 0 N m"),
            "holding_torque": (lambda v: v >= 0, "must be >= 0 N m"),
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
        for kind in ACTUATOR_KINDS:
            if kind in values:
                values[kind] = _actuator_block(values[kind], kind)
        return cls(**values)

    def over(self, base: JointOverrides) -> JointOverrides:
        """These values where given, ``base`` elsewhere (a spring replaces a spring whole).

        A ``pair:`` or ``stiffness_motor:`` block merges key by key over the same block of ``base`` (these keys
        win); a joint that gives one kind does not take the other kind from ``base``, and ``false`` opts out.
        """
        merged = {
            f.name: getattr(base, f.name) if getattr(self, f.name) is None else getattr(self, f.name)
            for f in fields(self)
        }
        own = [k for k in ACTUATOR_KINDS if getattr(self, k) not in (None, False)]
        for kind in ACTUATOR_KINDS:
            mine, theirs = getattr(self, kind), getattr(base, kind)
            if mine is False or (own and kind not in own):
                merged[kind] = None
            elif isinstance(mine, tuple) and isinstance(theirs, tuple):
                merged[kind] = tuple(sorted({**dict(theirs), **dict(mine)}.items()))
        return JointOverrides(**merged)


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
        max_motor_speed: v_max [rad/s], the motor speed at which the drive's torque–speed line reaches zero: driving
            (τ_m and θ̇ of one sign) it gives at most max_motor_torque · (1 − |θ̇|/v_max), braking max_motor_torque
            (inf: no limit, the default; needs a finite max_motor_torque).
        motor_friction: Coulomb friction on the motor side [N m], regularised as
            f tanh(θ̇ / v), v = √((0.01 rad/s)² + (f · 1 ms / B)²) (0: none, the default).
        holding_torque: Static friction on the motor side [N m] (0: none, the default): a motor at rest stays at
            rest while the torque on it is at most this, and slides with ``motor_friction`` once it is more
            (stick–slip, decided at each plant step). A self-locking spindle holds more than its largest load.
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
    actuator: ActuatorBlock | None = None
    max_motor_speed: float = math.inf
    holding_torque: float = 0.0

    @property
    def kind(self) -> str:
        """``"ordinary"`` (one motor; σ set and held), ``"pair"`` or ``"stiffness_motor"``."""
        return "ordinary" if self.actuator is None else self.actuator.kind

    def _check_actuator(self) -> None:
        """The rules a ``pair:`` / ``stiffness_motor:`` block sets on the joint's spring, motor and σ."""
        family = self.spring.kind
        if self.actuator is None:
            if family == "tension":
                raise SpecError(
                    "the tension spring is the tendons of a two-motor pair: valid only with a 'pair:' block", key="spring"
                )
            return
        kind = self.actuator.kind
        allowed = ALLOWED_SPRINGS[kind]
        if family not in allowed:
            why = REFUSED_WHY.get((kind, family), "")
            raise SpecError(
                f"the {family} spring is not allowed with '{kind}:'" + (f" ({why})" if why else "")
                + f"; springs allowed there: {', '.join(allowed)}", key="spring",
            )
        if not self.motor:
            raise SpecError(f"'motor: false' and '{kind}:' contradict: a joint without a motor has no motors to add", key=kind)
        lo, hi = self.actuator.sigma_range()
        what = "the stiffness motor's range" if kind == "stiffness_motor" else "the half difference (θ_a − θ_b)/2 the pair's ranges allow"
        if not lo - 1e-12 <= self.sigma <= hi + 1e-12:
            raise SpecError(f"the initial sigma {self.sigma:g} rad is outside {what}, [{lo:g}, {hi:g}] rad", key="sigma")
        if family == "tension" and not lo > 0:
            raise SpecError(
                f"a tension pair needs a range that keeps sigma = (θ_a − θ_b)/2 > 0 (both tendons taut; condition (7)): "
                f"its motors' ranges allow sigma down to {lo:g} rad; give range: [[lo_a, hi_a], [lo_b, hi_b]] "
                "with lo_a > hi_b", key="pair.range",
            )

    def __post_init__(self) -> None:
        try:
            if self.end_stops != (0.0, 0.0):
                object.__setattr__(self, "end_stops", _end_stops(self.end_stops))
            JointOverrides(
                max_motor_torque=self.max_motor_torque,
                motor_friction=self.motor_friction,
                holding_torque=self.holding_torque,
                motor=self.motor,
                motor_inertia=self.motor_inertia,
                link_damping=self.link_damping,
                motor_damping=self.motor_damping,
                max_deflection=self.max_deflection,
                sigma=self.sigma,
            )
            object.__setattr__(self, "max_motor_speed", _motor_speed(self.max_motor_speed, self.max_motor_torque))
            self._check_actuator()
            object.__setattr__(self, "sigma", self.spring.check_sigma(self.sigma))
        except SpecError as e:
            raise e.located(joint=self.name) from None
        for name in ("motor_inertia", "link_damping", "motor_damping", "max_deflection", "motor_friction", "holding_torque"):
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
            blocks = {k: given.pop(k) for k in ACTUATOR_KINDS if k in given}
            blocks = {k: b for k, b in blocks.items() if b is not False}
            if len(blocks) > 1:
                raise SpecError(
                    "has both a 'pair:' and a 'stiffness_motor:' block; a joint has one kind of actuator: keep one",
                    joint=name, key="pair",
                )
            if blocks:
                ((kind, items),) = blocks.items()
                base = {
                    "motor_inertia": float(given["motor_inertia"]),
                    "motor_damping": float(given.get("motor_damping", DEFAULT_MOTOR_DAMPING)),
                    "max_motor_torque": given.get("max_motor_torque", math.inf),
                    "motor_friction": float(given.get("motor_friction", 0.0)),
                    "max_motor_speed": given.get("max_motor_speed", math.inf),
                    "holding_torque": float(given.get("holding_torque", 0.0)),
                }
                try:
                    given["actuator"] = ActuatorBlock.resolve(kind, items, base)
                except SpecError as e:
                    raise e.located(joint=name) from None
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
