"""One run as data: :class:`Scenario`, picklable and cheap to send to another process.

A scenario names its spec, controller, gains, target, duration, events, plant options, the
model error of the plant and the sensors, and :meth:`Scenario.run` builds and simulates it.
Overrides name a field (``kp=50``) or a key inside a dict field with a dot
(``**{"perturbation.mass_scale": 1.2}``): what :func:`vsa_pin.sweep` varies. Each process
and thread builds a robot once per spec and model error and keeps it
(:func:`cached_robot`), so a worker running many scenarios pays for the model once; the
robots are keyed on the files' content (:func:`spec_digest`), so an edited spec, URDF or mesh
is built anew.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ScenarioError, VsaPinError

__all__ = ["DICT_FIELDS", "PERTURBATION_KEYS", "PLANT_KEYS", "SENSOR_KEYS", "Scenario", "cached_robot", "spec_digest"]

PLANT_KEYS = ("atol", "dt", "integrator", "max_substeps", "on_deflection", "rtol", "substeps")
"""Keys of ``Scenario.plant``: the :class:`~vsa_pin.Plant` options (``dt`` [s] defaults to the control period)."""

PERTURBATION_KEYS = (
    "damping_scale", "mass_scale", "motor_inertia_scale", "payload", "payload_com", "payload_frame", "payload_mass",
    "sigma_offset", "stiffness_scale",
)
"""Keys of ``Scenario.perturbation``: :meth:`~vsa_pin.VSARobot.perturbed`'s arguments, and the payload's
fields as plain values (``payload_mass`` [kg], ``payload_frame``, ``payload_com`` [m]) so they can be swept;
a frame without a mass (or 0 kg) is no payload."""

SENSOR_KEYS = ("bias", "delay", "noise", "resolution", "seed", "velocity")
"""Keys of ``Scenario.sensors``: the :class:`~vsa_pin.Sensors` arguments (the seed defaults to the scenario's)."""

DICT_FIELDS = {"plant": PLANT_KEYS, "perturbation": PERTURBATION_KEYS, "sensors": SENSOR_KEYS}
"""The dict fields, and the keys each takes."""

_local = threading.local()
_MESH_REF = re.compile(r"""filename\s*=\s*["']([^"']+)["']""")
_mesh_digests: dict[str, tuple[tuple[int, int, int], str]] = {}
_spec_layout: dict[str, tuple[Path | None, tuple[Path, ...], tuple[Path, ...]]] = {}
_urdf_meshes: dict[tuple[str, tuple[Path, ...]], tuple[tuple[str, Path | None], ...]] = {}
_digest_lock = threading.Lock()


def _sha256_file(path: Path) -> str:
    """A file's SHA-256 (hex), read in chunks."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _mesh_sha256(path: Path) -> str:
    """A mesh file's SHA-256, hashed again only when its size, time or inode change (meshes are large and seldom edited)."""
    try:
        st = path.stat()
    except OSError:
        return "missing"
    stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
    with _digest_lock:
        got = _mesh_digests.get(str(path))
    if got is not None and got[0] == stamp:
        return got[1]
    digest = _sha256_file(path)
    with _digest_lock:
        _mesh_digests[str(path)] = (stamp, digest)
    return digest


def _layout(file: Path, text: str) -> tuple[Path | None, tuple[Path, ...], tuple[Path, ...]]:
    """(the URDF, its package folders, the spec's environment meshes) of a spec's text (None: it does not load)."""
    key = hashlib.sha256(f"{file}\0{text}".encode()).hexdigest()
    with _digest_lock:
        got = _spec_layout.get(key)
    if got is None:
        from ..model.spec import load_spec
        from ..model.urdf import resolve_urdf

        try:
            spec = load_spec(file)
            description = resolve_urdf(spec.urdf, spec.base_dir, file=spec.file, package_dirs=spec.package_dirs)
            got = (description.urdf_path, tuple(description.package_dirs),
                   tuple(Path(o.file) for o in spec.environment if o.file is not None))
        except VsaPinError:  # the robot's own load says what is wrong
            got = (None, (), ())
        with _digest_lock:
            _spec_layout[key] = got
    return got


def _mesh_files(urdf: Path, urdf_text: str, package_dirs: tuple[Path, ...]) -> tuple[tuple[str, Path | None], ...]:
    """Every mesh a URDF names (visual and collision), with the file it resolves to (None: not found)."""
    key = (hashlib.sha256(f"{urdf}\0{urdf_text}".encode()).hexdigest(), package_dirs)
    with _digest_lock:
        got = _urdf_meshes.get(key)
    if got is None:
        found: list[tuple[str, Path | None]] = []
        for ref in sorted(set(_MESH_REF.findall(urdf_text))):
            if ref.startswith("package://"):
                name, _, rest = ref[len("package://"):].partition("/")
                candidates = [d / name / rest for d in package_dirs]
            else:
                plain = Path(ref[len("file://"):] if ref.startswith("file://") else ref)
                candidates = [plain if plain.is_absolute() else urdf.parent / plain]
            found.append((ref, next((c for c in candidates if c.is_file()), None)))
        got = tuple(found)
        with _digest_lock:
            _urdf_meshes[key] = got
    return got


def spec_digest(spec: str | Path) -> str:
    """SHA-256 (hex) of what a robot is built from: the spec's text, its URDF's text and every mesh
    file they name. Two specs with one digest build the same robot; an edit to any of the files changes it.

    A spec that cannot be read has the digest of its path (loading it says what is wrong).
    """
    from ..robots import resolve

    try:
        file = Path(resolve(str(spec)) if not isinstance(spec, Path) else spec).resolve()
        text = file.read_text(encoding="utf-8")
    except (VsaPinError, OSError, UnicodeDecodeError):
        return hashlib.sha256(f"unreadable\0{spec}".encode()).hexdigest()
    h = hashlib.sha256(b"spec\0" + text.encode("utf-8"))
    urdf, package_dirs, env_meshes = _layout(file, text)
    if urdf is not None:
        try:
            urdf_text = urdf.read_bytes()
        except OSError:
            urdf_text = b""
        h.update(b"\0urdf\0" + urdf_text)
        for ref, path in _mesh_files(urdf, urdf_text.decode("utf-8", errors="replace"), package_dirs):
            h.update(f"\0mesh\0{ref}\0{_mesh_sha256(path) if path is not None else 'missing'}".encode())
    for path in env_meshes:
        h.update(f"\0object mesh\0{path.name}\0{_mesh_sha256(path)}".encode())
    return h.hexdigest()


def cached_robot(spec: str | Path, perturbation: Mapping[str, Any] | None = None) -> Any:
    """The robot of ``spec`` with ``perturbation`` applied, built once per process and thread and
    content (:func:`spec_digest`): a spec, URDF or mesh edited since is built anew."""
    from ..dynamics.robot import load_robot
    from ..robots import resolve

    cache: dict[Any, Any] = _local.__dict__.setdefault("robots", {})
    path = resolve(str(spec)) if not isinstance(spec, Path) else spec
    where = str(Path(path).resolve())
    content = spec_digest(path)
    key = (where, content, _freeze(perturbation or {}))
    if key not in cache:
        for k in [k for k in cache if k[0] == where and k[1] != content]:  # built from files since edited
            del cache[k]
        if len(cache) > 64:  # a sweep over many model errors: keep the nominal robots, forget the rest
            for k in [k for k in cache if k[2]]:
                del cache[k]
        nominal_key = (where, content, ())
        if nominal_key not in cache:
            cache[nominal_key] = load_robot(path)
        robot = cache[nominal_key]
        cache[key] = robot.perturbed(**_perturbed_args(perturbation)) if perturbation else robot
    return cache[key]


def _freeze(value: Any) -> Any:
    """A hashable stand-in for a value of a scenario's dict."""
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), _freeze(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_freeze(v) for v in np.asarray(value, dtype=object).tolist())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__name__, _freeze(dataclasses.asdict(value)))
    return value


def _perturbed_args(perturbation: Mapping[str, Any] | None) -> dict[str, Any]:
    """VSARobot.perturbed's keyword arguments from a scenario's perturbation dict."""
    from ..model.perturbation import Payload

    args = dict(perturbation or {})
    mass = args.pop("payload_mass", None)
    frame = args.pop("payload_frame", None)
    com = args.pop("payload_com", None)
    if mass is not None or frame is not None:
        if "payload" in args:
            raise ScenarioError("perturbation: give either 'payload' or 'payload_mass' and 'payload_frame', not both")
        if frame is None:
            if mass:  # a mass needs a place; 0 kg is no payload
                raise ScenarioError("perturbation: 'payload_mass' needs 'payload_frame', the frame the payload is fixed at")
        elif mass:  # a frame alone (a sweep of the mass sets it per run): 0 kg until then
            args["payload"] = Payload(str(frame), float(mass), tuple(com) if com is not None else (0.0, 0.0, 0.0))
    elif com is not None:
        raise ScenarioError("perturbation: 'payload_com' needs 'payload_mass' and 'payload_frame'")
    return args


def _numbers(value: Any) -> bool:
    """Whether ``value`` is finite numbers."""
    try:
        return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
    except (TypeError, ValueError):
        return False


def _number(value: Any) -> bool:
    """Whether ``value`` is one finite number (not a bool, not text)."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(float(value))


def _positive(name: str, value: Any, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if not (_number(value) and float(value) > 0):
        raise ScenarioError(f"Scenario {name} must be a finite number > 0 (got {value!r})")


def _gains(name: str, value: Any) -> None:
    if isinstance(value, Mapping):
        values = list(value.values())
    else:
        try:
            values = list(np.atleast_1d(np.asarray(value, dtype=float)).ravel())
        except (TypeError, ValueError):
            raise ScenarioError(f"Scenario {name} must be numbers [N m/rad or N m s/rad] (got {value!r})") from None
    try:
        ok = all(math.isfinite(float(v)) and float(v) >= 0 for v in values)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ScenarioError(f"Scenario {name} must be finite and ≥ 0 (got {value!r})")


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run, as data (module doc).

    Args:
        spec: A spec file or a shipped arm's name.
        controller: ``"link-side"`` (66), ``"motor-pd"`` (65), ``"link-pd"`` (67) (the keys
            of :data:`vsa_pin.controllers.BY_NAME`), or a picklable factory
            ``f(robot) -> controller`` for one's own.
        kp: K_P [N m/rad]: a scalar, per joint, a mapping or a matrix.
        kd: K_D [N m s/rad].
        q_des: The target: a vector, a mapping, a :class:`~vsa_pin.Trajectory`; None: the
            robot's :meth:`~vsa_pin.VSARobot.default_pose`.
        duration: Simulated time [s].
        control_rate: Controller rate [Hz].
        events: Events of the run (:class:`~vsa_pin.Impulse`, :class:`~vsa_pin.GainChange`, ...).
        plant: :class:`~vsa_pin.Plant` options (:data:`PLANT_KEYS`); ``dt`` defaults to
            the control period, ``on_deflection`` to ``"raise"`` (a spring past its
            ``max_deflection`` ends the run: verdict ``"stopped"``).
        torque_feedback: B_θ [kg m²] of the torque loop (56) around the controller, or None.
        perturbation: The plant's model error (:data:`PERTURBATION_KEYS`); the controller
            keeps the spec as written.
        sensors: :class:`~vsa_pin.Sensors` arguments (:data:`SENSOR_KEYS`); empty: ideal.
        log_rate: Rate [Hz] of the log (None: ``simulate``'s default, 500 Hz).
        seed: Seed of everything random in the run (the sensors' noise); None draws afresh
            each run (``sweep`` gives every row its own seed, from 0 by default).
        q0: The initial link position [rad] (None: the target's start), the motors holding it.
        environment: The objects the arm can touch (mappings as in a spec's ``environment:``, or
            :class:`~vsa_pin.ContactObject` s), in place of the spec's; None keeps the spec's.
    """

    spec: str | Path
    controller: str | Callable[[Any], Any] = "link-side"
    kp: Any = 50.0
    kd: Any = 2.0
    q_des: Any = None
    duration: float = 2.0
    control_rate: float = 3330.0
    events: tuple[Any, ...] = ()
    plant: Mapping[str, Any] = field(default_factory=dict)
    torque_feedback: Any = None
    perturbation: Mapping[str, Any] = field(default_factory=dict)
    sensors: Mapping[str, Any] = field(default_factory=dict)
    log_rate: float | None = None
    seed: int | None = None
    q0: Any = None
    environment: Any = None

    def __post_init__(self) -> None:
        from ..controllers import BY_NAME
        from ..model.environment import Environment

        if not isinstance(self.spec, (str, Path)) or not str(self.spec):
            raise ScenarioError(f"Scenario spec must be a spec file or a shipped arm's name (got {self.spec!r})")
        if isinstance(self.controller, str):
            if self.controller not in BY_NAME:
                raise ScenarioError(f"Scenario controller '{self.controller}' is unknown; choices are: {', '.join(sorted(BY_NAME))}, or a factory f(robot) -> controller")
        elif not callable(self.controller):
            raise ScenarioError(f"Scenario controller must be a name ({', '.join(sorted(BY_NAME))}) or a factory f(robot) -> controller")
        if isinstance(self.q_des, (str, bytes)) or not (
            self.q_des is None or isinstance(self.q_des, Mapping) or callable(self.q_des) or _numbers(self.q_des)
        ):
            raise ScenarioError(f"Scenario q_des must be a vector [rad], a mapping, a Trajectory or a callable (got {self.q_des!r})")
        _gains("kp", self.kp)
        _gains("kd", self.kd)
        _positive("duration", self.duration)
        _positive("control_rate", self.control_rate)
        _positive("log_rate", self.log_rate, allow_none=True)
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0):
            raise ScenarioError(f"Scenario seed must be a whole number ≥ 0 or None (got {self.seed!r})")
        if self.torque_feedback is not None:
            _gains("torque_feedback", self.torque_feedback)
        object.__setattr__(self, "events", tuple(self.events))
        if self.environment is not None:  # validated now: a sweep checks its scenarios before it runs them
            if isinstance(self.environment, (str, bytes, Mapping)) or not hasattr(self.environment, "__iter__"):
                raise ScenarioError(f"Scenario environment must be a list of objects (got {self.environment!r})")
            object.__setattr__(self, "environment", tuple(Environment(self.environment)))
        for name, keys in DICT_FIELDS.items():
            value = getattr(self, name)
            if not isinstance(value, Mapping):
                raise ScenarioError(f"Scenario {name} must be a dict with keys from: {', '.join(keys)} (got {value!r})")
            unknown = sorted(str(k) for k in value if k not in keys)
            if unknown:
                raise ScenarioError(f"Scenario {name}: unknown key '{unknown[0]}'; keys are: {', '.join(keys)}")
            object.__setattr__(self, name, dict(value))
        self._check_values()

    def _check_values(self) -> None:
        """The checks that need no robot: the sensors, the perturbation's numbers, the plant's options."""
        from ..model.perturbation import Perturbation, as_payload
        from ..simulation.sensors import Sensors

        try:
            Sensors(**{**self.sensors, "seed": self.sensors.get("seed", self.seed)})
        except ScenarioError:
            raise
        except Exception as e:  # VsaPinError or TypeError from Sensors: name the field
            raise ScenarioError(f"Scenario sensors: {e}") from None
        for key in ("mass_scale", "stiffness_scale", "motor_inertia_scale"):
            value = self.perturbation.get(key)
            if value is not None and not isinstance(value, Mapping):
                if isinstance(value, (str, bytes)) or not _numbers(value) or np.any(np.asarray(value, dtype=float) <= 0):
                    raise ScenarioError(f"Scenario perturbation.{key} must be finite and > 0 (got {value!r})")
        mass = self.perturbation.get("payload_mass")
        if mass is not None and (isinstance(mass, bool) or not isinstance(mass, (int, float, np.integer, np.floating)) or not (math.isfinite(mass) and mass >= 0)):
            raise ScenarioError(f"Scenario perturbation.payload_mass must be a finite number ≥ 0 kg (got {mass!r})")
        try:
            args = _perturbed_args(self.perturbation)
            if args.get("payload") is not None:
                args["payload"] = as_payload(args["payload"])
            Perturbation(**args)  # the rules perturbed() holds them to (a mass_scale is one factor or a mapping)
        except ScenarioError:
            raise
        except VsaPinError as e:
            raise ScenarioError(f"Scenario perturbation: {e}") from None
        from ..dynamics.plant import ON_DEFLECTION, check_plant_options

        opts = self.plant
        if "dt" in opts:
            _positive("plant.dt", opts["dt"])
        if "on_deflection" in opts and opts["on_deflection"] not in ON_DEFLECTION:
            raise ScenarioError(f"Scenario plant.on_deflection '{opts['on_deflection']}' is unknown; choices are: {', '.join(ON_DEFLECTION)}")
        try:  # what the options mean together (substeps belong to the fixed integrator), as the plant will judge them
            check_plant_options(**{k: opts[k] for k in ("integrator", "substeps", "atol", "rtol", "max_substeps") if k in opts})
        except VsaPinError as e:
            raise ScenarioError(f"Scenario plant: {e}") from None

    # ------------------------------------------------------------------ overrides
    @staticmethod
    def field_names() -> list[str]:
        """The names an override may use: every field, and ``FIELD.KEY`` for the dict fields' keys."""
        names = [f.name for f in dataclasses.fields(Scenario)]
        return sorted(names + [f"{d}.{k}" for d, keys in DICT_FIELDS.items() for k in keys])

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with ``overrides``: ``kp=50``, or a dict field's key, ``**{"perturbation.mass_scale": 1.2}``."""
        fields = {f.name for f in dataclasses.fields(self)}
        direct: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        for name, value in overrides.items():
            head, dot, key = name.partition(".")
            if not dot and head in fields:
                direct[head] = value
            elif dot and head in DICT_FIELDS and key in DICT_FIELDS[head]:
                nested.setdefault(head, {})[key] = value
            else:
                raise ScenarioError(f"Scenario has no parameter '{name}'; parameters are: {', '.join(self.field_names())}")
        for head, keys in nested.items():
            direct[head] = {**(direct.get(head, getattr(self, head))), **keys}
        return dataclasses.replace(self, **direct) if direct else self

    # ------------------------------------------------------------------ running
    def build(self) -> tuple[Any, Any, Any]:
        """(plant, controller, sensors) of this scenario, the plant reset at q0 (robots from :func:`cached_robot`)."""
        from .. import controllers as C
        from ..model.environment import Environment
        from ..dynamics.plant import Plant
        from ..simulation.sensors import Sensors

        nominal = cached_robot(self.spec)
        true = cached_robot(self.spec, self.perturbation) if self.perturbation else nominal
        world = tuple(true.spec.environment) if self.environment is None else self.environment
        if tuple(true.environment) != world:  # the robot is shared by the runs of a process: its world is this run's
            true.environment = Environment(world)
        q_des = nominal.default_pose() if self.q_des is None else self.q_des
        if isinstance(self.controller, str):
            import warnings

            with warnings.catch_warnings():  # a sweep below (65)'s gain bound is asked for: the metrics tell
                warnings.simplefilter("ignore", C.GainBelowBoundWarning)
                ctrl: Any = C.BY_NAME[self.controller](nominal, kp=self.kp, kd=self.kd, q_des=q_des)
        else:
            ctrl = self.controller(nominal)
            if not hasattr(ctrl, "compute"):
                raise ScenarioError(f"Scenario controller factory returned {type(ctrl).__name__}, not a controller")
        if self.torque_feedback is not None:
            ctrl = C.TorqueFeedback(ctrl, self.torque_feedback)
        opts = {"on_deflection": "raise", **self.plant}  # a spring past its range ends the run (a real joint is switched off)
        dt = opts.pop("dt", 1.0 / self.control_rate)
        plant = Plant(true, dt, **opts)
        if self.q0 is not None:
            start = self.q0
        elif hasattr(q_des, "position"):
            start = q_des.position(0.0)
        elif callable(q_des):
            start = q_des(0.0)
        else:
            start = q_des
        plant.reset(start)
        sensors = Sensors(**{**self.sensors, "seed": self.sensors.get("seed", self.seed)}) if self.sensors else None
        return plant, ctrl, sensors

    def run(self, **overrides: Any) -> Any:
        """Build and simulate this scenario (with ``overrides``, see :meth:`replace`) → :class:`~vsa_pin.SimLog`."""
        from ..simulation.loop import simulate

        sc = self.replace(**overrides)
        plant, ctrl, sensors = sc.build()
        from ..simulation.loop import DEFAULT_LOG_RATE

        rate = DEFAULT_LOG_RATE if sc.log_rate is None else sc.log_rate
        return simulate(plant, ctrl, sc.duration, sc.control_rate, sc.events, progress=False, sensors=sensors, log_rate=rate)
