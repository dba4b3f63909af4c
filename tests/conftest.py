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
def panda_hand_push(panda):
    """A push on the Panda's hand while the arm moves, 3.3 mm from the nearest surface sample of
    the localizer (seed 0, 5 mm), on a face where the point is determined to 0.3 mm (benchmark
    case 10 of benchmarks/localize.py): ``(push, log)``, the log with encoder noise."""
    from forceobs.sim.pushes import Push, simulate_pushes

    push = Push("panda_hand", [-0.0297, 0.0058, 0.0138], [37.46, -11.99, -6.41], start=0.1,
                duration=0.5, rise=0.05)
    q0 = np.array([-0.2624, 0.1144, -1.2055, -1.3503, -0.692, 2.5716, -1.3323])
    log = simulate_pushes(panda, [push], q0=q0, duration=0.7, noise="encoder", seed=1010,
                          amplitude=np.array([0.25, 0.2, 0.23, 0.21, 0.11, 0.12, 0.13]),
                          frequency=np.array([0.59, 0.57, 0.33, 0.31, 0.4, 0.42, 0.38]),
                          phase=np.array([0.72, 0.56, 2.63, 4.92, 4.49, 2.49, 2.74]))
    return push, log


@pytest.fixture(scope="session")
def ulna7_push(ulna7):
    """A 30 N push on ulna7's link6 at a known point while the arm moves: ``(push, log)``, the
    log with encoder noise."""
    from groundtruth import ULNA7_MOTION, ULNA7_Q0

    from forceobs.sim.pushes import Push, simulate_pushes

    push = Push("link6", [0.0331, 0.0114, 0.03], [-30.0, -4.0, 5.0], start=0.1, duration=0.4,
                rise=0.05)
    log = simulate_pushes(ulna7, [push], q0=ULNA7_Q0, duration=0.6, noise="encoder", seed=3,
                          **ULNA7_MOTION)
    return push, log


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
