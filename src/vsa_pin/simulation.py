"""Closed-loop simulation: a controller at its own rate (zero-order hold) on a plant at its own dt.

``simulate`` owns time. Each control cycle it applies the events due, reads the plant's
state, computes the command, holds it over the control period while the plant integrates
(in steps of ``plant.dt``, split where the period or an impulse starts or ends), and logs.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .controllers import Controller, TorqueFeedback
from .energy import link_side_shaping, motor_pd_shaping, plant_energy, unique_rows
from .equilibrium import QbarResult, solve_qbar
from .exceptions import ConvergenceError, VsaPinError
from .plant import DeflectionLimitError, Plant, State

__all__ = ["GainChange", "Impulse", "SigmaChange", "SimLog", "TargetChange", "simulate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Impulse:
    """An external torque on the links, held over [t0, t1) [s]: a push by a person.

    ``torque`` [N m] is a scalar for ``joint`` (a name), or a per-joint vector/mapping
    when ``joint`` is None.
    """

    t0: float
    t1: float
    torque: float | Sequence[float] | Mapping[str, float]
    joint: str | None = None

    def vector(self, robot) -> FloatArray:  # type: ignore[no-untyped-def]
        """The external torque as a per-joint vector [N m]."""
        if self.joint is None:
            return robot.vector(self.torque, "torque")
        return robot.vector({self.joint: float(self.torque)}, "torque", fill=0.0)  # type: ignore[arg-type]


@dataclass(frozen=True)
class GainChange:
    """Set K_P [N m/rad] and/or K_D [N m s/rad] at time ``t`` [s]."""

    t: float
    kp: Any = None
    kd: Any = None


@dataclass(frozen=True)
class TargetChange:
    """Set q_d [rad] at time ``t`` [s]."""

    t: float
    q_des: Any


@dataclass(frozen=True)
class SigmaChange:
    """Set the stiffness adjusters σ [rad] at time ``t`` [s]."""

    t: float
    sigma: Any


LOG_ARRAYS = ("t", "q", "dq", "theta", "dtheta", "u", "tau_m", "tau", "tau_ext", "qbar", "q_des", "sigma", "kp", "kd")
ENERGY_ARRAYS = ("H", "V", "V1")


@dataclass
class SimLog:
    """What a run did, sampled at every control cycle (and at the end).

    Arrays (first axis: samples): ``t`` [s]; ``q, dq, theta, dtheta`` the state; ``u`` the
    controller's command [N m]; ``tau_m`` the motor torque applied [N m] (u itself unless a
    torque loop (56) is used); ``tau`` the spring torque ψ(θ − q) [N m]; ``tau_ext`` [N m];
    ``qbar`` q̄(θ) [rad]; ``q_des`` [rad]; ``sigma`` [rad]; ``kp``, ``kd`` gain matrices; energies ``H``
    (39), ``V`` (28) and ``V1`` (11) [J] (computed with the motor inertia the controller
    sees: B_θ under a torque loop).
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
    q_des: FloatArray
    sigma: FloatArray
    kp: FloatArray
    kd: FloatArray
    H: FloatArray
    V: FloatArray
    V1: FloatArray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, in the order of the columns."""
        return tuple(self.meta.get("joint_names", ()))

    def save(self, path: str | Path) -> Path:
        """Write the log as a compressed ``.npz`` (arrays by name, ``meta`` as JSON)."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in LOG_ARRAYS + ENERGY_ARRAYS}
        np.savez_compressed(path, meta=np.array(json.dumps(self.meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimLog:
        """Read a log written by :meth:`save`."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                arrays = {name: data[name] for name in LOG_ARRAYS + ENERGY_ARRAYS}
                meta = json.loads(str(data["meta"]))
        except (OSError, KeyError, ValueError) as e:
            raise VsaPinError(f"{path}: not a vsa_pin log ({e})") from None
        return cls(**arrays, meta=meta)

    def plot(self, path: str | Path | None = None, **options: Any):  # type: ignore[no-untyped-def]
        """Plot the run (matplotlib); saved as PNG when ``path`` is given. See :func:`vsa_pin.plotting.plot_log`."""
        from .plotting import plot_log

        return plot_log(self, path, **options)

    def to_html(self, path: str | Path, robot: Any = None, fps: float = 30.0) -> Path:
        """Write a self-contained HTML replay of the run (meshcat animation; no server, no network).

        ``robot`` defaults to the one loaded from the spec file the run used.
        """
        from .viewer import Viewer

        if robot is None:
            spec = self.meta.get("spec_file")
            if not spec or not Path(spec).is_file():
                raise VsaPinError("to_html needs the robot: pass robot=..., the run's spec file is not known")
            from .robot import load_robot

            robot = load_robot(spec)
        with Viewer(robot, quiet=True) as viewer:
            viewer.record(self, path, fps=fps)
        return Path(path)

    def final_error(self) -> float:
        """max |q − q_d| [rad] at the last sample."""
        return float(np.max(np.abs(self.q[-1] - self.q_des[-1])))


def _events_sorted(events: Iterable[object]) -> tuple[list[object], list[Impulse]]:
    timed, impulses = [], []
    for ev in events:
        if isinstance(ev, Impulse):
            if not ev.t1 > ev.t0:
                raise VsaPinError(f"impulse needs t1 > t0 (got {ev.t0}, {ev.t1})")
            impulses.append(ev)
        elif isinstance(ev, (GainChange, TargetChange, SigmaChange)):
            timed.append(ev)
        else:
            raise VsaPinError(
                f"unknown event {ev!r}; events are: GainChange, Impulse, SigmaChange, TargetChange"
            )
    timed.sort(key=lambda e: e.t)  # type: ignore[attr-defined]
    return timed, impulses


def simulate(
    plant: Plant,
    controller: Controller | TorqueFeedback,
    duration: float,
    control_rate: float = 3330.0,
    events: Iterable[object] = (),
    progress: bool | None = None,
    *,
    log_qbar: bool = True,
    viewer: Any = None,
    realtime: bool = False,
) -> SimLog:
    """Run ``controller`` on ``plant`` for ``duration`` [s] from the plant's current state.

    Args:
        plant: The plant, already :meth:`~vsa_pin.Plant.reset`.
        controller: A controller, optionally wrapped in :class:`~vsa_pin.controllers.TorqueFeedback`.
        duration: Simulated time [s].
        control_rate: Controller rate [Hz]; the command is held between cycles.
        events: :class:`Impulse`, :class:`GainChange`, :class:`TargetChange`, :class:`SigmaChange`.
        progress: Show a progress bar (tqdm) once the run has taken more than a second of
            wall time; default on, False to hide.
        log_qbar: Log q̄(θ) also for controllers that do not compute it (one warm-started
            Newton solve per cycle).
        viewer: A :class:`~vsa_pin.Viewer` to update live (frames are dropped, the
            simulation is never slowed unless ``realtime``).
        realtime: Pace the simulation to wall-clock time (for watching it).

    A plant made with ``on_deflection="raise"`` ends the run where a spring passes its
    ``max_deflection`` (a real joint would be switched off there): the log stops at that
    cycle and ``log.meta["stopped"]`` says why.
    """
    if not (control_rate > 0 and math.isfinite(control_rate)):
        raise VsaPinError(f"control_rate must be a positive number of Hz (got {control_rate!r})")
    if not (duration >= 0 and math.isfinite(duration)):
        raise VsaPinError(f"duration must be a non-negative number of seconds (got {duration!r})")
    robot = plant.robot
    if controller.robot is not robot:
        raise VsaPinError("the controller and the plant must use the same VSARobot")
    n, period = robot.nq, 1.0 / control_rate
    cycles = int(round(duration * control_rate))
    timed, impulses = _events_sorted(events)
    feedback = controller if isinstance(controller, TorqueFeedback) else None
    inner = feedback.inner if feedback is not None else controller
    t0 = plant.t

    samples = cycles + 1
    log_t = t0 + period * np.arange(samples)
    log_x = np.empty((samples, 4 * n))
    log_u = np.empty((samples, n))
    log_tau_m = np.empty((samples, n)) if feedback is not None else log_u
    qbar_rows = np.full((samples, n), np.nan)
    settings: list[tuple[int, FloatArray, FloatArray, FloatArray, FloatArray]] = []  # change only at events
    ext_of = [(t0 + ev.t0, t0 + ev.t1, ev.vector(robot)) for ev in impulses]
    cuts = sorted({t for a, b, _ in ext_of for t in (a, b)})
    bar = _progress_bar(cycles, progress)
    frame = _Frames(viewer, realtime, t0)
    qbar_last: QbarResult | None = None
    stopped = None
    next_event = 0
    fused = _fused_runs(plant, inner, period, viewer, realtime, log_t, cycles, timed, cuts)
    ratio = feedback.ratio if feedback is not None else None
    wall0 = time.perf_counter()
    redo = False  # the next cycle goes through Python: the compiled loop stopped before it
    try:
        i = 0
        while i < samples:
            t = log_t[i]
            changed = i == 0
            while next_event < len(timed) and t0 + timed[next_event].t <= t + 1e-12:  # type: ignore[attr-defined]
                _apply(timed[next_event], controller, robot)
                next_event += 1
                changed = True
            if changed:
                settings.append((i, inner.q_des.copy(), robot.sigma.copy(), inner.kp.matrix.copy(), inner.kd.matrix.copy()))
            run = fused(i) if fused is not None and not redo else 0
            redo = False
            if run:  # the compiled loop, up to the next event, impulse edge or bar update
                solver, setting = inner.kernel_setting()  # type: ignore[union-attr]
                tau_ext = _external(ext_of, t)
                done, status = plant.run_link_side(
                    solver, run, tau_ext, setting, ratio, (log_x, log_u, log_tau_m, qbar_rows), i
                )
                plant.t = log_t[i + done - (status in (1, 2))]
                if bar is not None:
                    bar.update(min(done, cycles - bar.n))
                if status not in (1, 2):  # 3: the q̄ solve of cycle i + done failed; Python redoes it and reports
                    i += done
                    redo = status == 3
                    continue
                i += done - 1  # its step is redone below, where the plant reports what happened
                tau_m, t = log_tau_m[i], log_t[i]
            else:
                s = plant.state
                log_x[i] = plant.x
                if feedback is not None:
                    log_u[i], tau_m = feedback.command(s)
                    log_tau_m[i] = tau_m
                else:
                    log_u[i] = tau_m = inner.compute(s)
                qb = inner.qbar
                if qb is None and log_qbar:
                    qbar_last = solve_qbar(robot, s.theta, q0=qbar_last, raise_on_failure=False)
                    qb = qbar_last.q
                if qb is not None:
                    qbar_rows[i] = qb
                if i == cycles:
                    break
            try:
                _advance(plant, tau_m, t, t + period, ext_of, cuts)
            except DeflectionLimitError as e:  # the plant was told to stop there: end the run, keep the log
                stopped = str(e)
                samples = i + 1
                break
            if bar is not None and i % 200 == 0:
                bar.update(min(200, cycles - bar.n))
            frame.show(plant, inner)
            i += 1
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    log_t, log_x, log_u, log_tau_m, qbar_rows = (a[:samples] for a in (log_t, log_x, log_u, log_tau_m, qbar_rows))
    log = _expand(robot, log_x, log_t, settings, ext_of)
    log.update(u=log_u, tau_m=log_tau_m, qbar=qbar_rows)
    log_kp, log_kd = log.pop("kp"), log.pop("kd")
    b_seen = feedback.motor_inertia_scaled if feedback is not None else np.asarray(robot.motor_inertia)
    H, V, V1 = _energies(robot, log_t, log, log_kp, b_seen)
    meta = {
        "joint_names": list(robot.joint_names),
        "controller": repr(controller),
        "controller_name": (f"TorqueFeedback({type(inner).__name__})" if feedback is not None else type(inner).__name__),
        "equation": getattr(controller, "equation", ""),
        "control_rate": control_rate,
        "plant_dt": plant.dt,
        "integrator": plant.integrator,
        "wall_time": wall,
        "spec": str(robot.spec.file) if robot.spec.file else robot.spec.urdf,
        "spec_file": str(Path(robot.spec.file).resolve()) if robot.spec.file else None,
        "events": [repr(e) for e in list(timed) + list(impulses)],
        "plant_events": [str(e) for e in plant.events],
        "stopped": stopped,
    }
    return SimLog(t=log_t, **log, kp=log_kp, kd=log_kd, H=H, V=V, V1=V1, meta=meta)


def _expand(robot, x, t, settings, ext_of) -> dict[str, FloatArray]:  # type: ignore[no-untyped-def]
    """Split the logged states, and spread the settings (which change at events) over the samples."""
    n = robot.nq
    out = {"q": x[:, :n], "dq": x[:, n : 2 * n], "theta": x[:, 2 * n : 3 * n], "dtheta": x[:, 3 * n :]}
    starts = [s[0] for s in settings if s[0] < len(t)] + [len(t)]
    settings = settings[: len(starts) - 1]
    counts = np.diff(starts)
    for j, name in enumerate(("q_des", "sigma", "kp", "kd"), start=1):
        out[name] = np.repeat(np.stack([s[j] for s in settings]), counts, axis=0)
    tau_ext = np.zeros((len(t), n))
    for a, b, vec in ext_of:
        tau_ext[(t >= a - 1e-12) & (t < b - 1e-12)] += vec
    out["tau_ext"] = tau_ext
    tau = np.empty((len(t), n))
    for rows in _sigma_groups(robot, out["sigma"]):
        tau[rows] = robot.spring_bank().torque(out["theta"][rows] - out["q"][rows])
    out["tau"] = tau
    return out


def _sigma_groups(robot, sigma_rows: FloatArray) -> Iterator[FloatArray]:  # type: ignore[no-untyped-def]
    """The rows logged at each σ (it changes only at events), with the robot at that σ meanwhile."""
    values, which = unique_rows(sigma_rows)
    for k, sigma in enumerate(values):
        with robot.at_sigma(sigma):
            yield np.flatnonzero(which == k)


def _apply(event: object, controller: Controller | TorqueFeedback, robot) -> None:  # type: ignore[no-untyped-def]
    if isinstance(event, GainChange):
        controller.set_gains(event.kp, event.kd)
    elif isinstance(event, TargetChange):
        controller.set_target(event.q_des)
    elif isinstance(event, SigmaChange):
        robot.sigma = event.sigma
        controller.reset()


FUSED_RUN = 1000
"""Most cycles per call of the compiled loop (the progress bar moves between calls)."""


def _fused_runs(plant, inner, period, viewer, realtime, log_t, cycles, timed, cuts):  # type: ignore[no-untyped-def]
    """For cycle i, how many cycles from i the compiled loop may run (0: this one in Python); None if never.

    It runs (66) on a native robot with one plant step per control period and no viewer,
    between the cycles where timed events apply and around the cycles an impulse edge
    falls in or next to (those take the Python path, which splits the plant step).
    """
    kernel_setting = getattr(inner, "kernel_setting", None)
    if (
        kernel_setting is None or kernel_setting() is None or plant.backend != "native"
        or viewer is not None or realtime or abs(plant.dt - period) > 1e-12 * period
    ):
        return None
    t0 = log_t[0]
    slow: set[int] = set()
    for c in cuts:
        lo = int(np.searchsorted(log_t, c - period - 1e-9, side="left"))
        hi = int(np.searchsorted(log_t, c + 1e-9, side="right"))
        slow.update(range(lo, hi))
    bounds = {cycles} | slow | {k + 1 for k in slow}
    bounds |= {int(np.searchsorted(log_t, t0 + ev.t - 1e-12, side="left")) for ev in timed}
    ends = np.array(sorted(bounds))

    def run(i: int) -> int:
        if i >= cycles or i in slow:
            return 0
        end = int(ends[np.searchsorted(ends, i, side="right")])
        return min(end - i, FUSED_RUN)

    return run


def _external(ext_of, t: float) -> FloatArray | None:  # type: ignore[no-untyped-def]
    """The external torque [N m] of the impulses acting at time t [s], or None."""
    tau_ext = None
    for a, b, vec in ext_of:
        if a <= t + 1e-12 and t + 1e-12 < b:
            tau_ext = vec if tau_ext is None else tau_ext + vec
    return tau_ext


def _advance(plant: Plant, tau_m: FloatArray, t: float, t_end: float, ext_of, cuts) -> None:  # type: ignore[no-untyped-def]
    """Integrate from t to t_end with τ_m held, in plant steps, split at impulse edges."""
    dt = plant.dt
    if not cuts and abs(t_end - t - dt) < 1e-12:  # the usual case: one plant step per control period
        plant.step(tau_m)
        plant.t = t_end
        return
    while t_end - t > 1e-12:
        h = min(dt, t_end - t)
        for c in cuts:
            if t + 1e-12 < c < t + h:
                h = c - t
                break
        plant.step(tau_m, _external(ext_of, t), dt=None if h == dt else h)
        t += h
    plant.t = t_end  # keep the control grid free of rounding drift


def _energies(robot, t, log, kp, b_seen):  # type: ignore[no-untyped-def]
    """H (39), V (28), V₁ (11) per sample, with the motor inertia the controller sees.

    Samples are grouped by σ (it changes only at events) so each group uses its springs.
    """
    samples = len(t)
    H, V, V1 = np.empty(samples), np.full(samples, np.nan), np.full(samples, np.nan)
    for rows in _sigma_groups(robot, log["sigma"]):
        s = State(0.0, log["q"][rows], log["dq"][rows], log["theta"][rows], log["dtheta"][rows])
        H[rows] = h = plant_energy(robot, s, b_seen)
        try:
            V1[rows] = h + motor_pd_shaping(robot, s.theta, kp[rows], log["q_des"][rows])
        except ConvergenceError:  # no θ_d holds q_d (a passive joint): V₁ stays NaN
            pass
        ok = ~np.isnan(log["qbar"][rows]).any(axis=1)
        if ok.any():
            r_ok = rows[ok]
            V[r_ok] = h[ok] + link_side_shaping(robot, s.theta[ok], log["qbar"][r_ok], kp[r_ok], log["q_des"][r_ok])
    return H, V, V1


def _progress_bar(cycles: int, progress: bool | None):  # type: ignore[no-untyped-def]
    if progress is False or cycles < 200:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # optional: pip install tqdm
        return None
    # delay: only runs longer than a second show it; disable=None: only on a terminal unless asked
    return tqdm(
        total=cycles, unit="cycle", delay=1.0, mininterval=0.5, leave=False, desc="simulate",
        disable=None if progress is None else False,
    )


class _Frames:
    """Live viewer updates at a steady frame rate; drops frames, never slows the run (unless realtime)."""

    def __init__(self, viewer: Any, realtime: bool, t0: float, fps: float = 30.0) -> None:
        self.viewer = viewer
        self.realtime = realtime
        self.t0 = t0
        self.wall0 = time.perf_counter()
        self.period = 1.0 / fps
        self.next_wall = self.wall0

    def show(self, plant: Plant, controller: Controller) -> None:
        if self.viewer is None and not self.realtime:
            return
        now = time.perf_counter()
        if self.realtime:
            ahead = (plant.t - self.t0) - (now - self.wall0)
            if ahead > 0:
                time.sleep(ahead)
                now = time.perf_counter()
        if self.viewer is not None and now >= self.next_wall:
            s = plant.state
            self.viewer.submit(s.q, theta=s.theta, qbar=controller.qbar, q_des=controller.q_des)  # never waits
            self.next_wall = now + self.period
