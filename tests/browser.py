"""Headless Chromium for the viewer tests (playwright driving Debian's chromium, no download)."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable

import numpy as np
import pytest

ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
PATIENCE_MS = 300_000
"""How long [ms] playwright waits for a page, a screenshot or the browser's start: only a guard against a hang."""


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def require_browser():  # type: ignore[no-untyped-def]
    """playwright's sync API and a Chromium, or a visible skip (a failure where CI asks for the browser)."""
    missing = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing = "playwright is not installed (pip install playwright)"
        sync_playwright = None
    if missing is None and chromium_path() is None:
        missing = "no Chromium on PATH (apt-get install chromium)"
    if missing:
        if os.environ.get("VSA_PIN_REQUIRE_BROWSER"):
            pytest.fail(f"browser tests required but {missing}")
        pytest.skip(missing)
    return sync_playwright


def pixels(png: bytes) -> np.ndarray:
    """RGB array of a screenshot."""
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def robot_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the solid (white/grey/black) robot: not the blue background gradient."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (np.abs(r - b) < 40) & (np.abs(g - b) < 40) & ((r > 170) | (r < 70))


def colour_mask(img: np.ndarray, colour: str) -> np.ndarray:
    """Pixels tinted by a ghost: orange (θ), green (q̄) or blue-violet (q_d)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    if colour == "orange":
        return (r > b + 50) & (r > g + 15)
    if colour == "green":
        return (g > r + 40) & (g > b + 10)
    raise ValueError(colour)


def wait_for(page, condition: Callable[[np.ndarray], bool], timeout: float = 300.0) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Screenshots until ``condition`` holds on one (the scene streams in), or the last one.

    ``timeout`` [s] only guards against a scene that never comes: the wait ends as soon as the page
    shows what is asked, so a loaded machine waits longer instead of failing.
    """
    end = time.monotonic() + timeout
    img = pixels(page.screenshot())
    while not condition(img) and time.monotonic() < end:
        page.wait_for_timeout(1000)
        img = pixels(page.screenshot())
    return img
