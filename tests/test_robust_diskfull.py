"""A full disk: every writer fails with one line and exit 2, and leaves no partial file.

The disk is a 64 kB tmpfs (root only; skipped elsewhere) that the test fills with a file of its
own first, so that even a writer of a few bytes meets ENOSPC.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from forceobs.cli import main


@pytest.fixture(scope="module")
def full_disk(tmp_path_factory):
    where = tmp_path_factory.mktemp("full")
    mnt = where / "disk"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip()})")
    try:
        filler = mnt / "filler"
        fd = os.open(filler, os.O_WRONLY | os.O_CREAT)   # fill every block
        try:
            for size in (4096, 512, 1):
                while True:
                    try:
                        os.write(fd, b"\0" * size)
                    except OSError:
                        break
        finally:
            os.close(fd)
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    import forceobs
    from forceobs.sim import simulate

    path = tmp_path_factory.mktemp("log") / "run.npz"
    simulate(forceobs.load_robot("ulna7"), "wipe1", dt=2e-3, control_dt=2e-3,
             progress=False).save(path)
    return path


def _writers(log: Path, disk: Path) -> dict[str, list]:
    robot = ["--robot", "ulna7"]
    return {
        "simulate-npz": ["simulate", *robot, "--trajectory", "wipe1", "--dt", "2e-3",
                         "--control-dt", "2e-3", "--out", disk / "sim.npz"],
        "simulate-csv": ["simulate", *robot, "--trajectory", "wipe1", "--dt", "2e-3",
                         "--control-dt", "2e-3", "--out", disk / "sim.csv"],
        "observe-npz": ["observe", log, *robot, "--out", disk / "est.npz"],
        "observe-csv": ["observe", log, *robot, "--out", disk / "est.csv"],
        "detect": ["detect", log, *robot, "--out", disk / "det.npz"],
        "identify": ["identify", log, *robot, "--v-min", "1e-3", "--out", disk / "fr.json"],
        "view-html": ["view", log, *robot, "--html", disk / "run.html"],
        "sweep": ["sweep", "--log", log, "--levels", "0,1", "--quiet", "--no-view",
                  "--out", disk / "sweep"],
    }


WRITERS = ["simulate-npz", "simulate-csv", "observe-npz", "observe-csv", "detect", "identify",
           "view-html", "sweep"]


@pytest.mark.parametrize("writer", WRITERS)
def test_every_writer_fails_whole_on_a_full_disk(full_disk, run_log, capsys, writer):
    argv = [str(a) for a in _writers(run_log, full_disk)[writer]]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [x for x in err.splitlines() if x.strip() and "warning" not in x]
    assert len(lines) == 1 and lines[0].startswith("forceobs: error:"), err
    assert "No space left on device" in err
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]   # nothing partial, hidden


def test_a_full_disk_is_one_line_on_stderr_of_the_real_command(full_disk, run_log):
    """In a process of its own: the writer numpy left open prints no 'Exception ignored'."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    done = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(run_log), "--robot",
                           "ulna7", "--out", str(full_disk / "est.npz")], capture_output=True,
                          text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "No space left on device" in done.stderr, done.stderr
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]
