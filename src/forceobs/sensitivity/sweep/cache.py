"""A sweep's cache folder: simulated ground truth (reused whenever its settings match) and the
settings a study was run with, so that ``--resume`` continues only a matching study."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from forceobs.errors import InvalidParameter, LogError
from forceobs.io.log import JointLog, load_log
from forceobs.model.robot import Robot, load_robot
from forceobs.sensitivity.sweep.settings import SweepSettings, digest


def simulate_ground_truth(settings: SweepSettings, trajectory: str,
                          robot: Robot | None = None) -> JointLog:
    """Simulate the true robot along one trajectory (needs :mod:`forceobs.sim`)."""
    try:
        from forceobs.sim import simulate
    except ImportError:
        raise InvalidParameter("trajectory", trajectory, "the simulator (forceobs.sim) is not "
                               "available here; pass a simulated log with --log") from None
    robot = robot or load_robot(settings.robot)
    return simulate(robot, trajectory, dt=settings.dt, control_dt=settings.control_dt,
                    force=settings.force, friction=settings.friction, progress=False)


#: The robot the forked simulation workers use (set by :func:`ground_truth` before forking), so
#: that options given at load time (package dirs, armature, locks) reach them.
_FORK_ROBOT: list[Robot] = []


def _simulate_to(settings: SweepSettings, trajectory: str, path: str) -> str:
    """Worker: simulate and save the log atomically (runs in a subprocess)."""
    simulate_ground_truth(settings, trajectory, _FORK_ROBOT[0] if _FORK_ROBOT else None
                          ).save(path)
    return path


def ground_truth(settings: SweepSettings, cache_dir: Path | None, robot: Robot, *,
                 jobs: int = 1, progress: Callable[[str], None] | None = None,
                 warmup: Callable[[], Any] | None = None) -> dict[str, JointLog]:
    """The simulated log of each trajectory, from ``cache_dir`` when already simulated.

    Logs are cached as ``cache_dir/sim-<trajectory>-<hash>.npz`` keyed by
    :meth:`SweepSettings.sim_key`; missing ones are simulated (in ``jobs`` forked processes,
    while ``warmup`` runs here).
    """
    logs: dict[str, JointLog] = {}
    todo: list[tuple[str, Path | None]] = []
    for traj in settings.trajectories:
        path = None
        if cache_dir is not None:
            path = cache_dir / f"sim-{safe_name(traj)}-{digest(settings.sim_key(traj))}.npz"
            if path.is_file():
                try:
                    logs[traj] = load_log(path, robot)
                    continue
                except LogError:            # a truncated or damaged cache file: simulate again
                    pass
        todo.append((traj, path))
    if jobs > 1 and len(todo) > 1 and all(p is not None for _, p in todo):
        from forceobs.sensitivity.pool import fork_available, forked_pool

        # fork: the workers start with everything imported (no second import of pinocchio)
        _FORK_ROBOT[:] = [robot] if fork_available() else []
        with forked_pool(min(jobs, len(todo))) as pool:
            futs = {traj: pool.submit(_simulate_to, settings, traj, str(p)) for traj, p in todo}
            if warmup is not None:
                warmup()                                   # while the workers simulate
            for traj, fut in futs.items():
                logs[traj] = load_log(fut.result(), robot)
                if progress:
                    progress(f"simulated {traj}")
    else:
        for traj, path in todo:
            log = simulate_ground_truth(settings, traj, robot)
            if path is not None:
                log.save(path)
            logs[traj] = log
            if progress:
                progress(f"simulated {traj}")
    return {t: logs[t] for t in settings.trajectories}


def safe_name(name: str) -> str:
    """A short file-name-safe form of a trajectory name (cache files)."""
    text = "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(name).stem or name)
    return text[:40] or "trajectory"


def trajectory_name(setting: Any, fallback: str) -> str:
    """The name of a log's trajectory: ``settings["trajectory"]`` is a built-in name or, for
    waypoints given as JSON, the task's dictionary with its ``name``; else ``fallback``."""
    if isinstance(setting, dict):
        setting = setting.get("name")
    name = str(setting).strip() if isinstance(setting, str) else ""
    return name or fallback


SETTINGS_FILE = "settings.json"

#: The settings of a study that started and has not written its report yet (an interrupted
#: one); renamed to :data:`SETTINGS_FILE` once the report is written, so that ``settings.json``
#: always describes the report beside it.
RUNNING_FILE = "running.json"


def _canonical(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def stored_settings(folder: Path) -> dict[str, Any] | None:
    """The sweep settings a report folder was made with (``cache/settings.json``, written with
    the report, else ``summary.json``); ``None`` when the folder holds neither."""
    found = stored_studies(folder, running=False)
    return found[0] if found else None


def stored_studies(folder: Path, *, running: bool = True) -> list[dict[str, Any]]:
    """The settings of the studies in ``folder`` that ``--resume`` may continue: an interrupted
    one (``cache/running.json``) first, then the one the report shows."""
    folder = Path(folder)
    out = []
    places = [(folder / "cache" / SETTINGS_FILE, None), (folder / "summary.json", "settings")]
    if running:
        places.insert(0, (folder / "cache" / RUNNING_FILE, None))
    for path, key in places:
        if path.is_file():
            try:
                data = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError, UnicodeDecodeError):
                continue
            data = data.get(key) if key and isinstance(data, dict) else data
            if isinstance(data, dict) and data not in out:
                out.append(data)
    return out


def settings_difference(settings: SweepSettings, stored: dict[str, Any]) -> list[str]:
    """The settings that differ, as ``name: there -> here`` (empty when they match)."""
    here = _canonical(settings.to_dict())
    there = _canonical(stored)
    out = []
    for key in sorted(set(here) | set(there)):
        if here.get(key) != there.get(key):
            label = _CONTENT_KEYS.get(key, key)
            out.append(f"{label} {_short(there.get(key))} there, {_short(here.get(key))} here")
    return out


#: Settings that are digests of contents, named for the message of a refused ``--resume``.
_CONTENT_KEYS = {"robot_model": "robot model (URDF, description) digest",
                 "friction_model": "friction numbers digest", "logs": "logs (signal digests)"}


def _short(value: Any) -> str:
    text = json.dumps(value)
    if isinstance(value, list) and len(value) > 4 and all(isinstance(v, (int, float))
                                                         for v in value):
        text = f"[{value[0]:g}..{value[-1]:g}, {len(value)} values]"
    return text if len(text) <= 40 else text[:37] + "..."


def check_resume(folder: Path, settings: SweepSettings) -> None:
    """Refuse to resume ``folder`` unless it holds a study with exactly these settings.

    Raises:
        InvalidParameter: No earlier study there, or one made with other settings (named).
    """
    studies = stored_studies(folder)
    if not studies:
        raise InvalidParameter("--resume", str(folder), "holds no earlier sweep (no "
                               "cache/settings.json or summary.json); drop --resume to start one")
    diffs = [settings_difference(settings, s) for s in studies]
    diff = min(diffs, key=len)
    if diff:
        raise InvalidParameter("--resume", str(folder), "holds a study with other settings ("
                               + "; ".join(diff[:3]) + (f"; {len(diff) - 3} more" if len(diff) > 3
                                                        else "")
                               + "): give the same options, or a new --out without --resume")


def newest_matching(base: Path, stem: str, settings: SweepSettings) -> Path:
    """The newest ``base/stem*`` folder whose study has these settings (for ``--resume``)."""
    found = sorted((d for d in Path(base).glob(stem + "*") if d.is_dir()),
                   key=lambda d: d.stat().st_mtime, reverse=True)
    others = 0
    for d in found:
        studies = stored_studies(d)
        if not studies:
            continue
        if any(not settings_difference(settings, s) for s in studies):
            return d
        others += 1
    why = (f"{others} earlier {base / (stem + '*')} folders hold studies with other settings"
           if others else f"there is no earlier {base / (stem + '*')} folder")
    raise InvalidParameter("--resume", True, f"{why}; give the same options as the run to "
                           "resume, or --out DIR")
