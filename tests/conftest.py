"""Shared fixtures: small robots loaded once per session, and a seeded generator."""

from __future__ import annotations

import importlib
import os
import re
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


#: Test files whose text matches this may reach the compiled contact kernels (numba).
_KERNEL_USERS = re.compile(r"locali[sz]|isolat|detect|ContactLocalizer|--pushes|pair")


@pytest.fixture(scope="session", autouse=True)
def _contact_kernels(request: pytest.FixtureRequest) -> None:
    """Compile the contact kernels (numba, ``cache=True``) once per session, before the first
    test, when the session runs a test that may use them: the compile (once per checkout; then
    loaded from ``__pycache__`` beside kernel.py in ~1 s) is charged to this fixture, not to
    whichever test calls them first."""
    files = {Path(str(item.fspath)) for item in request.session.items}
    if not any(_KERNEL_USERS.search(f.read_text(errors="ignore")) for f in files if f.is_file()):
        return
    from forceobs.observers.contact.localize import ContactLocalizer

    robot = forceobs.load_robot("ulna7")
    loc = ContactLocalizer(robot)                        # loads or compiles the localizer's
    nv = robot.nv
    bands = np.ones(nv)
    bands.flags.writeable = False                        # the batch path's read-only bands:
    loc._scores(np.array([0]), loc.core.kinematics(robot.neutral()), np.zeros(nv), bands)  # 2nd
    isolate = importlib.import_module("forceobs.observers.contact.isolate")
    isolate._misfit(np.zeros((1, 6, nv)), np.zeros((1, nv)), np.ones((1, nv)))   # and the link's
