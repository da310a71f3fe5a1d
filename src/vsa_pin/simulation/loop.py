"""Closed-loop simulation: a controller at its own rate (zero-order hold) on a plant at its own dt.

``simulate`` owns time. Each control cycle it applies the events due (:mod:`vsa_pin.events`),
reads the plant's state, computes the command, holds it over the control period while the
plant integrates (in steps of ``plant.dt``, split where the period or an impulse starts or
ends), and logs (:mod:`vsa_pin.log`). Where the robot's backend runs the closed loop in one
call (the compiled kernel), it hands it stretches of cycles between events: the controller's
law as the controller states it (:meth:`~vsa_pin.controllers.Controller.loop_law`), or its own
``compute`` called back every cycle. The loop never asks which controller it runs.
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

from ..backends import LoopLaw, LoopStatus
from ..controllers import (
    Controller,
    LinkSideController,
    MotorPDController,
    TorqueFeedback,
)
from ..dynamics.equilibrium import NEWTON_MAX_ITER, RTOL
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
from ..exceptions import ClosedLoopError, ConvergenceError, DeflectionLimitError, VsaPinError
from ..dynamics.energy import motor_pd_shaping_many, plant_energy
from .log import LOG_FORMAT, SimLog, expand_log, log_energies, position_map, sigma_groups
from ..dynamics.plant import Plant, State, saturate_drive, spring_limits
from .recorder import Recorder
from .sensors import SensorModel, Sensors
from ..version import __version__

__all__ = ["DEFAULT_LOG_RATE", "simulate"]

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
            Newton solve per logged sample, after the run, at the θ the controller read).
        viewer: A :class:`~vsa_pin.Viewer` to update live (frames are dropped, the
            simulation is never slowed unless ``realtime``).
        realtime: Pace the simulation to wall-clock time (for watching it).
        sensors: What the controller reads (:class:`~vsa_pin.Sensors`); default ideal: the
            true state, and a run bit-for-bit as without. The compiled loop reads them in
            the kernel.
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
    run = _Run(plant, controller, duration, control_rate, events, sensors, log_rate, live=viewer is not None or realtime)
    frames = _Frames(viewer, realtime, run.t0, contact_rows=None if run.touching is None else run.touching[1])
    run.drive(_progress_bar(run.cycles, progress), frames)
    return run.log(log_qbar, sensors)


class _Run:
    """One closed-loop run: its inputs checked, its recorder, sensors and events, the loop that drives it
    (stretches of cycles in the backend's compiled loop, or one cycle at a time in Python), and its log."""

    def __init__(
        self, plant: Plant, controller: Controller | TorqueFeedback, duration: float, control_rate: float,
        events: Iterable[object], sensors: Sensors | None, log_rate: float | None, live: bool,
    ) -> None:
        self.stride = _check_rates(duration, control_rate, log_rate)
        self.plant, self.controller, self.robot = plant, controller, plant.robot
        self.model = controller.robot  # the controller's model of the robot: the plant's, or a nominal one (model error)
        _check_model(self.model, self.robot)
        robot, n, self.period = self.robot, self.robot.nq, 1.0 / control_rate
        self.cycles = int(round(duration * control_rate))
        self.timed, impulses = sort_events(events)
        check_events(self.timed, impulses, robot, duration, controller)
        self.impulses = impulses
        self.feedback = controller if isinstance(controller, TorqueFeedback) else None
        self.inner: Controller = controller.inner if isinstance(controller, TorqueFeedback) else controller
        self.t0 = plant.t
        controller.reset()  # a reused controller starts as a fresh one: no warm start kept from an earlier run
        check_period = getattr(self.inner, "check_control_period", None)  # a controller with a sampled-data limit warns past it
        if check_period is not None:
            check_period(self.period, plant.state.q)
        self.samples = self.cycles + 1
        self.log_t: FloatArray = self.t0 + self.period * np.arange(self.samples, dtype=float)
        self.limit = np.asarray(robot.max_motor_torque)
        self.speed = np.asarray(robot.max_motor_speed)
        self.speed_limited = bool(np.isfinite(self.speed).any())  # a torque–speed line: the bound moves with θ̇
        self.limited = bool(np.isfinite(self.limit).any())  # the drives saturate: the applied torque is logged apart from u
        history = 1 if sensors is None or sensors.ideal else sensors.delay + 1  # rows the sensors read back
        self.contact = robot.contact_model()  # the world as it is now (the compiled backend gets its copy here)
        contact = self.contact
        self.touching = None if contact is None else (len(contact.objects), lambda x: robot.engine.contact_rows(contact, x))
        self.via = robot.nm > n  # stiffness motors or motor pairs: m motors, σ a state
        self.rec = Recorder(
            self.samples, n, self.stride, self.feedback is not None or self.limited, history,
            self.limit if self.limited else None, self.touching,
            m=robot.nm, positions=position_map(robot) if self.via else None,
            speed=self.speed if self.speed_limited else None,
        )
        goal = getattr(self.inner, "goal", None) if self.via else None
        self.stiffness_rows = None if goal is None else (np.full((self.samples, len(goal.joints)), np.nan), np.full((self.samples, len(goal.joints)), np.nan))
        self.settings: list[tuple[int, FloatArray, FloatArray, FloatArray]] = []  # (row, σ, K_P, K_D): change only at events
        self.ext_of = [(self.t0 + ev.t0, self.t0 + ev.t1, ev.vector(robot)) for ev in impulses]
        self.cuts = sorted({t for a, b, _ in self.ext_of for t in (a, b)})
        self.reading = None if sensors is None or sensors.ideal else SensorModel(sensors, robot, self.period, self.rec.capacity)
        self.rec.reading = self.reading
        self.plan = None if live else _stretches(plant, self.model, self.period, self.log_t, self.cycles, self.timed, self.cuts)
        self.ratio = self.feedback.ratio if self.feedback is not None else None
        self.next_event = 0
        self.stopped: str | None = None
        self.failure: tuple[BaseException, State] | None = None  # what the controller's own compute raised in a stretch
        self.wall = 0.0

    # ------------------------------------------------------------------ the loop
    def drive(self, bar: Any, frames: _Frames) -> None:
        """Run every cycle: events, then a stretch in the backend's loop or one cycle in Python, then the plant's step."""
        plant, rec, cycles = self.plant, self.rec, self.cycles
        wall0 = time.perf_counter()
        redo = False  # the next cycle runs in Python: the backend's loop stopped before it
        i = 0
        try:
            while i < self.samples:
                t = self.log_t[i]
                self._apply_events(i, t)
                rec.make_room(i)
                r = i - rec.base  # this cycle's row in the chunk
                count = min(self.plan(i), rec.capacity - r) if self.plan is not None and not redo else 0
                redo = False
                if count:  # up to the next event, impulse edge or bar update, in the backend's loop
                    done, status = self._stretch(i, r, count)
                    stepped_last = status not in (LoopStatus.NON_FINITE, LoopStatus.DEFLECTION_LIMIT, LoopStatus.STEP_BUDGET)
                    plant.t = self.log_t[i + done - (not stepped_last)]
                    if bar is not None:
                        bar.update(min(done, cycles - bar.n))
                    if stepped_last:
                        i += done
                        if status == LoopStatus.LAW_FAILED:
                            self._raise_failure(i)  # a controller's own compute raised: as it would cycle by cycle
                            redo = True  # a shipped law's q̄ solve failed: cycle i is redone in Python, which reports
                        continue
                    i += done - 1  # its step is redone below, where the plant reports what happened
                    tau_m, t = rec.tau_m[i - rec.base], self.log_t[i]
                else:
                    tau_m = self._cycle(i, r, t)
                    if i == cycles:
                        break
                try:
                    _advance(plant, tau_m, t, t + self.period, self.ext_of, self.cuts)
                except DeflectionLimitError as e:  # the plant was told to stop there: end the run, keep the log
                    self.stopped = str(e)
                    self.samples = i + 1
                    break
                if bar is not None and i % 200 == 0:
                    bar.update(min(200, cycles - bar.n))
                frames.show(plant, self.inner)
                i += 1
        except KeyboardInterrupt:  # Ctrl-C (the main thread only): end at this cycle, keep what ran
            if i == 0:
                raise
            self.stopped = "interrupted"
            self.samples = i
        finally:
            if bar is not None:
                bar.close()
            self.wall = time.perf_counter() - wall0

    def _apply_events(self, i: int, t: float) -> None:
        """Apply the timed events due at cycle i (time t [s]); keep the settings where they change."""
        changed = i == 0
        timed = self.timed
        while self.next_event < len(timed) and self.t0 + timed[self.next_event].t <= t + 1e-12:
            apply_event(timed[self.next_event], self.controller, self.robot)
            self.next_event += 1
            changed = True
        if changed:
            inner = self.inner
            self.settings.append((i, self.robot.sigma.copy(), inner.kp.matrix.copy(), inner.kd.matrix.copy()))

    def _stretch(self, i: int, r: int, count: int) -> tuple[int, LoopStatus]:
        """Cycles i … i + count − 1 (buffer rows from r) in the backend's loop, with the controller's law."""
        inner, rec = self.inner, self.rec
        law = inner.loop_law(self.log_t[i : i + count] - self.t0)
        if law is None:  # the controller's own compute, called back from the loop
            law = LoopLaw("python", {"command": self._python_command(i, r)}, inner.q_des)
        rec.q_des[r : r + count] = law.q_des
        if law.stiffness is not None and self.stiffness_rows is not None:  # the stiffness target and K_S of each cycle, for V
            self.stiffness_rows[0][i : i + count], self.stiffness_rows[1][i : i + count] = law.stiffness
        done, status = self.robot.engine.run_loop(
            self.plant, self.model.engine.make_law(law), count, float(self.log_t[i]), external_torque(self.ext_of, self.log_t[i]),
            self.ratio, (rec.x, rec.u, rec.tau_m, rec.qbar), r, self.reading,
            contact=None if rec.contact_rows is None else (self.contact, rec.contact_rows),
        )
        inner.track(self.log_t[i + max(done, 1) - 1] - self.t0)  # the controller aims where its last cycle did
        return done, status

    def _python_command(self, i0: int, r0: int) -> Callable[..., FloatArray | None]:
        """The backend loop's call into the controller's own ``compute`` for the cycles from i0 (buffer rows from r0)."""
        inner, log_t, t0, n = self.inner, self.log_t, self.t0, self.robot.nm
        compute, tracks, rec = inner.compute, inner.reference is not None, self.rec
        goal, stiffness_rows = getattr(inner, "goal", None), self.stiffness_rows
        tracks = tracks or (goal is not None and (goal.reference is not None or goal.stiffness_reference is not None))

        def command(cycle: int, t: float, q: FloatArray, dq: FloatArray, theta: FloatArray, dtheta: FloatArray) -> FloatArray | None:
            s = State(log_t[i0 + cycle], q, dq, theta, dtheta)
            try:
                if tracks:
                    inner.track(s.t - t0)
                    rec.q_des[r0 + cycle] = inner.q_des
                u = _command_of(compute(s), n, inner)
            except BaseException as e:  # kept, and raised by the loop once the plant has the state reached
                self.failure = (e, s)
                return None
            if stiffness_rows is not None and goal is not None:  # the stiffness target and K_S of this cycle, for V
                stiffness_rows[0][i0 + cycle], stiffness_rows[1][i0 + cycle] = goal.s_des, goal.ks
            qb = inner.qbar
            if qb is not None:
                rec.qbar[r0 + cycle] = qb
            return u

        return command

    def _raise_failure(self, i: int) -> None:
        """Raise what the controller's own compute raised at cycle i in the backend's loop (nothing if it did not)."""
        if self.failure is None:
            return
        error, read = self.failure
        self.failure = None
        if isinstance(error, ConvergenceError):
            raise _loop_failure(error, self.plant, read, None) from None
        raise error

    def _cycle(self, i: int, r: int, t: float) -> FloatArray:
        """Cycle i in Python: log the state, read, compute the command; returns the torque the drives apply [N m]."""
        inner, feedback, rec, plant, reading = self.inner, self.feedback, self.rec, self.plant, self.reading
        inner.track(t - self.t0)
        rec.q_des[r] = inner.q_des
        s = plant.state
        rec.x[r] = plant.x
        tau_read = self._spring_torque() if feedback is not None or reading is not None else None  # the true spring
        if reading is not None and tau_read is not None:
            s, tau_read = reading.measure(i, r, t, rec.x, tau_read)
        try:
            if feedback is not None:
                u, tau_m = feedback.command(s, tau_read)
                rec.u[r] = u
            else:
                rec.u[r] = tau_m = _command_of(inner.compute(s), self.robot.nm, inner)
        except ConvergenceError as e:  # q̄ failed: say so where the loop, not the springs, is the cause
            raise _loop_failure(e, plant, s, tau_read) from None
        if self.stiffness_rows is not None:  # the stiffness target and K_S of this cycle, for V
            self.stiffness_rows[0][i], self.stiffness_rows[1][i] = inner.goal.s_des, inner.goal.ks  # type: ignore[attr-defined]
        if self.speed_limited:  # the torque–speed line at the plant's motor speed at the cycle's start, held over it
            tau_m = saturate_drive(tau_m, plant.state.dtheta, self.limit, self.speed)
        elif self.limited:
            tau_m = np.clip(tau_m, -self.limit, self.limit)
        if rec.tau_m is not rec.u:
            rec.tau_m[r] = tau_m
        qb = inner.qbar
        if qb is not None:
            rec.qbar[r] = qb
        return np.asarray(tau_m)

    def _spring_torque(self) -> FloatArray:
        """The springs' torque on each motor [N m] (∂U/∂θ: ψ(θ − q) with one motor per joint), what (56) feeds back."""
        if not self.via:
            return self.plant.spring_torque()
        s = self.plant.state
        return np.asarray(self.robot.elastic_motor_torque(s.theta, s.q), dtype=float)

    # ------------------------------------------------------------------ the log
    def log(self, log_qbar: bool, sensors: Sensors | None) -> SimLog:
        """The run's log: the kept samples, their settings, energies and meta."""
        robot, model, inner, feedback, rec = self.robot, self.model, self.inner, self.feedback, self.rec
        samples = self.samples
        kept, (log_x, log_u, log_tau_m, qbar_rows, qdes_rows, peak, measured_rows) = rec.finish(samples)
        self.kept = kept
        log_t = self.log_t[kept]
        settings = _thin_settings(self.settings, kept) if self.stride > 1 else self.settings
        log = expand_log(robot, log_x, log_t, settings, self.ext_of, self.period)
        m = robot.nm
        if log_qbar:  # q̄ where the controller did not compute it, at the θ it read
            read_theta = measured_rows[:, 2, :m] if measured_rows is not None else log["theta"]
            _fill_qbar(robot, log["sigma"], read_theta, qbar_rows)
        log.update(u=log_u, tau_m=log_tau_m, qbar=qbar_rows, q_des=qdes_rows, deflection_peak=peak)
        log_kp, log_kd = log.pop("kp"), log.pop("kd")
        H, V, V1 = self._energies(log_t, log, log_kp)
        touched = rec.contact_log(samples)
        stored = touched.pop("contact_energy")
        if self.contact is not None:  # the contact springs' energy is the plant's: in H, and in V and V₁ through it
            H, V, V1 = H + stored, V + stored, V1 + stored
        meta = self._meta(samples, settings)
        reads: dict[str, FloatArray] = {}
        if measured_rows is not None:
            meta["sensors"] = repr(sensors)
            meta["seeds"] = {"sensors": self.reading.seed if self.reading is not None else None}
            widths = (robot.nq, robot.nq, m, m, m)
            reads = {f"{name}_meas": measured_rows[:, k, : widths[k]] for k, name in enumerate(("q", "dq", "theta", "dtheta", "tau"))}
        elif self.via:  # ideal sensors: what a torque loop reads is the springs' torque on each motor
            th, q = np.asarray(log["theta"]), np.asarray(log["q"])
            reads = {"tau_meas": np.asarray(robot.elastic_motor_torque(th, q), dtype=float).reshape(len(q), m)}
        return SimLog(t=log_t, **log, kp=log_kp, kd=log_kd, H=H, V=V, V1=V1, meta=meta, **reads, **touched)

    def _energies(self, log_t: FloatArray, log: dict[str, Any], log_kp: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """H on the true plant; V and V₁ on the controller's model (its σ, its B), or its own V_C."""
        robot, model, inner, feedback = self.robot, self.model, self.inner, self.feedback
        b_true = feedback.motor_inertia_scaled if feedback is not None else np.asarray(robot.motor_inertia)
        if self.via:
            return self._via_energies(log_t, log, log_kp, b_true)
        H, V, V1 = log_energies(robot, log_t, log, log_kp, b_true, shaped=model is robot)
        if model is not robot:
            b_model = feedback.motor_inertia_scaled if feedback is not None else np.asarray(model.motor_inertia)
            shifted = {**log, "sigma": np.asarray(log["sigma"]) - robot.sigma_offset + model.sigma_offset}
            _, V, V1 = log_energies(model, log_t, shifted, log_kp, b_model)
        if hasattr(inner, "shaping"):  # a controller with its own energy function: V = H + its V_C (on its model)
            V = _own_energy(inner, model, robot, log_t, log, H if model is robot else None, feedback)
        return H, V, V1

    def _via_energies(
        self, log_t: FloatArray, log: dict[str, Any], log_kp: Any, b_true: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """m motors: H per sample on the true plant (σ a state); for a controller with a stiffness target, on its own
        model at the logged q_d, K_P, s_d and K_S of each sample: V = H + its V_c, and V₁ = H + the generalised
        (65)'s V_C1 (:func:`~vsa_pin.dynamics.energy.motor_pd_shaping_many`); NaN otherwise."""
        robot, model, inner = self.robot, self.model, self.inner
        s = State(0.0, np.asarray(log["q"]), np.asarray(log["dq"]), np.asarray(log["theta"]), np.asarray(log["dtheta"]))
        H = np.atleast_1d(np.asarray(plant_energy(robot, s, b_true), dtype=float))
        samples = len(log_t)
        V, V1 = np.full(samples, np.nan), np.full(samples, np.nan)
        if self.stiffness_rows is None:
            return H, V, V1
        shaping = getattr(inner, "shaping_energy", None)
        H_model = H if model is robot else np.atleast_1d(np.asarray(plant_energy(model, s, b_true), dtype=float))
        kept = self.kept
        s_des, ks = self.stiffness_rows[0][kept], self.stiffness_rows[1][kept]
        q_des, kp_rows = np.asarray(log["q_des"]), np.asarray(log_kp)
        known = ~np.isnan(s_des).any(axis=1)
        qbar = np.asarray(log["qbar"])
        ok = known & ~np.isnan(qbar).any(axis=1)
        if shaping is not None and ok.any():
            V[ok] = H_model[ok] + shaping(s.theta[ok], qbar[ok], kp_rows[ok], q_des[ok], s_des[ok], ks[ok])
        if known.any():
            try:
                V1[known] = H_model[known] + motor_pd_shaping_many(
                    model, s.theta[known], kp_rows[known], q_des[known], s_des[known], ks[known]
                )
            except ConvergenceError:  # no motor pose holds a target (a passive joint): V₁ stays NaN
                pass
        return H, V, V1

    def _meta(self, samples: int, settings: list[tuple[Any, ...]]) -> dict[str, Any]:
        """What the log says about its run: controller, rates, models, world, stops, versions."""
        robot, model, controller, inner, contact = self.robot, self.model, self.controller, self.inner, self.contact
        plant = self.plant
        return {
            "joint_names": list(robot.joint_names),
            "motor_names": list(robot.motor_names),
            "joint_kinds": list(robot.joint_kinds),
            "controller": repr(controller),
            "controller_name": (f"TorqueFeedback({type(inner).__name__})" if self.feedback is not None else type(inner).__name__),
            "equation": getattr(controller, "equation", ""),
            "control_rate": 1.0 / self.period,
            "plant_dt": plant.dt,
            "integrator": plant.integrator,
            "wall_time": self.wall,
            "spec": str(robot.spec.file) if robot.spec.file else robot.spec.urdf,
            "spec_file": str(Path(robot.spec.file).resolve()) if robot.spec.file else None,
            "events": [repr(e) for e in list(self.timed) + list(self.impulses)],
            "inputs": {"changes": [float(e.t) for e in self.timed], "pushes": [[float(e.t0), float(e.t1)] for e in self.impulses]},
            "plant_events": [str(e) for e in plant.events],
            "stopped": self.stopped,
            "contact_objects": [] if contact is None else list(contact.names),
            "environment": [] if contact is None else [o.to_dict() for o in contact.objects],  # the run's world, for its replay
            "base": [[float(v) + 0.0 for v in robot.base.translation], [float(v) + 0.0 for v in pin.rpy.matrixToRpy(robot.base.rotation)]],
            "max_deflection": list(map(float, spring_limits(robot))),  # inf on a joint without a spring: it has no limit
            "saturated_cycles": self.rec.saturated,
            "cycles": samples - 1,
            "log_stride": self.stride,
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


def _check_rates(duration: float, control_rate: float, log_rate: float | None) -> int:
    """Refuse a rate [Hz] or duration [s] the run cannot have; returns the log's stride (every k-th cycle)."""
    if not (control_rate > 0 and math.isfinite(control_rate)):
        raise VsaPinError(f"control_rate must be a positive number of Hz (got {control_rate!r})")
    if log_rate is not None and not (isinstance(log_rate, (int, float)) and math.isfinite(log_rate) and log_rate > 0):
        raise VsaPinError(f"log_rate must be a positive number of Hz or None (got {log_rate!r})")
    if not (duration >= 0 and math.isfinite(duration)):
        raise VsaPinError(f"duration must be a non-negative number of seconds (got {duration!r})")
    return 1 if log_rate is None else max(1, int(round(control_rate / log_rate)))


def _check_model(model: Any, robot: Any) -> None:
    """Refuse a controller's model whose elastic joints are not the plant's, in its order."""
    if model is not robot and tuple(model.joint_names) != tuple(robot.joint_names):
        raise VsaPinError(
            f"the controller's robot has joints ({', '.join(model.joint_names)}), the plant's "
            f"({', '.join(robot.joint_names)}): a nominal model needs the plant's elastic joints, in its order"
        )


_FLOAT = np.dtype(np.float64)


def _command_of(u: Any, n: int, controller: Any) -> FloatArray:
    """A controller's command as n motor torques [N m] (a number: the same on every joint)."""
    if type(u) is np.ndarray and u.dtype is _FLOAT and u.shape == (n,):  # the usual case, every cycle
        return u
    out = np.asarray(u, dtype=float)
    if out.shape == (n,):
        return out
    if out.shape == ():
        return np.full(n, float(out))
    raise VsaPinError(
        f"{type(controller).__name__}.compute returned shape {out.shape}: it must return {n} motor torques [N m], one per joint"
    )


def _fill_qbar(robot: Any, sigma: FloatArray, theta: FloatArray, qbar: FloatArray) -> None:
    """q̄ (61) at θ [rad] in the rows of ``qbar`` that hold none (NaN), each solve warm-started from the one before
    (as :func:`~vsa_pin.solve_qbar`: tolerance 1e-10 N m, its relative tolerance; a failed solve keeps where it got)."""
    missing: NDArray[np.bool_] = np.asarray(np.isnan(qbar).any(axis=1))
    if not missing.any():
        return
    if robot.nm > robot.nq:  # m motors: σ is a state, the general (61) on the robot's backend
        general = robot.engine.qbar_solver()
        last: FloatArray | None = None
        for k in np.flatnonzero(missing):
            th = np.ascontiguousarray(theta[k], dtype=float)
            start = np.asarray(robot.position_coordinates(th), dtype=float) if last is None else last
            general.solve(th, start, 1e-10, RTOL, NEWTON_MAX_ITER)
            last = np.array(general.q)
            qbar[k] = last
        return
    for rows in sigma_groups(robot, np.asarray(sigma)):
        solver = robot.engine.qbar_solver()  # at this σ
        q: FloatArray | None = None
        for k in rows[missing[rows]]:
            th = np.ascontiguousarray(theta[k])
            solver.solve(th, th if q is None else q, 1e-10, RTOL, NEWTON_MAX_ITER)
            q = np.array(solver.q)
            qbar[k] = q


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
    motors = robot.motor_names  # θ, θ̇ and τ have one entry per motor (the joints' names with one motor per joint)
    signals = [("q", read.q, names), ("q̇", read.dq, names), ("θ", read.theta, motors), ("θ̇", read.dtheta, motors)]
    if tau_read is not None:
        signals.append(("τ", tau_read, motors))
    for label, values, where in signals:
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float)))
        if bad.size:
            joint = where[int(bad[0])]
            kind = "joint" if where is names or robot.nm == robot.nq else "motor"
            return ClosedLoopError(
                f"t = {t:.6g} s: the controller read a non-finite {label} on {kind} '{joint}' ({float(np.asarray(values)[bad[0]])}), "
                f"so its q̄ solve (61) failed; the plant's state is finite: check the sensors (noise, bias, resolution) "
                f"or the controller's inputs; {last}",
                t, joint, x, result, cause="reading",
            )
    if robot.nm > robot.nq:  # m motors: the joints' position coordinates stand for θ here
        P = position_map(robot)
        read = State(t, read.q, read.dq, P @ np.asarray(read.theta, dtype=float), P @ np.asarray(read.dtheta, dtype=float))
        x = State(x.t, x.q, x.dq, P @ x.theta, P @ x.dtheta)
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


STRETCH = 1000
"""Most cycles per call of the backend's loop (the progress bar moves between calls)."""


def _model_record(robot: Any) -> dict[str, Any]:
    """What a log keeps of a robot model: its spec's hash and its perturbations."""
    return {"spec_sha256": robot.spec.sha256, "perturbations": [p.record() for p in robot.perturbations]}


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


def _stretches(
    plant: Plant, model: Any, period: float, log_t: FloatArray, cycles: int, timed: list[Any], cuts: list[float],
) -> Callable[[int], int] | None:
    """For cycle i, how many cycles from i the backend's loop may run in one call (0: this one in Python); None if never.

    It runs where the plant's and the controller's model's backends fuse the loop, with one plant step
    per control period, between the cycles where timed events apply and around the cycles an impulse
    edge falls in or next to (those take the Python path, which splits the plant step).
    """
    if not plant.robot.engine.fuses_loop or not model.engine.fuses_loop or abs(plant.dt - period) > 1e-12 * period:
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
        return min(end - i, STRETCH)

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
    speed = plant.state.dtheta.copy()  # the drives' torque–speed line stays at the cycle's start (τ_m is held)
    while t_end - t > 1e-12:
        h = min(dt, t_end - t)
        for c in cuts:
            if t + 1e-12 < c < t + h:
                h = c - t
                break
        plant.step(tau_m, external_torque(ext_of, t), dt=None if h == dt else h, drive_speed=speed)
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
