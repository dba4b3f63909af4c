"""Sensitivity sweeps: how wrong the force estimate gets when the observer's model is wrong.

The study of thesis 001, ch. 4, on any robot with a tool frame: simulate the true robot along a
trajectory once (ground truth), then run the momentum observer with a perturbed model at each
level of each parameter, one joint at a time and on all joints at once, and measure the error of
the contact-force estimate (eq. 4.3-4.5). Linear parameters are evaluated by superposition
(:mod:`.superposition`), the contact-frame offset and ``exact_rerun`` by re-running the observer.

Products (see :func:`run_sweep`): the ideal case (Tables 4.1, 4.2), per level metrics, the
sensitivity S (slope of MAE/RMSE against the size of the uncertainty, with its fit quality) per
target, parameter and axis, and the all-joint uncertainty at which MAPE reaches 10 % per axis.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidParameter
from ..files import atomic_path
from ..log import JointLog, load_log
from ..robot import Robot, load_robot
from . import metrics, perturb
from .superposition import Superposition, rerun

AXES = ("x", "y", "z")
DEFAULT_LEVELS = tuple(float(x) for x in range(-10, 11))
CACHE_VERSION = 1
PART_VERSION = 2


def parse_levels(text: str) -> tuple[float, ...]:
    """Levels from ``START:STOP:STEP`` (inclusive, e.g. ``-10:10:1``) or ``a,b,c``."""
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if not s > 0 or b < a:
                raise ValueError
            n = int(round((b - a) / s))
            vals = a + s * np.arange(n + 1)
            vals = vals[vals <= b + 1e-9 * max(1.0, abs(b))]
        else:
            vals = np.array([float(x) for x in text.split(",") if x.strip()])
    except ValueError:
        raise InvalidParameter("--levels", text, "use START:STOP:STEP with STEP > 0 and "
                               "START <= STOP (e.g. -10:10:1) or a list like -5,0,5") from None
    vals = np.unique(np.round(vals, 12))
    if len(vals) < 2 or not np.isfinite(vals).all():
        raise InvalidParameter("--levels", text, "needs at least two finite levels")
    return tuple(float(v) for v in vals)


@dataclass
class SweepSettings:
    """Everything that defines a sweep (saved with every figure in summary.json).

    Attributes:
        robot: Robot name or URDF path (true robot and nominal observer model).
        trajectories: Built-in trajectory names of the simulator (``wipe1``, ``wipe2``).
        parameters: Parameters to perturb (:data:`~.perturb.PARAMETERS`).
        levels: Uncertainty levels in % (in mm for ``offset``), both signs.
        gain: Observer gain K in 1/s.
        method: Observer discretisation ``exact`` or ``euler``.
        torque_hold: ``zoh`` or ``linear``.
        friction: True friction of the simulation and nominal friction of the observer.
        window: MAPE window: ``"contact"`` or ``(t0, t1)`` in s.
        window_margin: Trim in s of the ``"contact"`` window at both ends.
        mape_limit: MAPE in % that defines the usable-uncertainty threshold (thesis: 10 %).
        dt: Simulation step in s.
        control_dt: Controller (logging) period in s.
        force: Desired normal force in N.
        frame: Contact frame (default: the tool frame).
        payload_mass: Point payload in kg for robots without a payload frame.
        joint: Target shown in the one-joint figures (default: the second, joint 2 as in the
            thesis, or the first when there is one).
        exact_rerun: Re-run the observer at every level instead of superposing (cross-check).
    """

    robot: str = "ulna7"
    trajectories: tuple[str, ...] = ("wipe1", "wipe2")
    parameters: tuple[str, ...] = ("coulomb",)
    levels: tuple[float, ...] = DEFAULT_LEVELS
    gain: float = 1000.0
    method: str = "exact"
    torque_hold: str = "zoh"
    friction: str = "robot"
    window: str | tuple[float, float] = "contact"
    window_margin: float = 0.5
    mape_limit: float = 10.0
    dt: float = 1e-4
    control_dt: float = 1e-3
    force: float = 10.0
    frame: str | None = None
    payload_mass: float = 1.0
    joint: str | None = None
    exact_rerun: bool = False

    def __post_init__(self) -> None:
        self.trajectories = tuple(self.trajectories)
        self.parameters = tuple(perturb.check_parameter(p) for p in self.parameters)
        self.levels = tuple(float(x) for x in self.levels)
        if isinstance(self.window, list):
            self.window = tuple(self.window)  # type: ignore[assignment]
        if not self.trajectories:
            raise InvalidParameter("trajectories", self.trajectories, "give at least one")
        if len(set(self.levels)) < 2:
            raise InvalidParameter("levels", self.levels, "needs at least two distinct levels")
        for name in ("gain", "dt", "control_dt", "mape_limit"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise InvalidParameter(name, val, "must be a positive number")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        d = asdict(self)
        d["trajectories"] = list(self.trajectories)
        d["parameters"] = list(self.parameters)
        d["levels"] = list(self.levels)
        d["window"] = self.window if isinstance(self.window, str) else list(self.window)
        return d

    def sim_key(self, trajectory: str) -> dict[str, Any]:
        """What the ground truth of one trajectory depends on."""
        return {"robot": self.robot, "trajectory": trajectory, "dt": self.dt,
                "control_dt": self.control_dt, "force": self.force, "friction": self.friction,
                "v": CACHE_VERSION}

    def part_key(self, trajectory: str, parameter: str) -> dict[str, Any]:
        """What the results of one trajectory and parameter depend on."""
        d = self.to_dict()
        for k in ("trajectories", "parameters", "mape_limit"):
            d.pop(k)
        d.update(trajectory=trajectory, parameter=parameter, sim=self.sim_key(trajectory),
                 part_version=PART_VERSION)
        return d


def digest(obj: Any) -> str:
    """Short stable hash of a JSON-ready object (cache keys)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


# ------------------------------------------------------------------ ground truth
def simulate_ground_truth(settings: SweepSettings, trajectory: str,
                          robot: Robot | None = None) -> JointLog:
    """Simulate the true robot along one trajectory (needs :mod:`forceobs.sim`)."""
    try:
        from ..sim import simulate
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
            path = cache_dir / f"sim-{_safe(traj)}-{digest(settings.sim_key(traj))}.npz"
            if path.is_file():
                logs[traj] = load_log(path, robot)
                continue
        todo.append((traj, path))
    if jobs > 1 and len(todo) > 1 and all(p is not None for _, p in todo):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        # fork: the workers start with everything imported (no second import of pinocchio)
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        _FORK_ROBOT[:] = [robot] if ctx is not None else []
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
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


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(name).stem or name)


# ------------------------------------------------------------------ results
@dataclass
class IdealCase:
    """Errors of the observer with the exact model (thesis Tables 4.1, 4.2).

    Attributes:
        residual_mae / residual_rmse: Per joint, N m, (nv,), of ``r - tau_ext``.
        force_mae / force_rmse: Per axis, N, (3,), whole run.
        force_mape: Per axis, %, (3,), in the contact window.
        window: ``(t0, t1)`` of the MAPE window in s.
    """

    residual_mae: np.ndarray
    residual_rmse: np.ndarray
    force_mae: np.ndarray
    force_rmse: np.ndarray
    force_mape: np.ndarray
    window: tuple[float, float]


@dataclass
class ParameterResult:
    """Metrics of one parameter on one trajectory, for every target and level.

    Attributes:
        trajectory, parameter: What was swept.
        unit: ``%`` or ``mm``.
        targets: Joint/link/axis names, then ``all``.
        levels: (L,) levels.
        force_mae, force_rmse, force_mape: (T, L, 3) in N, N and %.
        residual_mae, residual_rmse: (T, L, nv) in N m.
        residual_moving: (T, L, nv) median ``|r - tau_ext|`` while each joint moves, N m.
        series: Downsampled time series for the plots (``t``; ``all_lo/all_hi``, ``one_lo/
            one_hi``: force estimates (n, 3) at the extreme levels, all targets / the featured one;
            ``res_lo/res_hi``: residual errors (n, nv) at the extreme levels, all targets).
        featured: The target of the one-joint figures.
        how: ``superposition`` or ``brute-force``.
        rerun_deviation: Largest relative deviation superposition vs brute force (exact_rerun).
        seconds: Wall time spent.
    """

    trajectory: str
    parameter: str
    unit: str
    targets: list[str]
    levels: np.ndarray
    force_mae: np.ndarray
    force_rmse: np.ndarray
    force_mape: np.ndarray
    residual_mae: np.ndarray
    residual_rmse: np.ndarray
    residual_moving: np.ndarray
    series: dict[str, np.ndarray]
    featured: str
    how: str
    rerun_deviation: float | None = None
    seconds: float = 0.0

    _ARRAYS = ("levels", "force_mae", "force_rmse", "force_mape", "residual_mae",
               "residual_rmse", "residual_moving")

    def save(self, path: Path, key: str) -> None:
        """Write as one ``.npz`` (atomic), with its cache key."""
        meta = {"trajectory": self.trajectory, "parameter": self.parameter, "unit": self.unit,
                "targets": self.targets, "featured": self.featured, "how": self.how,
                "rerun_deviation": self.rerun_deviation, "seconds": self.seconds, "key": key}
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update({f"series_{k}": v for k, v in self.series.items()})
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, path: Path, key: str) -> ParameterResult | None:
        """Read a saved part; ``None`` when missing, unreadable or made with other settings."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.pop("key") != key:
                    return None
                arrays = {k: z[k] for k in cls._ARRAYS}
                series = {k[7:]: z[k] for k in z.files if k.startswith("series_")}
        except (OSError, ValueError, KeyError, json.JSONDecodeError):
            return None
        return cls(series=series, **meta, **arrays)


@dataclass
class TrajectoryResult:
    """One trajectory: its ground truth (downsampled for plots), ideal case and parameters."""

    name: str
    t: np.ndarray
    truth: np.ndarray
    nominal: np.ndarray
    ideal: IdealCase
    parameters: dict[str, ParameterResult] = field(default_factory=dict)
    sim_settings: dict[str, Any] = field(default_factory=dict)
    samples: int = 0


@dataclass
class SweepResult:
    """A whole sweep: settings, per trajectory results and wall times."""

    settings: SweepSettings
    robot: Robot
    trajectories: dict[str, TrajectoryResult]
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    nominal_log: JointLog | None = None
    nominal_estimate: np.ndarray | None = None

    def sensitivities(self) -> list[dict[str, Any]]:
        """S per trajectory, parameter, target, axis and metric (MAE, RMSE), with fit quality."""
        rows = []
        for tr in self.trajectories.values():
            for pr in tr.parameters.values():
                for i, target in enumerate(pr.targets):
                    for a, axis in enumerate(AXES):
                        for name, arr in (("mae", pr.force_mae), ("rmse", pr.force_rmse)):
                            fit = metrics.sensitivity(pr.levels, arr[i, :, a])
                            rows.append({"trajectory": tr.name, "parameter": pr.parameter,
                                         "target": target, "axis": axis, "metric": name,
                                         "unit": f"N/{pr.unit}", **fit})
        return rows

    def thresholds(self) -> list[dict[str, Any]]:
        """All-target uncertainty at which MAPE reaches the limit, per axis (Fig. 4.23/4.24)."""
        rows = []
        lim = self.settings.mape_limit
        for tr in self.trajectories.values():
            for pr in tr.parameters.values():
                i = pr.targets.index("all")
                for a, axis in enumerate(AXES):
                    th = metrics.threshold_level(pr.levels, pr.force_mape[i, :, a], lim)
                    rows.append({"trajectory": tr.name, "parameter": pr.parameter,
                                 "axis": axis, "limit_pct": lim, "unit": pr.unit,
                                 "level": th["min"], "level_neg": th["neg"],
                                 "level_pos": th["pos"],
                                 "mape_defined": bool(np.isfinite(pr.force_mape[i, :, a]).any())})
        return rows

    def residual_check(self) -> list[dict[str, Any]]:
        """Injected Coulomb error vs the residual error it causes (thesis sec. 4.2.2).

        For ``coulomb`` on all joints at the largest level ``u``: the injected error ``|u| Fc_j``
        per joint next to the median ``|r_j - tau_ext_j|`` while that joint moves.
        """
        rows: list[dict[str, Any]] = []
        friction = _observer_friction(self.robot, self.settings)
        if not hasattr(friction, "Fc"):
            return rows
        for tr in self.trajectories.values():
            pr = tr.parameters.get("coulomb")
            if pr is None:
                continue
            i = pr.targets.index("all")
            k = int(np.argmax(np.abs(pr.levels)))
            u = pr.levels[k] / 100.0
            for j, name in enumerate(self.robot.dof_names):
                rows.append({"trajectory": tr.name, "joint": name, "level_pct": float(pr.levels[k]),
                             "injected": float(abs(u) * friction.Fc[j]),
                             "residual_error": float(pr.residual_moving[i, k, j])})
        return rows


def _observer_friction(robot: Robot, settings: SweepSettings):  # noqa: ANN202
    from ..observers.momentum import resolve_friction

    return resolve_friction(robot, settings.friction)


# ------------------------------------------------------------------ the study
def _downsample(n: int, limit: int = 1000) -> np.ndarray:
    return np.arange(0, n, max(1, int(np.ceil(n / limit))))


def ideal_case(sup: Superposition, log: JointLog, window: np.ndarray) -> IdealCase:
    """Tables 4.1 and 4.2 for the nominal observer run."""
    truth = log.wrench[:, :3]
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
    truth = log.wrench[:, :3]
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
    kw = dict(gain=sup.K, friction=sup.friction, method=sup.method, torque_hold=sup.torque_hold,
              frame=sup.frame, payload_mass=settings.payload_mass, terms=sup.terms)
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
        settings: What to sweep.
        out: Output folder (its ``cache/`` keeps simulations and finished parts), or ``None``.
        resume: Reuse finished parts from ``out/cache`` (simulations are always reused).
        logs: Ground-truth logs by trajectory name instead of simulating.
        robot: The loaded robot (default: load ``settings.robot``).
        progress: Show a progress bar on stderr.
        jobs: Processes for simulating several trajectories.
        warmup: Called while the simulations run elsewhere (e.g. to import the plotting).
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    robot = robot or load_robot(settings.robot)
    if settings.frame is not None:
        robot.frame_id(settings.frame)
    for p in settings.parameters:
        if p in ("coulomb", "viscous"):
            perturb.coulomb_viscous(_observer_friction(robot, settings), p)
    cache = None if out is None else Path(out) / "cache"
    steps = len(settings.trajectories) * (1 + len(settings.parameters))
    bar = tqdm(total=steps, desc="sweep", unit="step", file=sys.stderr, disable=not progress,
               leave=False)
    timings: dict[str, float] = {}
    t_sim = time.perf_counter()
    if logs is None:
        logs = ground_truth(settings, cache, robot, jobs=jobs, warmup=warmup,
                            progress=lambda s: bar.set_postfix_str(s))
    else:
        missing = [t for t in settings.trajectories if t not in logs]
        if missing:
            raise InvalidParameter("trajectories", missing, f"no log given for them; logs are "
                                   f"for {', '.join(logs)}")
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
        tr = TrajectoryResult(traj, log.t[keep], log.wrench[keep, :3], sup.f0[keep],
                              ideal_case(sup, log, window),
                              sim_settings=dict(log.settings), samples=len(log))
        bar.update(1)
        for param in settings.parameters:
            key = digest(settings.part_key(traj, param))
            path = None if cache is None else cache / f"part-{_safe(traj)}-{param}-{key}.npz"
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
