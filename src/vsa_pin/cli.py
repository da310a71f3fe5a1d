"""The ``vsa-pin`` command line: demo, simulate, check, init. Parsing and printing only.

Errors print one line (file, joint, rule) without a traceback and exit with status 1
(2 for a wrong command line, as argparse does).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from .exceptions import VsaPinError

if TYPE_CHECKING:
    from .simulation.log import SimLog
    from .dynamics.robot import VSARobot

__all__ = ["main"]

CONTROLLERS = ("link-pd", "link-side", "motor-pd")
"""The names of vsa_pin.controllers.BY_NAME (kept here so --help needs no import of the model)."""


def _spec_path(value: str) -> Path:
    """A spec file path, or the name of a shipped arm (``panda``)."""
    from .robots import resolve

    return resolve(value)


def _vector(robot: VSARobot, text: str | None, name: str, default: Any, option: str | None = None) -> Any:
    """A per-joint vector from 'a,b,c', 'x' (every joint) or 'joint=x,joint=y' (others default).

    ``option`` is the command-line option named in messages (default ``--NAME``).
    """
    if text is None:
        return default
    flag = option or f"--{name.replace('_', '-')}"
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if any("=" in p for p in parts):
        pairs: dict[str, float] = {}
        for part in parts:
            key, _, value = part.partition("=")
            key = key.strip()
            if key not in robot.joint_names:
                raise VsaPinError(f"{flag}: unknown joint '{key}'; joints are: {', '.join(robot.joint_names)}")
            pairs[key] = _number(value, flag, text)
        return robot.vector(pairs, name, fill=default)
    values = [_number(p, flag, text) for p in parts]
    if not values:
        raise VsaPinError(f"{flag}: expected numbers, 'x' or 'joint=x,...' (got {text!r})")
    return robot.vector(values[0] if len(values) == 1 else values, name)


def _number(value: str, flag: str, text: str) -> float:
    """A finite number from the command line, or an error naming the option."""
    try:
        x = float(value)
    except ValueError:
        raise VsaPinError(f"{flag}: expected numbers, 'x' or 'joint=x,...' (got {text!r})") from None
    if not math.isfinite(x):
        raise VsaPinError(f"{flag}: values must be finite numbers (got {value.strip()!r} in {text!r})")
    return x


def _impulse(robot: VSARobot, text: str) -> Any:
    from .simulation.events import Impulse

    try:
        joint, t0, t1, torque = text.rsplit(":", 3)
        values = [float(t0), float(t1), float(torque)]
    except ValueError:
        raise VsaPinError(f"--impulse: expected JOINT:T0:T1:TORQUE, e.g. panda_joint2:1.0:1.05:10 (got {text!r})") from None
    if not all(math.isfinite(v) for v in values):
        raise VsaPinError(f"--impulse: T0, T1 and TORQUE must be finite numbers (got {text!r})")
    if joint not in robot.joint_names:
        raise VsaPinError(f"--impulse: unknown joint '{joint}'; joints are: {', '.join(robot.joint_names)}")
    return Impulse(values[0], values[1], values[2], joint)


def _pair(text: str, option: str, example: str) -> tuple[str, str]:
    """KEY:VALUE of a repeatable option, or an error naming the option and its form."""
    key, sep, value = text.rpartition(":")
    if not sep or not key.strip() or not value.strip():
        raise VsaPinError(f"{option}: expected {example.split(' ')[0]}, e.g. {example.split(' ')[1]} (got {text!r})")
    return key.strip(), value.strip()


def _perturbed(args: argparse.Namespace, robot: VSARobot) -> VSARobot:
    """The plant's robot: the spec with the model error asked for (the controller keeps the spec)."""
    from .model.perturbation import Payload

    changes: dict[str, Any] = {}
    if args.mass_scale is not None:
        changes["mass_scale"] = _mass_scale(args.mass_scale)
    if args.stiffness_scale is not None:
        changes["stiffness_scale"] = _vector(robot, args.stiffness_scale, "stiffness_scale", 1.0)
    truth = robot.perturbed(**changes) if changes else robot
    for text in args.payload or []:
        frame, mass = _pair(text, "--payload", "FRAME:MASS panda_link7:1.0")
        truth = truth.perturbed(payload=Payload(frame, _number(mass, "--payload", text)))
    return truth


def _mass_scale(text: str) -> float | dict[str, float]:
    """--mass-scale: one factor for every link, or 'link=s,link=s'."""
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if parts and all("=" in p for p in parts):
        return {k.strip(): _number(v, "--mass-scale", text) for k, _, v in (p.partition("=") for p in parts)}
    if len(parts) != 1:
        raise VsaPinError(f"--mass-scale: expected one factor or 'link=s,...' (got {text!r})")
    return _number(parts[0], "--mass-scale", text)


def _sensor_value(robot: VSARobot, text: str, signal: str, option: str) -> Any:
    """A sensor's value: a number, 'a,b,c', 'joint=x,...', or 'NNbit' (a full turn over 2^NN counts, 2π/2^NN)."""
    bits = text.lower().removesuffix("s").removesuffix("bit")
    if bits != text.lower() and bits.strip().isdigit():
        if signal not in ("q", "theta") or not 1 <= int(bits) <= 64:
            raise VsaPinError(f"{option} {signal}:{text}: NNbit is an encoder's count per turn, 1 to 64 bits, for q or theta")
        return 2.0 * math.pi / 2 ** int(bits)
    return _vector(robot, text, signal, 0.0, option=option)


def _sensors(args: argparse.Namespace, robot: VSARobot) -> Any:
    """The Sensors of --noise, --resolution, --delay, --velocity and --seed (None: ideal)."""
    from .simulation.sensors import SIGNALS, Sensors

    tables: dict[str, dict[str, Any]] = {"noise": {}, "resolution": {}}
    for option, what, example in (("--noise", "noise", "SIGNAL:STD q:1e-4"), ("--resolution", "resolution", "SIGNAL:STEP theta:17bit")):
        for text in getattr(args, what) or []:
            signal, value = _pair(text, option, example)
            if signal not in SIGNALS:
                raise VsaPinError(f"{option}: unknown signal '{signal}'; signals are: {', '.join(SIGNALS)}")
            tables[what][signal] = _sensor_value(robot, value, signal, option)
    sensors = Sensors(
        noise=tables["noise"] or None, resolution=tables["resolution"] or None, delay=args.delay,
        velocity=args.velocity, seed=args.seed,
    )
    return None if sensors.ideal else sensors


def _metrics_lines(log: SimLog) -> list[str]:
    """The run's metrics summary (vsa_pin.metrics.summary), as printed."""
    from .studies.metrics import objects_touched, summary

    m = summary(log)
    touched = objects_touched(log)
    energy = {True: "yes", False: "NO", None: "n/a (no energy function)"}[m["energy_decreasing"]]
    settling = "never" if math.isnan(m["settling_time"]) else f"{m['settling_time']:.3g} s"
    return [
        f"metrics: verdict {m['verdict']}",
        f"  steady-state error {m['steady_state_error']:.3g} rad (max |q - q_d| over the last 10 %); rms {m['rms_error']:.3g} rad",
        f"  overshoot {m['overshoot']:.3g} rad; settling time {settling} after the last input",
        f"  peak deflection {100 * m['peak_deflection_ratio']:.1f} % of max_deflection; "
        f"motors at a drive limit {100 * m['saturation_fraction']:.1f} % of cycles; energy decreasing: {energy}",
    ] + ([f"  peak contact force {m['peak_contact_force']:.3g} N ("
          + (", ".join(f"{name} {f:.3g} N" for name, f in touched.items()) or "nothing touched") + ")"]
         if log.meta.get("contact_objects") else [])


def _viewer(robot: VSARobot, no_view: bool) -> Any:
    if no_view:
        return None
    from .view.viewer import Viewer

    return Viewer.try_start(robot)


def _run(
    args: argparse.Namespace, robot: VSARobot, controller: Any, q0: Any, events: list[Any], duration: float, sensors: Any = None
) -> SimLog:
    from .dynamics.plant import Plant
    from .simulation.loop import simulate

    plant = Plant(robot, 1.0 / args.control_rate, on_deflection="record")
    plant.reset(q0)
    viewer = _viewer(robot, args.no_view)
    if viewer is not None and sys.stdin.isatty():  # a person at a terminal: time to open the page
        viewer.display(q0)
        print(f"open {viewer.url} in a browser; starting in 5 s", file=sys.stderr)
        time.sleep(5.0)
    try:
        log = simulate(
            plant, controller, duration, args.control_rate, events, viewer=viewer, realtime=getattr(args, "realtime", False),
            sensors=sensors, **({"log_rate": args.log_rate} if getattr(args, "log_rate", None) else {}),
        )
        if viewer is not None:
            viewer.flush()
    finally:
        if viewer is not None and not getattr(args, "keep_view", False):
            viewer.close()
    return log


OUTPUT_SUFFIXES = {"--out": (".npz",), "--html": (".html", ".htm")}
"""File types each output option writes (``--plot``: what matplotlib can save)."""


def _plot_suffixes() -> tuple[str, ...]:
    from .view.plotting import plot_formats

    return tuple(f".{k}" for k in plot_formats())


def _output_path(option: str, path: Path | None, force: bool) -> Path | None:
    """The file an output option will write, checked before anything runs.

    The folder must exist, the suffix must be one the option writes (``--out run`` writes
    ``run.npz``), a folder is refused, and an existing file unless ``force``.
    """
    if path is None:
        return None
    suffixes = OUTPUT_SUFFIXES.get(option) or _plot_suffixes()
    if path.is_dir():
        raise VsaPinError(f"{option} {path}: is a folder; give a file name ending in {suffixes[0]}")
    if option == "--out" and path.suffix == "":
        path = path.with_name(path.name + ".npz")
    if path.suffix.lower() not in suffixes:
        raise VsaPinError(f"{option} {path}: unsupported file type '{path.suffix}'; {option} writes: {', '.join(suffixes)}")
    if not path.parent.exists():
        raise VsaPinError(f"{option} {path}: the folder {path.parent} does not exist")
    if path.exists() and not force:
        raise VsaPinError(f"{option} {path}: exists; not overwritten (use --force)")
    return path


def _outputs(log: SimLog, robot: VSARobot, npz: Path | None, png: Path | None, html: Path | None) -> int:
    """Write what was asked, each on its own; 1 when one of them could not be written (said on stderr), else 0."""
    status = 0
    jobs = (
        ("log:   ", npz, lambda p: log.save(p), ""),
        ("plot:  ", png, lambda p: log.plot(p), ""),
        ("replay:", html, lambda p: log.to_html(p, robot), " (opens offline in a browser)"),
    )
    for label, target, write, note in jobs:
        if target is None:
            continue
        try:
            written = write(target)
            print(f"{label} {written if isinstance(written, Path) else target}{note}")
        except (VsaPinError, OSError, ValueError) as e:
            print(f"{label.rstrip(':').strip()}: {target} not written: {e}", file=sys.stderr)
            status = 1
    return status


def _backend_line(robot: VSARobot) -> str:
    """Which backend runs, and why not the compiled kernel where it is not."""
    if robot.native_reason:
        return f"{robot.backend} ({robot.native_reason})"
    return f"{robot.backend} (compiled kernel)"


# ---------------------------------------------------------------------- commands
def cmd_demo(args: argparse.Namespace) -> int:
    """`vsa-pin demo`: the link-side controller on a shipped arm, live view, plot, replay, summary."""
    from . import controllers as C
    from .dynamics.robot import load_robot
    from .simulation.events import GainChange, Impulse

    out = Path(args.out)
    spec = _spec_path(args.arm)
    png, html = out / f"{spec.stem}.png", out / f"{spec.stem}.html"
    if out.exists() and not out.is_dir():
        raise VsaPinError(f"--out {out}: exists and is not a folder; the demo writes {png.name} and {html.name} into a folder")
    robot = load_robot(spec)
    q_des = robot.default_pose()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise VsaPinError(f"--out {out}: cannot create the folder ({e.strerror or e})") from None
    if not os.access(out, os.W_OK):
        raise VsaPinError(f"--out {out}: the folder is not writable")
    rep = robot.check_conditions()
    print(f"{robot.spec.name or args.arm}: {robot.nq} elastic joints; conditions (7), (8) {'hold' if rep.ok else 'FAIL'}")
    print(f"backend: {_backend_line(robot)}")
    ctrl = C.LinkSideController(robot, kp=200.0, kd=5.0, q_des=q_des)
    d = args.duration
    push = np.where(np.arange(robot.nq) % 2, -1.0, 1.0) * np.maximum(2.0, 0.1 * np.abs(robot.gravity(q_des)).max())
    events = [GainChange(0.5 * d, kp=20.0), Impulse(0.2 * d, 0.2 * d + 0.05, push), Impulse(0.7 * d, 0.7 * d + 0.05, -push)]
    print(f"link-side controller (66): K_P = 200 N m/rad, then 20 at t = {0.5 * d:g} s; pushes at {0.2 * d:g} s and {0.7 * d:g} s")
    args.realtime = args.realtime or not (args.no_view or args.fast)  # a person is watching: real speed
    log = _run(args, robot, ctrl, q_des, events, d)
    status = _outputs(log, robot, None, png, None if args.no_html else html)
    steps = np.array(_control_step_us(robot, ctrl, log))
    print(
        f"summary: final |q - q_d| = {log.final_error():.2e} rad; last q̄: residual "
        f"{ctrl.last.residual if ctrl.last else float('nan'):.1e} N m after "
        f"{ctrl.last.iterations if ctrl.last else 0} Newton iteration(s); "
        f"control step {np.median(steps):.1f} µs (median); simulated {_simulated(log)} in {log.meta['wall_time']:.1f} s"
    )
    return _stopped_code(log, status)


def _control_step_us(robot: VSARobot, ctrl: Any, log: SimLog) -> list[float]:
    """µs of the controller on the last 200 logged states (re-run, warm-started along them)."""
    from .dynamics.plant import State

    ctrl.reset()
    out = []
    for i in range(max(0, len(log.t) - 200), len(log.t)):
        s = State(float(log.t[i]), log.q[i], log.dq[i], log.theta[i], log.dtheta[i])
        t0 = time.perf_counter()
        ctrl.compute(s)
        out.append((time.perf_counter() - t0) * 1e6)
    return out[1:] or [float("nan")]


def cmd_simulate(args: argparse.Namespace) -> int:
    """`vsa-pin simulate`: one controller on a spec, with pushes; writes the requested files."""
    from . import controllers as C
    from .dynamics.robot import load_robot

    robot = load_robot(_spec_path(args.spec))
    reference = None
    if args.trajectory is not None:
        from .controllers.trajectory import Trajectory

        if args.q_des is not None:
            raise VsaPinError("--trajectory and --q-des both give the target; give one")
        reference = Trajectory.load(args.trajectory, robot.joint_names)
        q_des = reference
        q_start = reference.position(0.0)
    else:
        q_des = q_start = _vector(robot, args.q_des, "q_des", robot.default_pose())
    q0 = _vector(robot, args.q0, "q0", q_start)
    duration = args.duration
    if duration is None:  # the trajectory and a second to settle, else 2 s
        duration = float(reference.times[-1]) + 1.0 if reference is not None else 2.0
    plant_robot = _perturbed(args, robot)
    sensors = _sensors(args, robot)
    kp = _vector(robot, args.kp, "kp", np.full(robot.nq, 50.0))
    kd = _vector(robot, args.kd, "kd", np.full(robot.nq, 2.0))
    cls = C.BY_NAME[args.controller]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", C.GainBelowBoundWarning)
        ctrl: Any = cls(robot, kp=kp, kd=kd, q_des=q_des)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if args.torque_feedback is not None:
        b_theta = _vector(robot, args.torque_feedback, "motor_inertia_scaled", None, option="--torque-feedback")
        try:
            ctrl = C.TorqueFeedback(ctrl, b_theta)
        except VsaPinError as error:  # name the option the user typed
            raise VsaPinError(f"--torque-feedback: {error}") from None
    events = [_impulse(robot, text) for text in args.impulse or []]
    outputs = [_output_path(o, p, args.force) for o, p in (("--out", args.out), ("--plot", args.plot), ("--html", args.html))]
    if plant_robot is not robot:
        print(f"model error: the plant is {', '.join(p.describe() for p in plant_robot.perturbations)}; the controller "
              "uses the spec as written")
    if sensors is not None:
        print(f"sensors: {sensors}")
    if reference is not None and reference.times[-1] > duration:
        print(f"warning: the trajectory ends at {reference.times[-1]:g} s, after the run (--duration {duration:g} s)", file=sys.stderr)
    log = _run(args, plant_robot, ctrl, q0, events, duration, sensors)
    print(
        f"{args.controller} {getattr(ctrl, 'equation', '')}: simulated {_simulated(log)} at {args.control_rate:g} Hz "
        f"in {log.meta['wall_time']:.1f} s ({_backend_line(robot)}); final |q - q_d| = {log.final_error():.2e} rad"
    )
    if len(log.t) == 1:
        print(
            f"warning: --duration {duration:g} s is shorter than one control period "
            f"({1.0 / args.control_rate:.3g} s): no cycle ran", file=sys.stderr,
        )
    else:
        for line in _metrics_lines(log):
            print(line)
    for e in log.meta["plant_events"][:5]:
        print(f"event: {e}")
    return _stopped_code(log, _outputs(log, robot, *outputs))


def _simulated(log: SimLog) -> str:
    """The time the log covers, as printed in summaries."""
    return f"{float(log.t[-1] - log.t[0]):.4g} s"


def _stopped_code(log: SimLog, status: int) -> int:
    """130 for a run ended by Ctrl-C (its partial outputs written), else ``status``."""
    if log.meta.get("stopped") == "interrupted":
        print(f"vsa-pin: interrupted at t = {float(log.t[-1]):.4g} s; wrote what was asked from the partial log", file=sys.stderr)
        return 130
    return status


def _sweep_value(text: str) -> Any:
    """A parameter value from the command line: a whole number where it reads as one (``3``), a number
    where it reads as one (``2.5``, ``1e3``), else the text."""
    text = text.strip()
    if re.fullmatch(r"[-+]?\d+", text):
        return int(text)
    try:
        value = float(text)
    except ValueError:
        return text
    if not math.isfinite(value):
        raise VsaPinError(f"sweep values must be finite (got {text!r})")
    return value


def _sweep_param(text: str) -> tuple[str, list[Any]]:
    """--param NAME=START:STOP:COUNT (an inclusive linear range; whole numbers where the ends and every
    step are) or NAME=a,b,c."""
    name, eq, values = text.partition("=")
    name, values = name.strip(), values.strip()
    if not eq or not name or not values:
        raise VsaPinError(f"--param: expected NAME=START:STOP:COUNT or NAME=a,b,c, e.g. kp=5:200:12 (got {text!r})")
    if ":" in values and values.count(":") != 2:
        raise VsaPinError(f"--param {name}: a range is START:STOP:COUNT, e.g. kp=5:200:12 (got {values!r})")
    if values.count(":") == 2:
        start, stop, count = values.split(":")
        try:
            lo, hi, k = float(start), float(stop), int(count)
        except ValueError:
            raise VsaPinError(f"--param {name}: START:STOP:COUNT needs two numbers and a whole count (got {values!r})") from None
        if k < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
            raise VsaPinError(f"--param {name}: COUNT must be ≥ 1 and the ends finite (got {values!r})")
        points = [float(v) for v in np.linspace(lo, hi, k)]
        if all(isinstance(_sweep_value(end), int) for end in (start, stop)) and all(v == round(v) for v in points):
            return name, [int(round(v)) for v in points]
        return name, points
    return name, [_sweep_value(v) for v in values.split(",") if v.strip()]


_SWEEP_OPTIONS = {"resume": "--resume", "overwrite": "--force"}
"""How the sweep's messages name its options on the command line."""


def cmd_sweep(args: argparse.Namespace) -> int:
    """`vsa-pin sweep`: one scenario over a grid of parameters, on every core or a Dask scheduler; a table and a map."""
    from .studies.scenario import Scenario
    from .studies.sweeps import _check_out, sweep

    fixed: dict[str, Any] = {}
    for text in args.set or []:
        name, eq, value = text.partition("=")
        name = name.strip()
        if not eq or not name:
            raise VsaPinError(f"--set: expected NAME=VALUE, e.g. perturbation.payload_frame=panda_link8 (got {text!r})")
        if name in fixed:
            raise VsaPinError(f"--set {name} is given twice; give it once")
        fixed[name] = [_sweep_value(v) for v in value.split(",")] if "," in value else _sweep_value(value)
    params: dict[str, list[Any]] = {}
    for text in args.param or []:
        name, values = _sweep_param(text)
        if name in params:
            raise VsaPinError(f"--param {name} is given twice; give all its values in one: --param {name}=a,b,c or {name}=START:STOP:COUNT")
        if name in fixed:
            raise VsaPinError(f"{name} is both swept (--param) and fixed (--set); give one")
        params[name] = values
    if not params:
        raise VsaPinError("vsa-pin sweep needs at least one --param NAME=START:STOP:COUNT")
    spec = str(_spec_path(args.spec))
    base = Scenario(spec, args.controller, kd=args.kd, duration=args.duration, control_rate=args.control_rate,
                    log_rate=args.log_rate)
    if args.torque_feedback is not None:
        fixed.setdefault("torque_feedback", args.torque_feedback)
    scenario = base.replace(**fixed)
    out = args.out
    if out is not None and out.suffix.lower() not in (".parquet", ".csv"):
        raise VsaPinError(f"--out {out}: unsupported file type '{out.suffix}'; --out writes: .parquet, .csv")
    if out is not None and not out.parent.is_dir():
        raise VsaPinError(f"--out {out}: the folder {out.parent} does not exist")
    if args.resume and out is None:
        raise VsaPinError("--resume finishes the sweep of --out: give --out")
    if out is not None:
        _check_out(out, args.resume, args.force, _SWEEP_OPTIONS)  # before any run: a table or unfinished journal there
    plot = _output_path("--plot", args.plot, args.force or args.resume)
    if plot is not None:
        numeric = ("steady_state_error", "rms_error", "overshoot", "settling_time", "peak_deflection_ratio", "saturation_fraction",
                   "peak_contact_force", "wall_time")
        if args.value not in numeric:
            raise VsaPinError(f"--value {args.value}: not a number to map; choices are: {', '.join(numeric)}")
        if len(params) < 2:
            raise VsaPinError("--plot maps a metric over two parameters: give two --param")
    executor = args.scheduler
    runs = int(np.prod([len(v) for v in params.values()]))
    where = f"the Dask scheduler {executor}" if executor else f"{args.workers or os.cpu_count()} local process(es)"
    name = scenario.controller if isinstance(scenario.controller, str) else getattr(scenario.controller, "__name__", "a controller")
    print(f"sweep: {runs} runs of {name} on {args.spec} ({scenario.duration:g} s each) on {where}")
    try:
        df = sweep(scenario, params, executor=executor, out=out, resume=args.resume, overwrite=args.force,
                   workers=args.workers, progress=None, option_names=_SWEEP_OPTIONS)
    except KeyboardInterrupt as e:  # its message: the rows kept, and how to resume
        print(f"vsa-pin: {e or 'sweep interrupted'}", file=sys.stderr)
        return 130
    counts = df["status"].value_counts().to_dict()
    verdicts = df["verdict"].fillna("n/a").value_counts().to_dict() if "verdict" in df else {}
    print("status: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    if verdicts:
        print("verdict: " + ", ".join(f"{k} {v}" for k, v in sorted(verdicts.items())))
    print(f"wall time per run: median {df['wall_time'].median():.3g} s")
    failed = df[df["status"].isin(["error", "lost"])]
    for message, count in failed["error"].value_counts().head(3).items():
        print(f"error ({count} run{'s' if count > 1 else ''}): {message}", file=sys.stderr)
    if out is not None:
        print(f"table: {out}")
    if plot is not None:
        from .view.plotting import sweep_map

        x, y = list(params)[:2]
        sweep_map(df, x, y, args.value, plot, title=f"{name}: {args.value} (✕: failed, ○: not settled)")
        print(f"map:   {plot}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """`vsa-pin check`: the condition report; exit status 0 only when (7) and (8) hold."""
    from .dynamics.conditions import check_samples
    from .dynamics.robot import load_robot

    check_samples(args.samples)
    robot = load_robot(_spec_path(args.spec))
    q_des = _vector(robot, args.q_des, "--q-des", robot.default_pose(), option="--q-des")
    print(f"{args.spec}: {robot.nq} elastic joints ({', '.join(robot.joint_names)})")
    for name, lo, hi in zip(robot.joint_names, robot.lower_limit, robot.upper_limit):
        if hi <= lo:
            print(
                f"warning: joint '{name}': its URDF range [{lo:g}, {hi:g}] has no width; "
                "the conditions were checked at that one position only", file=sys.stderr,
            )
    rep = robot.check_conditions(samples=args.samples)
    print(rep.format(local_bound=(q_des, _gain_bound_at(robot, q_des))))
    return 0 if rep.ok else 1


def _gain_bound_at(robot: VSARobot, q_des: Any) -> float | str:
    """``MotorPDController.minimum_gain()`` at ``q_des`` [N m/rad], or why (65) has no bound there."""
    from . import controllers as C

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", C.GainBelowBoundWarning)
            return C.MotorPDController(robot, 1.0, 1.0, q_des).minimum_gain()
    except VsaPinError as e:
        return f"none ({e})"


def cmd_init(args: argparse.Namespace) -> int:
    """`vsa-pin init`: a commented starting spec, to stdout or a new file."""
    from .model.spec_template import spec_text

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        text = spec_text(args.urdf, spring=args.spring, stiffness=args.stiffness, output=args.output)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    if out.exists() and not args.force:
        raise VsaPinError(f"{out}: exists; not overwritten (use --force, or print to stdout)")
    if not out.parent.is_dir():
        raise VsaPinError(f"{out}: the folder {out.parent} does not exist")
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------- parser
def _positive(unit: str) -> Any:
    """An argparse type: a finite number > 0 in ``unit``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number of {unit} (got {text!r})") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0 {unit} (got {text!r})")
        return value

    return parse


def _cycles(text: str) -> int:
    """An argparse type: a whole number of control cycles ≥ 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of control cycles ≥ 0 (got {text!r})") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number of control cycles ≥ 0 (got {text!r})")
    return value


def _common_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--control-rate", type=_positive("Hz"), default=3330.0, metavar="HZ", help="controller rate [Hz] (default 3330, the paper's)")
    p.add_argument("--no-view", action="store_true", help="no live view in the browser (headless)")
    p.add_argument("--realtime", action="store_true", help="pace the simulation to the wall clock (for watching)")
    p.add_argument("--keep-view", action="store_true", help="keep the view's server running until Ctrl-C at the end (the default at a terminal)")


class _Parser(argparse.ArgumentParser):
    """argparse, with a wrong command line reported in one line (and exit status 2), not the usage text."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    ap = _Parser(
        prog="vsa-pin",
        description="Robot arms with variable stiffness actuators: model, q̄, simulation, energy-shaping control. SI units: rad, N m, N m/rad, s.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("demo", help="the main job: a shipped arm under the link-side controller, live view, plot, replay",
                       description="Run the link-side controller (66) on a shipped arm through a gain switch (K_P 200 -> 20 N m/rad) and two pushes; open the live view, write a PNG plot and an offline HTML replay.")
    p.add_argument("arm", nargs="?", default="panda", help="shipped arm (a spec in robots/, default panda) or a spec file")
    p.add_argument("--duration", type=_positive("s"), default=4.0, metavar="S", help="simulated time [s] (default 4)")
    p.add_argument("--out", default="vsa-pin-demo", metavar="DIR",
                   help="folder for ARM.png and ARM.html, named by the arm (or the spec file's stem); a rerun of the same arm "
                        "replaces its own two files, another arm's are kept (default ./vsa-pin-demo)")
    p.add_argument("--no-html", action="store_true", help="do not write the HTML replay")
    _common_run_options(p)
    p.add_argument("--fast", action="store_true", help="with the live view, run as fast as possible instead of at wall-clock speed")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("simulate", help="simulate a controller on a spec",
                       description="Simulate one of the paper's controllers on a VSA spec. Vectors are 'x' (every joint), 'a,b,c' (one per joint) or 'joint=x,...'.")
    p.add_argument("spec", help="spec file (YAML) or shipped arm name")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="link-side", help="(65) motor-pd, (66) link-side, (67) link-pd")
    p.add_argument("--kp", metavar="NM_PER_RAD", help="K_P [N m/rad] (default 50)")
    p.add_argument("--kd", metavar="NMS_PER_RAD", help="K_D on the motor velocity [N m s/rad] (default 2)")
    p.add_argument("--q-des", metavar="RAD", help="desired link position q_d [rad] (default: a pose inside the limits)")
    p.add_argument("--q0", metavar="RAD", help="initial link position [rad] (default q_d), the motors holding it")
    p.add_argument("--duration", type=_positive("s"), metavar="S", help="simulated time [s] (default 2, or the trajectory's end + 1)")
    p.add_argument("--trajectory", type=Path, metavar="FILE", help="follow a reference through waypoints (CSV: t, one column per joint, optional header; YAML: times, positions)")
    p.add_argument("--torque-feedback", metavar="B_THETA", help="wrap in the torque loop (56) scaling the motor inertia to B_THETA [kg m^2]")
    p.add_argument("--impulse", action="append", metavar="JOINT:T0:T1:TORQUE", help="push joint JOINT with TORQUE [N m] from T0 to T1 [s]; repeatable")
    g = p.add_argument_group("model error (the plant differs, the controller uses the spec)")
    g.add_argument("--payload", action="append", metavar="FRAME:MASS", help="a point mass [kg] fixed at a frame; repeatable")
    g.add_argument("--mass-scale", metavar="S", help="link masses and inertias x S: one factor, or 'link=s,...'")
    g.add_argument("--stiffness-scale", metavar="S", help="spring torques x S: 'x', 'a,b,c' or 'joint=x,...'")
    g = p.add_argument_group("sensors (what the controller reads)")
    g.add_argument("--noise", action="append", metavar="SIGNAL:STD", help="white noise on q, dq, theta, dtheta or tau [rad, rad/s, N m]; repeatable")
    g.add_argument("--resolution", action="append", metavar="SIGNAL:STEP", help="quantisation step, or NNbit for 2*pi/2^NN (theta:17bit); repeatable")
    g.add_argument("--delay", type=_cycles, default=0, metavar="CYCLES", help="whole control cycles between sampling and reading (default 0)")
    g.add_argument("--velocity", choices=["exact", "difference"], default="exact", help="velocities as measured, or filtered differences of the read positions")
    g.add_argument("--seed", type=int, metavar="N", help="seed of the sensor noise (default: a fresh draw each run)")
    p.add_argument("--out", type=Path, metavar="RUN.npz", help="write the log (.npz: t, q, dq, theta, dtheta, u, tau_m, tau, qbar, ...)")
    p.add_argument("--plot", type=Path, metavar="RUN.png", help="write a plot")
    p.add_argument("--html", type=Path, metavar="RUN.html", help="write an offline HTML replay")
    p.add_argument("--log-rate", type=_positive("Hz"), metavar="HZ", help="log rate [Hz] (default 500; the control rate logs every cycle)")
    p.add_argument("--force", action="store_true", help="overwrite existing --out, --plot, --html files")
    _common_run_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("sweep", help="run a scenario over a grid of parameters (every core or a Dask scheduler): a table and a map",
                       description="Run one controller on a spec over a grid of parameters: a process per core, or a Dask scheduler. "
                                   "Each run is a row (parameters, seed, metrics, status); with --out every finished row is journaled "
                                   "at once, so a killed sweep keeps its rows and --resume runs only the missing ones.")
    p.add_argument("spec", help="spec file (YAML) or shipped arm name")
    p.add_argument("--controller", choices=sorted(CONTROLLERS), default="link-side", help="(65) motor-pd, (66) link-side, (67) link-pd")
    p.add_argument("--param", action="append", metavar="NAME=START:STOP:COUNT", help="a swept parameter: an inclusive linear range, or NAME=a,b,c; repeatable (every combination runs)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="a fixed parameter, e.g. perturbation.payload_frame=panda_link8 or q_des=2.0,-0.5 (a vector); repeatable")
    p.add_argument("--kd", type=float, default=2.0, metavar="NMS_PER_RAD", help="K_D [N m s/rad] (default 2)")
    p.add_argument("--torque-feedback", type=_positive("kg m^2"), metavar="B_THETA", help="wrap in the torque loop (56) with motor inertia B_THETA [kg m^2]")
    p.add_argument("--duration", type=_positive("s"), default=2.0, metavar="S", help="simulated time of each run [s] (default 2)")
    p.add_argument("--control-rate", type=_positive("Hz"), default=3330.0, metavar="HZ", help="controller rate [Hz] (default 3330)")
    p.add_argument("--log-rate", type=_positive("Hz"), metavar="HZ", help="log rate of each run [Hz] (default 500)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help="local processes (default: every core)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler (pip install 'vsa-pin[dask]')")
    p.add_argument("--out", type=Path, metavar="SWEEP.parquet", help="the table (.parquet or .csv), journaled as it runs")
    p.add_argument("--plot", type=Path, metavar="MAP.png", help="a heat map of --value over the first two --param")
    p.add_argument("--value", default="steady_state_error", help="the metric of the map (default steady_state_error)")
    p.add_argument("--resume", action="store_true", help="finish the sweep of --out: run only the rows missing from its journal")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out (and its journal) and --plot")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("check", help="validate a spec and report conditions (7), (8) and the gain bounds of footnote 6",
                       description="Validate a spec and print the condition report (stiffness in N m/rad) with both gain bounds "
                                   "of the motor PD (65): the global, conservative one of footnote 6 over the whole range, and "
                                   "the one at q_d (MotorPDController.minimum_gain()). Exit status 0 only when the conditions hold.")
    p.add_argument("spec", help="spec file (YAML) or shipped arm name")
    p.add_argument("--samples", type=int, default=400, help="configurations sampled over the joint range (default 400, at least 32)")
    p.add_argument("--q-des", metavar="RAD", help="the target q_d [rad] of the motor PD (65)'s gain bound at q_d "
                   "(default: the pose `simulate` targets); 'x', 'a,b,c' or 'joint=x,...'")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("init", help="write a commented starting spec for a URDF",
                       description="Write a commented starting spec for any URDF (joints, limits and effort read with yourdfpy) to stdout or --output.")
    p.add_argument("urdf", help="URDF file, or example-robot-data:NAME")
    p.add_argument("--spring", choices=["linear", "progressive"], default="linear", help="spring type for every joint (default linear)")
    p.add_argument("--stiffness", type=_positive("N m/rad"), metavar="NM_PER_RAD", help="stiffness [N m/rad] (default: effort / 0.1 rad per joint)")
    p.add_argument("-o", "--output", metavar="SPEC.yaml", help="write here instead of stdout (never overwrites without --force)")
    p.add_argument("--force", action="store_true", help="overwrite --output")
    p.set_defaults(func=cmd_init)
    return ap


def _show_warning(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
    """A warning as one line on stderr, without the source line Python shows."""
    print(f"vsa-pin: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vsa-pin``."""
    args = build_parser().parse_args(argv)
    from .exceptions import PurePythonWarning

    warnings.simplefilter("ignore", PurePythonWarning)  # the commands print the backend and its reason themselves
    warnings.showwarning = _show_warning
    if hasattr(args, "keep_view") and not args.no_view and sys.stdin.isatty():
        args.keep_view = True  # at a terminal the view stays until Ctrl-C; scripts and CI end at once
    try:
        code = args.func(args)
        if getattr(args, "keep_view", False) and not getattr(args, "no_view", True):
            print("view kept open; Ctrl-C to stop", file=sys.stderr)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
        return code
    except VsaPinError as e:
        print(f"vsa-pin: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vsa-pin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `vsa-pin check ... | head`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
