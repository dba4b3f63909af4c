"""A script in benchmarks/ runs with that folder first on ``sys.path``: a script named like a
module that a dependency imports (``coverage``, which numba probes) breaks every benchmark that
compiles a kernel. Import the heavy dependencies the way a benchmark does, and compile."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"

PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
import numpy, scipy.optimize, pinocchio, matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot
import numba
print(numba.njit(lambda x: x + 1)(1))
"""


def test_no_benchmark_script_shadows_a_module_the_dependencies_import():
    stems = {p.stem for p in BENCH.glob("*.py")}
    assert not stems & set(sys.stdlib_module_names), stems & set(sys.stdlib_module_names)
    run = subprocess.run([sys.executable, "-c", PROBE, str(BENCH)], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0 and run.stdout.strip() == "2", run.stderr[-2000:]
