"""Shared fixtures: the shipped Panda spec, a Panda with every spring type, a seeded RNG."""

from __future__ import annotations

import numpy as np
import pytest

import vsa_pin

from .helpers import DATA, ROBOTS


@pytest.fixture(scope="session")
def panda() -> vsa_pin.VSARobot:
    return vsa_pin.load_robot(ROBOTS / "panda.yaml")


@pytest.fixture(scope="session")
def panda_mixed() -> vsa_pin.VSARobot:
    return vsa_pin.load_robot(DATA / "panda_mixed.yaml")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
