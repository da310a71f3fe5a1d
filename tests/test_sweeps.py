"""Sweeps: the same rows as runs made one by one, on processes and Dask; nothing lost (kill, resume, errors, lost workers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

import vsa_pin
from vsa_pin import metrics
from vsa_pin.sweeps import journal_path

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
    deadline = time.time() + 120
    while time.time() < deadline and (not journal.exists() or len(journal.read_text().splitlines()) < 3):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = len(journal.read_text().splitlines())
    assert 3 <= finished < 12 and not out.exists()
    with pytest.raises(vsa_pin.ScenarioError, match="exists; not overwritten"):
        vsa_pin.sweep(SCENARIO.replace(duration=1.0), grid, out=out, progress=False)
    resumed = vsa_pin.sweep(SCENARIO.replace(duration=1.0), grid, workers=2, out=out, resume=True, progress=False)
    assert len(journal.read_text().splitlines()) == 12  # only the missing rows ran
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
    assert len(journal_path(out).read_text().splitlines()) == 2 and list(again["kp"]) == [20, 40.0]


def test_stopped_runs_and_unsendable_tasks():
    """A run a spring switches off has status 'stopped'; a lambda, which cannot reach a worker process, is refused up front."""
    unstable = SCENARIO.replace(controller="link-pd", duration=2.0, sensors={})
    rows = vsa_pin.sweep(unstable, {"kp": [3000.0]}, workers=1, progress=False)
    assert rows["status"].tolist() == ["stopped"] and rows["verdict"].tolist() == ["stopped"]
    with pytest.raises(vsa_pin.ScenarioError, match="the task cannot be sent to another process"):
        vsa_pin.sweep(lambda x: {"y": x}, {"x": [1]}, progress=False)
    with pytest.raises(vsa_pin.ScenarioError, match="unknown payload frame 'nowhere'; frames are: "):
        vsa_pin.sweep(SCENARIO, {"perturbation.payload_frame": ["forearm", "nowhere"]}, progress=False)
