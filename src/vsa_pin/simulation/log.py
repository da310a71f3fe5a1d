"""What a run recorded: :class:`SimLog`, its file format, and the energies of its samples."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..dynamics.energy import link_side_shaping, motor_pd_shaping, plant_energy, unique_rows
from ..model.environment import Environment
from ..exceptions import ConvergenceError, LogFileError, VsaPinError
from ..dynamics.plant import State

__all__ = ["CONTACT_ARRAYS", "DERIVED_ARRAYS", "ENERGY_ARRAYS", "LOG_ARRAYS", "LOG_FORMAT", "MEASURED_ARRAYS", "MOTOR_ARRAYS", "PEAK_ARRAYS", "PIECEWISE_ARRAYS", "Piecewise", "SimLog", "TARGET_ARRAYS", "expand_log", "log_energies", "position_map", "sigma_groups"]

FloatArray = NDArray[np.float64]


LOG_ARRAYS = ("t", "q", "dq", "theta", "dtheta", "u", "tau_m", "tau", "tau_ext", "qbar", "q_des", "sigma", "kp", "kd")
ENERGY_ARRAYS = ("H", "V", "V1")
MEASURED_ARRAYS = ("q_meas", "dq_meas", "theta_meas", "dtheta_meas", "tau_meas")
"""What the controller read (:class:`~vsa_pin.Sensors`); the true signals where the sensors are ideal."""

MOTOR_ARRAYS = ("theta", "dtheta", "u", "tau_m", "theta_meas", "dtheta_meas", "tau_meas")
"""The log arrays with one column per motor (``meta["motor_names"]``); the others have one per joint."""

PEAK_ARRAYS = ("deflection_peak",)
"""Per sample, the largest |θ − q| [rad] of the cycles it stands for (a thinned log keeps the peaks)."""

CONTACT_ARRAYS = ("contact_force", "contact_point", "contact_depth", "contact_peak")
"""Per sample and environment object (``meta["contact_objects"]``): the force on the arm [N] and the
force-weighted contact point [m] (samples, objects, 3), world frame; the deepest penetration [m] and
the largest force magnitude of the cycles the sample stands for [N] (samples, objects)."""

DERIVED_ARRAYS = ("stiffness",)
"""Computed after the run from the logged states: ``stiffness``, the joint stiffness K(θ, q) = ∂²U/∂q² [N m/rad]
per sample and joint (``robot.joint_stiffness``; ∂ψ/∂φ(θ − q, σ) with one motor per joint). A log of format 6 or
older, or one written before it was kept, has none (None)."""

LOG_FORMAT = 7
"""Version of the saved-log format this vsa_pin writes; it reads every version up to it.

1: the arrays and ``meta`` (no format key); 2: ``meta`` adds ``format``, ``vsa_pin_version``,
``backend``, ``spec_text``, ``spec_sha256``, ``seeds`` and ``joint_kinds``; 3: the measured
signals (older logs read them as the true ones); 4: ``deflection_peak``, thinned logs
(``meta["log_stride"]``, ``meta["cycles"]``), and σ, K_P, K_D (and a fixed q_d) stored once
per change; 5: the contact arrays (:data:`CONTACT_ARRAYS`; older logs read as without objects)
and ``meta["contact_objects"]``, ``meta["base"]``; 6: ``meta["environment"]``, the run's objects as
spec mappings (:attr:`SimLog.environment`; older logs replay the world of their robot); 7: m motors,
``meta["motor_names"]`` naming the columns of ``theta``, ``dtheta``, ``u``, ``tau_m`` and their measured
signals (older logs: one motor per joint, named as the joint), and ``sigma`` per sample where stiffness
motors or motor pairs make σ a state (``robot.joint_sigma(θ)``), and the joint stiffness ``stiffness``
(:data:`DERIVED_ARRAYS`; a log of format 7 may lack it).
"""


class Piecewise(np.lib.mixins.NDArrayOperatorsMixin):
    """A per-sample array stored once per change: the rows where a value starts, and the values.

    It reads like the full (samples, …) array (``log.kp[i]``, slices, ``np.asarray(log.kp)``,
    iteration) but keeps only the changes: gains and σ change at events, not per sample.
    """

    def __init__(self, starts: Any, values: Any, length: int) -> None:
        self.starts = np.asarray(starts, dtype=np.int64).reshape(-1)
        self.values = np.asarray(values)
        self.length = int(length)
        if len(self.starts) != len(self.values) or (len(self.starts) and self.starts[0] != 0) or np.any(np.diff(self.starts) <= 0):
            raise VsaPinError("a piecewise log array needs increasing starts from row 0, one per value")

    @classmethod
    def of(cls, rows: Any) -> Piecewise:
        """The changes of a full per-sample array."""
        rows = np.asarray(rows)
        if len(rows) == 0:
            return cls(np.zeros(0, dtype=np.int64), rows, 0)
        flat = rows.reshape(len(rows), -1)
        starts = np.concatenate([[0], np.flatnonzero(np.any(flat[1:] != flat[:-1], axis=1)) + 1])
        return cls(starts, rows[starts], len(rows))

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.length, *self.values.shape[1:])

    @property
    def ndim(self) -> int:
        return self.values.ndim

    @property
    def dtype(self) -> Any:
        return self.values.dtype

    def __len__(self) -> int:
        return self.length

    def _which(self, rows: Any) -> Any:
        return np.searchsorted(self.starts, rows, side="right") - 1

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, tuple):
            return self[key[0]][(slice(None), *key[1:]) if not np.isscalar(key[0]) else key[1:]]
        if isinstance(key, (int, np.integer)):
            i = int(key) + (self.length if key < 0 else 0)
            if not 0 <= i < self.length:
                raise IndexError(f"row {key} of {self.length}")
            return self.values[self._which(i)]
        return self.values[self._which(np.arange(self.length)[key])]

    def __iter__(self) -> Iterator[Any]:
        for k, start in enumerate(self.starts):
            end = self.starts[k + 1] if k + 1 < len(self.starts) else self.length
            for _ in range(int(end - start)):
                yield self.values[k]

    def __array__(self, dtype: Any = None, copy: Any = None) -> FloatArray:
        out = np.repeat(self.values, np.diff(np.append(self.starts, self.length)), axis=0)
        return out if dtype is None else out.astype(dtype)

    def __repr__(self) -> str:
        return f"Piecewise({len(self.starts)} values over {self.length} samples, shape {self.shape})"

    def __getattr__(self, name: str) -> Any:
        """The full array's methods and attributes (``log.q_des.max(0)``, ``.T``, ``.tolist()``)."""
        if name.startswith("_") or not hasattr(np.ndarray, name):
            raise AttributeError(f"'Piecewise' object has no attribute '{name}'")
        return getattr(np.asarray(self), name)

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        """Arithmetic and NumPy functions see the full array (``log.q - log.q_des``)."""
        inputs = tuple(np.asarray(x) if isinstance(x, Piecewise) else x for x in inputs)
        return getattr(ufunc, method)(*inputs, **kwargs)


PIECEWISE_ARRAYS = ("sigma", "kp", "kd")
"""The log arrays stored once per change (:class:`Piecewise`); σ only where it changes at events, not where
stiffness motors or motor pairs make it a state (there it is per sample)."""

TARGET_ARRAYS = ("q_des",)
"""Stored once per change where that is smaller (a fixed target), per sample where not (a reference q_d(t))."""


@dataclass(repr=False)
class SimLog:
    """What a run did, sampled at every control cycle tᵢ, or every k-th in a thinned log (and at the end).

    States are sampled at tᵢ: ``t`` [s]; ``q, dq, theta, dtheta``; ``tau`` the spring torque
    ψ(θ − q) [N m]; ``qbar`` q̄(θ) [rad]. Inputs are what was applied over [tᵢ, tᵢ₊₁): ``u``
    the controller's command [N m]; ``tau_m`` the motor torque applied [N m] (u itself unless
    a torque loop (56) is used); ``tau_ext`` the external torque [N m] as its mean over the
    interval, so a push shorter than a control period still shows (at the last sample, the
    torque acting then); ``q_des`` [rad], ``sigma`` [rad] and the gain matrices ``kp``,
    ``kd`` in force. Energies ``H`` (39), ``V`` (28) and ``V1`` (11) [J] are computed with
    the motor inertia the controller sees (B_θ under a torque loop).

    ``stiffness`` is the joint stiffness at the link K(θ, q) = ∂²U/∂q² [N m/rad] at each sample, one
    column per joint (``robot.joint_stiffness`` of the logged θ and q, on the plant's robot: ∂ψ/∂φ at
    θ − q and the σ in force for an ordinary joint; with a stiffness motor or a pair it follows σ as the
    motors move it). None for an older log, which did not keep it.

    ``deflection_peak`` is the largest |θ − q| [rad] over the cycles a sample stands for
    (``simulate(…, log_rate=…)``); in a log of every cycle, |θ − q| itself.

    ``q_meas``, ``dq_meas``, ``theta_meas``, ``dtheta_meas`` and ``tau_meas`` are what the
    controller read at tᵢ through its :class:`~vsa_pin.Sensors` (the true signals where they
    are ideal).

    ``contact_force`` [N] is the total force each environment object exerts on the arm, shape
    (samples, objects, 3) in the world frame (objects in ``meta["contact_objects"]``; no
    object: (samples, 0, 3)); ``contact_point`` [m] where it acts (force-weighted; NaN without
    contact), ``contact_depth`` [m] the deepest penetration, and ``contact_peak`` [N] the
    largest |force| over the cycles a sample stands for (a thinned log keeps the peaks).

    ``meta`` keeps the events as given (``events``), what the plant noticed, why the run
    stopped early (``stopped``), the world (``environment``: the objects the arm could touch,
    as spec mappings; :attr:`environment` makes them again) and the provenance:
    ``vsa_pin_version``, ``backend``, ``spec_text`` and ``spec_sha256``, ``seeds`` and the log
    ``format`` (:data:`LOG_FORMAT`).
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    theta: FloatArray
    dtheta: FloatArray
    u: FloatArray
    tau_m: FloatArray
    tau: FloatArray
    tau_ext: FloatArray
    qbar: FloatArray
    q_des: Any
    sigma: Any
    kp: Any
    kd: Any
    H: FloatArray
    V: FloatArray
    V1: FloatArray
    meta: dict[str, Any] = field(default_factory=dict)
    deflection_peak: FloatArray | None = None
    q_meas: FloatArray | None = None
    dq_meas: FloatArray | None = None
    theta_meas: FloatArray | None = None
    dtheta_meas: FloatArray | None = None
    tau_meas: FloatArray | None = None
    contact_force: FloatArray | None = None
    contact_point: FloatArray | None = None
    contact_depth: FloatArray | None = None
    contact_peak: FloatArray | None = None
    stiffness: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in PIECEWISE_ARRAYS:  # full per-sample arrays (older logs, hand-built ones) are kept by change
            value = getattr(self, name)
            if not isinstance(value, Piecewise):
                pw = Piecewise.of(value)
                if name != "sigma" or len(pw.starts) * 2 <= max(len(value), 1):  # σ a state (stiffness motors): per sample
                    setattr(self, name, pw)
        for name in TARGET_ARRAYS:
            value = getattr(self, name)
            if not isinstance(value, Piecewise) and len(value) > 8:
                pw = Piecewise.of(value)
                if len(pw.starts) * 4 <= len(value):
                    setattr(self, name, pw)
        if self.deflection_peak is None:  # a log of every cycle: each sample is its own peak
            th, q = np.asarray(self.theta), np.asarray(self.q)
            self.deflection_peak = np.abs(th - q) if th.shape == q.shape else np.full(q.shape, np.nan)
        for name in MEASURED_ARRAYS:  # ideal sensors: what was read is the truth
            if getattr(self, name) is None:
                setattr(self, name, getattr(self, name.removesuffix("_meas")))
        m, k = len(self.t), len(self.meta.get("contact_objects", ()))
        if self.contact_force is None:  # no environment (or an older log)
            self.contact_force = np.zeros((m, k, 3))
        if self.contact_point is None:
            self.contact_point = np.full((m, k, 3), np.nan)
        if self.contact_depth is None:
            self.contact_depth = np.zeros((m, k))
        if self.contact_peak is None:
            self.contact_peak = np.linalg.norm(self.contact_force, axis=2)

    def __repr__(self) -> str:
        span = f"{float(self.t[0]):g}–{float(self.t[-1]):g} s" if len(self.t) else "empty"
        stopped = self.meta.get("stopped")
        return (
            f"SimLog({len(self.t)} samples, {span}, joints {list(self.joint_names)}, "
            f"{self.meta.get('controller_name', '?')}" + (f", stopped: {stopped}" if stopped else "") + ")"
        )

    def _repr_html_(self) -> str:
        """A short summary in a notebook (:func:`vsa_pin.plotting.log_summary`)."""
        from ..view.plotting import log_summary

        return log_summary(self)._repr_html_()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, in the order of the columns."""
        return tuple(self.meta.get("joint_names", ()))

    @property
    def motor_names(self) -> tuple[str, ...]:
        """The motors, in the order of the columns of ``theta``, ``dtheta``, ``u`` and ``tau_m`` (the joints for a log
        of one motor per joint, and for a log of format 6 or older)."""
        return tuple(self.meta.get("motor_names") or self.meta.get("joint_names", ()))

    @property
    def environment(self) -> Environment | None:
        """The objects the run's arm could touch, as an :class:`~vsa_pin.Environment` made anew from
        ``meta["environment"]`` (their spec mappings, in the order of ``contact_objects``); None for a
        log of format 5 or older, which did not keep them.

        Raises:
            ContactObjectError: An object cannot be made again here (a mesh file no longer found).
        """
        world = self.meta.get("environment")
        return None if world is None else Environment(world)

    def save(self, path: str | Path) -> Path:
        """Write the log as a compressed ``.npz`` (arrays by name, ``meta`` as JSON); returns the file written.

        A path without the ``.npz`` suffix gets it (``run`` writes ``run.npz``). The file is
        written beside its final name and then renamed, so an existing log is never left half
        overwritten.

        Raises:
            LogFileError: The folder does not exist, the file cannot be written, or a ``meta``
                value is not JSON.
        """
        path = Path(path)
        if path.suffix.lower() != ".npz":
            path = path.with_name(path.name + ".npz")
        _check_writable(path, "the log")
        arrays: dict[str, Any] = {}
        for name in LOG_ARRAYS + ENERGY_ARRAYS + MEASURED_ARRAYS + PEAK_ARRAYS + CONTACT_ARRAYS + DERIVED_ARRAYS:
            value = getattr(self, name)
            if value is None:  # a derived array the log does not have (an older log's)
                continue
            if isinstance(value, Piecewise):  # by change: its starts and values
                arrays[f"{name}_starts"], arrays[f"{name}_values"] = value.starts, value.values
            else:
                arrays[name] = value
        meta = {**self.meta, "format": self.meta.get("format", LOG_FORMAT)}
        for key, value in meta.items():
            try:
                json.dumps(value)
            except (TypeError, ValueError) as e:
                raise LogFileError(path, f"cannot be saved as JSON ({e})", field=f"meta.{key}") from None
        tmp = None
        try:
            with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False) as f:
                tmp = f.name
                np.savez_compressed(f, meta=np.array(json.dumps(meta)), **arrays)
            os.replace(tmp, path)
        except OSError as e:
            if tmp is not None and os.path.exists(tmp):
                os.unlink(tmp)
            raise LogFileError(path, f"cannot write the log ({e.strerror or e})") from None
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimLog:
        """Read a log written by :meth:`save` (``run`` finds ``run.npz``), of any format up to :data:`LOG_FORMAT`.

        The file is checked as it is read: every array a log needs is there, holds numbers,
        and has one row per sample of ``t`` and the widths ``meta`` gives (its joints, its
        contact objects); ``meta`` is a JSON mapping with a whole-number ``format``.

        Raises:
            LogFileError: The file is missing, is not a vsa_pin log or is damaged, or breaks
                one of these rules (the message names the field).
        """
        path = Path(path)
        if not path.exists() and path.with_name(path.name + ".npz").exists():
            path = path.with_name(path.name + ".npz")
        if not path.exists():
            raise LogFileError(path, "log file not found")
        if path.is_dir():
            raise LogFileError(path, "is a folder, not a log file")
        if not zipfile.is_zipfile(path):
            raise LogFileError(path, "not a vsa_pin log (not an .npz archive, or one cut short)")
        arrays: dict[str, Any] = {}
        try:
            with np.load(path, allow_pickle=False) as data:
                files = set(data.files)
                if "meta" not in files:
                    raise LogFileError(path, "missing: a vsa_pin log keeps its meta as JSON", field="meta")
                try:
                    meta = json.loads(str(data["meta"]))
                except ValueError as e:
                    raise LogFileError(path, f"is not JSON ({e})", field="meta") from None
                if not isinstance(meta, dict):
                    raise LogFileError(path, f"must be a mapping (got {type(meta).__name__})", field="meta")
                fmt = _log_format(path, meta)
                for name in LOG_ARRAYS + ENERGY_ARRAYS:  # format 4: some by change; before: per sample
                    if f"{name}_starts" in files and f"{name}_values" in files:
                        arrays[name] = (data[f"{name}_starts"], data[f"{name}_values"])
                    elif name in files:
                        arrays[name] = data[name]
                    else:
                        raise LogFileError(path, "missing from the file: every log has it", field=name)
                arrays.update({name: data[name] for name in MEASURED_ARRAYS + PEAK_ARRAYS + CONTACT_ARRAYS + DERIVED_ARRAYS if name in files})
        except LogFileError:
            raise
        except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile, zlib.error) as e:
            raise LogFileError(path, f"not a vsa_pin log, or a damaged one ({type(e).__name__}: {e})") from None
        _check_log(path, arrays, meta, fmt)
        return cls(**arrays, meta=meta)

    def plot(self, path: str | Path | None = None, **options: Any) -> Any:
        """Plot the run (matplotlib); saved as PNG when ``path`` is given. See :func:`vsa_pin.plotting.plot_log`."""
        from ..view.plotting import plot_log

        return plot_log(self, path, **options)

    def to_html(self, path: str | Path, robot: Any = None, fps: float = 30.0) -> Path:
        """Write a self-contained HTML replay of the run (meshcat animation; no server, no network).

        ``robot`` defaults to the one of the run's spec: its file (``meta["spec_file"]``), or,
        where that file was edited since, the text the run used (``meta["spec_text"]``, its
        paths relative to the file's folder). The objects drawn are the run's own
        (:attr:`environment`: those added in Python, a ``Scenario``'s world), whichever robot
        is given; a log of format 5 or older, which did not keep them, shows the robot's.

        Raises:
            LogFileError: The folder of ``path`` does not exist, or the page cannot be written.
        """
        from ..view.viewer import ReplayFile, Viewer

        path = Path(path)
        _check_writable(path, "the replay")
        if robot is None:
            robot = self._run_robot()
        logged = self.joint_names
        if logged and tuple(robot.joint_names) != logged:
            raise VsaPinError(
                f"to_html: the robot's joints ({', '.join(robot.joint_names)}) are not the log's "
                f"({', '.join(logged)}): pass the robot the run used"
            )
        world = self.environment
        own = robot.environment
        if world is not None:  # the viewer draws robot.environment: the run's world while it draws
            robot.environment = world
        try:
            with Viewer(robot, quiet=True) as viewer:
                html = viewer.record(self, None, fps=fps)
        finally:
            robot.environment = own
        try:
            path.write_text(html, encoding="utf-8")
        except OSError as e:
            raise LogFileError(path, f"cannot write the replay ({e.strerror or e})") from None
        return ReplayFile(path)  # a Path that a notebook shows inline

    def _run_robot(self) -> Any:
        """The robot of the run's spec (see :meth:`to_html`)."""
        from ..dynamics.robot import VSARobot, load_robot

        spec = self.meta.get("spec_file")
        if not spec:
            raise VsaPinError("to_html needs the robot: pass robot=..., the run's spec file is not known (a spec given as a mapping)")
        if not Path(spec).is_file():
            raise VsaPinError(f"to_html needs the robot: pass robot=..., the run's spec file {spec} is not found")
        robot = load_robot(spec)
        text, sha = self.meta.get("spec_text"), self.meta.get("spec_sha256")
        if isinstance(text, str) and text and sha and robot.spec.sha256 != sha:  # the file was edited since the run
            import yaml

            from ..model.spec import SpecLoader, VSASpec

            data = yaml.load(text, Loader=SpecLoader)  # a yaml.SafeLoader: no Python objects are built
            robot = VSARobot(VSASpec.from_dict(data, base_dir=Path(spec).resolve().parent, file=spec, text=text))
        return robot

    def final_error(self) -> float:
        """max |q − q_d| [rad] at the last sample."""
        return float(np.max(np.abs(self.q[-1] - self.q_des[-1])))


def _check_writable(path: Path, what: str) -> None:
    """Refuse, before any work, to write ``what`` where its folder is missing or the path is a folder."""
    folder = path.parent
    if not folder.exists():
        raise LogFileError(path, f"cannot write {what}: folder '{folder}' does not exist (create it first)")
    if not folder.is_dir():
        raise LogFileError(path, f"cannot write {what}: '{folder}' is not a folder")
    if path.is_dir():
        raise LogFileError(path, f"cannot write {what}: the path is a folder")


def _log_format(path: Path, meta: Mapping[str, Any]) -> int:
    """``meta["format"]`` (1 where absent), a whole number this vsa_pin reads."""
    fmt = meta.get("format", 1)
    if isinstance(fmt, bool) or not isinstance(fmt, int):
        raise LogFileError(path, f"must be a whole number, the log's format (got {fmt!r})", field="meta.format")
    if fmt < 1:
        raise LogFileError(path, f"must be 1 or more (got {fmt})", field="meta.format")
    if fmt > LOG_FORMAT:
        raise LogFileError(
            path, f"log format {fmt} was written by vsa_pin {meta.get('vsa_pin_version', '?')}; this vsa_pin "
            f"reads formats 1 to {LOG_FORMAT}: upgrade vsa_pin to read it"
        )
    return fmt


def _names(path: Path, meta: Mapping[str, Any], key: str, what: str) -> list[str] | None:
    """``meta[key]``, a list of names, or None where absent."""
    names = meta.get(key)
    if names is None:
        return None
    if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
        raise LogFileError(path, f"must be a list of {what} names (got {names!r})", field=f"meta.{key}")
    return names


def _check_log(path: Path, arrays: dict[str, Any], meta: Mapping[str, Any], fmt: int) -> None:
    """Check a log's arrays against ``t`` and ``meta`` as read from ``path`` (see :meth:`SimLog.load`); the
    arrays kept by change, read as (starts, values), become :class:`Piecewise`."""

    def numbers(field: str, value: Any) -> NDArray[Any]:
        a = np.asarray(value)
        if a.dtype.kind not in "fiu":
            raise LogFileError(path, f"must hold numbers (got an array of {a.dtype})", field=field)
        return a

    t = numbers("t", arrays["t"])
    if t.ndim != 1:
        raise LogFileError(path, f"must be one time [s] per sample, a 1-D array (got shape {t.shape})", field="t")
    if len(t) == 0:
        raise LogFileError(path, "is empty: a log has at least one sample", field="t")
    if not np.all(np.isfinite(t)):
        raise LogFileError(path, "must be finite times [s]", field="t")
    steps = np.flatnonzero(np.diff(t) <= 0)
    if len(steps):
        i = int(steps[0])
        raise LogFileError(path, f"must increase (sample {i + 1} at {t[i + 1]:g} s follows {t[i]:g} s)", field="t")
    m = len(t)
    joints = _names(path, meta, "joint_names", "joint")
    if joints is None:  # a hand-made log: q gives the joints
        q = numbers("q", arrays["q"])
        if q.ndim != 2:
            raise LogFileError(path, f"must be (samples, joints) (got shape {q.shape})", field="q")
        n, of_joints = q.shape[1], f"{q.shape[1]} joints"
    else:
        n, of_joints = len(joints), f"{len(joints)} joints ({', '.join(joints)})"
    motors = _names(path, meta, "motor_names", "motor")
    if motors is None or motors == joints:  # format 6 and older: one motor per joint, named as the joint
        nm, of_motors = n, of_joints
    else:
        nm, of_motors = len(motors), f"{len(motors)} motors ({', '.join(motors)})"
    objects = _names(path, meta, "contact_objects", "contact object") or []
    k = len(objects)
    of_objects = f"{k} contact objects ({', '.join(objects)})" if k else "no contact object (meta.contact_objects)"
    world = meta.get("environment")
    if world is not None and (
        not isinstance(world, list) or not all(isinstance(o, Mapping) for o in world) or [o.get("name") for o in world] != objects
    ):
        raise LogFileError(
            path, f"must be the run's objects ({', '.join(objects) or 'none'}, as in meta.contact_objects) as mappings",
            field="meta.environment",
        )
    widths: dict[str, tuple[tuple[int, ...], str]] = {
        name: ((n,), of_joints) for name in LOG_ARRAYS + MEASURED_ARRAYS + PEAK_ARRAYS + DERIVED_ARRAYS
    }
    widths.update({name: ((nm,), of_motors) for name in MOTOR_ARRAYS})
    widths.update({"kp": ((n, n), of_joints), "kd": ((nm, nm), of_motors), **{name: ((), "") for name in ENERGY_ARRAYS}})
    widths.update({"contact_force": ((k, 3), of_objects), "contact_point": ((k, 3), of_objects)})
    widths.update({"contact_depth": ((k,), of_objects), "contact_peak": ((k,), of_objects)})
    for name, value in list(arrays.items()):
        if name == "t":
            continue
        tail, of = widths[name]
        needs = f"a log of {m} samples" + (f" and {of}" if of else "")
        if isinstance(value, tuple):  # kept by change: the rows where each value starts, and the values
            starts, values = numbers(f"{name}_starts", value[0]), numbers(f"{name}_values", value[1])
            if starts.ndim != 1 or starts.dtype.kind not in "iu" or values.shape != (len(starts), *tail):
                raise LogFileError(
                    path, f"is kept by change as starts {starts.shape} and values {values.shape}; {needs} needs whole-number "
                    f"starts (changes,) and values (changes, {', '.join(map(str, tail))})", field=name,
                )
            if len(starts) == 0 or starts[0] != 0 or np.any(np.diff(starts) <= 0) or starts[-1] >= m:
                raise LogFileError(path, f"is kept by change: its starts must increase from row 0 and stay below {m} (the samples)", field=name)
            arrays[name] = Piecewise(starts, values, m)
            continue
        a = numbers(name, value)
        if a.shape != (m, *tail):
            raise LogFileError(path, f"has shape {a.shape}; {needs} needs {(m, *tail)}", field=name)


def expand_log(
    robot: Any, x: FloatArray, t: FloatArray, settings: Sequence[tuple[Any, ...]],
    ext_of: Sequence[tuple[float, float, FloatArray]], period: float,
) -> dict[str, FloatArray]:
    """Split the logged states, spread the settings (which change at events) over the samples,
    and average each impulse over the control periods [tᵢ, tᵢ + period) it overlaps; the springs' link torque
    ``tau`` and the joint stiffness ``stiffness`` (K = ∂²U/∂q²) of each sample follow from its θ and q."""
    n, m = robot.nq, robot.nm
    out = {"q": x[:, :n], "dq": x[:, n : 2 * n], "theta": x[:, 2 * n : 2 * n + m], "dtheta": x[:, 2 * n + m :]}
    starts = [s[0] for s in settings if s[0] < len(t)]
    settings = settings[: len(starts)]
    for j, name in enumerate(("sigma", "kp", "kd"), start=1):
        out[name] = Piecewise(starts, np.stack([s[j] for s in settings]), len(t))  # type: ignore[assignment]
    via = m > n  # stiffness motors or motor pairs: σ per sample, from θ
    tau_ext = np.zeros((len(t), n))
    ends = np.append(t[1:], t[-1])  # the last sample has no interval: the torque acting at it
    for a, b, vec in ext_of:
        span = np.where(ends > t, ends - t, period)  # each sample's interval (a control period, or more in a thinned log)
        overlap = np.round(np.clip(np.minimum(ends, b) - np.maximum(t, a), 0.0, None) / span, 12)  # share of the interval
        at_end = (t[-1] >= a - 1e-12) & (t[-1] < b - 1e-12)
        overlap[-1] = float(at_end)
        tau_ext += overlap[:, None] * vec
    out["tau_ext"] = tau_ext
    tau = np.empty((len(t), n))
    stiffness = np.empty((len(t), n))
    if via:  # every sample at once: the elastic model takes rows
        theta_rows, q_rows = np.ascontiguousarray(out["theta"]), np.ascontiguousarray(out["q"])
        out["sigma"] = np.asarray(robot.joint_sigma(theta_rows), dtype=float).reshape(len(t), n)
        tau[:] = robot.elastic_link_torque(theta_rows, q_rows)
        stiffness[:] = robot.joint_stiffness(theta_rows, q_rows)
        out["tau"], out["stiffness"] = tau, stiffness
        return out
    for rows in sigma_groups(robot, out["sigma"]):
        bank = robot.spring_bank()
        phi = out["theta"][rows] - out["q"][rows]
        tau[rows] = bank.torque(phi)
        stiffness[rows] = bank.stiffness(phi)  # K = ∂ψ/∂φ (θ − q, σ) = ∂²U/∂q², the joint stiffness at the link
    out["tau"], out["stiffness"] = tau, stiffness
    return out


def position_map(robot: Any) -> FloatArray:
    """The (n, m) matrix taking θ to the joints' position coordinates (``robot.position_coordinates``, linear in θ:
    the position motor, or a pair's mean)."""
    return np.column_stack([np.asarray(robot.position_coordinates(e), dtype=float) for e in np.eye(robot.nm)])


def sigma_groups(robot: Any, sigma_rows: FloatArray) -> Iterator[NDArray[np.intp]]:
    """The rows logged at each σ (it changes only at events), with the robot at that σ meanwhile."""
    values, which = unique_rows(np.asarray(sigma_rows))
    for k, sigma in enumerate(values):
        with robot.at_sigma(sigma):
            yield np.flatnonzero(which == k)


def log_energies(
    robot: Any, t: FloatArray, log: dict[str, FloatArray], kp: FloatArray, b_seen: FloatArray, shaped: bool = True
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """H (39), V (28), V₁ (11) per sample, with the motor inertia the controller sees.

    Samples are grouped by σ (it changes only at events) so each group uses its springs.
    ``shaped=False`` computes H alone (V and V₁ stay NaN).
    """
    samples = len(t)
    H, V, V1 = np.empty(samples), np.full(samples, np.nan), np.full(samples, np.nan)
    for rows in sigma_groups(robot, log["sigma"]):
        s = State(0.0, log["q"][rows], log["dq"][rows], log["theta"][rows], log["dtheta"][rows])
        H[rows] = h = plant_energy(robot, s, b_seen)
        if not shaped:
            continue
        try:
            V1[rows] = h + motor_pd_shaping(robot, s.theta, kp[rows], log["q_des"][rows])
        except ConvergenceError:  # no θ_d holds q_d (a passive joint): V₁ stays NaN
            pass
        ok = ~np.isnan(log["qbar"][rows]).any(axis=1)
        if ok.any():
            r_ok = rows[ok]
            V[r_ok] = h[ok] + link_side_shaping(robot, s.theta[ok], log["qbar"][r_ok], kp[r_ok], log["q_des"][r_ok])
    return H, V, V1
