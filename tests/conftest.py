"""Shared fixtures: both backends, the shipped Panda spec, a Panda with every spring type, a seeded RNG.

A module whose results depend on the backend marks itself
``pytestmark = pytest.mark.usefixtures("backend")``: each of its tests then runs on the
pure-Python and on the compiled backend, and every robot it builds (the fixtures below
included) uses that backend. Where the kernel was not built the compiled runs skip
visibly, unless ``VSA_PIN_REQUIRE_NATIVE`` is set (CI), where they fail.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import vsa_pin
from vsa_pin.backends import available_backends, default_backend, set_default_backend

from .browser import ARGS, chromium_path, require_browser
from .helpers import DATA, ROBOTS

HAVE_KERNEL = "native" in available_backends()
if not HAVE_KERNEL and os.environ.get("VSA_PIN_REQUIRE_NATIVE"):
    raise RuntimeError("VSA_PIN_REQUIRE_NATIVE is set but vsa_pin._kernel does not load")

_robots: dict[tuple[Path, str | None], vsa_pin.VSARobot] = {}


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
        b = p.chromium.launch(executable_path=chromium_path(), headless=True, args=ARGS)
        yield b
        b.close()
