"""Closed-loop simulation: a controller at its own rate (zero-order hold) on a plant at its own dt.

``simulate`` owns time. Each control cycle it applies the events due (:mod:`vsa_pin.events`),
reads the plant's state, computes the command, holds it over the control period while the
plant integrates (in steps of ``plant.dt``, split where the period or an impulse starts or
ends), and logs (:mod:`vsa_pin.log`). Where the robot's backend runs stretches of (66)
cycles in one call, it hands them over between events.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .backends import LoopStatus
from .controllers import (
    Controller,
    LinkSideController,
    MotorPDController,
    TorqueFeedback,
)
from .equilibrium import QbarResult, solve_qbar
from .events import (
    GainChange,
    Impulse,
    SigmaChange,
    TargetChange,
    apply_event,
    check_events,
    external_torque,
    sort_events,
)
from .exceptions import ClosedLoopError, ConvergenceError, DeflectionLimitError, VsaPinError
from .log import LOG_FORMAT, SimLog, expand_log, log_energies, sigma_groups
from .plant import Plant, spring_limits
from .recorder import Recorder
from .sensors import SensorModel, Sensors
from .trajectory import Trajectory
from .version import __version__

__all__ = ["DEFAULT_LOG_RATE", "GainChange", "Impulse", "SigmaChange", "SimLog", "TargetChange", "simulate"]

FloatArray = NDArray[np.float64]


DEFAULT_LOG_RATE = 500.0
"""The log's default rate [Hz]: every 7th cycle at 3.33 kHz (476 Hz), ample for arm dynamics,
and a 60 s run of a 7-joint arm keeps about 20 MB (every cycle: 43 MB, and 140 MB when the gains
were logged per sample)."""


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
    sensors: Sensors | None = None,
    log_rate: float | None = DEFAULT_LOG_RATE,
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
        sensors: What the controller reads (:class:`~vsa_pin.Sensors`); default ideal: the
            true state, and a run bit-for-bit as without. The compiled loop of (66) reads
            them in the kernel.
        log_rate: Rate [Hz] of the log's samples (default :data:`DEFAULT_LOG_RATE`; None or
            the control rate: every control cycle). The log keeps
            every k-th cycle, k = round(control_rate / log_rate) ≥ 1, and the last;
            ``deflection_peak`` keeps the largest |θ − q| of the cycles each sample stands
            for, and ``tau_ext`` the mean push over its interval.

    A plant made with ``on_deflection="raise"`` ends the run where a spring passes its
    ``max_deflection`` (a real joint would be switched off there): the log stops at that
    cycle and ``log.meta["stopped"]`` says why. Ctrl-C (``KeyboardInterrupt``) ends the run
    at the current cycle the same way, ``meta["stopped"] = "interrupted"``, and the partial
    log is returned; nothing here installs a signal handler, so ``simulate`` also runs in
    thread and process pools.

    Every event is checked before the first cycle (values, and times within the run).
    """
    if not (control_rate > 0 and math.isfinite(control_rate)):
        raise VsaPinError(f"control_rate must be a positive number of Hz (got {control_rate!r})")
    if log_rate is not None and not (isinstance(log_rate, (int, float)) and math.isfinite(log_rate) and log_rate > 0):
        raise VsaPinError(f"log_rate must be a positive number of Hz or None (got {log_rate!r})")
    stride = 1 if log_rate is None else max(1, int(round(control_rate / log_rate)))
    if not (duration >= 0 and math.isfinite(duration)):
        raise VsaPinError(f"duration must be a non-negative number of seconds (got {duration!r})")
    robot = plant.robot
    model = controller.robot  # the controller's model of the robot: the plant's, or a nominal one (model error)
    if model is not robot and tuple(model.joint_names) != tuple(robot.joint_names):
        raise VsaPinError(
            f"the controller's robot has joints ({', '.join(model.joint_names)}), the plant's "
            f"({', '.join(robot.joint_names)}): a nominal model needs the plant's elastic joints, in its order"
        )
    n, period = robot.nq, 1.0 / control_rate
    cycles = int(round(duration * control_rate))
    timed, impulses = sort_events(events)
    check_events(timed, impulses, robot, duration)
    feedback: TorqueFeedback | None
    inner: Controller
    if isinstance(controller, TorqueFeedback):
        feedback, inner = controller, controller.inner
    else:
        feedback, inner = None, controller
    t0 = plant.t
    controller.reset()  # a reused controller starts as a fresh one: no warm start kept from an earlier run
    check_period = getattr(inner, "check_control_period", None)  # a controller with a sampled-data limit warns past it
    if check_period is not None:
        check_period(period, plant.state.q)

    samples = cycles + 1
    log_t: FloatArray = t0 + period * np.arange(samples, dtype=float)
    limit = np.asarray(robot.max_motor_torque)
    limited = bool(np.isfinite(limit).any())  # the drives saturate: the applied torque is logged apart from u
    history = 1 if sensors is None or sensors.ideal else sensors.delay + 1  # rows the sensors read back
    contact = robot.contact_model()  # the world as it is now (the compiled backend gets its copy here)
    touching = None if contact is None else (len(contact.objects), lambda x: robot.engine.contact_rows(contact, x))
    rec = Recorder(samples, n, stride, feedback is not None or limited, history, limit if limited else None, touching)
    log_x, log_u, log_tau_m, qbar_rows, qdes_rows = rec.x, rec.u, rec.tau_m, rec.qbar, rec.q_des  # this chunk's rows
    settings: list[tuple[int, FloatArray, FloatArray, FloatArray]] = []  # (row, σ, K_P, K_D): change only at events
    ext_of = [(t0 + ev.t0, t0 + ev.t1, ev.vector(robot)) for ev in impulses]
    cuts = sorted({t for a, b, _ in ext_of for t in (a, b)})
    bar = _progress_bar(cycles, progress)
    frame = _Frames(viewer, realtime, t0, contact_rows=None if touching is None else touching[1])
    qbar_last: QbarResult | None = None
    stopped = None
    next_event = 0
    reading = None if sensors is None or sensors.ideal else SensorModel(sensors, robot, period, rec.capacity)
    rec.reading = reading
    fused = _fused_runs(plant, inner, period, viewer, realtime, log_t, cycles, timed, cuts)
    ratio = feedback.ratio if feedback is not None else None
    wall0 = time.perf_counter()
    redo = False  # the next cycle runs cycle by cycle: the fused loop stopped before it
    try:
        i = 0
        while i < samples:
            t = log_t[i]
            changed = i == 0
            while next_event < len(timed) and t0 + timed[next_event].t <= t + 1e-12:
                apply_event(timed[next_event], controller, robot)
                next_event += 1
                changed = True
            if changed:
                settings.append((i, robot.sigma.copy(), inner.kp.matrix.copy(), inner.kd.matrix.copy()))
            rec.make_room(i)
            r = i - rec.base  # this cycle's row in the chunk
            run = min(fused(i), rec.capacity - r) if fused is not None and not redo else 0
            redo = False
            if run:  # the fused loop, up to the next event, impulse edge or bar update
                solver, setting = inner.loop_setting()  # type: ignore[attr-defined]  # _fused_runs checked it has one
                if inner.reference is not None:  # q_d(t) of each cycle of the stretch, one row each
                    setting = {**setting, "q_des": _reference_rows(inner, log_t[i : i + run] - t0)}
                    qdes_rows[r : r + run] = setting["q_des"]
                else:
                    qdes_rows[r : r + run] = inner.q_des
                tau_ext = external_torque(ext_of, t)
                done, status = robot.engine.run_link_side(
                    plant, solver, setting, run, tau_ext, ratio, (log_x, log_u, log_tau_m, qbar_rows), r, reading
                )
                inner.track(log_t[i + done - 1] - t0)  # the controller aims where its last cycle did
                stepped_last = status not in (LoopStatus.NON_FINITE, LoopStatus.DEFLECTION_LIMIT, LoopStatus.STEP_BUDGET)
                plant.t = log_t[i + done - (not stepped_last)]
                if bar is not None:
                    bar.update(min(done, cycles - bar.n))
                if stepped_last:  # QBAR_FAILED: cycle i + done failed its q̄ solve; it is redone cycle by cycle, which reports
                    i += done
                    redo = status == LoopStatus.QBAR_FAILED
                    continue
                i += done - 1  # its step is redone below, where the plant reports what happened
                tau_m, t = log_tau_m[i - rec.base], log_t[i]
            else:
                inner.track(t - t0)
                qdes_rows[r] = inner.q_des
                s = plant.state
                log_x[r] = plant.x
                tau_read = plant.spring_torque() if feedback is not None or reading is not None else None  # the true spring
                if reading is not None and tau_read is not None:
                    s, tau_read = reading.measure(i, r, t, log_x, tau_read)
                try:
                    if feedback is not None:
                        log_u[r], tau_m = feedback.command(s, tau_read)
                    else:
                        log_u[r] = tau_m = inner.compute(s)
                except ConvergenceError as e:  # q̄ failed: say so where the loop, not the springs, is the cause
                    raise _loop_failure(e, plant, s, tau_read) from None
                if limited:
                    tau_m = np.clip(tau_m, -limit, limit)
                if log_tau_m is not log_u:
                    log_tau_m[r] = tau_m
                qb = inner.qbar
                if qb is None and log_qbar:
                    qbar_last = solve_qbar(robot, s.theta, q0=qbar_last, raise_on_failure=False)
                    qb = qbar_last.q
                if qb is not None:
                    qbar_rows[r] = qb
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
    except KeyboardInterrupt:  # Ctrl-C (the main thread only): end at this cycle, keep what ran
        if i == 0:
            raise
        stopped = "interrupted"
        samples = i
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    kept, (log_x, log_u, log_tau_m, qbar_rows, qdes_rows, peak, measured_rows) = rec.finish(samples)
    log_t = log_t[kept]
    saturated = rec.saturated
    if stride > 1:
        settings = _thin_settings(settings, kept)
    log = expand_log(robot, log_x, log_t, settings, ext_of, period)
    log.update(u=log_u, tau_m=log_tau_m, qbar=qbar_rows, q_des=qdes_rows, deflection_peak=peak)
    log_kp, log_kd = log.pop("kp"), log.pop("kd")
    b_true = feedback.motor_inertia_scaled if feedback is not None else np.asarray(robot.motor_inertia)
    H, V, V1 = log_energies(robot, log_t, log, log_kp, b_true, shaped=model is robot)
    if model is not robot:  # H on the true plant; V and V₁ on the controller's model (its σ, its B)
        b_model = feedback.motor_inertia_scaled if feedback is not None else np.asarray(model.motor_inertia)
        shifted = {**log, "sigma": np.asarray(log["sigma"]) - robot.sigma_offset + model.sigma_offset}
        _, V, V1 = log_energies(model, log_t, shifted, log_kp, b_model)
    if hasattr(inner, "shaping"):  # a controller with its own energy function: V = H + its V_C (on its model)
        V = _own_energy(inner, model, robot, log_t, log, H if model is robot else None, feedback)
    touched = rec.contact_log(samples)
    stored = touched.pop("contact_energy")
    if contact is not None:  # the contact springs' energy is the plant's: in H, and in V and V₁ through it
        H, V, V1 = H + stored, V + stored, V1 + stored
    meta: dict[str, Any] = {
        "joint_names": list(robot.joint_names),
        "joint_kinds": list(robot.joint_kinds),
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
        "inputs": {"changes": [float(e.t) for e in timed], "pushes": [[float(e.t0), float(e.t1)] for e in impulses]},
        "plant_events": [str(e) for e in plant.events],
        "stopped": stopped,
        "contact_objects": [] if contact is None else list(contact.names),
        "environment": [] if contact is None else [o.to_dict() for o in contact.objects],  # the run's world, for its replay
        "base": [[float(v) + 0.0 for v in robot.base.translation], [float(v) + 0.0 for v in pin.rpy.matrixToRpy(robot.base.rotation)]],
        "max_deflection": list(map(float, spring_limits(robot))),  # inf on a joint without a spring: it has no limit
        "saturated_cycles": saturated,
        "cycles": samples - 1,
        "log_stride": stride,
        "plant_model": _model_record(robot),
        "controller_model": _model_record(model),
        "energy": _energy_function(inner, [k for *_, k, _ in settings]),
        "format": LOG_FORMAT,
        "vsa_pin_version": __version__,
        "backend": robot.backend,
        "spec_text": robot.spec.text,
        "spec_sha256": robot.spec.sha256,
        "seeds": {},
    }
    if measured_rows is not None:
        meta["sensors"] = repr(sensors)
        meta["seeds"] = {"sensors": reading.seed if reading is not None else None}
        rows = measured_rows
        reads = {f"{name}_meas": rows[:, k] for k, name in enumerate(("q", "dq", "theta", "dtheta", "tau"))}
        return SimLog(t=log_t, **log, kp=log_kp, kd=log_kd, H=H, V=V, V1=V1, meta=meta, **reads, **touched)
    return SimLog(t=log_t, **log, kp=log_kp, kd=log_kd, H=H, V=V, V1=V1, meta=meta, **touched)


RUNAWAY_SPEED = 100.0
"""[rad/s] A joint or motor faster than this (no arm's joint is) when q̄ fails past a spring's range: the loop went unstable."""


def _loop_failure(error: ConvergenceError, plant: Plant, read: Any, tau_read: FloatArray | None) -> ConvergenceError:
    """The error for a controller whose q̄ solve failed at a cycle (``read``: what it read, at ``read.t`` [s]).

    A :class:`~vsa_pin.ClosedLoopError` where the cause is the loop: a reading that is not finite,
    or a spring the loop drove past its ``max_deflection`` (outside the range where (7) is checked,
    so q̄ (61) need not exist there); else ``error`` itself (the springs may not hold the arm).
    Either way the message names the time, the joint and the last finite state.
    """
    robot, x = plant.robot, plant.state
    names = robot.joint_names
    t = float(getattr(read, "t", plant.t))
    result = getattr(error, "result", None)
    head = str(error).split(";")[0]

    def rounded(v: Any) -> list[float]:
        return [float(f"{float(a):.4g}") for a in np.asarray(v, dtype=float)]

    last = f"the last finite state: q = {rounded(x.q)}, q̇ = {rounded(x.dq)}, θ = {rounded(x.theta)}, θ̇ = {rounded(x.dtheta)}"
    signals = [("q", read.q), ("q̇", read.dq), ("θ", read.theta), ("θ̇", read.dtheta)]
    if tau_read is not None:
        signals.append(("τ", tau_read))
    for label, values in signals:
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float)))
        if bad.size:
            joint = names[int(bad[0])]
            return ClosedLoopError(
                f"t = {t:.6g} s: the controller read a non-finite {label} on joint '{joint}' ({float(np.asarray(values)[bad[0]])}), "
                f"so its q̄ solve (61) failed; the plant's state is finite: check the sensors (noise, bias, resolution) "
                f"or the controller's inputs; {last}",
                t, joint, x, result, cause="reading",
            )
    off = np.abs(np.asarray(read.theta, dtype=float) - x.theta) / np.asarray(robot.max_deflection)
    if float(np.max(off)) > 1.0:  # the sensors read θ beyond a spring's range from the truth
        j = int(np.argmax(off))
        return ClosedLoopError(
            f"t = {t:.6g} s: the controller read θ = {float(read.theta[j]):.4g} rad on joint '{names[j]}', where the plant's "
            f"is {float(x.theta[j]):.4g} rad, so its q̄ solve (61) failed: check the sensors (noise, bias, resolution) "
            f"or the controller's inputs; {last}",
            t, names[j], x, result, cause="reading",
        )
    phi = np.asarray(x.theta) - np.asarray(x.q)
    over = np.abs(phi) / spring_limits(robot)
    k = int(np.argmax(over))
    if over[k] > 1.0:
        speed = float(np.max(np.abs(np.concatenate([x.dq, x.dtheta]))))
        what = "went unstable" if speed > RUNAWAY_SPEED else "drove a spring past its range"
        return ClosedLoopError(
            f"t = {t:.6g} s: the closed loop {what}: joint '{names[k]}' is deflected {phi[k]:+.4g} rad, past its "
            f"max_deflection {robot.max_deflection[k]:.4g} rad, moving at up to {speed:.4g} rad/s, where q̄ (61) need not "
            f"exist ({head}); lower the gains or the damping, or raise the control rate; {last}",
            t, names[k], x, result,
        )
    error.args = (f"t = {t:.6g} s: {error}; {last}",)
    return error


def _thin_settings(settings: list[tuple[Any, ...]], keep: NDArray[np.intp]) -> list[tuple[Any, ...]]:
    """The settings by the thinned log's rows: each sample shows the setting in force at its cycle."""
    out: list[tuple[Any, ...]] = []
    for row, *values in settings:
        j = int(np.searchsorted(keep, row, side="left"))  # the first kept sample at or after the change
        if j >= len(keep):
            continue
        if out and out[-1][0] == j:
            out[-1] = (j, *values)
        else:
            out.append((j, *values))
    return out


FUSED_RUN = 1000
"""Most cycles per call of the compiled loop (the progress bar moves between calls)."""


def _model_record(robot: Any) -> dict[str, Any]:
    """What a log keeps of a robot model: its spec's hash and its perturbations."""
    return {"spec_sha256": robot.spec.sha256, "perturbations": [p.record() for p in robot.perturbations]}


def _reference_rows(controller: Controller, times: FloatArray) -> FloatArray:
    """The controller's reference q_d(t) [rad] at each of ``times`` [s], one row each (C order)."""
    ref = controller.reference
    if isinstance(ref, Trajectory):
        rows = ref.position(times)
    else:
        rows = np.stack([controller.robot.vector(ref(float(x)), "q_des") for x in times])  # type: ignore[misc]
    if not np.all(np.isfinite(rows)):
        raise VsaPinError("the reference q_d(t) is not finite over the run")
    return np.ascontiguousarray(rows, dtype=float)


def _own_energy(
    inner: Any, model: Any, robot: Any, t: FloatArray, log: dict[str, Any], H_model: FloatArray | None, feedback: Any
) -> FloatArray:
    """V = H + V_C per sample for a controller that states its V_C (``inner.shaping(θ, q̄)``), on its own model.

    ``H_model`` is H on the controller's model when the log already has it (no model error), else None.
    """
    sigma = np.asarray(log["sigma"]) - robot.sigma_offset + model.sigma_offset
    if H_model is None:  # model error: H on the controller's model (its σ, its B)
        b_model = feedback.motor_inertia_scaled if feedback is not None else np.asarray(model.motor_inertia)
        H_model, _, _ = log_energies(model, t, {**log, "sigma": sigma}, np.zeros((len(t), 0, 0)), b_model, shaped=False)
    V = np.full(len(t), np.nan)
    qbar = np.asarray(log["qbar"])
    for rows in sigma_groups(model, sigma):
        ok = rows[~np.isnan(qbar[rows]).any(axis=1)]
        if ok.size:
            V[ok] = H_model[ok] + inner.shaping(np.asarray(log["theta"])[ok], qbar[ok])
    return V


def _energy_function(controller: Any, gains: list[FloatArray]) -> str | None:
    """The log's energy that is the controller's Lyapunov function: V for (66), V₁ for (65) when every
    K_P of the run was above its gain bound (at the final target); None for the others."""
    if isinstance(controller, LinkSideController) or hasattr(controller, "shaping"):
        return "V"
    if isinstance(controller, MotorPDController):
        smallest = min(float(np.linalg.eigvalsh(0.5 * (k + k.T))[0]) for k in gains)
        return "V1" if smallest > controller.minimum_gain() else None
    return None


def _fused_runs(
    plant: Plant, inner: Any, period: float, viewer: Any, realtime: bool, log_t: FloatArray, cycles: int,
    timed: list[Any], cuts: list[float],
) -> Callable[[int], int] | None:
    """For cycle i, how many cycles from i the compiled loop may run (0: this one in Python); None if never.

    It runs (66) where the robot's backend fuses it, with one plant step per control period and no viewer,
    between the cycles where timed events apply and around the cycles an impulse edge
    falls in or next to (those take the Python path, which splits the plant step).
    """
    if (
        not hasattr(inner, "loop_setting") or not plant.robot.engine.fuses_link_side or not inner.robot.engine.fuses_link_side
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


def _advance(
    plant: Plant, tau_m: FloatArray, t: float, t_end: float, ext_of: list[tuple[float, float, FloatArray]], cuts: list[float]
) -> None:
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
        plant.step(tau_m, external_torque(ext_of, t), dt=None if h == dt else h)
        t += h
    plant.t = t_end  # keep the control grid free of rounding drift


def _progress_bar(cycles: int, progress: bool | None) -> Any:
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

    def __init__(self, viewer: Any, realtime: bool, t0: float, fps: float = 30.0, contact_rows: Any = None) -> None:
        self.viewer = viewer
        self.contact_rows = contact_rows  # per object: force on the arm [N] and its point [m] (world), for the arrows
        self.realtime = realtime
        self.t0 = t0
        self.wall0 = time.perf_counter()
        self.period = 1.0 / fps
        self.next_wall = self.wall0

    def show(self, plant: Plant, controller: Any) -> None:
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
            forces = None
            if self.contact_rows is not None:
                force, point, _, _ = self.contact_rows(plant.x[None, :])
                forces = (point[0], force[0])
            self.viewer.submit(s.q, theta=s.theta, qbar=controller.qbar, q_des=controller.q_des, forces=forces)  # never waits
            self.next_wall = now + self.period
