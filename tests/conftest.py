"""Shared fixtures: both backends, the shipped Panda spec, a Panda with every spring type, a seeded RNG, an example script run in-process.

A module whose results depend on the backend marks itself
``pytestmark = pytest.mark.usefixtures("backend")``: each of its tests then runs on the
pure-Python and on the compiled backend, and every robot it builds (the fixtures below
included) uses that backend. Where the kernel was not built the compiled runs skip
visibly, unless ``VSA_PIN_REQUIRE_NATIVE`` is set (CI), where they fail.

The suite runs on one worker process per core (pytest-xdist, ``-n auto`` in pyproject's addopts);
a run that picks tests by name (``file::test`` or ``-k``) runs in-process, as does ``-n 0``.
The browser tests share one worker, so one Chromium renders at a time.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import vsa_pin
from vsa_pin.backends import available_backends, default_backend, set_default_backend

from .browser import ARGS, PATIENCE_MS, chromium_path, require_browser
from .helpers import DATA, ROBOTS, ROOT

HAVE_KERNEL = "native" in available_backends()
if not HAVE_KERNEL and os.environ.get("VSA_PIN_REQUIRE_NATIVE"):
    raise RuntimeError("VSA_PIN_REQUIRE_NATIVE is set but vsa_pin._kernel does not load")

_robots: dict[tuple[Path, str | None], vsa_pin.VSARobot] = {}


def pytest_addoption(parser: pytest.Parser, pluginmanager: pytest.PytestPluginManager) -> None:
    """Without pytest-xdist (or with ``-p no:xdist``) the options pyproject's addopts give it are accepted and ignored."""
    if not pluginmanager.has_plugin("xdist"):
        group = parser.getgroup("xdist", "distributed testing (pytest-xdist is not loaded: the tests run in this process)")
        add = getattr(group, "_addoption", group.addoption)  # as xdist does: pytest keeps lowercase short options for itself
        add("-n", "--numprocesses", dest="numprocesses", default=None, help="ignored without pytest-xdist")
        group.addoption("--dist", dest="dist", default="no", help="ignored without pytest-xdist")


@pytest.hookimpl(optionalhook=True)  # a hook of pytest-xdist, absent without it
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto``: no workers for tests picked by name (starting a worker, which imports Pinocchio, takes longer than
    most tests); else xdist's own count, one per core (``PYTEST_XDIST_AUTO_NUM_WORKERS`` overrides both)."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None
    if config.option.keyword or any("::" in arg for arg in config.args):
        return 0
    return None


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests that drive Chromium go to one worker (``--dist loadgroup``): one browser at a time, launched once per module."""
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("browser"))


@pytest.fixture(params=["python", "native"])
def backend(request: pytest.FixtureRequest) -> Iterator[str]:
    """The backend every robot of the test is built with."""
    if request.param == "native" and not HAVE_KERNEL:
        pytest.skip("vsa_pin._kernel was not built (pure-Python install)")
    before = default_backend()
    set_default_backend(request.param)
    try:
        yield request.param
    finally:
        set_default_backend(before)


def _shared(path: Path) -> vsa_pin.VSARobot:
    """One robot per spec and backend for the whole session."""
    key = (path, default_backend())
    if key not in _robots:
        _robots[key] = vsa_pin.load_robot(path)
    return _robots[key]


@pytest.fixture
def panda() -> vsa_pin.VSARobot:
    return _shared(ROBOTS / "panda.yaml")


@pytest.fixture
def panda_mixed() -> vsa_pin.VSARobot:
    return _shared(DATA / "panda_mixed.yaml")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    """A headless Chromium for the viewer's browser tests (skipped without one, unless CI requires it)."""
    sync_playwright = require_browser()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), headless=True, args=ARGS, timeout=PATIENCE_MS)
        new_page = b.new_page

        def patient_page(*args, **kwargs):  # type: ignore[no-untyped-def]
            page = new_page(*args, **kwargs)
            page.set_default_timeout(PATIENCE_MS)  # playwright's 30 s for a page load or a screenshot: too short on a loaded machine
            return page

        b.new_page = patient_page  # type: ignore[method-assign]
        yield b
        b.close()


@pytest.fixture
def example(monkeypatch, capsys):  # type: ignore[no-untyped-def]
    """Runs examples/SCRIPT ARGS as ``python examples/SCRIPT ARGS`` does, in this process: (exit status, stdout, stderr)."""
    import runpy

    monkeypatch.syspath_prepend(str(ROOT / "examples"))

    def run(script: str, *args: str) -> tuple[int, str, str]:
        path = ROOT / "examples" / script
        monkeypatch.setattr(sys, "argv", [str(path), *args])
        try:
            runpy.run_path(str(path), run_name="__main__")
            code = 0
        except SystemExit as done:
            code = done.code if isinstance(done.code, int) else int(done.code is not None)
        finally:
            if "matplotlib.pyplot" in sys.modules:
                sys.modules["matplotlib.pyplot"].close("all")
        out, err = capsys.readouterr()
        return code, out, err

    return run
