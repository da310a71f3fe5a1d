"""Thousands of runs: :func:`sweep` a :class:`~vsa_pin.Scenario` over a grid or samples, on every core or a Dask cluster.

Each run becomes one row: its parameters, its seed, the metrics of
:func:`vsa_pin.metrics.summary`, a ``status`` (``"ok"``, ``"diverged"``, ``"error"`` or
``"lost"``), the error message and the wall time. Nothing is lost:

* with ``out=`` (a ``.parquet`` or ``.csv`` file) every finished row is appended at once to
  a journal beside it (``OUT.journal.jsonl``, one JSON line per run, flushed to disk), and
  the table is written from the journal at the end. A sweep that is killed keeps every
  finished row; ``resume=True`` runs only the missing ones. A run that was interrupted
  (Ctrl-C in a worker) is not finished, and runs again on resume. The journal names the
  scenario that wrote it by content (every field and array, the spec's files, a function's
  code), so another scenario's journal is refused, and it is locked while a sweep writes it;
* a run that raises or diverges is a row with its status, never the end of the sweep;
* a worker that dies has its run retried once, then recorded as ``"lost"``;
* bad parameter names or values are refused before any run starts.

Every row carries its seed: the scenario's ``seed`` (default 0) mixed with the row's
parameters, so a row draws the same noise whatever the order it runs in, on resume too.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import enum
import functools
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import signal
import sys
import time
import types
from collections.abc import Callable, Iterable, Mapping, Sequence, Sized
from pathlib import Path
from typing import Any

import numpy as np

from .._moved import flat_name
from ..exceptions import ClosedLoopError, ScenarioError, SimulationError, StepBudgetError, VsaPinError
from .scenario import Scenario, _sha256_file

__all__ = ["FINGERPRINT_VERSION", "JOURNAL_SUFFIX", "MAX_RUNS", "STATUSES", "grid", "journal_path", "read_table", "sweep"]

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


def _identity(name: str, value: Any) -> Any:
    """A parameter value as it enters a run's key: plain values as they are; a spec with the digest of its
    files' content; a file with its content's; anything else (a Trajectory, a function, an object) by a
    digest of its content, the same in every process (:func:`_digest`)."""
    if name == "spec":
        from .scenario import spec_digest

        return [_plain(value), spec_digest(value)[:16]]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.tolist()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [_identity("", v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _identity("", v) for k, v in value.items()}
    try:
        digest = _digest(value, "a sweep parameter")
    except _Unfingerprintable:  # no content to go by: its repr (another object's row is never taken for it)
        return repr(value)
    return f"{type(value).__qualname__}#{hashlib.sha256(json.dumps(digest, sort_keys=True).encode()).hexdigest()[:16]}"


def _key_part(name: str, value: Any) -> str:
    """One parameter's value in a run's key, as canonical JSON (whole numbers as floats)."""
    return json.dumps(_number(_identity(name, value)), sort_keys=True, default=repr)


def _key(params: Mapping[str, Any]) -> str:
    """The run's identity: its parameters as canonical JSON, each value by its content (:func:`_identity`)."""
    return "{" + ", ".join(f"{json.dumps(k)}: {_key_part(k, v)}" for k, v in sorted(params.items())) + "}"


FINGERPRINT_VERSION = 2
"""The form of the fingerprint a journal's lines carry (``"v2:…"``); journals of an older form are refused."""

_OWN_MODULES = ("vsa_pin", "numpy", "scipy", "pinocchio", "builtins", "functools", "math", "collections")


class _Unfingerprintable(Exception):
    """A value whose effect on a run cannot be told from its content."""

    def __init__(self, where: str, what: str) -> None:
        super().__init__(where, what)
        self.where, self.what = where, what


def _plain_number(x: float) -> Any:
    return float(x) if math.isfinite(x) else repr(float(x))


def _array_digest(arr: np.ndarray) -> list[Any]:
    a = np.ascontiguousarray(arr, dtype=float)
    return ["array", list(a.shape), hashlib.sha256(a.tobytes()).hexdigest()]


def _is_numeric_sequence(value: Any) -> bool:
    """A (nested) list or tuple of plain numbers, the same as an array of them."""
    if not value:
        return False
    return all((isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)))
               or (isinstance(v, (list, tuple)) and _is_numeric_sequence(v)) for v in value)


def _code_digest(code: Any, h: Any) -> None:
    """Feed a code object (bytecode, constants, names; nested code recursively, line numbers left out) to ``h``."""
    h.update(code.co_code)
    h.update(repr((code.co_argcount, code.co_kwonlyargcount, code.co_flags & 0x0F, code.co_names,
                   code.co_varnames, code.co_freevars, code.co_cellvars)).encode())
    for const in code.co_consts:
        if hasattr(const, "co_code"):
            _code_digest(const, h)
        elif isinstance(const, frozenset):
            h.update(repr(sorted(repr(c) for c in const)).encode())
        else:
            h.update(repr(const).encode())


def _global_names(code: Any) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if hasattr(const, "co_code"):
            names |= _global_names(const)
    return names


def _function_digest(fn: Any, where: str, seen: set[int]) -> list[Any]:
    """A function by module, qualified name and a hash of its code, defaults, closure values and the
    plain values of the module-level names it reads (functions of its own module recursively)."""
    module, name = getattr(fn, "__module__", None), getattr(fn, "__qualname__", "?")
    module = flat_name(module) if isinstance(module, str) else module
    if id(fn) in seen:
        return ["function", module, name]
    seen.add(id(fn))
    h = hashlib.sha256()
    _code_digest(fn.__code__, h)
    out: list[Any] = ["function", module, name, h.hexdigest()]
    out.append(_digest(fn.__defaults__ or (), f"{where} (the defaults of {name})", seen))
    out.append(_digest(fn.__kwdefaults__ or {}, f"{where} (the defaults of {name})", seen))
    cells = []
    for var, cell in zip(fn.__code__.co_freevars, fn.__closure__ or ()):
        try:
            value = cell.cell_contents
        except ValueError:  # a cell not yet filled
            value = None
        cells.append([var, _digest(value, f"{where} (the value '{var}' that {name} holds)", seen)])
    out.append(cells)
    names: list[Any] = []
    g = getattr(fn, "__globals__", {})
    for var in sorted(_global_names(fn.__code__)):
        if var not in g:
            continue
        value = g[var]
        if isinstance(value, types.ModuleType):
            names.append([var, "module", flat_name(value.__name__)])
            continue
        if isinstance(value, (types.FunctionType, type)) and str(getattr(value, "__module__", "")).split(".")[0] in _OWN_MODULES:
            names.append([var, "callable", flat_name(str(value.__module__)), str(value.__qualname__)])  # the library's: by name
            continue
        try:
            names.append([var, _digest(value, where, seen)])
        except _Unfingerprintable:  # a module-level object of its own: its name stands for it
            names.append([var, "object", flat_name(type(value).__module__), type(value).__qualname__])
    out.append(names)
    return out


def _class_digest(cls: type, where: str, seen: set[int]) -> list[Any]:
    """A class by module and qualified name; one defined outside vsa_pin and the libraries it uses
    also by the code of its methods (its bases' too)."""
    out: list[Any] = ["class", flat_name(cls.__module__), cls.__qualname__]  # by the flat layout's path: journals outlive moves
    if cls.__module__.split(".")[0] in _OWN_MODULES or id(cls) in seen:
        return out
    seen.add(id(cls))
    for klass in cls.__mro__:
        if klass.__module__.split(".")[0] in _OWN_MODULES:
            continue
        for attr, value in sorted(vars(klass).items()):
            fn = value.__func__ if isinstance(value, (staticmethod, classmethod)) else value
            if isinstance(fn, types.FunctionType):
                out.append([klass.__qualname__, attr, _function_digest(fn, where, seen)])
    return out


def _digest(value: Any, where: str, seen: set[int] | None = None) -> Any:
    """A JSON-able stand-in for ``value`` that is the same in every process for the same content,
    and differs where the content differs (every array, file content and function code included)."""
    from ..controllers.trajectory import Trajectory

    seen = set() if seen is None else seen
    if value is None or isinstance(value, (bool, np.bool_, str)):
        return value if not isinstance(value, np.bool_) else bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return _plain_number(float(value))
    if isinstance(value, complex):
        return ["complex", _plain_number(value.real), _plain_number(value.imag)]
    if isinstance(value, bytes):
        return ["bytes", hashlib.sha256(value).hexdigest()]
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf":
            return _array_digest(value)
        return ["list", [_digest(v, where, seen) for v in value.tolist()]]
    if isinstance(value, (list, tuple)):
        if _is_numeric_sequence(value):
            try:
                return _array_digest(np.asarray(value, dtype=float))
            except ValueError:  # ragged
                pass
        return ["list", [_digest(v, where, seen) for v in value]]
    if isinstance(value, Mapping):
        items = [[str(k), _digest(v, where, seen)] for k, v in value.items()]
        return ["dict", sorted(items, key=lambda kv: (kv[0], json.dumps(kv[1], sort_keys=True)))]
    if isinstance(value, (set, frozenset)):
        return ["set", sorted(json.dumps(_digest(v, where, seen), sort_keys=True) for v in value)]
    if isinstance(value, Path):
        return ["path", str(value), _sha256_file(value) if value.is_file() else None]
    if isinstance(value, Trajectory):
        return ["Trajectory", _class_digest(type(value), where, seen), _array_digest(value.times), _array_digest(value.positions)]
    if isinstance(value, enum.Enum):
        return ["enum", flat_name(type(value).__module__), type(value).__qualname__, value.name]
    if isinstance(value, type):
        return _class_digest(value, where, seen)
    if isinstance(value, types.FunctionType):
        return _function_digest(value, where, seen)
    if isinstance(value, types.MethodType):
        return ["method", _digest(value.__self__, where, seen), _function_digest(value.__func__, where, seen)]
    if isinstance(value, functools.partial):
        return ["partial", _digest(value.func, where, seen), _digest(value.args, where, seen), _digest(value.keywords, where, seen)]
    if isinstance(value, (types.BuiltinFunctionType, np.ufunc)):
        return ["builtin", getattr(value, "__module__", None), getattr(value, "__qualname__", getattr(value, "__name__", None))]
    if dataclasses.is_dataclass(value):
        return ["dataclass", _class_digest(type(value), where, seen),
                [[f.name, _digest(getattr(value, f.name), where, seen)] for f in dataclasses.fields(value) if f.compare]]
    if id(value) in seen:
        return ["cycle", type(value).__qualname__]
    state = getattr(value, "__dict__", None)
    if isinstance(state, dict) and type(value).__module__.split(".")[0] not in ("pinocchio", "builtins"):
        seen.add(id(value))
        return ["object", _class_digest(type(value), where, seen), _digest(state, where, seen)]
    raise _Unfingerprintable(where, f"{type(value).__module__}.{type(value).__qualname__}")


def _fingerprint_parts(task: Any) -> dict[str, str]:
    """What the sweep runs apart from its parameters, part by part (a short hash each): a Scenario's
    fields, its spec by content (:func:`~vsa_pin.scenario.spec_digest`); a task function by its code."""
    from .scenario import spec_digest

    def short(value: Any) -> str:
        return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:16]

    try:
        if isinstance(task, Scenario):
            parts = {"spec": spec_digest(task.spec)[:16]}
            for f in dataclasses.fields(task):
                if f.name != "spec":
                    parts[f.name] = short(_digest(getattr(task, f.name), f"Scenario {f.name}"))
            return parts
        return {"task": short(_digest(task, "the sweep's function"))}
    except _Unfingerprintable as e:
        raise ScenarioError(
            f"sweep out: {e.where} holds a {e.what}, whose effect on a run cannot be told from its content, so a "
            "resumed sweep could not tell its rows from another's; give plain values (numbers, arrays, strings, "
            "Trajectory, functions defined at the top of a module), or sweep without out="
        ) from None


def _fingerprint(task: Any, parts: Mapping[str, str] | None = None) -> str:
    """What the sweep runs, apart from its parameters: a journal from another scenario is not resumed."""
    parts = _fingerprint_parts(task) if parts is None else parts
    return f"v{FINGERPRINT_VERSION}:" + hashlib.sha256(json.dumps(dict(parts), sort_keys=True).encode()).hexdigest()[:16]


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
        if isinstance(e, StepBudgetError) or (isinstance(e, ClosedLoopError) and e.cause == "reading"):
            # a start inside an object, a reading the law cannot use: an error of the run, not the controller's divergence
            row.update(_METRIC_NAN, status="error", error=f"{type(e).__name__}: {e}")
        else:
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
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=context, initializer=_end_with_parent, initargs=(os.getpid(),))
        return pool, True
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


def _end_with_parent(parent: int) -> None:
    """A pool worker's start: end it when the sweep's process dies, which (killed) cannot shut its pool down.
    Linux: the kernel's parent-death signal; elsewhere, and should that fail, a thread watching the parent."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) == 0  # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:
        import threading

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, name="vsa_pin-parent-watch", daemon=True).start()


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
    option_names: Mapping[str, str] | None = None,
) -> Any:
    """Run ``scenario`` once per row of ``params`` and tabulate (module doc).

    Args:
        scenario: A :class:`~vsa_pin.Scenario` (a row's parameters are its overrides:
            ``kp``, ``perturbation.payload_mass``, ...), or any picklable function
            ``f(**params) -> dict`` whose dict becomes the row.
        params: ``{name: [values]}`` (every combination) or a sequence of dicts (samples);
            at most :data:`MAX_RUNS` runs.
        executor: None: a process per core (fork where the platform allows, so workers start
            warm; they end with the calling process); any ``concurrent.futures.Executor`` (a Dask
            ``Client.get_executor()`` too); or a Dask scheduler address ``"tcp://HOST:PORT"``
            (``pip install 'vsa-pin[dask]'``).
        out: A ``.parquet`` or ``.csv`` file for the table, journaled as it runs. One sweep at
            a time writes it (its journal is locked); another is refused.
        resume: Run only the rows missing from ``out``'s journal, then write the whole table.
            A journal written by another scenario (any field, the spec's files' content, a
            function's code) is refused.
        progress: A progress bar (runs done of total, ETA); default: on a terminal.
        overwrite: Replace an existing ``out`` (and its journal).
        workers: Processes of the default executor (default: every core).
        keep_logs: Also ship every run's :class:`~vsa_pin.SimLog` back, in a ``log`` column
            (memory grows with the runs; default: the metrics only).
        option_names: How messages name ``resume`` and ``overwrite`` (the command line:
            ``{"resume": "--resume", "overwrite": "--force"}``).

    Returns:
        A ``pandas.DataFrame``, one row per run in ``params``' order: the parameters,
        ``seed``, the metrics, ``status``, ``error``, ``wall_time`` [s].

    Raises:
        KeyboardInterrupt: On Ctrl-C, once the runs in flight are dropped; its message says
            how many rows the journal keeps and how to resume.
    """
    import pandas as pd

    names = {"resume": "resume=True", "overwrite": "overwrite=True", **(option_names or {})}
    params = _listed(params)
    total = _count(params)
    if total > MAX_RUNS:
        raise ScenarioError(f"sweep: {total:,} runs is more than {MAX_RUNS:,}; split the grid into sweeps of at most {MAX_RUNS:,} runs (each its own out)")
    out_path = _check_out(out, resume, overwrite, names) if out is not None else None
    if total > 100_000 and progress is not False and (progress or sys.stderr.isatty()):
        print(f"sweep: checking and preparing {total:,} runs …", file=sys.stderr, flush=True)  # about 20 s per 10⁶
    rows = grid(params)
    base_seed = 0
    if isinstance(scenario, Scenario):
        base_seed = scenario.seed or 0
        if rows:
            _check_runs(scenario, params, rows)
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
    keys = _keys(params, rows)
    seeds = [int(r["seed"]) if "seed" in r and r["seed"] is not None else _seed(base_seed, k) for r, k in zip(rows, keys)]
    if len(set(keys)) != len(keys):
        raise ScenarioError("sweep: two runs have the same parameters; give each sample a distinct value (e.g. 'seed')")

    journal: Path | None = None
    lock: _JournalLock | None = None
    parts: dict[str, str] = {}
    done: dict[str, dict[str, Any]] = {}
    if out_path is not None:
        parts = _fingerprint_parts(scenario)
        journal = journal_path(out_path)
        lock = _JournalLock(journal, out_path)
    try:
        if journal is not None and out_path is not None:
            _check_out(out_path, resume, overwrite, names)  # again, now that no other sweep can write it
            if not resume or not _journal_rows(journal):
                journal.unlink(missing_ok=True)  # overwritten, or empty (a sweep that failed before its first row)
            else:
                done = _read_journal(journal, set(keys), parts, out_path, names)
        todo = [i for i, k in enumerate(keys) if k not in done]
        results: dict[int, dict[str, Any]] = {}
        bar = _bar(len(rows), len(rows) - len(todo), progress)
        handle = _open_journal(journal, parts) if journal is not None and todo else None
        try:
            if todo:
                pool, owned = _executor(executor, workers)
                try:
                    _run_all(pool, owned, scenario, rows, seeds, keys, todo, keep_logs, results, handle, bar, executor, workers,
                             _fingerprint(scenario, parts) if parts else "")
                finally:
                    if owned:
                        pool.shutdown(wait=True, cancel_futures=True)
        except KeyboardInterrupt:
            kept = len(done) + len(results)
            if journal is None:
                raise KeyboardInterrupt(f"sweep interrupted: {len(results)} of {len(rows)} runs finished, none kept (no out)") from None
            raise KeyboardInterrupt(
                f"sweep interrupted: {kept} of {len(rows)} runs kept in {journal}; {names['resume']} runs the other {len(rows) - kept}"
            ) from None
        finally:
            if handle is not None:
                handle.close()
            if bar is not None:
                bar.close()
            if journal is not None and not _journal_rows(journal):
                journal.unlink(missing_ok=True)  # nothing finished: nothing to resume, nothing to block a rerun
        table = []
        for i, (row, key, seed) in enumerate(zip(rows, keys, seeds)):
            got = done[key] if key in done else results[i]
            table.append({**{k: _plain(v) for k, v in row.items()}, "seed": seed, **{k: v for k, v in got.items() if k not in row}})
        df = pd.DataFrame(table)
        if "seed" in df:
            df["seed"] = df["seed"].astype("int64")
        if out_path is not None:
            _write_table(df.drop(columns=["log"], errors="ignore"), out_path)
    finally:
        if lock is not None:
            lock.release()
    return df


MAX_RUNS = 1_000_000
"""The most runs one sweep takes (its rows are held in memory, and checked before the first run)."""

_GROUP_LIMIT = 100_000
"""Parameters that are checked together (module doc of :func:`_check_runs`) up to this many combinations."""


def _listed(params: Any) -> Any:
    """``params`` with every iterable of values made a list once (a generator is read only once)."""
    if isinstance(params, Mapping):
        return {k: list(v) if isinstance(v, Iterable) and not isinstance(v, (str, bytes, Mapping)) else v for k, v in params.items()}
    return list(params) if isinstance(params, Iterable) and not isinstance(params, (str, bytes)) else params


def _count(params: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> int:
    """How many runs ``params`` makes, without making them."""
    if isinstance(params, Mapping):
        n = 1
        for v in params.values():
            n *= len(v) if isinstance(v, Sized) and not isinstance(v, (str, bytes)) else 1
        return n
    return len(params) if isinstance(params, Sized) else 0


def _keys(params: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]], rows: list[dict[str, Any]]) -> list[str]:
    """The rows' keys (:func:`_key`); for a grid, put together from each value's part, made once."""
    if not isinstance(params, Mapping) or not params:
        return [_key(r) for r in rows]
    names = list(params)
    parts = [[f"{json.dumps(n)}: {_key_part(n, v)}" for v in params[n]] for n in names]
    order = sorted(range(len(names)), key=lambda i: names[i])
    return ["{" + ", ".join(combo[i] for i in order) + "}" for combo in itertools.product(*parts)]


def _group(name: str) -> str:
    """Parameters whose values are checked together: a dict field's keys; the seed with the sensors;
    the spec with what depends on the robot."""
    head = name.partition(".")[0]
    if head in ("seed", "sensors"):
        return "sensors"
    if head in ("spec", "q_des", "q0", "perturbation", "environment"):
        return "robot"
    return head


def _check_runs(scenario: Scenario, params: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]], rows: list[dict[str, Any]]) -> None:
    """Every run's names and values, before any run, without building every run: a grid's parameters
    are checked group by group (:func:`_group`; every combination inside a group up to
    :data:`_GROUP_LIMIT`, else value by value), the others at their first value; samples one by one."""
    if isinstance(params, Mapping):
        names = list(params)
        sizes = [len(rows_of) for rows_of in (list(params[n]) for n in names)]
        strides = [int(np.prod(sizes[i + 1:])) for i in range(len(names))]
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            groups.setdefault(_group(n), []).append(i)
        picked = {0}
        for members in groups.values():
            if int(np.prod([sizes[i] for i in members])) <= _GROUP_LIMIT:
                for combo in itertools.product(*(range(sizes[i]) for i in members)):
                    picked.add(sum(c * strides[i] for c, i in zip(combo, members)))
            else:
                for i in members:
                    picked.update(c * strides[i] for c in range(sizes[i]))
        chosen = sorted(picked)
    else:
        chosen = list(range(len(rows)))
    runs = []
    for i in chosen:
        try:
            runs.append(scenario.replace(**rows[i]))
        except VsaPinError as e:
            raise ScenarioError(f"sweep run {i} ({_key(rows[i])}): {e}") from None
        except (TypeError, ValueError) as e:  # a value of a type no check foresaw
            raise ScenarioError(f"sweep run {i} ({_key(rows[i])}): {type(e).__name__}: {e}") from None
    _check_with_robot(runs, [rows[i] for i in chosen], chosen)


def _check_out(out: str | Path | None, resume: bool, overwrite: bool, names: Mapping[str, str]) -> Path:
    """``out`` as a path, refused where a sweep cannot write it: its type, its folder, a finished
    table or a journal with rows (unless resumed or overwritten). An empty journal does not count."""
    out_path = Path(str(out))
    if out_path.suffix.lower() not in (".parquet", ".csv"):
        raise ScenarioError(f"sweep out {out_path}: unsupported file type '{out_path.suffix}'; choices are: .parquet, .csv")
    if not out_path.parent.is_dir():
        raise ScenarioError(f"sweep out {out_path}: the folder {out_path.parent} does not exist")
    if resume or overwrite:
        return out_path
    journal = journal_path(out_path)
    rows = _journal_rows(journal)
    if out_path.exists():
        raise ScenarioError(f"sweep out {out_path}: exists; not overwritten (use {names['resume']} to finish it, or {names['overwrite']})")
    if rows:
        raise ScenarioError(
            f"sweep out {out_path}: its journal {journal} exists and holds {rows} finished run{'s' if rows != 1 else ''} of a "
            f"sweep that did not finish; not overwritten (use {names['resume']} to finish it, or {names['overwrite']})"
        )
    return out_path


def _journal_rows(journal: Path) -> int:
    """How many rows a journal holds (0 when it does not exist)."""
    try:
        with journal.open("rb") as f:
            return sum(1 for line in f if line.startswith(b'{"key"'))
    except OSError:
        return 0


def _open_journal(journal: Path, parts: Mapping[str, str]) -> Any:
    """The journal, open to append: a new one starts with its header (what wrote it, part by part);
    an entry a kill cut short is ended, so the next starts on a line of its own."""
    handle = journal.open("a", encoding="utf-8")
    if handle.tell() == 0:
        header = {"journal": FINGERPRINT_VERSION, "task": _fingerprint(None, parts), "parts": dict(parts)}
        handle.write(json.dumps(header) + "\n")
    else:
        with journal.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                handle.write("\n")
    handle.flush()
    return handle


class _JournalLock:
    """One sweep at a time on an ``out``: an exclusive lock on ``OUT.journal.jsonl.lock``, held until
    its table is written; another sweep is refused at once. (No lock where ``fcntl`` is missing.)"""

    def __init__(self, journal: Path, out: Path) -> None:
        self.path = journal.with_name(journal.name + ".lock")
        self.fd: int | None = None
        try:
            import fcntl
        except ImportError:  # not a POSIX system
            return
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise ScenarioError(f"sweep out {out}: cannot write beside it ({e.strerror}: {self.path})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                try:
                    owner = self.path.read_text().strip()
                except OSError:
                    owner = ""
                raise ScenarioError(
                    f"sweep out {out}: another sweep{f' (process {owner})' if owner else ''} is writing it (its journal "
                    f"{journal.name} is locked); wait for it to end, or give another out"
                ) from None
            try:  # the file locked must still be the one at the path (another sweep may have removed it meanwhile)
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd

    def release(self) -> None:
        """Unlock, and remove the lock file."""
        if self.fd is not None:
            self.path.unlink(missing_ok=True)
            os.close(self.fd)
            self.fd = None


def _run_all(
    pool: Any, owned: bool, task: Any, rows: list[dict[str, Any]], seeds: list[int], keys: list[str], todo: list[int],
    keep_logs: bool, results: dict[int, dict[str, Any]], handle: Any, bar: Any, executor: Any, workers: int | None,
    fingerprint: str,
) -> None:
    """Submit every row of ``todo`` (a few per worker in flight at a time) and journal each as it finishes. A
    run whose worker died (its pool broke, taking the other runs in flight with it) runs once more on its own:
    in a fresh one-process pool (the default executor) or resubmitted (a given one); if that fails too it is "lost"."""

    def finish(i: int, row: dict[str, Any]) -> None:
        results[i] = row
        if handle is not None:
            entry = {"key": keys[i], "task": fingerprint, "row": {k: _plain(v) for k, v in row.items() if k != "log"}}
            handle.write(json.dumps(entry, default=repr) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        if bar is not None:
            bar.update(1)

    window = max(64, 4 * (workers or os.cpu_count() or 1)) if executor is None else 1024
    failed: list[int] = []
    pending: dict[cf.Future[Any], int] = {}
    queue = iter(todo)

    def fill() -> None:
        for i in queue:
            try:
                pending[pool.submit(run_row, task, rows[i], seeds[i], keep_logs)] = i
            except cf.process.BrokenProcessPool:  # a worker died while the rest were queued
                failed.append(i)
            if len(pending) >= window:
                return

    fill()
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
        fill()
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


_PART_NAMES = {"spec": "the spec's content (its text, URDF or meshes)", "task": "the function's code or values"}


def _read_journal(
    journal: Path, wanted: set[str], parts: Mapping[str, str], out: Path, names: Mapping[str, str]
) -> dict[str, dict[str, Any]]:
    """The finished rows of a journal, by run key (a line a kill cut short is skipped); a journal
    of another scenario (a field, the spec's content, a function's code …) or of an older form is refused."""
    fingerprint = _fingerprint(None, parts)
    done: dict[str, dict[str, Any]] = {}
    written: Mapping[str, str] = {}
    with journal.open(encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, start=1):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line a kill cut short: that run is not finished
            if not isinstance(entry, dict):
                continue
            if "journal" in entry:  # the header
                header = entry.get("parts")
                written = header if isinstance(header, dict) else {}
                continue
            task = entry.get("task")
            if not (isinstance(task, str) and task.startswith(f"v{FINGERPRINT_VERSION}:")):
                raise ScenarioError(
                    f"sweep out {out}: its journal {journal} (line {number}) was written by an older vsa_pin, which did not record "
                    f"the scenario's content; its rows cannot be told from another scenario's: finish it with the version that "
                    f"wrote it, or start anew with {names['overwrite']}"
                )
            if task != fingerprint:
                differ = [_PART_NAMES.get(k, k) for k in sorted(set(parts) | set(written)) if parts.get(k) != written.get(k)]
                what = f" (it differs in: {', '.join(differ)})" if written and differ else ""
                raise ScenarioError(
                    f"sweep out {out}: its journal {journal} (line {number}) was written by another scenario or task{what}; its rows "
                    f"would not be the same runs: resume only the sweep that wrote it, or start anew with {names['overwrite']}"
                )
            if entry.get("key") in wanted:
                done[entry["key"]] = entry["row"]
    return done


def _check_with_robot(runs: list[Scenario], rows: list[dict[str, Any]], index: Sequence[int]) -> None:
    """The checks that need the robot, before any run: the first run is built whole; the payload frame
    and target length of every run checked. The robots built here are the ones forked workers
    inherit, so none of them builds its own."""
    from .scenario import cached_robot

    first = runs[0]
    try:
        robot = cached_robot(first.spec)
    except ScenarioError:
        raise
    except Exception as e:  # a spec that does not load: say so before any run
        raise ScenarioError(f"sweep: the spec {first.spec} does not load: {e}") from None
    frames = {f.name for f in robot.model.frames}
    for i, sc, row in zip(index, runs, rows):
        frame = sc.perturbation.get("payload_frame")
        if frame is not None and frame not in frames:
            raise ScenarioError(f"sweep run {i} ({_key(row)}): unknown payload frame '{frame}'; frames are: {', '.join(sorted(frames))}")
        if sc.q_des is not None and not callable(sc.q_des) and not isinstance(sc.q_des, Mapping) and np.size(sc.q_des) != robot.nq:
            raise ScenarioError(f"sweep run {i} ({_key(row)}): q_des needs {robot.nq} values, one per joint ({', '.join(robot.joint_names)})")
    try:
        first.build()
    except Exception as e:
        raise ScenarioError(f"sweep run {index[0]} ({_key(rows[0])}): {type(e).__name__}: {e}") from None


def read_table(path: str | Path) -> Any:
    """A sweep's table as written by :func:`sweep` (``.parquet`` or ``.csv``), as a ``pandas.DataFrame``.

    Both read back alike, as :func:`sweep` returned the table: a vector or mapping parameter as a
    list or dict, a missing text or flag (``verdict``, ``energy_decreasing``) as None, ``error`` as
    text ("" for none).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep table")
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise ScenarioError(f"{path}: unsupported sweep table type '{path.suffix}'; choices are: .csv, .parquet")
    try:
        df = pd.read_csv(path) if suffix == ".csv" else pd.read_parquet(path)
    except ImportError:
        raise ScenarioError(f"{path}: reading parquet needs pyarrow (pip install pyarrow)") from None
    except Exception as e:  # noqa: BLE001 - pandas and pyarrow raise many kinds for a file that is not a table
        raise ScenarioError(f"{path}: not a sweep table ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'unreadable'})") from None
    for column in df.columns:
        values = df[column]
        if values.dtype.kind in "biufcmM" and not (column in _TEXT_COLUMNS and values.isna().all()):
            continue  # numbers (NaN for a missing metric), read alike from both
        cells = [None if _missing(v) else _csv_cell(v) if suffix == ".csv" else _plain(v) if isinstance(v, np.ndarray) else v
                 for v in values.tolist()]
        df[column] = pd.Series(cells, index=df.index, dtype=object)
    if "error" in df:
        df["error"] = df["error"].map(lambda v: "" if v is None else str(v))
    return df


_TEXT_COLUMNS = ("verdict", "energy_decreasing", "status", "error")
"""Columns of text or flags: all missing, a CSV reads them as numbers (NaN); they are None."""


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _csv_cell(value: Any) -> Any:
    """A CSV cell as written from the table: a list or dict back from its text; other text as is."""
    if isinstance(value, str) and value[:1] in "[{" and value[-1:] in "]}":
        import ast

        try:
            return ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return value
    return value


def _write_table(df: Any, path: Path) -> None:
    """Write the table next to itself, then move it in place (a kill never leaves half a file)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    if path.suffix.lower() == ".csv":
        df.to_csv(tmp, index=False)
    else:
        try:
            df.to_parquet(tmp, index=False)
        except ImportError:
            raise ScenarioError(f"sweep out {path}: writing parquet needs pyarrow (pip install pyarrow), or use a .csv file") from None
        except Exception as e:  # noqa: BLE001 - pyarrow's many kinds: a column parquet cannot hold (lists mixed with dicts …)
            tmp.unlink(missing_ok=True)
            raise ScenarioError(
                f"sweep out {path}: parquet cannot hold this table ({type(e).__name__}: {e}); every row is kept in "
                f"{journal_path(path)}: give a .csv out"
            ) from None
    os.replace(tmp, path)


def _bar(total: int, initial: int, progress: bool | None) -> Any:
    if progress is False:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, unit="run", desc="sweep", disable=None if progress is None else False, smoothing=0.1)
