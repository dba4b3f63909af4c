"""``forceobs pair demo | estimate | table``: the cylindrical-pair estimator (paper 000)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.errors import InvalidParameter
from forceobs.io.files import atomic_path, check_output_folder, output_folder, record_output_file
from forceobs.plotting import pyplot


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``pair`` command group."""
    p = sub.add_parser("pair", help="cylindrical-pair contact-state estimator (paper 000)")
    s = p.add_subparsers(dest="pair_command", metavar="ACTION", parser_class=type(p))
    d = s.add_parser("demo", help="simulated height adjustment: classify, close the loop, plot")
    d.add_argument("--out", default="results/pair-demo", help="output folder")
    d.add_argument("--phase-duration", type=float, default=2.0, help="seconds per contact phase")
    d.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    d.add_argument("--environment", choices=("static", "dynamic", "both"), default="both",
                   help="the stage holding the shaft: static, dynamic (moving) or both runs "
                        "(both)")
    d.add_argument("--speed", type=float, default=0.0025,
                   help="height-adjustment speed in m/s; negative lowers the sleeve (0.0025)")
    d.add_argument("--sensor", choices=tuple(_ranges()), default=None,
                   help="limit the F/T sensor to these ranges (readings clip, flagged)")
    d.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    d.set_defaults(func=_run_demo)
    e = s.add_parser("estimate", help="estimate contact states of an F/T log (.npz or .csv)")
    e.add_argument("log", help=".npz with 'reading' (N, 6) [F1 F2 F3 M1 M2 M3] in N, N m; "
                   "optional 't', 'platform_acc' (N, 3), 'ee_z_acc' (N,), 'sensor_rotation' "
                   "(N, 3, 3), 'ee_z_vel' (N,) axial velocity of the sleeve in m/s (sets the "
                   "friction direction; default: moving up); or a .csv with columns t, "
                   "reading_0..5, platform_acc_0..2, ee_z_acc, ee_z_vel, sensor_rotation_0..8 "
                   "(row-major)")
    e.add_argument("--out", required=True, help="output .npz")
    add_overwrite_option(e)
    e.add_argument("--prefix", default="", help="key prefix in the log (e.g. open_ for a demo npz)")
    e.add_argument("--environment", choices=("static", "dynamic"), default=None,
                   help="static or moving stage (default: the log's settings, else static)")
    e.add_argument("--alpha-deg", type=float, default=None,
                   help="contact-plane angle, deg (default: the log's settings, else 0)")
    e.add_argument("--beta-deg", type=float, default=None,
                   help="sensor turn about F1, deg (default: the log's settings, else 0)")
    e.add_argument("--mu", type=float, default=None, help="friction coefficient (0.145)")
    e.add_argument("--window", type=int, default=1, help="moving average, samples")
    e.add_argument("--mass", type=float, default=None,
                   help="mass of the tool below the sensor, kg (9.513)")
    e.add_argument("--l-g", type=float, default=None,
                   help="sensor origin to the tool's centre of mass along the axis, m (0.10)")
    e.add_argument("--band-force", type=float, default=3.0,
                   help="null band of the resultant force F_R, +-N (3)")
    e.add_argument("--band-moment", type=float, default=0.3,
                   help="null band of the resultant moment M_R, +-N m (0.3)")
    e.add_argument("--d-window", type=float, default=0.004,
                   help="half-width of the single-point d_value windows, m (0.004)")
    e.add_argument("--min-force", type=float, default=5.0,
                   help="force-based approach: a contact force below this is none, N (5)")
    e.add_argument("--sensor", choices=tuple(_ranges()), default=None,
                   help="flag readings at the sensor's range (state 'saturated')")
    e.add_argument("--direction", choices=("up", "down"), default=None,
                   help="the sleeve's motion when the log has no 'ee_z_vel' (default up)")
    e.set_defaults(func=_run_estimate)
    t = s.add_parser("table", help="accuracy on a grid of forward-model states; paper's figures")
    t.set_defaults(func=_run_table)


def _ranges() -> dict:
    from forceobs.sensors.pair.estimator import SENSOR_RANGES

    return SENSOR_RANGES


def _fmt_confusion(mat: np.ndarray, rows: list[str], cols: list[str]) -> str:
    w = max(len(c) for c in cols) + 1
    lines = ["true \\ est".ljust(11) + "".join(c.rjust(w) for c in cols)]
    for r, row in zip(rows, mat, strict=True):
        lines.append(r.ljust(11) + "".join(str(v).rjust(w) for v in row))
    return "\n".join(lines)


def _plot(path: Path, run: dict[str, Any], closed: dict[str, Any], title: str) -> None:
    plt = pyplot()

    from forceobs.sensors.pair.model import AMBIGUOUS, STATES

    t = run["t"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax[0].plot(t, run["f_a"], "C0", label="f_a true")
    ax[0].plot(t, run["f_b"], "C1", label="f_b true")
    ax[0].plot(t, run["est_f_a"], "C0", alpha=0.35, lw=0.6, label="f_a estimated (mu-free split)")
    ax[0].plot(t, run["est_f_b"], "C1", alpha=0.35, lw=0.6, label="f_b estimated (mu-free split)")
    ax[0].set_ylabel("open loop\nforce (N)")
    ax[0].legend(loc="upper left", fontsize=8, ncol=2)
    ax[1].plot(t, run["f_a"] + run["f_b"], "C3", label="open loop")
    ax[1].plot(t, closed["f_a"] + closed["f_b"], "C2", label="closed loop (Table 1 actions)")
    ax[1].set_ylabel("f_a + f_b (N)")
    ax[1].legend(loc="upper left", fontsize=8)
    geo = run["settings"]["geometry"]
    touching = run["est_state"] != "null"
    ax[2].plot(t[touching], run["est_d_value"][touching], "k.", ms=1, label="d_value (eq. 12/34)")
    for d in (geo["l_t"], geo["l_t"] + geo["l_w"]):
        ax[2].axhline(d, color="C2", ls="--", lw=0.8)
    b = run["settings"]["bands"]
    for lo, hi in ((b["d1"], b["d2"]), (b["d3"], b["d4"])):
        ax[2].axhspan(lo, hi, color="C2", alpha=0.15)
    ax[2].set_ylim(geo["l_t"] - 0.08, geo["l_t"] + geo["l_w"] + 0.15)
    ax[2].set_ylabel("d_value (m)\n(not null)")
    ax[2].legend(loc="upper left", fontsize=8)
    names = list(STATES) + [AMBIGUOUS]
    code = {s: i for i, s in enumerate(names)}
    ax[3].plot(t, [code[s] for s in run["state"]], "C0", lw=3, alpha=0.5, label="true")
    ax[3].plot(t, [code[s] for s in run["est_state"]], "k.", ms=1, label="estimated")
    ax[3].set_yticks(range(len(names)), names)
    ax[3].set_xlabel("time (s)")
    ax[3].legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _run_demo(args: argparse.Namespace) -> int:
    from forceobs.sim.rigs.pair import PHASES, PairScenario, confusion, simulate

    if not 0.4 <= args.phase_duration <= 600:       # also rejects NaN
        raise InvalidParameter("--phase-duration", args.phase_duration, "give 0.4 to 600 s")
    out = check_output_folder(args.out, command="pair demo", expect=["summary.json"])
    if not args.no_plots:
        from forceobs.plotting import require_plots

        require_plots("--no-plots")
    envs = ("static", "dynamic") if args.environment == "both" else (args.environment,)
    summary: dict[str, Any] = {}
    with output_folder(out, command="pair demo") as tmp:
        for env in envs:
            sc = PairScenario(environment=env, phase_duration=args.phase_duration, seed=args.seed,
                              speed=args.speed, sensor=args.sensor)
            bar = sys.stderr.isatty()
            open_run = simulate(sc, progress=bar)
            closed = simulate(sc, closed_loop=True, progress=bar)
            mat, rows, cols = confusion(open_run["state"], open_run["est_state"])
            acc = float(np.trace(mat[:, :4]) / mat.sum())
            print(f"{env} environment: {len(open_run['t'])} samples at {sc.rate:g} Hz, "
                  f"{sc.speed * 1e3:g} mm/s; state accuracy {acc:.1%}")
            print(_fmt_confusion(mat, rows, cols))
            forces = {}
            for k, name in enumerate(PHASES):
                sel = open_run["phase"] == k
                fo = float(np.mean(open_run["f_a"][sel] + open_run["f_b"][sel]))
                fc = float(np.mean(closed["f_a"][sel] + closed["f_b"][sel]))
                forces[name] = {"open_loop": fo, "closed_loop": fc}
                print(f"  phase {name:9s}: mean f_a+f_b open loop {fo:6.1f} N, "
                      f"closed loop {fc:6.1f} N")
            summary[env] = {"accuracy": acc, "confusion": mat.tolist(), "rows": rows,
                            "columns": cols, "mean_contact_force": forces}
            saved: dict[str, Any] = {f"open_{k}": v for k, v in open_run.items()
                                     if isinstance(v, np.ndarray)}
            saved.update({f"closed_{k}": v for k, v in closed.items()
                          if isinstance(v, np.ndarray)})
            saved["settings"] = json.dumps(open_run["settings"])
            np.savez(tmp / f"{env}.npz", **saved)
            if not args.no_plots:
                _plot(tmp / f"{env}.png", open_run, closed,
                      f"Cylindrical pair, {env} environment: forces, d_value, contact state")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


#: Arrays of an F/T log for ``pair estimate`` and their widths (CSV: ``name_0..name_{k-1}``).
PAIR_LOG_ARRAYS = {"reading": 6, "t": 1, "platform_acc": 3, "ee_z_acc": 1, "ee_z_vel": 1,
                   "sensor_rotation": 9}


def read_pair_log(path: Path, prefix: str = "") -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays of an F/T log (``.npz``, or ``.csv`` with ``reading_0..5``, ``t``,
    ``platform_acc_0..2``, ``ee_z_acc``, ``ee_z_vel``, ``sensor_rotation_0..8`` row-major, after
    an optional ``# settings: {json}`` line) and its settings.

    Raises:
        LogError: Unreadable file, object or non-numeric arrays, no readings (names the column).
    """
    from forceobs.errors import LogError
    from forceobs.io.log import open_npz, read_csv_table

    key = f"{prefix}reading"
    data: dict[str, np.ndarray] = {}
    settings: Any = {}
    if path.suffix.lower() == ".csv":
        header, table, settings = read_csv_table(
            path, "an F/T log CSV needs a header t,reading_0,...,reading_5")
        col = {h: i for i, h in enumerate(header)}
        for k, width in PAIR_LOG_ARRAYS.items():
            name = f"{prefix}{k}"
            names = [name] if width == 1 else [f"{name}_{i}" for i in range(width)]
            if all(n in col for n in names):
                a = table[:, [col[n] for n in names]]
                data[k] = a[:, 0] if width == 1 else (a.reshape(-1, 3, 3) if width == 9 else a)
        if "reading" not in data:
            raise LogError(f"no columns {key}_0..{key}_5; columns are {', '.join(header)}",
                           path=path, column=f"{key}_0")
    else:
        with open_npz(path) as z:
            if key not in z.files:
                raise LogError(f"no array {key!r}; arrays are {', '.join(z.files)}", path=path,
                               column=key)
            for k in PAIR_LOG_ARRAYS:
                name = f"{prefix}{k}"
                if name in z.files:
                    try:
                        data[k] = np.asarray(z[name], dtype=float)
                    except (TypeError, ValueError):
                        raise LogError(f"not numeric (dtype {z[name].dtype})", path=path,
                                       column=name) from None
            if "settings" in z.files:
                try:
                    settings = json.loads(str(z["settings"]))
                except json.JSONDecodeError:
                    settings = {}
    return data, settings if isinstance(settings, dict) else {}


def _scalar(value: Any) -> float:
    """A stored angle in rad, 0 when absent or not one finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return 0.0
    return x if np.isfinite(x) else 0.0


def _log_geometry(args: argparse.Namespace, stored: dict[str, Any]) -> tuple[str, float, float]:
    """Environment and alpha, beta (rad): the options when given, else the log's settings
    (``pair demo`` logs keep them in ``scenario`` and use them only in the dynamic
    environment; ``pair estimate`` outputs keep the ones used at the top), else static, 0, 0."""
    scenario = stored.get("scenario")
    if isinstance(scenario, dict):
        env_log = scenario.get("environment")
        moving = env_log == "dynamic"
        defaults = [_scalar(scenario.get(k)) if moving else 0.0 for k in ("alpha", "beta")]
    else:
        env_log = stored.get("environment")
        defaults = [_scalar(stored.get(k)) for k in ("alpha", "beta")]
    env = args.environment or (env_log if env_log in ("static", "dynamic") else "static")
    out = []
    for name, given, default in (("--alpha-deg", args.alpha_deg, defaults[0]),
                                 ("--beta-deg", args.beta_deg, defaults[1])):
        if given is not None and not np.isfinite(given):
            raise InvalidParameter(name, given, "give a finite angle in degrees")
        out.append(float(np.radians(given)) if given is not None else default)
    return env, out[0], out[1]


def _run_estimate(args: argparse.Namespace) -> int:
    from forceobs.errors import LogError
    from forceobs.sensors.pair.bands import PairBands
    from forceobs.sensors.pair.estimator import PairEstimator
    from forceobs.sensors.pair.model import PairGeometry

    path = Path(args.log)
    if not path.is_file():
        raise LogError("no such file; give an .npz or .csv F/T log", path=path)
    out_path = claim_file(args, args.out)
    data, stored = read_pair_log(path, args.prefix)
    key = f"{args.prefix}reading"
    shape = data["reading"].shape
    if len(shape) != 2 or shape[1] != 6 or shape[0] == 0:
        raise LogError(f"shape {shape}: give (N, 6) readings [F1 F2 F3 M1 M2 M3], N >= 1",
                       path=path, column=key)
    n = shape[0]
    if "t" in data and data["t"].shape != (n,):
        raise LogError(f"shape {data['t'].shape}, the readings need ({n},)", path=path,
                       column=f"{args.prefix}t")
    for k in ("ee_z_vel", "ee_z_acc"):
        if k in data and data[k].shape != (n,):
            raise LogError(f"shape {data[k].shape}, the readings need ({n},)", path=path,
                           column=f"{args.prefix}{k}")
    changes = {k: v for k, v in (("mu", args.mu), ("m", args.mass), ("l_g", args.l_g))
               if v is not None}
    geo = PairGeometry(**changes)
    for name, v in (("--band-force", args.band_force), ("--band-moment", args.band_moment),
                    ("--min-force", args.min_force)):
        if not (np.isfinite(v) and v > 0):
            raise InvalidParameter(name, v, "must be a positive finite number (N, N m)")
    bands = PairBands.default(geo, window=args.d_window, force=args.band_force,
                              moment=args.band_moment)
    bands = PairBands(**{**bands.as_dict(), "min_force": args.min_force})
    environment, alpha, beta = _log_geometry(args, stored)
    est = PairEstimator(geo, bands, environment=environment, alpha=alpha, beta=beta,
                        window=args.window, ranges=args.sensor)
    motion = None if args.direction is None else (1.0 if args.direction == "up" else -1.0)
    out = est.estimate(data["reading"], platform_acc=data.get("platform_acc"),
                       ee_z_acc=data.get("ee_z_acc", 0.0),
                       sensor_rotation=data.get("sensor_rotation"), motion=motion,
                       ee_z_vel=data.get("ee_z_vel"))
    t = data.get("t", np.arange(n, dtype=float))
    with atomic_path(out_path) as tmp, open(tmp, "wb") as fh:
        saved: dict[str, Any] = {"t": t, **out.arrays(), "settings": json.dumps(out.settings)}
        np.savez(fh, **saved)
    record_output_file(out_path, "pair estimate")
    states, counts = np.unique(out.state, return_counts=True)
    print(f"{n} samples: " + ", ".join(f"{s} {c}" for s, c in zip(states, counts, strict=True)))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _run_table(args: argparse.Namespace) -> int:
    from forceobs.demos.pair_evaluation import (
        friction_sensitivity,
        grid_accuracy,
        small_angle_deviation,
    )
    from forceobs.sensors.pair.model import PairGeometry

    geo = PairGeometry()
    print(f"critical d_value: {geo.l_t:.3f} and {geo.l_t + geo.l_w:.3f} m (paper 0.287, 0.337)")
    fs = friction_sensitivity(geo, assumed_mu=np.array([0.1, 0.2]), f_a=120.0)
    d_lo, d_hi = fs["d_value"]
    print(f"single-point d_value, assumed mu 0.1..0.2: {d_lo:.5f}..{d_hi:.5f}"
          " m (paper 0.28633-0.28783)")
    print(f"f_a deviation (f_a = 120 N), assumed mu 0.1..0.2: {fs['f_a_error'][0]:+.1f}.."
          f"{fs['f_a_error'][1]:+.1f} N (paper about +27..-17 N)")
    sa = small_angle_deviation(geo)
    print(f"theta ~ 0 error at {np.degrees(geo.theta_max):.2f} deg, forces 0-100 N: f_a "
          f"{sa['da'].min():+.1f}..{sa['da'].max():+.1f} N, f_b {sa['db'].min():+.1f}.."
          f"{sa['db'].max():+.1f} N (paper about +-8 N)")
    for level in (True, False):
        print(f"\ngrid of forward-model states, sensor rotation {'used' if level else 'unused'}"
              " (weight leveling):")
        print("true mu | d_value correct | force-based correct | sense correct (two-point) | "
              "largest f_a/f_b error: eq. 1-4 / mu-free split")
        for row in grid_accuracy(geo, level=level):
            print(f"{row['mu']:7.3f} | {row['d_value']:15.1%} | {row['force_based']:19.1%} | "
                  f"{row['sense']:25.1%} | {row['force_error_eq']:6.1f} / "
                  f"{row['force_error_split']:.1f} N")
    return 0
