"""The README's tour runs as written: its commands are read from README.md itself and run in a
fresh folder that holds only the shipped ``examples/``, one after the other, as a new user would."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _block(marker: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(rf"<!-- {marker} -->\n```[a-z]*\n(.*?)\n```", text, re.S)
    assert m, f"README.md has no block after <!-- {marker} -->"
    return m.group(1)


def tour_commands() -> list[list[str]]:
    """The tour's forceobs commands, comments removed (``source .venv/...`` is the shell's)."""
    out = []
    for line in _block("tour").splitlines():
        words = shlex.split(line, comments=True)
        if not words or words[0] == "source":
            continue
        assert words[0] == "forceobs", f"a tour line that is not a forceobs command: {line!r}"
        out.append(words[1:])
    return out


def test_the_tour_is_there_and_says_what_it_runs():
    cmds = tour_commands()
    assert len(cmds) >= 10
    names = [c[0] for c in cmds]
    for needed in ("simulate", "observe", "sweep", "identify", "detect", "localize", "view"):
        assert needed in names
    # every input of the tour is shipped or made by an earlier command
    made: set[str] = set()
    for c in cmds:
        for i, w in enumerate(c):
            if w in ("--out", "--simulate", "--html") and i + 1 < len(c):
                made.add(c[i + 1])
        for w in c[1:2]:  # the positional input
            if not w.startswith("-") and w not in made and c[0] != "robot":
                assert (ROOT / w).exists(), f"{c[0]} reads {w}, which nothing makes or ships"


@pytest.mark.slow
def test_the_tour_runs_verbatim(tmp_path):
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for argv in tour_commands():
        proc = subprocess.run([sys.executable, "-m", "forceobs", *argv], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, (argv, proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr, (argv, proc.stderr[-2000:])
    for name in ("run.npz", "est.npz", "run.html", "sweep1/index.html", "free.npz",
                 "friction.json", "vendor.npz", "det.npz", "loc.npz", "loc.html"):
        assert (tmp_path / name).is_file(), name
    # the Python snippet on the tour's run: the force in contact against the simulated truth
    code = _block("tour-python")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    err = np.array([float(x) for x in proc.stdout.strip().strip("[]").split()])
    assert err.shape == (3,) and np.all(err < 0.05), proc.stdout  # the README says about 0.01 N
