"""End to end in a real browser: a simulated run drawn by headless Chromium (software WebGL).

The page is opened at a time in the middle of the contact (``page.html#t=...`` stops the
animation there), photographed, and compared with an empty scene: enough pixels must change
(robot, table, trail) and the arrows must show in their colours (true force blue, estimate
magenta). Same for the live server page (websocket) and the static HTML export.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from browser import changed_fraction, chromium_path, screenshot

import forceobs
from forceobs.cli import main
from forceobs.viz import View

pytestmark = [pytest.mark.skipif(chromium_path() is None,
                                 reason="chromium missing and apt-get not usable"),
              pytest.mark.slow]


def _masks(img: np.ndarray) -> tuple[int, int]:
    """(magenta-ish, blue-ish) pixel counts: the estimate's and the true force's colours."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    magenta = (r > 150) & (b > 120) & (g < r - 60) & (g < b - 40)
    blue = (b > r + 60) & (b > g + 25)
    return int(magenta.sum()), int(blue.sum())


def _shows_run(img: np.ndarray, empty: np.ndarray, *, estimate: bool = True) -> bool:
    """The checks of a drawn run: the scene changed (robot, table, trail) and the arrows show."""
    magenta, blue = _masks(img)
    arrows = magenta > 40 and blue > 200 if estimate else blue > 250
    return changed_fraction(img, empty) > 0.05 and arrows


def _first_line(proc: subprocess.Popen, timeout: float = 60.0) -> str:
    """First stdout line of ``proc``, or "" after ``timeout`` s (no hang on a silent child)."""
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    return out[0].strip() if out else ""


@pytest.fixture(scope="module")
def run(ulna7, tmp_path_factory):
    """A short simulated wipe of ulna7 with the momentum observer's estimate."""
    from forceobs.observers import estimate_residual, estimate_wrench

    d = tmp_path_factory.mktemp("browser")
    try:
        from forceobs.sim import simulate
    except ImportError:  # the simulator is not there yet: a synthetic run
        from browser import synthetic_log

        log = synthetic_log(ulna7, duration=3.0, dt=1e-3)
    else:
        log = simulate(ulna7, "wipe1", dt=1e-3, control_dt=1e-3)
    r = estimate_residual(ulna7, log, gain=1000.0)
    est = estimate_wrench(ulna7, log.q, r)
    log.save(d / "run.npz")
    np.savez(d / "est.npz", t=log.t, residual=r, force=est.values, condition=est.condition,
             settings='{"frame": "tool", "reference": "local_world_aligned"}')
    contact = np.flatnonzero(log.contact)
    assert contact.size > 100, "the run must touch the table"
    t_show = float(log.t[contact[len(contact) // 2]] - log.t[0])
    View().save_html(d / "empty.html")
    empty = screenshot((d / "empty.html").as_uri(), d / "empty.png")
    return {"dir": d, "log": log, "t": t_show, "empty": empty}


def test_the_checks_fail_on_a_blank_page(run):
    """A page that draws nothing (white, or the empty scene) must not pass the checks below."""
    d = run["dir"]
    (d / "blank.html").write_text("<!DOCTYPE html><html><body style='background:#fff'>"
                                  "</body></html>")
    blank = screenshot((d / "blank.html").as_uri(), d / "blank.png")
    for img in (blank, run["empty"]):
        assert not _shows_run(img, run["empty"])
        assert not _shows_run(img, run["empty"], estimate=False)
    # the empty scene itself rendered (Meshcat's background gradient, not a white page)
    assert changed_fraction(blank, run["empty"]) > 0.05


def test_static_html_shows_robot_and_both_arrows(ulna7, run):
    d = run["dir"]
    out = d / "run.html"
    assert main(["view", str(d / "run.npz"), "--estimate", str(d / "est.npz"),
                              "--html", str(out)]) == 0
    img = screenshot(f"{out.as_uri()}#t={run['t']:.3f}", d / "run.png")
    assert changed_fraction(img, run["empty"]) > 0.05  # robot, table, trail: not a blank page
    magenta, blue = _masks(img)
    assert magenta > 40  # the estimated force arrow (thin, opaque)
    assert blue > 200  # the true force arrow around it (wide, translucent)
    assert _masks(run["empty"])[0] == 0
    assert _shows_run(img, run["empty"])


def test_static_html_true_force_arrow(ulna7, run):
    d = run["dir"]
    out = forceobs.viz.save_run_html(ulna7, run["log"], path=d / "truth.html")
    img = screenshot(f"{out.as_uri()}#t={run['t']:.3f}", d / "truth.png")
    assert changed_fraction(img, run["empty"]) > 0.05
    assert _masks(img)[1] > 250  # the blue true-force arrow (the scene hides Meshcat's axes)
    assert _shows_run(img, run["empty"], estimate=False)


def test_live_server_page_shows_robot_and_arrows(run):
    d = run["dir"]
    # Ctrl-C as at a terminal, even when the suite runs in the background (a shell without job
    # control starts background jobs with SIGINT ignored, and the view would inherit that)
    proc = subprocess.Popen([sys.executable, "-m", "forceobs", "view", str(d / "run.npz"),
                             "--estimate", str(d / "est.npz")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = _first_line(proc)
        assert line.startswith("open http://127.0.0.1:"), (line, proc.stderr.read()
                                                           if proc.poll() is not None else "")
        url = line.split()[1]
        img = screenshot(f"{url}#t={run['t']:.3f}", d / "live.png")
        assert changed_fraction(img, run["empty"]) > 0.05
        magenta, blue = _masks(img)
        assert magenta > 40 and blue > 200
    finally:
        proc.send_signal(signal.SIGINT)
        try:                            # a hang guard, not a time limit (loaded machines)
            rc = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
    assert rc == 0, proc.stderr.read()
