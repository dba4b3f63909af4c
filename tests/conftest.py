"""Shared fixtures: small robots loaded once per session, and a seeded generator."""

from __future__ import annotations

import os
from pathlib import Path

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


#: The real UR10e logs beside the checkout (``../shared/data/ur10e``); CI lays shared/ beside
#: its clone as well. Tests that need them skip when the folder is absent.
#: ``FORCEOBS_UR10E_DATA`` points elsewhere (e.g. from a git worktree).
UR10E_DATA = Path(os.environ.get("FORCEOBS_UR10E_DATA") or
                  Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ur10e")


@pytest.fixture(scope="session")
def ur10e_data() -> Path:
    """The folder of the real UR10e logs; skips the test when it is not there."""
    if not (UR10E_DATA / "ur10e.urdf").is_file():
        pytest.skip(f"real UR10e logs not found at {UR10E_DATA}")
    return UR10E_DATA
