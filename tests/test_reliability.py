"""Nothing lost, nothing silently wrong: each defect found by trying to break vsa_pin, as a test."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .helpers import DATA, ROBOTS, open_terminal, read_terminal
from .test_cli import cli, vsa_pin_cmd  # cli: `vsa-pin ARGS` in this process (a fixture)

Q = np.array([0.8, 0.6])


def _arm2_plant():  # type: ignore[no-untyped-def]
    robot = vsa_pin.load_robot("vsa_arm2")
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset(Q)
    return robot, plant


# ---------------------------------------------------------------- the command line
@pytest.mark.parametrize("samples", ["0", "-3", "5"])
def test_check_refuses_too_few_samples(samples, cli):
    """`check --samples 0` (or -3, 5) is refused in one line: too few samples support no verdict."""
    p = cli("check", "vsa_arm2", "--samples", samples)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert f"samples must be a whole number of at least 32 configurations (got {samples})" in p.stderr


@pytest.mark.parametrize(("args", "message"), [
    (("simulate", "vsa_arm2", "--control-rate", "0"), "argument --control-rate: must be a finite number > 0 Hz (got '0')"),
    (("init", str(ROBOTS / "vsa_arm2.urdf"), "--stiffness", "-5"), "argument --stiffness: must be a finite number > 0 N m/rad (got '-5')"),
    (("init", str(ROBOTS / "vsa_arm2.urdf"), "--stiffness", "nan"), "argument --stiffness: must be a finite number > 0 N m/rad (got 'nan')"),
    (("simulate", "vsa_arm2", "--q-des", "shoulder=0.1,bogus=2", "--no-view"), "--q-des: unknown joint 'bogus'; joints are: shoulder, elbow"),
    (("simulate", "vsa_arm2", "--impulse", "shoulder:0.1:0.2:nan", "--no-view"), "--impulse: T0, T1 and TORQUE must be finite numbers (got 'shoulder:0.1:0.2:nan')"),
    (("simulate", "vsa_arm2", "--torque-feedback", "x", "--no-view"), "--torque-feedback: expected numbers, 'x' or 'joint=x,...' (got 'x')"),
])
def test_bad_options_say_what_is_wrong(args, message, cli):
    """Bad option values end in one line naming the option, the joint and the rule, never a traceback."""
    p = cli(*args)
    assert p.returncode in (1, 2) and "Traceback" not in p.stderr
    assert message in p.stderr


def test_init_into_a_missing_folder(tmp_path, cli):
    """`init -o nodir/x.yaml` says the folder does not exist."""
    p = cli("init", str(ROBOTS / "vsa_arm2.urdf"), "-o", str(tmp_path / "nodir" / "x.yaml"))
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert f"the folder {tmp_path / 'nodir'} does not exist" in p.stderr


def test_demo_into_an_existing_file(tmp_path, cli):
    """`demo --out FILE` (a file, not a folder) is refused before anything runs; the file is untouched."""
    target = tmp_path / "notes.txt"
    target.write_text("mine")
    p = cli("demo", "--no-view", "--out", str(target))
    assert p.returncode == 1 and "Traceback" not in p.stderr and "exists and is not a folder" in p.stderr
    assert target.read_text() == "mine"


def test_check_into_a_closed_pipe():
    """`vsa-pin check … | head -1` ends quietly: no BrokenPipeError."""
    proc = subprocess.Popen([*vsa_pin_cmd(), "check", "vsa_arm2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=600)
    assert "BrokenPipeError" not in err and "Traceback" not in err


def test_malformed_urdf_shows_only_our_message():
    """A malformed URDF gives one line of ours, saying what is wrong, and nothing of urdfdom's on stderr."""
    spec = {"urdf": "broken.urdf"}
    message = "urdf 'broken.urdf': not well-formed XML: no element found at line 5, column 1"
    with pytest.raises(vsa_pin.UrdfError, match=re.escape(message)):
        vsa_pin.VSARobot.from_dict(spec, base_dir=DATA)
    code = f"import vsa_pin\ntry:\n    vsa_pin.VSARobot.from_dict({spec!r}, base_dir={str(DATA)!r})\nexcept vsa_pin.VsaPinError as e:\n    print(e)\n"
    import sys

    q = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert q.stderr == "" and q.stdout == message + "\n"


def test_short_duration_is_reported_as_what_ran(cli):
    """`--duration 1e-5` says no cycle ran, and reports 0 s simulated."""
    p = cli("simulate", "vsa_arm2", "--duration", "1e-5", "--no-view")
    assert p.returncode == 0, p.stderr
    assert "simulated 0 s" in p.stdout and "is shorter than one control period" in p.stderr


# ---------------------------------------------------------------- outputs
def test_outputs_checked_before_the_run(tmp_path, cli):
    """A bad plot suffix, an existing file or a folder as --out is refused before the run, and nothing is written."""
    (tmp_path / "old.npz").write_bytes(b"mine")
    for args, message in [
        (("--out", str(tmp_path / "a.npz"), "--plot", str(tmp_path / "bad.jpgx")), "--plot " + str(tmp_path / "bad.jpgx") + ": unsupported file type '.jpgx'; --plot writes: "),
        (("--out", str(tmp_path / "old.npz")), f"--out {tmp_path / 'old.npz'}: exists; not overwritten (use --force)"),
        (("--out", str(tmp_path)), f"--out {tmp_path}: is a folder; give a file name ending in .npz"),
    ]:
        p = cli("simulate", "vsa_arm2", "--duration", "0.01", "--no-view", *args)
        assert p.returncode == 1 and message in p.stderr and "simulated" not in p.stdout, (args, p.stderr)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["old.npz"] and (tmp_path / "old.npz").read_bytes() == b"mine"


def test_printed_paths_are_the_paths_written(tmp_path, cli):
    """`--out run` writes run.npz and prints it; --force replaces it; SimLog.save/load agree on the suffix."""
    p = cli("simulate", "vsa_arm2", "--duration", "0.01", "--no-view", "--out", str(tmp_path / "run"))
    assert p.returncode == 0 and f"log:    {tmp_path / 'run.npz'}" in p.stdout
    assert cli("simulate", "vsa_arm2", "--duration", "0.01", "--no-view", "--out", str(tmp_path / "run.npz")).returncode == 1
    assert cli("simulate", "vsa_arm2", "--duration", "0.01", "--no-view", "--force", "--out", str(tmp_path / "run.npz")).returncode == 0
    log = vsa_pin.SimLog.load(tmp_path / "run")
    assert log.save(tmp_path / "again") == tmp_path / "again.npz" and (tmp_path / "again.npz").is_file()


def test_one_failing_output_does_not_stop_the_others(tmp_path, monkeypatch, cli):
    """A replay that cannot be written still leaves the log and the plot, and the command exits 1."""
    p = cli("simulate", "vsa_arm2", "--duration", "0.01", "--no-view", "--out", str(tmp_path / "r.npz"),
            "--plot", str(tmp_path / "r.png"), "--html", str(tmp_path / "r.html"),
            )
    assert p.returncode == 0, p.stderr
    from vsa_pin.cli import _outputs

    robot, plant = _arm2_plant()
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, Q), 0.01, progress=False)
    monkeypatch.setattr(vsa_pin.SimLog, "to_html", lambda *a, **k: (_ for _ in ()).throw(vsa_pin.ViewerUnavailable("no server")))
    assert _outputs(log, robot, tmp_path / "b.npz", tmp_path / "b.png", tmp_path / "b.html") == 1
    assert (tmp_path / "b.npz").is_file() and (tmp_path / "b.png").is_file() and not (tmp_path / "b.html").exists()


# ---------------------------------------------------------------- events and runs
@pytest.mark.parametrize(("event", "message"), [
    (vsa_pin.GainChange(9.9, kp=-1.0), "GainChange(t=9.9, kp=-1.0, kd=None): kp must be positive semi-definite"),
    (vsa_pin.SigmaChange(5.0, [5.0, 5.0]), "SigmaChange(t=5.0, sigma=[5.0, 5.0]): "),
    (vsa_pin.TargetChange(12.0, [0.0, 0.0]), "TargetChange(t=12.0, q_des=[0.0, 0.0]): its time 12.0 s is not within the run [0, 10] s"),
    (vsa_pin.Impulse(1.0, 1.1, float("nan"), "shoulder"), "joint 'shoulder': torque: must be a finite number (got nan)"),
])
def test_events_are_checked_before_the_first_cycle(event, message):
    """A bad event in a 10 s run is refused at once, before any cycle, naming the event and the rule."""
    robot, plant = _arm2_plant()
    t0 = time.perf_counter()
    with pytest.raises(vsa_pin.VsaPinError, match=re_escape(message)):
        vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, Q), 10.0, 1000.0, [event], progress=False)
    assert plant.t == 0.0 and time.perf_counter() - t0 < 10.0  # the 10 s run (10^4 cycles) never started


def re_escape(text: str) -> str:
    """The text as a literal regular expression."""
    import re

    return re.escape(text)


def test_interrupt_keeps_the_partial_log():
    """KeyboardInterrupt mid-run ends it at that cycle: the log so far is returned, meta stopped = interrupted."""
    robot, plant = _arm2_plant()

    class Interrupting(C.MotorPDController):
        calls = 0

        def compute(self, state):  # type: ignore[no-untyped-def]
            Interrupting.calls += 1
            if Interrupting.calls == 51:
                raise KeyboardInterrupt
            return super().compute(state)

    log = vsa_pin.simulate(plant, Interrupting(robot, 3000.0, 30.0, Q), 1.0, 1000.0, progress=False, log_rate=None)
    assert log.meta["stopped"] == "interrupted" and len(log.t) == 50
    assert np.isfinite(log.H).all() and log.t[-1] == pytest.approx(0.049)


def test_ctrl_c_on_the_command_line_writes_what_was_asked(tmp_path):
    """SIGINT during `vsa-pin simulate --out --plot` writes the partial log and plot, then exits 130."""
    import os
    import re

    def cycles(text: str) -> int:  # the progress bar's count of control cycles done
        counts = re.findall(r"(\d+)/\d+ \[", text)
        return int(counts[-1]) if counts else 0

    master, terminal = open_terminal()  # stderr on a terminal: the run shows its progress bar, which tells how far it is
    proc = subprocess.Popen(
        [*vsa_pin_cmd(), "simulate", "vsa_arm2", "--duration", "600", "--no-view", "--realtime",
         "--out", str(tmp_path / "run.npz"), "--plot", str(tmp_path / "run.png")],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=terminal, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # a shell's background job ignores SIGINT
    )
    os.close(terminal)
    try:
        err = read_terminal(master, lambda text: cycles(text) >= 2000)  # 0.6 s simulated at 3330 Hz
        assert cycles(err) >= 2000, err
        proc.send_signal(signal.SIGINT)
        err += read_terminal(master, lambda text: False)
        out, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err
    log = vsa_pin.SimLog.load(tmp_path / "run.npz")
    assert log.meta["stopped"] == "interrupted" and 0.5 < log.t[-1] < 600
    assert (tmp_path / "run.png").is_file()


def test_all_passive_robot_simulates():
    """A robot whose joints are all passive (no spring, no motor) swings freely and keeps its energy."""
    robot = vsa_pin.VSARobot.from_dict(
        {"urdf": "pendulum.urdf", "defaults": {"motor_inertia": 0.05, "max_deflection": 3.2, "motor": False, "spring": {"type": "passive"}}},
        base_dir=ROBOTS,
    )
    plant = vsa_pin.Plant(robot, 1e-3, on_deflection="ignore")
    plant.reset([0.5], theta=[0.0])
    e0 = plant.energy()
    for _ in range(200):
        plant.step([0.0])
    assert plant.state.q[0] < 0.5 and abs(plant.energy() - e0) < 1e-6


# ---------------------------------------------------------------- specs
def test_duplicate_key_is_refused(tmp_path):
    """The same joint twice in a spec is refused, naming the key and both lines."""
    spec = tmp_path / "dup.yaml"
    spec.write_text(
        f"urdf: {ROBOTS / 'pendulum.urdf'}\ndefaults:\n  motor_inertia: 0.05\n  spring: {{type: linear, stiffness: 20}}\n"
        "joints:\n  hinge: {sigma: 0.0}\n  hinge: {sigma: 0.1}\n"
    )
    with pytest.raises(vsa_pin.SpecError, match=re_escape(f"{spec}: duplicate key 'hinge' at line 7 (first given at line 6); give it once")):
        vsa_pin.load_robot(spec)


def test_exponent_numbers_are_numbers(tmp_path):
    """`stiffness: 1e7` is a number (as YAML 1.2 and JSON read it)."""
    spec = tmp_path / "stiff.yaml"
    spec.write_text(f"urdf: {ROBOTS / 'pendulum.urdf'}\ndefaults:\n  motor_inertia: 0.05\n  max_deflection: 1.0\n  spring: {{type: linear, stiffness: 1e7}}\n")
    assert vsa_pin.load_robot(spec).spring_stiffness([0.0])[0] == 1e7


# ---------------------------------------------------------------- provenance
def test_saved_log_records_its_provenance(tmp_path):
    """A saved log keeps the vsa_pin version, the backend, the spec's text and hash, the seeds and its format."""
    import hashlib

    robot, plant = _arm2_plant()
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, Q), 0.01, progress=False)
    back = vsa_pin.SimLog.load(log.save(tmp_path / "run.npz"))
    meta = back.meta
    assert meta["vsa_pin_version"] == vsa_pin.__version__ and meta["backend"] == robot.backend
    assert meta["spec_text"] == (ROBOTS / "vsa_arm2.yaml").read_text()
    assert meta["spec_sha256"] == hashlib.sha256(meta["spec_text"].encode()).hexdigest()
    assert meta["format"] == vsa_pin.log.LOG_FORMAT == 7 and meta["seeds"] == {}


def test_older_and_newer_log_formats(tmp_path):
    """A log of format 1 (no format key) loads; one of a newer format says which vsa_pin reads it."""
    robot, plant = _arm2_plant()
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, Q), 0.01, progress=False)
    for fmt, name in ((None, "old"), (99, "new")):
        meta = {k: v for k, v in log.meta.items() if k != "format"}
        if fmt is not None:
            meta["format"] = fmt
        arrays = {k: getattr(log, k) for k in ("t", "q", "dq", "theta", "dtheta", "u", "tau_m", "tau", "tau_ext", "qbar", "q_des", "sigma", "kp", "kd", "H", "V", "V1")}
        np.savez_compressed(tmp_path / f"{name}.npz", meta=np.array(json.dumps(meta)), **arrays)
    assert np.array_equal(vsa_pin.SimLog.load(tmp_path / "old.npz").q, log.q)
    with pytest.raises(vsa_pin.VsaPinError, match=r"log format 99 was written by vsa_pin .*; this vsa_pin reads formats 1 to 7: upgrade"):
        vsa_pin.SimLog.load(tmp_path / "new.npz")


def test_simulate_runs_in_a_thread_pool():
    """simulate installs no signal handler: runs in worker threads finish and equal the same run in the main thread."""
    from concurrent.futures import ThreadPoolExecutor

    def one(_):  # type: ignore[no-untyped-def]
        robot, plant = _arm2_plant()
        return vsa_pin.simulate(plant, C.MotorPDController(robot, 3000.0, 30.0, Q), 0.05, 1000.0, progress=False).q

    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(one, range(2)))
    assert all(np.array_equal(r, one(0)) for r in runs)


def test_wrong_command_line_is_one_line(cli):
    """A wrong command line is one line on stderr (exit 2), not argparse's usage text; check validates --samples first."""
    p = cli("simulate", "vsa_arm2", "--control-rate", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "usage:" not in p.stderr
    assert p.stderr.startswith("vsa-pin simulate: error: argument --control-rate: must be a finite number > 0 Hz")
    c = cli("check", "vsa_arm2", "--samples", "0")
    assert c.stdout == "" and c.returncode == 1


def test_log_repr_is_short():
    """repr(SimLog) is one short line, not every array."""
    robot, plant = _arm2_plant()
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 2.0, Q), 0.05, progress=False)
    assert repr(log).startswith("SimLog(") and len(repr(log)) < 200


# ---------------------------------------------------------------- the sweep command line
def _sweep_cli(capsys, *args):  # type: ignore[no-untyped-def]
    """Run `vsa-pin sweep pendulum_stiff --duration 0.05 --workers 1 ARGS` in this process: (exit code, stdout, stderr)."""
    from vsa_pin.cli import main

    code = main(["sweep", "pendulum_stiff", "--duration", "0.05", "--workers", "1", *args])
    got = capsys.readouterr()
    return code, got.out, got.err


def test_sweep_command_line_takes_whole_numbers(tmp_path, capsys):
    """`--param seed=1,2`, `--param sensors.delay=0,1`, a whole range and `--set seed=3` set whole-number parameters (they were refused as 1.0)."""
    out = tmp_path / "s.csv"
    code, _, err = _sweep_cli(capsys, "--param", "seed=1,2", "--param", "sensors.delay=0,1", "--set", "q_des=0.3", "--out", str(out))
    assert code == 0, err
    table = vsa_pin.sweeps.read_table(out)
    assert table["seed"].tolist() == [1, 1, 2, 2] and table["sensors.delay"].tolist() == [0, 1, 0, 1]
    assert (table["status"] == "ok").all()
    code, _, err = _sweep_cli(capsys, "--param", "sensors.delay=0:2:3", "--set", "seed=3", "--out", str(out), "--force")
    assert code == 0, err
    table = vsa_pin.sweeps.read_table(out)
    keys = [vsa_pin.sweeps._key({"sensors.delay": d}) for d in (0, 1, 2)]  # each row's seed: the scenario's 3 mixed with the row
    assert table["seed"].tolist() == [vsa_pin.sweeps._seed(3, k) for k in keys] and table["sensors.delay"].tolist() == [0, 1, 2]


@pytest.mark.parametrize(("args", "message"), [
    (["--param", "kp=10,20", "--param", "kp=40"], "--param kp is given twice; give all its values in one: --param kp=a,b,c or kp=START:STOP:COUNT"),
    (["--param", "kp=10,20", "--set", "kd=1", "--set", "kd=2"], "--set kd is given twice; give it once"),
    (["--param", "kp=10,20", "--set", "kp=1"], "kp is both swept (--param) and fixed (--set); give one"),
])
def test_sweep_command_line_refuses_a_parameter_given_twice(capsys, args, message):
    """A parameter given twice is refused (the last one no longer silently wins)."""
    code, _, err = _sweep_cli(capsys, *args)
    assert code == 1 and err == f"vsa-pin: error: {message}\n"


def test_sweep_command_line_messages_name_its_flags(tmp_path, capsys):
    """On the command line an unfinished journal is called a journal, and the way out is --resume or --force, not overwrite=True."""
    out = tmp_path / "s.csv"
    assert _sweep_cli(capsys, "--param", "kp=20,40", "--out", str(out))[0] == 0
    code, _, err = _sweep_cli(capsys, "--param", "kp=20,40", "--out", str(out), "--resume", "--duration", "0.06")
    assert code == 1 and "(it differs in: duration)" in err and err.endswith("start anew with --force\n") and "overwrite=True" not in err
    out.unlink()
    code, _, err = _sweep_cli(capsys, "--param", "kp=20,40", "--out", str(out))
    journal = vsa_pin.sweeps.journal_path(out)
    assert code == 1 and err == (f"vsa-pin: error: sweep out {out}: its journal {journal} exists and holds 2 finished runs of a sweep "
                                 "that did not finish; not overwritten (use --resume to finish it, or --force)\n")


def test_sweep_command_line_interrupt_says_what_is_kept(tmp_path, capsys, monkeypatch):
    """Ctrl-C in `vsa-pin sweep` prints the sweep's own count of kept rows and how to resume, and exits 130."""
    said = []

    def interrupted(*args, **kwargs):  # type: ignore[no-untyped-def]
        said.append(kwargs["option_names"])
        raise KeyboardInterrupt("sweep interrupted: 1 of 2 runs kept in s.csv.journal.jsonl; --resume runs the other 1")

    monkeypatch.setattr(vsa_pin.sweeps, "sweep", interrupted)
    code, _, err = _sweep_cli(capsys, "--param", "kp=20,40", "--out", str(tmp_path / "s.csv"))
    assert code == 130 and err == "vsa-pin: sweep interrupted: 1 of 2 runs kept in s.csv.journal.jsonl; --resume runs the other 1\n"
    assert said == [{"resume": "--resume", "overwrite": "--force"}]
