"""The public API: every exported name resolves, the list is sorted, the import is light."""

from __future__ import annotations

import subprocess
import sys

import forceobs

#: Where each public name lives, by the layout of docs/design.md (written here, not read from the
#: package's lazy table).
HOME = {
    "errors": ["ConvergenceError", "DescriptionError", "ForceobsError", "ForceobsWarning",
               "FrameNotFound", "InvalidParameter", "LogError", "RobotModelError",
               "UnknownRobot"],
    "friction": ["CoulombViscous", "FrictionModel", "load_friction"],
    "io": ["JointLog", "load_log"],
    "model": ["Dynamics", "Robot", "RobotDescription", "available_robots", "load_robot"],
    "observers": ["MomentumObserver", "WrenchEstimate", "WrenchEstimator", "estimate_wrench",
                  "estimate_residual", "ContactDetector", "ContactLocalizer", "detect_contact",
                  "localize_contact"],
    "identification": ["FrictionFit", "identify_friction"],
    "sensitivity": ["SweepResult", "SweepSettings", "run_sweep"],
    "sim": ["simulate"],
    "viz": ["View", "save_run_html"],
}


def test_all_names_resolve_to_their_homes_and_are_sorted():
    assert forceobs.__all__ == sorted(forceobs.__all__)
    for folder, names in HOME.items():
        for name in names:
            assert name in forceobs.__all__, name
            obj = getattr(forceobs, name)
            assert obj.__name__ == name, name
            assert obj.__module__.startswith(f"forceobs.{folder}"), (name, obj.__module__)
    for name in set(forceobs.__all__) - {"__version__"}:   # names added later too
        module = getattr(forceobs, name).__module__
        assert any(module.startswith(f"forceobs.{folder}") for folder in HOME), (name, module)
    assert set(forceobs.__all__) <= set(dir(forceobs))
    from forceobs.friction import PRESETS

    assert {"ulna7", "panda"} <= set(PRESETS)       # the thesis' arm, the Panda
    # the version is the one of pyproject.toml
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "pyproject.toml").read_text()
    assert forceobs.__version__ == re.search(r'^version = "(.+)"', text, re.M).group(1)


def test_plain_import_does_not_load_the_heavy_parts():
    code = ("import sys, forceobs; heavy = [m for m in ('meshcat', 'casadi', 'matplotlib', "
            "'dask', 'forceobs.sim', 'forceobs.viz') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _clean_env():
    import os

    return {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}


def test_import_leaves_the_users_threads_alone_and_the_cli_takes_one():
    import subprocess
    import sys

    code = ("import os, forceobs, threadpoolctl\n"
            "assert 'OPENBLAS_NUM_THREADS' not in os.environ\n"
            "from forceobs.cli import blas_threads_limited\n"
            "blas = lambda: [i['num_threads'] for i in threadpoolctl.threadpool_info()"
            " if i['user_api'] == 'blas']\n"
            "before = blas()\n"
            "with blas_threads_limited():\n"
            "    inside = blas()\n"
            "print(max(before), max(inside))\n")
    out = subprocess.run([sys.executable, "-c", code], env=_clean_env(), capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    before, inside = int(out[0]), int(out[1])
    assert inside == 1   # the library's default here is one per core (2): the limit made it 1
    assert before >= inside
