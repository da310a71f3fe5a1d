"""Sweeps: the same rows as runs made one by one, on processes and Dask; nothing lost (kill, resume, errors, lost workers)."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import vsa_pin
from vsa_pin import metrics, sweeps
from vsa_pin.scenario import cached_robot
from vsa_pin.sweeps import _journal_rows, journal_path

from .helpers import ROBOTS

SCENARIO = vsa_pin.Scenario(
    str(ROBOTS / "vsa_arm2.yaml"), "link-side", kp=100.0, kd=3.0, q_des=[2.0, -0.5], duration=0.4,
    perturbation={"payload_frame": "forearm", "payload_mass": 0.0}, sensors={"noise": {"theta": 1e-5}},
    events=(vsa_pin.Impulse(0.1, 0.15, [3.0, 1.0]),), log_rate=1000.0,
)
GRID = {"kp": [20.0, 200.0], "perturbation.payload_mass": [0.0, 0.5, 1.0]}
METRICS = ["steady_state_error", "rms_error", "overshoot", "settling_time", "peak_deflection_ratio", "verdict", "status"]


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """The same rows, whatever the order, leaving wall time aside."""
    cols = [c for c in a.columns if c != "wall_time"]
    assert sorted(cols) == sorted(c for c in b.columns if c != "wall_time")
    key = ["kp", "perturbation.payload_mass"] if "kp" in a else list(a.columns[:1])
    left = a[cols].sort_values(key).reset_index(drop=True)
    right = b[cols].sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(left, right, check_dtype=False)


def test_sweep_on_two_processes_equals_runs_one_by_one():
    """Each row of a 2-process sweep holds the metrics of the same scenario run alone with the row's seed."""
    df = vsa_pin.sweep(SCENARIO, GRID, workers=2, progress=False)
    assert len(df) == 6 and list(df["kp"]) == [20.0, 20.0, 20.0, 200.0, 200.0, 200.0] and (df["status"] == "ok").all()
    for _, row in df.iterrows():
        log = SCENARIO.run(kp=row["kp"], seed=int(row["seed"]), **{"perturbation.payload_mass": row["perturbation.payload_mass"]})
        alone = metrics.summary(log)
        for name in METRICS[:-1]:
            assert alone[name] == row[name] or (np.isnan(alone[name]) and np.isnan(row[name])), name
    # an unknown payload pulls (66) off q_d: the error grows with the mass, and falls with K_P
    e = df.set_index(["kp", "perturbation.payload_mass"])["steady_state_error"]
    assert e[(20.0, 1.0)] > e[(20.0, 0.5)] > e[(20.0, 0.0)] and e[(200.0, 1.0)] < e[(20.0, 1.0)]


def test_sweep_on_a_dask_local_cluster_equals_the_process_sweep():
    """A Dask LocalCluster of 2 worker processes, through Client.get_executor(), gives the same table."""
    distributed = pytest.importorskip("distributed", reason="pip install 'vsa-pin[dask]'")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            on_dask = vsa_pin.sweep(SCENARIO, GRID, executor=client.get_executor(), progress=False)
            by_address = vsa_pin.sweep(SCENARIO, {"kp": [50.0]}, executor=cluster.scheduler_address, progress=False)
    _same_rows(on_dask, vsa_pin.sweep(SCENARIO, GRID, workers=2, progress=False))
    assert by_address["status"].tolist() == ["ok"]


def test_killed_sweep_resumes_to_the_same_table(tmp_path):
    """A sweep killed (SIGKILL) mid-way keeps its finished rows; resume=True runs the rest; the table equals an uninterrupted one."""
    out = tmp_path / "sweep.csv"
    grid = {"kp": [10.0, 20.0, 40.0, 80.0, 160.0, 320.0], "perturbation.payload_mass": [0.0, 1.0]}
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROBOTS.parent)!r})
        import vsa_pin
        from tests.test_sweeps import SCENARIO
        def slow(**p):
            time.sleep(0.3)
            return {{"value": p["kp"] * 2}}
        vsa_pin.sweep(SCENARIO.replace(duration=1.0), {grid!r}, workers=1, out={str(out)!r}, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    journal = journal_path(out)
    deadline = time.monotonic() + 900  # a guard against a hang only: the test waits for the journal's own rows
    while _journal_rows(journal) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = _journal_rows(journal)
    assert 3 <= finished < 12 and not out.exists()
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape(
        f"sweep out {out}: its journal {journal} exists and holds {finished} finished runs of a sweep that did not finish; "
        "not overwritten (use resume=True to finish it, or overwrite=True)")):
        vsa_pin.sweep(SCENARIO.replace(duration=1.0), grid, out=out, progress=False)
    resumed = vsa_pin.sweep(SCENARIO.replace(duration=1.0), grid, workers=2, out=out, resume=True, progress=False)
    assert _journal_rows(journal) == 12  # only the missing rows ran
    whole = vsa_pin.sweep(SCENARIO.replace(duration=1.0), grid, workers=2, progress=False)
    _same_rows(resumed, whole)
    _same_rows(vsa_pin.sweeps.read_table(out), whole)


def _explode(x: float) -> dict[str, float]:
    if x == 2:
        raise ValueError("x = 2 is not allowed")
    return {"y": x * x}


def _die(x: float) -> dict[str, float]:
    if x == 1:
        os._exit(3)  # the worker process dies
    return {"y": x + 1}


def test_errors_and_divergence_are_rows():
    """A run that raises and a run that diverges become rows with their status and message; the others finish."""
    df = vsa_pin.sweep(_explode, {"x": [1, 2, 3]}, workers=2, progress=False)
    assert df["status"].tolist() == ["ok", "error", "ok"] and df["y"].tolist()[::2] == [1, 9]
    assert df["error"][1] == "ValueError: x = 2 is not allowed"
    unstable = SCENARIO.replace(controller="link-pd", duration=1.0, plant={"integrator": "fixed", "on_deflection": "ignore"}, sensors={})
    rows = vsa_pin.sweep(unstable, {"kp": [20.0, 3000.0]}, workers=2, progress=False)
    assert rows["status"].tolist() == ["ok", "diverged"] and rows["verdict"][1] == "diverged"
    assert rows["error"][1].startswith("NonFiniteStateError: the plant state stopped being finite")


def test_a_lost_worker_is_retried_once_then_recorded():
    """A worker that dies has its run retried once, then the row says 'lost'; the other runs finish."""
    df = vsa_pin.sweep(_die, {"x": [0, 1, 2, 3]}, workers=2, progress=False)
    assert df["status"].tolist() == ["ok", "lost", "ok", "ok"] and df["y"][[0, 2, 3]].tolist() == [1, 3, 4]
    assert df["error"][1].startswith("worker lost twice: BrokenProcessPool")


@pytest.mark.parametrize(("params", "message"), [
    ({"kpp": [1.0]}, "Scenario has no parameter 'kpp'; parameters are: control_rate, controller, duration, environment, events, kd, kp, log_rate"),
    ({"perturbation.mass": [1.0]}, "Scenario has no parameter 'perturbation.mass'"),
    ({"kp": [10.0, -1.0]}, "sweep run 1 ({\"kp\": -1.0}): Scenario kp must be finite and ≥ 0 (got -1.0)"),
    ({"controller": ["link-side", "pid"]}, "Scenario controller 'pid' is unknown; choices are: link-pd, link-side, motor-pd"),
    ({"sensors.delay": [1.5]}, "Scenario sensors: Sensors delay must be a whole number of control cycles"),
    ({"perturbation.payload_mass": [-1.0]}, "perturbation.payload_mass must be a finite number ≥ 0 kg"),
    ({"kp": 5.0}, "sweep parameter 'kp' needs a list of values (got 5.0)"),
    ({"perturbation.mass_scale": ["abc"]}, "sweep run 0 ({\"perturbation.mass_scale\": \"abc\"}): Scenario perturbation.mass_scale must be finite and > 0 (got 'abc')"),
])
def test_bad_parameters_are_refused_before_any_run(tmp_path, params, message):
    """Unknown names list the valid ones, bad values name the field; nothing runs and nothing is written."""
    out = tmp_path / "s.parquet"
    with pytest.raises(vsa_pin.ScenarioError) as e:
        vsa_pin.sweep(SCENARIO, params, out=out, progress=False)
    assert message in str(e.value)
    assert not out.exists() and not journal_path(out).exists()


def test_monte_carlo_samples_and_parquet(tmp_path):
    """A sequence of dicts is run as given; the parquet table reads back equal; every row carries its seed."""
    pytest.importorskip("pyarrow")
    samples = [{"kp": 50.0, "perturbation.payload_mass": m} for m in (0.2, 0.7)]
    out = tmp_path / "mc.parquet"
    df = vsa_pin.sweep(SCENARIO, samples, workers=1, out=out, progress=False)
    back = vsa_pin.sweeps.read_table(out)
    _same_rows(back, df)
    assert df["seed"].nunique() == 2 and (df["seed"] == vsa_pin.sweep(SCENARIO, samples, workers=1, progress=False)["seed"]).all()


def test_resume_refuses_another_scenario(tmp_path):
    """A journal written by one scenario is not resumed by another (a different duration): its rows would not be the same runs."""
    out = tmp_path / "s.csv"
    vsa_pin.sweep(SCENARIO, {"kp": [20.0]}, workers=1, out=out, progress=False)
    with pytest.raises(vsa_pin.ScenarioError, match="was written by another scenario or task"):
        vsa_pin.sweep(SCENARIO.replace(duration=0.5), {"kp": [20.0, 40.0]}, workers=1, out=out, resume=True, progress=False)
    again = vsa_pin.sweep(SCENARIO, {"kp": [20, 40.0]}, workers=1, out=out, resume=True, progress=False)  # 20 is 20.0
    assert _journal_rows(journal_path(out)) == 2 and list(again["kp"]) == [20, 40.0]


def test_stopped_runs_and_unsendable_tasks():
    """A run a spring switches off has status 'stopped'; a lambda, which cannot reach a worker process, is refused up front."""
    unstable = SCENARIO.replace(controller="link-pd", duration=2.0, sensors={})
    rows = vsa_pin.sweep(unstable, {"kp": [3000.0]}, workers=1, progress=False)
    assert rows["status"].tolist() == ["stopped"] and rows["verdict"].tolist() == ["stopped"]
    with pytest.raises(vsa_pin.ScenarioError, match="the task cannot be sent to another process"):
        vsa_pin.sweep(lambda x: {"y": x}, {"x": [1]}, progress=False)
    with pytest.raises(vsa_pin.ScenarioError, match="unknown payload frame 'nowhere'; frames are: "):
        vsa_pin.sweep(SCENARIO, {"perturbation.payload_frame": ["forearm", "nowhere"]}, progress=False)


# ---------------------------------------------------------------------- fingerprints, journals, locks
PENDULUM = vsa_pin.Scenario(str(ROBOTS / "pendulum_stiff.yaml"), "link-side", kp=20.0, kd=1.0, q_des=[0.3], duration=0.05)
SPEC_TEXT = (ROBOTS / "pendulum_stiff.yaml").read_text().replace("urdf: pendulum.urdf", f"urdf: {ROBOTS / 'pendulum.urdf'}")


def _factory(robot):
    """A controller factory at the top of a module: fingerprinted by its code."""
    return vsa_pin.controllers.LinkSideController(robot, kp=20.0, kd=1.0, q_des=[0.3])


def _target(t):
    """A q_des function at the top of a module."""
    return np.array([0.3 * min(t, 1.0)])


def _slow(x):
    """A task that waits for the test's go (the event it sets) before it returns."""
    _GO.wait(timeout=120)
    return {"y": x}


def _interrupted(x):
    """A task that stands for Ctrl-C at its last run."""
    if x == 3:
        raise KeyboardInterrupt
    return {"y": x}


def _pid_then_sleep(folder, x):
    """A task that records its worker's pid, then runs for minutes."""
    (Path(folder) / f"{os.getpid()}.pid").write_text("")
    time.sleep(600)
    return {"y": x}


_GO = threading.Event()


_AMPLITUDE = vsa_pin.Trajectory([0, 1], [[0.0], [0.3]])


def _amplitude_target(t):
    """A q_des function that reads a module-level Trajectory (a callable object of another module)."""
    return _AMPLITUDE(t)


def _value(x):
    """A task that reports what it was given, by its position at t = 1 s."""
    return {"y": float(np.asarray(x(1.0))[0])}


def test_swept_values_are_keyed_by_content(tmp_path):
    """Swept Trajectories of one repr are two runs, and a resume never takes one's row for the other's; a swept function keys alike in every process."""
    a, b = vsa_pin.Trajectory([0, 1], [[0.0], [0.3]]), vsa_pin.Trajectory([0, 1], [[0.0], [0.4]])
    assert repr(a) == repr(b) and sweeps._key({"x": a}) != sweeps._key({"x": b})
    assert sweeps._key({"x": a}) == sweeps._key({"x": vsa_pin.Trajectory([0, 1], [[0.0], [0.3]])})
    assert vsa_pin.sweep(_value, {"x": [a, b]}, workers=1, progress=False)["y"].tolist() == [0.3, 0.4]
    out = tmp_path / "t.csv"
    vsa_pin.sweep(_value, {"x": [a]}, workers=1, out=out, progress=False)
    out.unlink()
    assert vsa_pin.sweep(_value, {"x": [b]}, workers=1, out=out, resume=True, progress=False)["y"].tolist() == [0.4]
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROBOTS.parent)!r})
        from tests.test_sweeps import _target
        from vsa_pin.sweeps import _key
        print(_key({{"q_des": _target}}))
    """)
    fresh = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.strip()
    assert fresh == sweeps._key({"q_des": _target}) and "0x" not in fresh


def test_a_swept_spec_is_keyed_by_its_content(tmp_path):
    """A swept spec file whose content changed is another run: its key follows the spec's text."""
    spec = tmp_path / "p.yaml"
    spec.write_text(SPEC_TEXT)
    before = sweeps._key({"spec": str(spec)})
    spec.write_text(SPEC_TEXT.replace("stiffness: 10.0", "stiffness: 20.0"))
    assert sweeps._key({"spec": str(spec)}) != before


def test_a_function_s_fingerprint_follows_the_callable_objects_it_reads(monkeypatch):
    """A q_des function reading a module-level Trajectory fingerprints differently once that Trajectory's waypoints change."""
    before = sweeps._fingerprint(PENDULUM.replace(q_des=_amplitude_target))
    monkeypatch.setattr(sys.modules[__name__], "_AMPLITUDE", vsa_pin.Trajectory([0, 1], [[0.0], [0.4]]))
    assert sweeps._fingerprint(PENDULUM.replace(q_des=_amplitude_target)) != before


def test_generators_of_values_sweep_every_value():
    """A generator or map as a parameter's values sweeps each of its values (it is read once)."""
    df = vsa_pin.sweep(_explode, {"x": (x for x in (1, 3))}, workers=1, progress=False)
    assert df["y"].tolist() == [1, 9]
    assert vsa_pin.sweep(_explode, {"x": map(int, "13")}, workers=1, progress=False)["y"].tolist() == [1, 9]


def test_a_run_that_starts_inside_an_object_is_an_error_row_not_a_divergence():
    """A step budget used up by a start inside a box is recorded as status 'error' with its message, not 'diverged'."""
    box = [{"name": "block", "shape": "box", "size": [1e5] * 3, "xyz": [0, 0, 0], "stiffness": 1e4}]
    sc = vsa_pin.Scenario(str(ROBOTS / "vsa_arm2.yaml"), "link-side", kp=20.0, kd=1.0, q_des=[0.8, 0.6], q0=[0.8, 0.6], duration=0.01,
                          environment=box, plant={"max_substeps": 40})
    with pytest.warns(vsa_pin.InitialContactWarning):
        df = vsa_pin.sweep(sc, {"kp": [20.0]}, workers=1, progress=False)
    assert df["status"].tolist() == ["error"] and df["error"][0].startswith("StepBudgetError: t = 0 s")


def test_a_module_level_factory_has_the_same_fingerprint_in_a_fresh_process():
    """A factory and a q_des function defined at module level fingerprint alike in every process (no addresses)."""
    sc = PENDULUM.replace(controller=_factory, q_des=_target)
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROBOTS.parent)!r})
        from tests.test_sweeps import PENDULUM, _factory, _target
        from vsa_pin.sweeps import _fingerprint
        print(_fingerprint(PENDULUM.replace(controller=_factory, q_des=_target)))
    """)
    fresh = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.strip()
    assert fresh == sweeps._fingerprint(sc) and fresh.startswith("v2:")


def test_the_fingerprint_covers_every_array_and_the_spec_content(tmp_path):
    """Trajectories of one repr but other waypoints, a TargetChange, the environment, sensors, perturbation and the spec's text all change it."""
    fp = sweeps._fingerprint
    a, b = vsa_pin.Trajectory([0, 1], [[0.0], [0.3]]), vsa_pin.Trajectory([0, 1], [[0.0], [0.4]])
    assert repr(a) == repr(b) and fp(PENDULUM.replace(q_des=a)) != fp(PENDULUM.replace(q_des=b))
    assert fp(PENDULUM.replace(q_des=a)) == fp(PENDULUM.replace(q_des=vsa_pin.Trajectory([0, 1], [[0.0], [0.3]])))
    events = [(vsa_pin.TargetChange(0.02, a),), (vsa_pin.TargetChange(0.02, b),)]
    assert fp(PENDULUM.replace(events=events[0])) != fp(PENDULUM.replace(events=events[1]))
    walls = [[{"name": "wall", "shape": "plane", "normal": [1, 0, 0], "offset": o, "stiffness": 1e4}] for o in (0.5, 0.6)]
    assert fp(PENDULUM.replace(environment=walls[0])) != fp(PENDULUM.replace(environment=walls[1]))
    assert fp(PENDULUM.replace(sensors={"noise": {"q": 1e-4}})) != fp(PENDULUM.replace(sensors={"noise": {"q": 2e-4}}))
    assert fp(PENDULUM.replace(perturbation={"mass_scale": 1.1})) != fp(PENDULUM.replace(perturbation={"mass_scale": 1.2}))
    assert fp(PENDULUM.replace(kp=[20.0])) == fp(PENDULUM.replace(kp=np.array([20.0])))
    spec = tmp_path / "p.yaml"
    spec.write_text(SPEC_TEXT)
    before = fp(PENDULUM.replace(spec=str(spec)))
    spec.write_text(SPEC_TEXT.replace("stiffness: 10.0", "stiffness: 20.0"))
    assert fp(PENDULUM.replace(spec=str(spec))) != before
    lock = threading.Lock()
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape(
        "sweep out: Scenario q_des (the value 'lock' that test_the_fingerprint_covers_every_array_and_the_spec_content.<locals>.held "
        "holds) holds a _thread.lock, whose effect on a run cannot be told from its content")):
        def held(t):
            with lock:
                return np.array([0.3])
        fp(PENDULUM.replace(q_des=held))


def test_resume_refuses_a_journal_whose_trajectory_or_spec_changed(tmp_path):
    """A resume after the target's waypoints or the spec file's content changed is refused, naming what differs."""
    spec = tmp_path / "p.yaml"
    spec.write_text(SPEC_TEXT)
    out = tmp_path / "s.csv"
    sc = PENDULUM.replace(spec=str(spec), q_des=vsa_pin.Trajectory([0, 0.05], [[0.0], [0.3]]))
    vsa_pin.sweep(sc, {"kp": [20.0]}, workers=1, out=out, progress=False)
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape("was written by another scenario or task (it differs in: q_des); its rows")):
        vsa_pin.sweep(sc.replace(q_des=vsa_pin.Trajectory([0, 0.05], [[0.0], [0.4]])), {"kp": [20.0, 40.0]}, workers=1, out=out,
                      resume=True, progress=False)
    spec.write_text(SPEC_TEXT.replace("stiffness: 10.0", "stiffness: 20.0"))
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape("(it differs in: the spec's content (its text, URDF or meshes))")):
        vsa_pin.sweep(sc, {"kp": [20.0, 40.0]}, workers=1, out=out, resume=True, progress=False)


def test_a_journal_of_the_older_form_is_refused_with_what_to_do(tmp_path):
    """A journal whose lines carry the fingerprint of an older vsa_pin is refused, saying how to go on."""
    out = tmp_path / "s.csv"
    journal_path(out).write_text(json.dumps({"key": '{"kp": 20.0}', "task": "0123456789abcdef", "row": {"status": "ok"}}) + "\n")
    with pytest.raises(vsa_pin.ScenarioError) as e:
        vsa_pin.sweep(PENDULUM, {"kp": [20.0]}, workers=1, out=out, resume=True, progress=False)
    assert str(e.value) == (
        f"sweep out {out}: its journal {journal_path(out)} (line 1) was written by an older vsa_pin, which did not record the "
        "scenario's content; its rows cannot be told from another scenario's: finish it with the version that wrote it, or "
        "start anew with overwrite=True"
    )


def test_the_robot_cache_follows_the_spec_files_content(tmp_path):
    """A robot is rebuilt once its spec file's content changed (stiffness 30 → 60 N m/rad), and kept while it is the same."""
    spec = tmp_path / "p.yaml"
    spec.write_text(SPEC_TEXT.replace("stiffness: 10.0", "stiffness: 30.0"))
    first = cached_robot(str(spec))
    assert cached_robot(str(spec)) is first
    spec.write_text(SPEC_TEXT.replace("stiffness: 10.0", "stiffness: 60.0"))  # the same size: only the content tells
    second = cached_robot(str(spec))
    assert second is not first
    assert [second.joints[0].spring.stiffness_value, first.joints[0].spring.stiffness_value] == [60.0, 30.0]
    assert cached_robot(str(spec)) is second


def test_a_torn_journal_line_does_not_swallow_the_next_row(tmp_path):
    """After a kill cut a journal line short, the rows journaled on resume each start on a line of their own and read back."""
    out = tmp_path / "s.csv"
    vsa_pin.sweep(_explode, {"x": [1]}, workers=1, out=out, progress=False)
    out.unlink()
    with journal_path(out).open("a") as f:
        f.write('{"key": "{\\"x\\": 3.0}", "task": "v2:')  # the kill came mid-write
    df = vsa_pin.sweep(_explode, {"x": [1, 3, 4]}, workers=1, out=out, resume=True, progress=False)
    assert df["y"].tolist() == [1, 9, 16] and _journal_rows(journal_path(out)) == 4
    again = vsa_pin.sweep(_explode, {"x": [1, 3, 4]}, workers=1, out=out, resume=True, progress=False)
    assert again["wall_time"].tolist() == df["wall_time"].tolist()  # every row read back: none ran again


def _alive(pid):
    """Whether process ``pid`` runs (a zombie, waiting for init to reap it, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_when_the_sweep_process_is_killed(tmp_path):
    """SIGKILL of a sweep's process ends its pool workers too (they are not left running under init)."""
    script = textwrap.dedent(f"""
        import functools, sys
        sys.path.insert(0, {str(ROBOTS.parent)!r})
        import vsa_pin
        from tests.test_sweeps import _pid_then_sleep
        vsa_pin.sweep(functools.partial(_pid_then_sleep, {str(tmp_path)!r}), {{"x": [1, 2]}}, workers=2, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script])
    pids: list[int] = []
    deadline = time.monotonic() + 900  # a guard against a hang only: the test waits for the workers' own files
    while len(pids) < 2 and time.monotonic() < deadline and proc.poll() is None:
        pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
        time.sleep(0.05)
    assert len(pids) == 2
    proc.kill()
    proc.wait()
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p in pids if _alive(p)]
    for p in left:  # should the test fail, leave nothing behind
        os.kill(p, signal.SIGKILL)
    assert not left


def test_a_second_sweep_on_one_out_is_refused_while_the_first_runs(tmp_path):
    """While one sweep writes an out (its journal locked), another on it is refused with a clear message; afterwards it may resume."""
    out = tmp_path / "s.csv"
    _GO.clear()
    with cf.ThreadPoolExecutor(2) as pool:
        first = pool.submit(vsa_pin.sweep, _slow, {"x": [1, 2]}, executor=cf.ThreadPoolExecutor(1), out=out, progress=False)
        lock = journal_path(out).with_name(journal_path(out).name + ".lock")
        deadline = time.monotonic() + 120
        while not lock.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        try:
            with pytest.raises(vsa_pin.ScenarioError) as e:
                vsa_pin.sweep(_slow, {"x": [1, 2]}, executor=cf.ThreadPoolExecutor(1), out=out, resume=True, progress=False)
        finally:
            _GO.set()
        assert str(e.value) == (f"sweep out {out}: another sweep (process {os.getpid()}) is writing it (its journal "
                                f"{journal_path(out).name} is locked); wait for it to end, or give another out")
        assert first.result()["y"].tolist() == [1, 2]
    assert not lock.exists()
    assert vsa_pin.sweep(_slow, {"x": [1, 2, 3]}, executor=cf.ThreadPoolExecutor(1), out=out, resume=True, progress=False)["y"].tolist() == [1, 2, 3]


class _Unreachable(cf.Executor):
    """An executor that fails at the first submit, as an unreachable scheduler does."""

    def submit(self, fn, /, *args, **kwargs):
        raise ConnectionError("the scheduler is unreachable")


def test_a_sweep_that_failed_before_its_first_row_does_not_block_the_rerun(tmp_path):
    """A sweep that fails before any row leaves no journal; an empty one (or one of a header only) does not block a rerun."""
    out = tmp_path / "s.csv"
    with pytest.raises(ConnectionError):
        vsa_pin.sweep(_explode, {"x": [1]}, executor=_Unreachable(), out=out, progress=False)
    assert not journal_path(out).exists()
    journal_path(out).write_text("")
    assert vsa_pin.sweep(_explode, {"x": [1]}, workers=1, out=out, progress=False)["y"].tolist() == [1]
    out.unlink()
    journal_path(out).write_text('{"journal": 2, "task": "v2:0", "parts": {}}\n')
    assert vsa_pin.sweep(_explode, {"x": [3]}, workers=1, out=out, progress=False)["y"].tolist() == [9]


def test_an_interrupted_sweep_says_how_many_rows_it_kept_and_how_to_resume(tmp_path):
    """Ctrl-C during a sweep ends in a KeyboardInterrupt whose message counts the rows journaled and names resume=True."""
    out = tmp_path / "s.csv"
    with pytest.raises(KeyboardInterrupt) as e:
        vsa_pin.sweep(_interrupted, {"x": [0, 1, 2, 3]}, executor=cf.ThreadPoolExecutor(1), out=out, progress=False)
    kept = _journal_rows(journal_path(out))
    assert str(e.value) == f"sweep interrupted: {kept} of 4 runs kept in {journal_path(out)}; resume=True runs the other {4 - kept}"


def test_csv_and_parquet_tables_read_back_alike(tmp_path):
    """read_table gives a CSV table as it gives parquet: vector parameters as lists, a missing flag or verdict as None."""
    pytest.importorskip("pyarrow")
    back = []
    for name in ("t.csv", "t.parquet"):
        df = vsa_pin.sweep(_flags, {"x": [1, 2, 3], "v": [[1.0, 2.0], [3.0, 4.0]]}, workers=1, out=tmp_path / name, progress=False)
        back.append(sweeps.read_table(tmp_path / name).drop(columns="wall_time"))
    pd.testing.assert_frame_equal(back[0], back[1])
    assert back[0]["v"][1] == [3.0, 4.0] and back[0]["energy_decreasing"].tolist()[:3] == [None, None, True]
    assert back[0]["verdict"].tolist()[2:4] == [None, None] and back[0]["error"].tolist() == [""] * 6
    assert back[0].drop(columns=["energy_decreasing", "verdict"]).equals(df.drop(columns=["wall_time", "energy_decreasing", "verdict"]).astype(back[0].drop(columns=["energy_decreasing", "verdict"]).dtypes.to_dict()))


def _flags(x, v):
    """Results with a missing flag (x = 1) and a missing verdict (x = 2)."""
    return {"energy_decreasing": None if x == 1 else x > 1, "verdict": None if x == 2 else "converged", "m": math.nan if x == 1 else x}


@pytest.mark.parametrize("content", [b"PAR1\x00\x01 not parquet", b"\xff\xfe\x00garbage"])
def test_a_file_that_is_not_a_table_is_refused(tmp_path, content):
    """read_table of a file that is not a table says so, naming the file, without a raw pandas or pyarrow error."""
    pytest.importorskip("pyarrow")
    path = tmp_path / "bad.parquet"
    path.write_bytes(content)
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape(f"{path}: not a sweep table (")):
        sweeps.read_table(path)


def test_wrong_plant_options_are_refused_by_the_scenario():
    """Scenario.run(**{'plant.rtol': 'x'}) and other plant options of the wrong kind are refused naming the field."""
    for key, value, rule in [("rtol", "x", "a finite number ≥ 0"), ("atol", 0.0, "a finite number > 0 [rad, rad/s]"),
                             ("atol", math.nan, "a finite number > 0 [rad, rad/s]"), ("substeps", 2.5, "a whole number ≥ 1 or None")]:
        with pytest.raises(vsa_pin.ScenarioError, match=re.escape(f"Scenario plant: {key} must be {rule} (got {value!r})")):
            PENDULUM.run(**{f"plant.{key}": value})


def test_a_big_grid_is_checked_cheaply_and_a_too_big_one_is_refused(monkeypatch):
    """10⁶ runs are checked by their groups' values (2000 scenarios, a bad last value still found); more than MAX_RUNS is refused at once."""
    built = []
    replace = vsa_pin.Scenario.replace
    monkeypatch.setattr(vsa_pin.Scenario, "replace", lambda self, **o: built.append(1) or replace(self, **o))
    params = {"kp": [float(k) for k in range(1, 1001)], "kd": [float(k) for k in range(1000)] + [-1.0]}
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape('sweep run 1000 ({"kd": -1.0, "kp": 1.0}): Scenario kd must be finite and ≥ 0')):
        sweeps._check_runs(PENDULUM, params, sweeps.grid(params))
    assert len(built) <= 2001
    small = {"kp": [1, 2.5], "sensors.noise": [{"q": 1e-3}, {"q": 2e-3}], "seed": [1, 2]}
    assert sweeps._keys(small, sweeps.grid(small)) == [sweeps._key(r) for r in sweeps.grid(small)]
    with pytest.raises(vsa_pin.ScenarioError, match=re.escape("sweep: 1,001,000 runs is more than 1,000,000; split the grid")):
        vsa_pin.sweep(PENDULUM, {"kp": list(range(1001)), "kd": list(range(1000))}, progress=False)


def test_a_journal_written_before_the_package_grouping_resumes(tmp_path, monkeypatch):
    """A journal whose fingerprint names library classes by their module path of the flat layout resumes: no kept row runs again."""
    import functools
    import shutil

    for f in (Path(__file__).parent / "data" / "journal_before_packages").iterdir():
        shutil.copy(f, tmp_path / f.name)
    monkeypatch.chdir(tmp_path)
    scenario = vsa_pin.Scenario(
        "pendulum_stiff.yaml",
        functools.partial(vsa_pin.controllers.LinkPDController, kp=20.0, kd=1.0, q_des=[0.3]),
        q_des=vsa_pin.Trajectory([0.0, 0.04], [[0.0], [0.3]]),
        duration=0.05,
        events=(vsa_pin.Impulse(0.01, 0.02, 0.5),),
    )
    kept = [json.loads(line)["row"] for line in (tmp_path / "table.csv.journal.jsonl").read_text().splitlines()[1:]]
    rows = vsa_pin.sweep(scenario, {"perturbation.mass_scale": [1.0, 1.1, 1.2]}, workers=1, out="table.csv", resume=True, progress=False)
    assert rows["wall_time"].tolist()[:2] == [row["wall_time"] for row in kept]  # read back, not run again
    assert _journal_rows(journal_path(tmp_path / "table.csv")) == 3 and rows["status"].tolist() == ["ok"] * 3
