"""Thousands of runs: :func:`sweep` a :class:`~vsa_pin.Scenario` over a grid or samples, on every core or a Dask cluster.

Each run becomes one row: its parameters, its seed, the metrics of
:func:`vsa_pin.metrics.summary`, a ``status`` (``"ok"``, ``"diverged"``, ``"error"`` or
``"lost"``), the error message and the wall time. Nothing is lost:

* with ``out=`` (a ``.parquet`` or ``.csv`` file) every finished row is appended at once to
  a journal beside it (``OUT.journal.jsonl``, one JSON line per run, flushed to disk), and
  the table is written from the journal at the end. A sweep that is killed keeps every
  finished row; ``resume=True`` runs only the missing ones. A run that was interrupted
  (Ctrl-C in a worker) is not finished, and runs again on resume;
* a run that raises or diverges is a row with its status, never the end of the sweep;
* a worker that dies has its run retried once, then recorded as ``"lost"``;
* bad parameter names or values are refused before any run starts.

Every row carries its seed: the scenario's ``seed`` (default 0) mixed with the row's
parameters, so a row draws the same noise whatever the order it runs in, on resume too.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ScenarioError, SimulationError
from .scenario import Scenario

__all__ = ["JOURNAL_SUFFIX", "STATUSES", "grid", "journal_path", "read_table", "sweep"]

STATUSES = ("ok", "stopped", "diverged", "error", "lost")
"""A row's ``status``: ran to its end (see ``verdict``), ended early (a spring past its range),
the state blew up, the run raised, its worker died twice."""

JOURNAL_SUFFIX = ".journal.jsonl"
"""The journal of ``out``: ``sweep.parquet`` → ``sweep.parquet.journal.jsonl``."""

_METRIC_NAN = {
    "steady_state_error": math.nan, "rms_error": math.nan, "overshoot": math.nan, "settling_time": math.nan,
    "peak_deflection_ratio": math.nan, "saturation_fraction": math.nan, "peak_contact_force": math.nan,
    "energy_decreasing": None, "verdict": None,
}


def grid(params: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The runs of ``params``: the Cartesian product of a {name: values} mapping (last name fastest),
    or a sequence of dicts (Monte-Carlo samples) as given."""
    if isinstance(params, Mapping):
        names = list(params)
        values = []
        for name in names:
            v = params[name]
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                raise ScenarioError(f"sweep parameter '{name}' needs a list of values (got {v!r})")
            v = list(v)
            if not v:
                raise ScenarioError(f"sweep parameter '{name}' has no values")
            values.append(v)
        return [dict(zip(names, combo)) for combo in itertools.product(*values)]
    rows = list(params)
    for i, row in enumerate(rows):
        if not isinstance(row, Mapping):
            raise ScenarioError(f"sweep sample {i} must be a dict of parameter values (got {row!r})")
    return [dict(r) for r in rows]


def journal_path(out: str | Path) -> Path:
    """Where the journal of ``out`` lives."""
    out = Path(out)
    return out.with_name(out.name + JOURNAL_SUFFIX)


def _plain(value: Any) -> Any:
    """A JSON- and table-friendly form of a parameter value."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return repr(value)


def _number(value: Any) -> Any:
    """Whole numbers as floats, so kp=20 and kp=20.0 are one run."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return [_number(v) for v in value] if isinstance(value, list) else value
    return float(value)


def _key(params: Mapping[str, Any]) -> str:
    """The run's identity: its parameters as canonical JSON."""
    return json.dumps({k: _number(_plain(v)) for k, v in sorted(params.items())}, sort_keys=True, default=repr)


def _fingerprint(task: Any) -> str:
    """What the sweep runs, apart from its parameters: a journal from another scenario is not resumed."""
    if isinstance(task, Scenario):
        import dataclasses

        text = json.dumps({f.name: _number(_plain(getattr(task, f.name))) for f in dataclasses.fields(task)}, sort_keys=True, default=repr)
    else:
        text = f"{getattr(task, '__module__', '?')}.{getattr(task, '__qualname__', repr(task))}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _seed(base: int, key: str) -> int:
    """The run's seed: ``base`` mixed with its parameters (stable across processes and sessions)."""
    digest = hashlib.sha256(f"{base}|{key}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


# ---------------------------------------------------------------------- one run (in a worker)
def run_row(task: Any, params: dict[str, Any], seed: int, keep_log: bool = False) -> dict[str, Any]:
    """Run one row in this process: a Scenario with ``params`` and ``seed``, or ``task(**params)``."""
    from .metrics import summary

    wall0 = time.perf_counter()
    row: dict[str, Any] = {}
    log = None
    try:
        if isinstance(task, Scenario):
            overrides = dict(params)
            overrides.setdefault("seed", seed)
            log = task.run(**overrides)
            row.update(summary(log))
            stopped = log.meta.get("stopped")
            if stopped == "interrupted":
                raise KeyboardInterrupt
            row["status"] = {"diverged": "diverged", "stopped": "stopped"}.get(row["verdict"], "ok")
            row["error"] = str(stopped) if stopped else ""
        else:
            got = task(**params)
            if not isinstance(got, Mapping):
                raise ScenarioError(f"the sweep's function returned {type(got).__name__}, not a dict of results")
            row.update({str(k): _plain(v) for k, v in got.items()})
            row.setdefault("status", "ok")
            row.setdefault("error", "")
    except KeyboardInterrupt:
        raise
    except SimulationError as e:  # the state blew up: a row, not the end of the sweep
        row.update(_METRIC_NAN, status="diverged", verdict="diverged", error=f"{type(e).__name__}: {e}")
    except Exception as e:  # a run that raises is a row with its message
        row.update(_METRIC_NAN if isinstance(task, Scenario) else {}, status="error", error=f"{type(e).__name__}: {e}")
    row["wall_time"] = time.perf_counter() - wall0
    if keep_log and log is not None:
        row["log"] = log
    return row


# ---------------------------------------------------------------------- executors
def _executor(executor: Any, workers: int | None) -> tuple[Any, bool]:
    """(the executor, whether the sweep owns it and shuts it down)."""
    if executor is None:
        n = workers or os.cpu_count() or 1
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")  # fork: warm workers
        return cf.ProcessPoolExecutor(max_workers=n, mp_context=context), True
    if isinstance(executor, str):
        if not executor.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ScenarioError(f"executor '{executor}' is not a Dask scheduler address (tcp://HOST:PORT) nor an Executor")
        try:
            from distributed import Client
        except ImportError:
            raise ScenarioError("a Dask scheduler needs the dask extra: pip install 'vsa-pin[dask]'") from None
        try:
            client = Client(executor, timeout=10)
        except (OSError, TimeoutError) as e:
            raise ScenarioError(f"cannot reach the Dask scheduler at {executor} ({type(e).__name__}: {e})") from None
        return _DaskExecutor(client), True
    if not isinstance(executor, cf.Executor):
        raise ScenarioError(f"executor must be a concurrent.futures.Executor, a Dask scheduler address or None (got {type(executor).__name__})")
    return executor, False


class _DaskExecutor(cf.Executor):
    """A Dask client's executor that also closes the client."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self.inner = client.get_executor(pure=False)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        return self.inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.inner.shutdown(wait=wait)
        self.client.close()


# ---------------------------------------------------------------------- the sweep
def sweep(
    scenario: Scenario | Callable[..., Mapping[str, Any]],
    params: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]],
    executor: cf.Executor | str | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool | None = None,
    *,
    overwrite: bool = False,
    workers: int | None = None,
    keep_logs: bool = False,
) -> Any:
    """Run ``scenario`` once per row of ``params`` and tabulate (module doc).

    Args:
        scenario: A :class:`~vsa_pin.Scenario` (a row's parameters are its overrides:
            ``kp``, ``perturbation.payload_mass``, ...), or any picklable function
            ``f(**params) -> dict`` whose dict becomes the row.
        params: ``{name: [values]}`` (every combination) or a sequence of dicts (samples).
        executor: None: a process per core (fork where the platform allows, so workers start
            warm); any ``concurrent.futures.Executor`` (a Dask ``Client.get_executor()``
            too); or a Dask scheduler address ``"tcp://HOST:PORT"`` (``pip install 'vsa-pin[dask]'``).
        out: A ``.parquet`` or ``.csv`` file for the table, journaled as it runs.
        resume: Run only the rows missing from ``out``'s journal, then write the whole table.
        progress: A progress bar (runs done of total, ETA); default: on a terminal.
        overwrite: Replace an existing ``out`` (and its journal).
        workers: Processes of the default executor (default: every core).
        keep_logs: Also ship every run's :class:`~vsa_pin.SimLog` back, in a ``log`` column
            (memory grows with the runs; default: the metrics only).

    Returns:
        A ``pandas.DataFrame``, one row per run in ``params``' order: the parameters,
        ``seed``, the metrics, ``status``, ``error``, ``wall_time`` [s].
    """
    import pandas as pd

    rows = grid(params)
    base_seed = 0
    if isinstance(scenario, Scenario):
        base_seed = scenario.seed or 0
        runs = []
        for i, row in enumerate(rows):  # names and values, before any run
            try:
                runs.append(scenario.replace(**row))
            except ScenarioError as e:
                raise ScenarioError(f"sweep run {i} ({_key(row)}): {e}") from None
        if rows:
            _check_with_robot(runs, rows)
    elif not callable(scenario):
        raise ScenarioError(f"sweep needs a Scenario or a function f(**params) -> dict (got {type(scenario).__name__})")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ScenarioError(f"sweep workers must be a whole number ≥ 1 (got {workers!r})")
    if not isinstance(executor, str) and not isinstance(executor, cf.ThreadPoolExecutor):
        import pickle

        try:  # a process or cluster executor ships the task: it must pickle
            pickle.dumps(scenario)
        except Exception as e:  # noqa: BLE001 - any pickling failure means the same
            raise ScenarioError(
                f"sweep: the task cannot be sent to another process ({type(e).__name__}: {e}); give a Scenario or a "
                "function defined at the top of a module (not a lambda or a local function)"
            ) from None
    keys = [_key(r) for r in rows]
    seeds = [int(r["seed"]) if "seed" in r and r["seed"] is not None else _seed(base_seed, k) for r, k in zip(rows, keys)]
    if len(set(keys)) != len(keys):
        raise ScenarioError("sweep: two runs have the same parameters; give each sample a distinct value (e.g. 'seed')")

    out_path = journal = None
    done: dict[str, dict[str, Any]] = {}
    if out is not None:
        out_path = Path(out)
        if out_path.suffix.lower() not in (".parquet", ".csv"):
            raise ScenarioError(f"sweep out {out_path}: unsupported file type '{out_path.suffix}'; choices are: .parquet, .csv")
        if not out_path.parent.is_dir():
            raise ScenarioError(f"sweep out {out_path}: the folder {out_path.parent} does not exist")
        journal = journal_path(out_path)
        if (out_path.exists() or journal.exists()) and not (resume or overwrite):
            raise ScenarioError(f"sweep out {out_path}: exists; not overwritten (use resume=True to finish it, or overwrite=True)")
        if overwrite and not resume:
            journal.unlink(missing_ok=True)
        if resume and journal.exists():
            done = _read_journal(journal, set(keys), _fingerprint(scenario))
    todo = [i for i, k in enumerate(keys) if k not in done]

    results: dict[int, dict[str, Any]] = {}
    bar = _bar(len(rows), len(rows) - len(todo), progress)
    handle = journal.open("a", encoding="utf-8") if journal is not None else None
    try:
        if todo:
            pool, owned = _executor(executor, workers)
            try:
                _run_all(pool, owned, scenario, rows, seeds, keys, todo, keep_logs, results, handle, bar, executor, workers)
            finally:
                if owned:
                    pool.shutdown(wait=True, cancel_futures=True)
    finally:
        if handle is not None:
            handle.close()
        if bar is not None:
            bar.close()
    table = []
    for i, (row, key, seed) in enumerate(zip(rows, keys, seeds)):
        got = done[key] if key in done else results[i]
        table.append({**{k: _plain(v) for k, v in row.items()}, "seed": seed, **{k: v for k, v in got.items() if k not in row}})
    df = pd.DataFrame(table)
    if "seed" in df:
        df["seed"] = df["seed"].astype("int64")
    if out_path is not None:
        _write_table(df.drop(columns=["log"], errors="ignore"), out_path)
    return df


def _run_all(
    pool: Any, owned: bool, task: Any, rows: list[dict[str, Any]], seeds: list[int], keys: list[str], todo: list[int],
    keep_logs: bool, results: dict[int, dict[str, Any]], handle: Any, bar: Any, executor: Any, workers: int | None,
) -> None:
    """Submit every row of ``todo`` and journal each as it finishes. A run whose worker died (its
    pool broke, taking the other runs in flight with it) runs once more on its own: in a fresh
    one-process pool (the default executor) or resubmitted (a given one); if that fails too it is "lost"."""

    fingerprint = _fingerprint(task)

    def finish(i: int, row: dict[str, Any]) -> None:
        results[i] = row
        if handle is not None:
            entry = {"key": keys[i], "task": fingerprint, "row": {k: _plain(v) for k, v in row.items() if k != "log"}}
            handle.write(json.dumps(entry, default=repr) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        if bar is not None:
            bar.update(1)

    failed: list[int] = []
    pending: dict[cf.Future[Any], int] = {}
    for i in todo:
        try:
            pending[pool.submit(run_row, task, rows[i], seeds[i], keep_logs)] = i
        except cf.process.BrokenProcessPool:  # a worker died while the rest were queued
            failed.append(i)
    while pending:
        finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            i = pending.pop(fut)
            try:
                row = fut.result()
            except KeyboardInterrupt:
                raise
            except Exception:  # the worker itself failed (killed, out of memory, lost): run again below
                failed.append(i)
                continue
            finish(i, row)
    for i in sorted(failed):
        alone, mine = (_executor(None, 1) if executor is None else (pool, False))
        try:
            row = alone.submit(run_row, task, rows[i], seeds[i], keep_logs).result()
        except KeyboardInterrupt:
            raise
        except Exception as e:
            row = {**(_METRIC_NAN if isinstance(task, Scenario) else {}), "status": "lost",
                   "error": f"worker lost twice: {type(e).__name__}: {e}", "wall_time": math.nan}
        finally:
            if mine:
                alone.shutdown(wait=True)
        finish(i, row)


def _read_journal(journal: Path, wanted: set[str], fingerprint: str) -> dict[str, dict[str, Any]]:
    """The finished rows of a journal, by run key (a torn last line from a kill is skipped); a journal
    of another scenario (its duration, controller, fixed parameters …) is refused."""
    done = {}
    with journal.open(encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line a kill cut short: that run is not finished
            if not isinstance(entry, dict):
                continue
            if entry.get("task") != fingerprint:
                raise ScenarioError(
                    f"sweep out: {journal} (line {number}) was written by another scenario or task; resume only "
                    "the sweep that wrote it, or start anew with overwrite=True"
                )
            if entry.get("key") in wanted:
                done[entry["key"]] = entry["row"]
    return done


def _check_with_robot(runs: list[Scenario], rows: list[dict[str, Any]]) -> None:
    """The checks that need the robot, before any run: the first run is built whole; every run's
    payload frame and target length are checked. The robots built here are the ones forked
    workers inherit, so none of them builds its own."""
    from .scenario import cached_robot

    first = runs[0]
    try:
        robot = cached_robot(first.spec)
    except ScenarioError:
        raise
    except Exception as e:  # a spec that does not load: say so before any run
        raise ScenarioError(f"sweep: the spec {first.spec} does not load: {e}") from None
    frames = {f.name for f in robot.model.frames}
    for i, (sc, row) in enumerate(zip(runs, rows)):
        frame = sc.perturbation.get("payload_frame")
        if frame is not None and frame not in frames:
            raise ScenarioError(f"sweep run {i} ({_key(row)}): unknown payload frame '{frame}'; frames are: {', '.join(sorted(frames))}")
        if sc.q_des is not None and not callable(sc.q_des) and not isinstance(sc.q_des, Mapping) and np.size(sc.q_des) != robot.nq:
            raise ScenarioError(f"sweep run {i} ({_key(row)}): q_des needs {robot.nq} values, one per joint ({', '.join(robot.joint_names)})")
    try:
        first.build()
    except Exception as e:
        raise ScenarioError(f"sweep run 0 ({_key(rows[0])}): {type(e).__name__}: {e}") from None


def read_table(path: str | Path) -> Any:
    """A sweep's table as written by :func:`sweep` (``.parquet`` or ``.csv``), as a ``pandas.DataFrame``."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep table")
    if path.suffix.lower() == ".csv":
        df = pd.read_csv(path)
        if "error" in df:
            df["error"] = df["error"].astype(object).where(df["error"].notna(), "").astype(str)
        return df
    return pd.read_parquet(path)


def _write_table(df: Any, path: Path) -> None:
    """Write the table next to itself, then move it in place (a kill never leaves half a file)."""
    tmp = path.with_name(path.name + ".tmp")
    if path.suffix.lower() == ".csv":
        df.to_csv(tmp, index=False)
    else:
        try:
            df.to_parquet(tmp, index=False)
        except ImportError:
            raise ScenarioError(f"sweep out {path}: writing parquet needs pyarrow (pip install pyarrow), or use a .csv file") from None
    os.replace(tmp, path)


def _bar(total: int, initial: int, progress: bool | None) -> Any:
    if progress is False:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, unit="run", desc="sweep", disable=None if progress is None else False, smoothing=0.1)
