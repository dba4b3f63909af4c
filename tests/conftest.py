"""Shared fixtures: small robots loaded once per session, and a seeded generator."""

from __future__ import annotations

import numpy as np
import pytest

import forceobs


@pytest.fixture(scope="session")
def ulna7() -> forceobs.Robot:
    return forceobs.load_robot("ulna7")


@pytest.fixture(scope="session")
def panda() -> forceobs.Robot:
    return forceobs.load_robot("panda")


@pytest.fixture(scope="session")
def pendulum() -> forceobs.Robot:
    return forceobs.load_robot("double_pendulum")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
