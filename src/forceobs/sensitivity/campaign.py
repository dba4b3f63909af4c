"""Campaigns: Monte-Carlo model errors (all parameters drawn at once) over robots x trajectories x
seeds, on Dask (a local cluster without a scheduler address) or in-process, with the same
numbers either way (each task seeds from ``(seed, robot, trajectory)``). A task simulates (or
reads) its ground truth once and evaluates its draws by superposition. Spec and outputs:
docs/sweep.md.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.sensitivity import metrics, perturb

if TYPE_CHECKING:
    from forceobs.model.robot import Robot
    from forceobs.sensitivity.sweep import SweepSettings

DISTRIBUTIONS = ("uniform", "normal")


@dataclass
class CampaignSpec:
    """A campaign (see the module docstring for the file format).

    Attributes:
        robots, trajectories, seeds: The grid of tasks.
        draws: Monte-Carlo draws per task.
        parameters: Perturbed together in every draw.
        spread: Uniform half-width or normal sigma in % (mm for ``offset``).
        distribution: ``uniform`` or ``normal``.
        sim: Simulator settings (``dt``, ``control_dt``, ``force``, ``friction``).
        observer: Observer settings (``gain``, ``method``, ``torque_hold``).
        window: MAPE window (``"contact"`` or ``[t0, t1]``), ``window_margin`` in s.
        mape_limit: MAPE in % counted as usable.
        cache: Folder of the simulated ground truth (must be reachable by every worker).
    """

    robots: list[str] = field(default_factory=lambda: ["ulna7"])
    trajectories: list[str] = field(default_factory=lambda: ["wipe1", "wipe2"])
    seeds: list[int] = field(default_factory=lambda: [0])
    draws: int = 100
    parameters: list[str] = field(default_factory=lambda: ["coulomb", "viscous", "mass",
                                                           "payload"])
    spread: float = 10.0
    distribution: str = "uniform"
    sim: dict[str, Any] = field(default_factory=dict)
    observer: dict[str, Any] = field(default_factory=dict)
    window: Any = "contact"
    window_margin: float = 0.5
    mape_limit: float = 10.0
    cache: str = "results/campaign-cache"

    def __post_init__(self) -> None:
        for name in ("robots", "trajectories", "seeds", "parameters"):
            val = getattr(self, name)
            if not isinstance(val, (list, tuple)) or not all(
                    isinstance(x, int if name == "seeds" else str) and not isinstance(x, bool)
                    for x in val):
                kind = "whole numbers" if name == "seeds" else "names"
                raise InvalidParameter(name, val, f"must be a list of {kind}, e.g. "
                                       + ("[0, 1]" if name == "seeds" else '["ulna7"]'))
        for p in self.parameters:
            perturb.check_parameter(p)
        if self.distribution not in DISTRIBUTIONS:
            raise InvalidParameter("distribution", self.distribution,
                                   f"use one of {', '.join(DISTRIBUTIONS)}")
        bad = [x for x in self.seeds if not 0 <= x < 2 ** 63]
        if bad:
            raise InvalidParameter("seeds", bad[0], "a seed is a whole number >= 0")
        if not (isinstance(self.draws, int) and not isinstance(self.draws, bool)
                and self.draws >= 1):
            raise InvalidParameter("draws", self.draws, "must be a whole number >= 1")
        cache = Path(self.cache).expanduser()
        if cache.exists() and not cache.is_dir():
            raise InvalidParameter("cache", self.cache, "is a file; give a folder for the "
                                   "simulated ground truth")
        if not (np.isfinite(self.spread) and self.spread > 0):
            raise InvalidParameter("spread", self.spread, "must be > 0 (% or mm)")
        for name in ("robots", "trajectories", "seeds", "parameters"):
            if not getattr(self, name):
                raise InvalidParameter(name, getattr(self, name), "give at least one")
        unknown = set(self.sim) - {"dt", "control_dt", "force", "friction"}
        if unknown:
            raise InvalidParameter("sim", sorted(unknown), "known keys: dt, control_dt, force, "
                                   "friction")
        unknown = set(self.observer) - {"gain", "method", "torque_hold"}
        if unknown:
            raise InvalidParameter("observer", sorted(unknown), "known keys: gain, method, "
                                   "torque_hold")

    @classmethod
    def load(cls, path: str | Path) -> CampaignSpec:
        """Read a ``.toml`` or ``.json`` spec.

        Raises:
            ForceobsError: Missing file, bad syntax or unknown keys (named in the message).
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidParameter("SPEC", str(path), "no such file; give a .toml or .json spec")
        text = path.read_text()
        try:
            if path.suffix.lower() == ".toml":
                import tomllib

                data = tomllib.loads(text)
            else:
                data = json.loads(text)
        except (ValueError, ImportError) as exc:
            raise ForceobsError(f"{path}: cannot read the spec ({exc})") from None
        if not isinstance(data, dict):
            raise ForceobsError(f"{path}: a spec is a table/object of settings")
        known = set(cls.__dataclass_fields__)
        extra = sorted(set(data) - known)
        if extra:
            raise ForceobsError(f"{path}: unknown keys {extra}; known: {', '.join(sorted(known))}")
        try:
            return cls(**data)
        except ForceobsError as exc:              # names the value already: add the file
            raise ForceobsError(f"{path}: {exc}") from None
        except (TypeError, ValueError) as exc:    # e.g. "robots": 3, "spread": "ten"
            raise ForceobsError(f"{path}: bad value ({exc}); lists for robots, trajectories, "
                                "seeds and parameters, numbers for draws and spread") from None

    def tasks(self) -> list[dict[str, Any]]:
        """One task per (robot, trajectory, seed), in a fixed order."""
        return [{"robot": r, "trajectory": t, "seed": int(s), "spec": asdict(self)}
                for r in self.robots for t in self.trajectories for s in self.seeds]


def _settings(spec: CampaignSpec, name: str, trajectory: str, robot: Robot) -> SweepSettings:
    """The sweep settings of one task, keyed by the loaded robot's and friction's contents."""
    from forceobs.sensitivity.sweep import SweepSettings, content_keys

    window = spec.window if isinstance(spec.window, str) else tuple(spec.window)
    settings = SweepSettings(robot=name, trajectories=(trajectory,), parameters=("coulomb",),
                             window=window, window_margin=spec.window_margin,
                             mape_limit=spec.mape_limit, **spec.sim, **spec.observer)
    content_keys(settings, robot)          # an edited description or friction file: new truth
    return settings


def task_rng(seed: int, robot: str, trajectory: str) -> np.random.Generator:
    """The task's generator: from its seed and the names, the same on any worker."""
    return np.random.default_rng([int(seed), zlib.crc32(robot.encode()),
                                  zlib.crc32(trajectory.encode())])


def prepare_truth(task: dict[str, Any]) -> str:
    """Simulate (or find in the cache) the ground truth of a task; returns the robot's name."""
    from forceobs.model.robot import load_robot
    from forceobs.sensitivity.sweep import ground_truth

    spec = CampaignSpec(**task["spec"])
    robot = load_robot(task["robot"])
    ground_truth(_settings(spec, task["robot"], task["trajectory"], robot), Path(spec.cache),
                 robot)
    return robot.name


def _unique_truths(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for t in tasks:
        seen.setdefault((t["robot"], t["trajectory"]), t)
    return list(seen.values())


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """One (robot, trajectory, seed): per-draw coefficients and metrics (plain arrays)."""
    from forceobs.model.robot import load_robot
    from forceobs.observers.wrench import WrenchEstimator
    from forceobs.sensitivity.superposition import Superposition
    from forceobs.sensitivity.sweep import ground_truth

    spec = CampaignSpec(**task["spec"])
    robot = load_robot(task["robot"])
    settings = _settings(spec, task["robot"], task["trajectory"], robot)
    log = ground_truth(settings, Path(spec.cache), robot)[task["trajectory"]]
    window = metrics.contact_window(log.t, log.contact, settings.window,
                                    margin=settings.window_margin)
    sup = Superposition(robot, log, gain=settings.gain, friction=settings.friction,
                        method=settings.method, torque_hold=settings.torque_hold)
    rng = task_rng(task["seed"], task["robot"], task["trajectory"])
    D = spec.draws
    from forceobs.limits import FLOAT, check_bytes

    check_bytes("draws", D, 2.0 * D * (sup.r0.size + sup.f0.size) * FLOAT,
                f"{D} draws x {len(log)} samples x {sup.r0.shape[1] + sup.f0.shape[1]} values "
                "x 2 x 8 B", "lower draws, or run more seeds of fewer draws")
    draw = (lambda n: rng.uniform(-spec.spread, spec.spread, (D, n))) \
        if spec.distribution == "uniform" else (lambda n: rng.normal(0.0, spec.spread, (D, n)))
    coeffs: dict[str, np.ndarray] = {}
    for p in spec.parameters:
        coeffs[p] = draw(len(perturb.targets(robot, p)))        # levels in % (mm)
    R = np.broadcast_to(sup.r0, (D,) + sup.r0.shape).copy()
    F = np.broadcast_to(sup.f0, (D,) + sup.f0.shape).copy()
    for p in spec.parameters:
        if p == "offset":
            continue
        dr, dF = sup.basis(p)
        c = coeffs[p] / 100.0
        R += np.einsum("lk,kni->lni", c, dr)
        F += np.einsum("lk,kni->lni", c, dF)
    if "offset" in coeffs:                     # not linear: its own Jacobian per draw
        for d in range(D):
            moved = perturb.with_frame_offset(robot, sup.frame, coeffs["offset"][d] * 1e-3)
            est = WrenchEstimator(moved, sup.frame, components="force")
            F[d] = est.solve(est.jacobians(log.q), R[d])[0]
    assert log.wrench is not None  # a simulated log carries its true wrench
    truth = log.wrench[:, :3]
    E = F - truth
    return {"robot": task["robot"], "trajectory": task["trajectory"], "seed": task["seed"],
            "coeffs": {k: v.tolist() for k, v in coeffs.items()},
            "force_mae": metrics.mae(E).tolist(), "force_rmse": metrics.rmse(E).tolist(),
            "force_mape": metrics.mape(F, truth, window).tolist(),
            "residual_mae": metrics.mae(R - log.tau_ext).tolist()}


def run_campaign(spec: CampaignSpec, *, scheduler: str | None = None, workers: int = 2,
                 in_process: bool = False, progress: bool = False) -> list[dict[str, Any]]:
    """Run every task; on Dask (a LocalCluster unless ``scheduler`` is given) or in-process.

    Args:
        scheduler: Address of a running Dask scheduler (``tcp://host:8786``).
        workers: Worker processes of the local cluster.
        in_process: Run the tasks one after the other here, without Dask.
        progress: Progress bar on stderr.
    """
    from tqdm import tqdm

    tasks = spec.tasks()
    Path(spec.cache).mkdir(parents=True, exist_ok=True)
    if in_process:
        for t in _unique_truths(tasks):
            prepare_truth(t)
        return [run_task(t) for t in tqdm(tasks, desc="campaign", disable=not progress,
                                          leave=False)]
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InvalidParameter("--scheduler", scheduler, "needs dask[distributed] (pip install "
                               "'forceobs[campaign]'), or run with --in-process") from None
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InvalidParameter("--scheduler", scheduler, f"cannot connect ({exc}); "
                                       "start one with 'dask scheduler' or omit it") from None
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        with client:
            # each ground truth once (several seeds share it), then the draws
            client.gather(client.map(prepare_truth, _unique_truths(tasks), pure=False))
            futures = client.map(run_task, tasks, pure=False)
            done: dict[int, dict[str, Any]] = {}
            index = {f.key: i for i, f in enumerate(futures)}
            bar = tqdm(total=len(tasks), desc="campaign", disable=not progress, leave=False)
            for fut in as_completed(futures):
                done[index[fut.key]] = fut.result()
                bar.update(1)
            bar.close()
        return [done[i] for i in range(len(tasks))]
    finally:
        if cluster is not None:
            cluster.close()


def aggregate(spec: CampaignSpec, results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (robot, trajectory, axis): MAPE/MAE statistics over all seeds and draws."""
    rows = []
    keys = dict.fromkeys((r["robot"], r["trajectory"]) for r in results)
    for robot, traj in keys:
        sel = [r for r in results if r["robot"] == robot and r["trajectory"] == traj]
        mape = np.concatenate([np.asarray(r["force_mape"], float) for r in sel])
        mae = np.concatenate([np.asarray(r["force_mae"], float) for r in sel])
        for a, axis in enumerate(("x", "y", "z")):
            m = mape[:, a]
            rows.append({"robot": robot, "trajectory": traj, "axis": axis, "draws": len(m),
                         "mape_mean": float(np.nanmean(m)), "mape_median": float(np.nanmedian(m)),
                         "mape_p95": float(np.nanpercentile(m, 95)),
                         "usable_fraction": float(np.mean(m < spec.mape_limit)),
                         "mae_mean": float(np.mean(mae[:, a])),
                         "mae_p95": float(np.percentile(mae[:, a], 95))})
    return rows


def write_campaign(spec: CampaignSpec, results: list[dict[str, Any]], out: Path) -> Path:
    """``campaign.csv`` (one row per draw) and ``campaign.json`` (spec, statistics), atomically."""
    from forceobs.io.files import output_folder, to_json

    for r in results:               # a diverged observer (forward Euler, K h >= 2): no report
        for key in ("force_mae", "force_rmse"):
            if not np.isfinite(np.asarray(r[key], float)).all():
                raise ForceobsError(f"campaign task {r['robot']}/{r['trajectory']}/seed "
                                    f"{r['seed']}: non-finite {key} (the observer diverged; "
                                    "with method 'euler' keep gain x control_dt below 2)")
    out = Path(out)
    cols = ["robot", "trajectory", "seed", "draw"] + [f"{m}_{a}" for m in ("mae", "rmse", "mape")
                                                      for a in "xyz"]
    summary = {"spec": asdict(spec), "statistics": aggregate(spec, results),
               "units": {"mae": "N", "mape": "%", "spread": "% (mm for offset)"}}
    with output_folder(out, command="campaign") as tmp:
        with open(tmp / "campaign.csv", "w") as fh:
            fh.write(",".join(cols) + "\n")
            for r in results:
                for d in range(len(r["force_mae"])):
                    vals = [*r["force_mae"][d], *r["force_rmse"][d], *r["force_mape"][d]]
                    fh.write(f"{r['robot']},{r['trajectory']},{r['seed']},{d},"
                             + ",".join(f"{v:.9g}" for v in vals) + "\n")
        (tmp / "campaign.json").write_text(to_json(summary, indent=1) + "\n")
    return out
