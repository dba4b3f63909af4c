"""Test helpers for the browser view: headless Chromium screenshots and a synthetic run.

Chromium is Debian's ``chromium`` package; :func:`chromium_path` installs it with apt-get (update
first) only when it is missing (CI starts from a clean machine and runs as root), and gives
``None`` when that cannot be done, so the browser tests skip. WebGL renders
in software (SwiftShader) with the flags of issue 9.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--no-first-run"]


@functools.lru_cache(maxsize=1)
def chromium_path() -> Path | None:
    """Chromium's executable, installing Debian's package when missing; ``None`` if impossible.

    Looked up once per session: ``/usr/bin/chromium`` or ``chromium`` on PATH. Only when neither
    exists, and only as root with apt-get: ``apt-get update``, then ``apt-get install -y
    chromium``. A failed or timed-out install gives ``None`` (the browser tests skip).
    """
    found = shutil.which("chromium")
    if CHROMIUM.exists() or found:
        return CHROMIUM if CHROMIUM.exists() else Path(found)
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        return None
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    try:
        for cmd in (["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
            subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           stdin=subprocess.DEVNULL, timeout=900, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return CHROMIUM if CHROMIUM.exists() else None


def screenshot(url: str, out: Path, *, size: tuple[int, int] = (640, 480),
               wait_ms: int = 6000, timeout: float = 120.0) -> np.ndarray:
    """Open ``url`` in headless Chromium, wait ``wait_ms`` of page time, return RGB (H, W, 3).

    ``--virtual-time-budget`` lets the page run its scripts and animation frames before the
    shot; a live page also needs real time for the websocket, so ``--timeout`` is passed too.
    """
    exe = chromium_path()
    if exe is None:
        raise RuntimeError("chromium is not installed and cannot be installed here")
    with tempfile.TemporaryDirectory(prefix="forceobs-chromium-") as profile:
        args = [str(exe), *FLAGS, f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}", f"--screenshot={out}",
                f"--virtual-time-budget={wait_ms}", "--hide-scrollbars", url]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, check=False)
    if not out.is_file():
        raise RuntimeError(f"chromium wrote no screenshot (exit {proc.returncode}): "
                           f"{proc.stderr[-600:]}")
    import matplotlib.image as mpimg

    img = mpimg.imread(str(out))
    if img.dtype != np.uint8:
        img = (np.asarray(img)[..., :3] * 255).round().astype(np.uint8)
    return np.asarray(img)[..., :3]


def color_fraction(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> float:
    """Fraction of pixels within ``tol`` (per channel) of ``rgb``."""
    d = np.abs(img.astype(int) - np.asarray(rgb, int)).max(axis=2)
    return float((d <= tol).mean())


def changed_fraction(img: np.ndarray, empty: np.ndarray, tol: int = 24) -> float:
    """Fraction of pixels that differ from the empty scene by more than ``tol``."""
    h = min(img.shape[0], empty.shape[0])
    w = min(img.shape[1], empty.shape[1])
    d = np.abs(img[:h, :w].astype(int) - empty[:h, :w].astype(int)).max(axis=2)
    return float((d > tol).mean())


def synthetic_log(robot, duration: float = 3.0, dt: float = 0.01, force: float = 30.0):
    """A joint-space motion of ``robot`` with a fake contact in the middle third.

    The wrench is ``force`` N along +z (world) at the tool frame while in contact; the table is
    horizontal at the tool's mean contact height, so the trail touches it.
    """
    import pinocchio as pin

    from forceobs import JointLog

    t = np.arange(0.0, duration, dt)
    n, nq = len(t), robot.nq
    q0 = robot.neutral()
    q0[1 % nq] = 0.6
    if nq > 3:
        q0[3] = 1.2
    q = np.tile(q0, (n, 1))
    q[:, 0] += 0.6 * np.sin(2 * np.pi * t / duration)
    v = np.gradient(q, t, axis=0)
    contact = (t > duration / 3) & (t < 2 * duration / 3)
    wrench = np.zeros((n, 6))
    wrench[contact, 2] = force
    wrench[contact, 0] = -0.3 * force
    data = robot.model.createData()
    fid = robot.frame_id()
    tool = np.empty((n, 3))
    for k in range(n):
        pin.framesForwardKinematics(robot.model, data, q[k])
        tool[k] = data.oMf[fid].translation
    table = {"origin": [float(tool[contact, 0].mean()), float(tool[contact, 1].mean()),
                        float(tool[contact, 2].mean())],
             "rotation": np.eye(3).tolist(), "size": [0.6, 0.6]}
    settings = {"robot": robot.name, "trajectory": "synthetic", "dt": dt, "control_dt": dt,
                "force": force, "table": table}
    return JointLog(t, q, v, np.zeros((n, robot.nv)), wrench=wrench, contact=contact,
                    frame=robot.tool_frame, settings=settings)
