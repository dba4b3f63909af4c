"""Running a sweep: the ideal case, every parameter at every level (superposition or re-runs),
cached per part."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from forceobs.errors import InvalidParameter, LogError
from forceobs.io.files import atomic_path, write_text_atomic
from forceobs.io.log import JointLog
from forceobs.model.robot import Robot, load_robot
from forceobs.observers.momentum import FrictionSpec, MomentumTerms
from forceobs.sensitivity import metrics, perturb
from forceobs.sensitivity.superposition import Superposition, rerun
from forceobs.sensitivity.sweep.cache import (
    RUNNING_FILE,
    SETTINGS_FILE,
    check_resume,
    ground_truth,
    safe_name,
)
from forceobs.sensitivity.sweep.results import (
    IdealCase,
    ParameterResult,
    SweepResult,
    TrajectoryResult,
    coulomb_presets_for,
    observer_friction,
)
from forceobs.sensitivity.sweep.settings import (
    SweepSettings,
    content_keys,
    digest,
    logs_digests,
)

#: Written into a sweep's ``cache/``: only such a folder is ours to write into.
CACHE_MARKER = ".forceobs-cache"


def finish_cache(out: Path) -> None:
    """After the report of a study is written into ``out``: its settings become
    ``cache/settings.json`` (they describe that report)."""
    import os

    running = Path(out) / "cache" / RUNNING_FILE
    if running.is_file() and (running.parent / CACHE_MARKER).is_file():
        os.replace(running, running.parent / SETTINGS_FILE)


def _downsample(n: int, limit: int = 1000) -> np.ndarray:
    return np.arange(0, n, max(1, int(np.ceil(n / limit))))


class RerunOptions(TypedDict):
    """The keyword arguments of :func:`~forceobs.sensitivity.superposition.rerun` that every
    level of a sweep shares."""

    gain: float | np.ndarray
    friction: FrictionSpec
    method: str
    torque_hold: str
    frame: str | None
    payload_mass: float
    terms: MomentumTerms | None


def true_force(log: JointLog) -> np.ndarray:
    """The simulated contact force (N, 3) in N, world axes: the sweep's ground truth."""
    if log.wrench is None:
        raise LogError("the sweep compares against the true contact wrench, and this log has "
                       "none: sweep simulated logs (forceobs simulate writes it)",
                       column="wrench")
    return log.wrench[:, :3]


def ideal_case(sup: Superposition, log: JointLog, window: np.ndarray) -> IdealCase:
    """Tables 4.1 and 4.2 for the nominal observer run."""
    truth = true_force(log)
    er = sup.r0 - log.tau_ext
    ef = sup.f0 - truth
    tw = log.t[window]
    return IdealCase(metrics.mae(er), metrics.rmse(er), metrics.mae(ef), metrics.rmse(ef),
                     metrics.mape(sup.f0, truth, window), (float(tw[0]), float(tw[-1])))


def sweep_parameter(sup: Superposition, log: JointLog, parameter: str, settings: SweepSettings,
                    window: np.ndarray) -> ParameterResult:
    """Metrics at every level of one parameter, one target at a time and all at once."""
    t0 = time.perf_counter()
    robot = sup.robot
    levels = np.asarray(settings.levels, float)
    units = perturb.targets(robot, parameter)
    tnames = units + ["all"]
    truth = true_force(log)
    settle = 5.0 / float(np.min(sup.K))
    featured = settings.joint if settings.joint in units else units[min(1, len(units) - 1)]
    linear = parameter in perturb.LINEAR and not settings.exact_rerun
    nv, L, T = robot.nv, len(levels), len(tnames)
    out = {k: np.full((T, L, 3), np.nan) for k in ("force_mae", "force_rmse", "force_mape")}
    out.update({k: np.full((T, L, nv), np.nan)
                for k in ("residual_mae", "residual_rmse", "residual_moving")})
    keep = _downsample(len(log))
    series: dict[str, np.ndarray] = {}
    deviation = 0.0 if settings.exact_rerun and parameter in perturb.LINEAR else None
    lo, hi = int(np.argmin(levels)), int(np.argmax(levels))
    kw = RerunOptions(gain=sup.K, friction=sup.friction, method=sup.method,
                      torque_hold=sup.torque_hold, frame=sup.frame,
                      payload_mass=settings.payload_mass, terms=sup.terms)
    for i, target in enumerate(tnames):
        unit = None if target == "all" else units.index(target)
        if linear:
            R, F = sup.one_at_a_time(parameter, levels, unit)
        else:
            runs = [rerun(robot, log, parameter, target, lv, **kw) for lv in levels]
            R = np.stack([r for r, _ in runs])
            F = np.stack([f for _, f in runs])
            if deviation is not None:
                Rs, Fs = sup.one_at_a_time(parameter, levels, unit)
                scale = max(np.abs(F).max(), 1e-12)
                deviation = max(deviation, float(np.abs(Fs - F).max() / scale))
        E = F - truth
        ER = R - log.tau_ext
        out["force_mae"][i] = metrics.mae(E)
        out["force_rmse"][i] = metrics.rmse(E)
        out["force_mape"][i] = metrics.mape(F, truth, window)
        out["residual_mae"][i] = metrics.mae(ER)
        out["residual_rmse"][i] = metrics.rmse(ER)
        if parameter in ("coulomb", "viscous"):      # the residual error at the extremes
            cols = list(range(nv)) if unit is None else [unit]
            for k in (lo, hi):
                mv = metrics.moving_error(ER[k], log.v, log.t, settle=settle)
                out["residual_moving"][i, k, cols] = mv[cols]
        if target == "all":
            series["all_lo"], series["all_hi"] = F[lo][keep], F[hi][keep]
            series["res_lo"], series["res_hi"] = ER[lo][keep], ER[hi][keep]
        if target == featured:
            series["one_lo"], series["one_hi"] = F[lo][keep], F[hi][keep]
    series["t"] = log.t[keep]
    return ParameterResult(str(log.settings.get("trajectory", "")), parameter,
                           perturb.UNITS[parameter], tnames, levels, series=series,
                           featured=featured,
                           how="brute-force" if not linear else "superposition",
                           rerun_deviation=deviation, seconds=time.perf_counter() - t0, **out)


def run_sweep(settings: SweepSettings, out: Path | None = None, *, resume: bool = False,
              logs: dict[str, JointLog] | None = None, robot: Robot | None = None,
              progress: bool = False, jobs: int = 2,
              warmup: Callable[[], Any] | None = None) -> SweepResult:
    """Run the study; cache the ground truth and finished parts under ``out/cache``.

    Args:
        out: Output folder (its ``cache/`` keeps simulations and finished parts), or ``None``.
        resume: Reuse finished parts from ``out/cache`` (simulations are always reused).
        logs: Ground-truth logs by trajectory name instead of simulating.
        robot: The loaded robot (default: load ``settings.robot``).
        jobs: Processes for simulating several trajectories.
        warmup: Called while the simulations run elsewhere (e.g. to import the plotting).
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    robot = robot or load_robot(settings.robot)
    content_keys(settings, robot)      # the cache follows the model and friction, not names
    if settings.frame is not None:
        robot.frame_id(settings.frame)
    for p in settings.parameters:
        if p in ("coulomb", "viscous"):
            friction = observer_friction(robot, settings)
            if friction is None and settings.friction == "robot":
                fits = coulomb_presets_for(robot)
                also = f" or a preset that fits it ({', '.join(fits)})" if fits else ""
                raise InvalidParameter(
                    "--friction", "robot", f"robot {robot.name!r} has no friction preset, so "
                    f"there is no {p} friction to perturb: pass --friction with a "
                    f"coulomb-viscous JSON for its joints (from `forceobs identify`){also}, or "
                    "sweep --parameter mass, payload or offset, which need no friction model")
            perturb.coulomb_viscous(friction, p)
    if logs is not None:               # a study of given logs follows them (resume, cache)
        settings.logs = logs_digests(logs)
    cache = None if out is None else Path(out) / "cache"
    if cache is not None:
        if cache.exists() and not (cache / CACHE_MARKER).is_file():
            raise InvalidParameter("--out", str(out), "holds a cache/ folder that forceobs did "
                                   "not write; move it or choose another folder")
        if resume:
            check_resume(cache.parent, settings)
        made = [d for d in (cache.parent, cache) if not d.exists()]
        try:
            cache.mkdir(parents=True, exist_ok=True)
            write_text_atomic(cache / CACHE_MARKER,
                              "simulations and finished parts of forceobs sweep\n")
            with atomic_path(cache / RUNNING_FILE) as tmp:   # settings.json: with the report
                tmp.write_text(json.dumps(settings.to_dict(), indent=1, default=str) + "\n")
        except BaseException:           # e.g. a full disk: the folders this run made go again
            if made:
                (cache / CACHE_MARKER).unlink(missing_ok=True)
                (cache / RUNNING_FILE).unlink(missing_ok=True)
                for d in reversed(made):
                    with contextlib.suppress(OSError):
                        d.rmdir()
            raise
    # a step: each trajectory's simulation, its ideal case, each of its parameters
    steps = len(settings.trajectories) * (2 + len(settings.parameters))
    bar = tqdm(total=steps, desc="sweep", unit="step", file=sys.stderr, disable=not progress,
               leave=False)
    bar.set_postfix_str("simulating" if logs is None else "")
    timings: dict[str, float] = {}
    t_sim = time.perf_counter()

    def simulated(text: str) -> None:
        bar.update(1)
        bar.set_postfix_str(text)

    if logs is None:
        logs = ground_truth(settings, cache, robot, jobs=jobs, warmup=warmup,
                            progress=simulated)
    else:
        missing = [t for t in settings.trajectories if t not in logs]
        if missing:
            raise InvalidParameter("trajectories", missing, f"no log given for them; logs are "
                                   f"for {', '.join(logs)}")
    bar.update(len(settings.trajectories) - bar.n)   # the ones read from the cache
    timings["ground_truth_s"] = time.perf_counter() - t_sim
    results: dict[str, TrajectoryResult] = {}
    first: tuple[JointLog, np.ndarray] | None = None
    t_obs = time.perf_counter()
    for traj in settings.trajectories:
        log = logs[traj]
        log.validate(robot)
        for name in ("wrench", "tau_ext"):
            if getattr(log, name) is None:
                raise InvalidParameter("log", traj, f"has no ground-truth {name!r}; a sweep "
                                       "needs a simulated log")
        log.settings.setdefault("trajectory", traj)
        window = metrics.contact_window(log.t, log.contact, settings.window,
                                        margin=settings.window_margin)
        sup = Superposition(robot, log, gain=settings.gain, friction=settings.friction,
                            method=settings.method, torque_hold=settings.torque_hold,
                            frame=settings.frame, payload_mass=settings.payload_mass)
        if first is None:
            first = (log, sup.f0)
        keep = _downsample(len(log))
        tr = TrajectoryResult(traj, log.t[keep], true_force(log)[keep], sup.f0[keep],
                              ideal_case(sup, log, window),
                              sim_settings=dict(log.settings), samples=len(log))
        bar.update(1)
        for param in settings.parameters:
            key = digest(settings.part_key(traj, param))
            path = None if cache is None else cache / f"part-{safe_name(traj)}-{param}-{key}.npz"
            pr = ParameterResult.load(path, key) if (resume and path and path.is_file()) else None
            if pr is None:
                pr = sweep_parameter(sup, log, param, settings, window)
                pr.trajectory = traj
                if path is not None:
                    pr.save(path, key)
            tr.parameters[param] = pr
            bar.set_postfix_str(f"{traj} {param}")
            bar.update(1)
        results[traj] = tr
    bar.close()
    timings["observer_s"] = time.perf_counter() - t_obs
    timings["total_s"] = time.perf_counter() - t_start
    return SweepResult(settings, robot, results, timings, nominal_log=first[0] if first else None,
                       nominal_estimate=first[1] if first else None)
