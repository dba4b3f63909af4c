"""Signals: a kill or a closed terminal stops every command like Ctrl-C (clean-up, status
128 + signal), the sweep's workers never outlive it, the view stops when signalled at start-up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1",
       "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}


def _group(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``, read from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d))
    return out


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(x) for x in fh.read().split()]
    except OSError:
        return []


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "forceobs", *argv], cwd=cwd, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _until(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return False


def _finish(proc: subprocess.Popen) -> None:
    """Kill what is left of the group this test started (its own session)."""
    for pid in _group(proc.pid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if proc.poll() is None:
        proc.wait()


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_a_killed_sweep_leaves_no_worker_and_no_partial_file(tmp_path, sig):
    """Killed while its two workers simulate: it exits at once with 128 + signal, its workers
    are gone with it (they used to run on for minutes, holding the caller's pipes), and neither
    a hidden temporary cache file nor a temporary folder stays."""
    proc = _start(["sweep", "--trajectory", "wipe1,wipe2", "--dt", "2e-4", "--levels", "0,1",
                   "--jobs", "2", "--no-view", "--quiet", "--out", "D"], tmp_path)
    try:
        assert _until(lambda: len(_children(proc.pid)) >= 2 or proc.poll() is not None, 60)
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.5)                                   # the workers are simulating
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=30)             # EOF: no worker holds the pipe
        rc = proc.returncode
        assert rc == 128 + getattr(signal, sig), err
        assert f"stopped ({sig})" in err and "Traceback" not in err
        assert _until(lambda: not _group(proc.pid), 10), _group(proc.pid)
        left = [p.name for p in tmp_path.rglob(".*") if p.name != ".forceobs-cache"]
        assert left == []
        # no log half-simulated: a simulation that finished before the signal stays whole in
        # cache/ for --resume (docs/sweep.md); none is cut short
        for sim in tmp_path.rglob("sim-*.npz"):
            with np.load(sim, allow_pickle=False) as z:
                assert all(z[k].size >= 0 for k in z.files) and "t" in z.files, sim
    finally:
        _finish(proc)


def test_a_sweep_killed_in_its_report_stage_leaves_no_temporary_folder(tmp_path):
    proc = _start(["sweep", "--trajectory", "wipe1,wipe2", "--dt", "1e-3", "--levels", "0,1",
                   "--jobs", "2", "--no-view", "--quiet", "--out", "D"], tmp_path)
    try:
        tmp_dirs = lambda: [p for p in (tmp_path / "D").glob(".D.*.tmp")]  # noqa: E731
        assert _until(lambda: tmp_dirs() or proc.poll() is not None, 120)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        rc = proc.returncode
        assert rc == 128 + signal.SIGTERM, err
        assert tmp_dirs() == []
        assert _until(lambda: not _group(proc.pid), 10), _group(proc.pid)
    finally:
        _finish(proc)


def test_sigkill_of_the_sweep_takes_its_workers_with_it(tmp_path):
    """PR_SET_PDEATHSIG: even a parent that cannot clean up (SIGKILL) leaves no worker."""
    proc = _start(["sweep", "--trajectory", "wipe1,wipe2", "--dt", "2e-4", "--levels", "0,1",
                   "--jobs", "2", "--no-view", "--quiet", "--out", "D"], tmp_path)
    try:
        assert _until(lambda: len(_children(proc.pid)) >= 2 or proc.poll() is not None, 60)
        workers = _children(proc.pid)
        proc.kill()
        proc.wait(timeout=10)
        assert _until(lambda: not set(workers) & set(_group(proc.pid)), 10)
    finally:
        _finish(proc)


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    import forceobs
    from forceobs.sim import simulate

    path = tmp_path_factory.mktemp("log") / "run.npz"
    simulate(forceobs.load_robot("ulna7"), "wipe1", dt=2e-3, control_dt=2e-3,
             progress=False).slice(0, 200).save(path)
    return path


@pytest.mark.parametrize("delay", [0.3, 1.0, 1.3, 1.6, 1.9, 2.2, 2.6])
def test_view_signalled_during_start_up_stops_and_leaves_nothing(run_log, tmp_path, delay):
    """A SIGTERM at any moment of the start-up (trimesh's import swallows the exception of the
    first one) stops the view (it used to serve on until SIGKILL): no server runs on, no meshcat
    log stays in TMPDIR."""
    env = {**ENV, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "forceobs", "view", str(run_log),
                             "--no-play"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
        rc = proc.returncode
        # -15: killed while Python imported forceobs, before the CLI ran (nothing to clean up)
        assert rc in (128 + signal.SIGTERM, -signal.SIGTERM), err
        assert "Traceback" not in err
        assert list(tmp_path.glob("forceobs-meshcat-*")) == []
        assert _until(lambda: not _servers_of(proc.pid), 10)
    finally:
        _finish(proc)
        for p in _servers_of(proc.pid):                   # the server runs in its own session
            os.kill(p, signal.SIGKILL)


def _servers_of(parent: int) -> list[int]:
    """Live Meshcat bridge processes started for ``parent`` (``--parent PID`` on their line)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                argv = fh.read().split(b"\0")
        except OSError:
            continue
        if b"forceobs.viz._bridge" in argv and str(parent).encode() in argv and _alive(int(d)):
            out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture(scope="module")
def long_log(tmp_path_factory) -> Path:
    """200 s of a moving ulna7 at 1 kHz (its CSV estimate takes seconds to write)."""
    import json

    import numpy as np

    t = np.arange(200_001) * 1e-3
    q = 0.3 * np.sin(np.outer(t, np.linspace(0.5, 1.5, 7)))
    v = np.cos(np.outer(t, np.linspace(0.5, 1.5, 7))) * 0.3 * np.linspace(0.5, 1.5, 7)
    path = tmp_path_factory.mktemp("long") / "run.npz"
    np.savez(path, t=t, q=q, v=v, tau=np.zeros_like(q),
             settings=np.array(json.dumps({"robot": "ulna7"})))
    return path


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_observe_killed_while_writing_leaves_no_hidden_file(long_log, tmp_path, sig):
    """Signalled while its hidden temporary .est.*.csv is being written: it is removed (it used
    to stay beside --out) and the command exits with 128 + signal."""
    proc = _start(["observe", str(long_log), "--robot", "ulna7", "--out", "est.csv"], tmp_path)
    try:
        assert _until(lambda: list(tmp_path.glob(".est.*")) or proc.poll() is not None, 120)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 128 + getattr(signal, sig), err
        assert sorted(p.name for p in tmp_path.iterdir()) == []
    finally:
        _finish(proc)


@pytest.mark.parametrize("wrapped", ["SIGTERM", "ctrl-c"])
def test_a_stop_python_wrapped_on_its_way_up_is_still_a_stop(monkeypatch, capsys, wrapped):
    """A SIGTERM that lands while an import creates a class (matplotlib's, in a sweep) reaches
    the CLI as "RuntimeError: Error calling __set_name__", raised from the Stopped: it exits
    with 128 + 15 (130 for Ctrl-C) and one line, not a traceback and status 1."""
    import argparse

    from forceobs.cli import app
    from forceobs.signals import Stopped

    def command(args):
        class Descriptor:
            def __set_name__(self, owner, name):
                raise Stopped(signal.SIGTERM) if wrapped == "SIGTERM" else KeyboardInterrupt

        type("Tfm", (), {"height": Descriptor()})         # what a class body does on import
        return 0

    parser = argparse.ArgumentParser()
    parser.set_defaults(func=command, command="x")
    monkeypatch.setattr(app, "build_parser", lambda: parser)
    status = app.main([])
    err = capsys.readouterr().err
    assert status == (128 + signal.SIGTERM if wrapped == "SIGTERM" else 130)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
