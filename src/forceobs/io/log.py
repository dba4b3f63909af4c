"""Reading joint logs, :func:`load_log`: NPZ, CSV with a header (columns in the robot's order or
by joint name), header-less vendor CSVs through a column map (:mod:`.columns`), ROS 2 bags
(:mod:`.bags`). Exact repeats of a time stamp are dropped, time going back is an error naming the
1-based row. The container is :class:`~forceobs.io.series.JointLog`; formats in docs/logs.md.
"""

from __future__ import annotations

import csv
import json
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import LogError
from forceobs.io.series import (
    CSV_SETTINGS_PREFIX,
    OPTIONAL_1D,
    OPTIONAL_2D,
    WRENCH_AXES,
    JointLog,
    check_text_table,
    from_raw,
)

if TYPE_CHECKING:
    from forceobs.io.columns import ColumnMap
    from forceobs.model.robot import Robot

#: Suffixes read as bag folders / bag storage files.
BAG_SUFFIXES = (".db3", ".mcap")


# --------------------------------------------------------------------------------- readers
def load_log(path: str | Path, robot: Robot | None = None, *,
             columns: ColumnMap | str | Path | dict[str, Any] | None = None,
             topic: str | None = None, stamp: str = "header") -> JointLog:
    """Read a joint log and check it (against ``robot`` when given: joints matched by name).

    Args:
        path: ``.npz``, ``.csv`` (with a header, or header-less with ``columns``), or a ROS 2
            bag (folder, ``.db3`` or ``.mcap``).
        columns: A column map (TOML/JSON path or :class:`~forceobs.io.columns.ColumnMap`).
        topic, stamp: For a bag, as :func:`~forceobs.io.bags.read_joint_states`.

    Returns:
        The log; exact repeats of a time stamp are dropped (counted in ``source``).

    Raises:
        LogError: Missing file, unknown format or column, wrong shape, NaN, time going back,
            joints that do not match the robot, values no arm reaches (:func:`check_ranges`);
            naming the file, the column and the 1-based data row.
    """
    path = Path(path)
    if not path.exists():
        raise LogError("no such file", path=path)
    if not path.is_dir() and not path.is_file():
        raise LogError("is not a regular file (a FIFO, a device or a socket would block or never "
                       "end); give a log file or a bag folder", path=path)
    suffix = path.suffix.lower()
    is_bag = path.is_dir() or suffix in BAG_SUFFIXES
    if topic is not None and not is_bag:
        raise LogError(f"--topic {topic!r} is for ROS 2 bags (a bag folder, .db3 or .mcap); "
                       "drop it for this file", path=path)
    if columns is not None and suffix != ".csv":
        raise LogError("a column map (--columns) reads .csv files only; drop it for this file",
                       path=path)
    try:
        if is_bag:
            from forceobs.io.bags import read_joint_states

            log = read_joint_states(path, topic=topic, stamp=stamp,
                                    drop=tuple(getattr(robot, "locked", ())) if robot else ())
        elif columns is not None:
            from forceobs.io.columns import read_mapped_csv

            log = read_mapped_csv(path, columns)
        elif suffix == ".npz":
            log = _read_npz(path)
        elif suffix == ".csv":
            log = _read_csv(path)
        else:
            raise LogError(f"unknown log format {path.suffix!r}; use .npz, .csv (with --columns "
                           "for vendor CSVs) or a ROS 2 bag (folder, .db3, .mcap)", path=path)
        log.source = {"path": str(path), **log.source}
        from_first_sample(log)
        if robot is not None:
            log = log.for_robot(robot)
            check_ranges(log, robot)
    except LogError as exc:
        if exc.path is None:
            raise LogError(getattr(exc, "message", str(exc)), column=exc.column, row=exc.row,
                           path=path) from None
        raise
    return log


def from_first_sample(log: JointLog) -> None:
    """One time convention for every command: ``log.t`` counts from the log's first sample, in s.

    A log whose clock starts elsewhere (a controller's, 200.53 s) is shifted; that clock's value
    at the first sample is kept in ``log.source["t0"]`` (s) and outputs carry it as ``t_log``. A
    bag's header stamps start at 0 already (``t0_ns``).
    """
    if "t0_ns" in log.source:
        log.source.setdefault("t0", int(log.source["t0_ns"]) * 1e-9)
    if len(log.t) and log.t[0] != 0.0:
        t0 = float(log.t[0])
        log.t = log.t - t0
        log.source["t0"] = float(log.source.get("t0", 0.0)) + t0


def log_clock(log: JointLog, t: np.ndarray) -> dict[str, np.ndarray]:
    """``{"t_log": t + t0}``, the times in the log's own clock, when it does not start at 0."""
    t0 = log.source.get("t0") if isinstance(log.source, dict) else None
    return {} if not t0 else {"t_log": np.asarray(t, float) + float(t0)}


#: A revolute joint's angle beyond this many turns is not an angle an arm reports.
MAX_TURNS = 4.0
#: Speeds and torques beyond this multiple of the URDF's limits are not measurements.
LIMIT_FACTOR = 10.0
#: The smallest thresholds (rad/s or m/s, N m or N), whatever small limits a URDF declares.
MIN_SPEED, MIN_EFFORT = 10.0, 100.0
#: The thresholds of a joint whose URDF declares no limit.
NO_LIMIT_SPEED, NO_LIMIT_EFFORT = 100.0, 1e5


def check_ranges(log: JointLog, robot: Robot) -> None:
    """Refuse angles, speeds and torques no arm reaches: a log read with the wrong columns or
    units (a column map shifted by one, degrees read as radians, raw encoder counts).

    Thresholds, per joint: ``|q| > 4`` turns (revolute joints with one coordinate); ``|v| >
    10 x`` the URDF's velocity limit (at least 10 rad/s; 100 rad/s without a limit); ``|tau| >
    10 x`` its effort limit (at least 100 N m; 1e5 without a limit).

    Raises:
        LogError: Names the column, the first row beyond and the value, and for a column-mapped
            CSV the map's keys and the file column to check.
    """
    model = robot.model
    names = list(robot.dof_names)
    vel = np.asarray(model.velocityLimit, float)
    eff = np.asarray(model.effortLimit, float)
    files = log.source.get("file_columns") if isinstance(log.source, dict) else None
    checks = []

    def limit(kind: str, lim: float, floor: float, none: float, unit: str) -> tuple[float, str]:
        if not (np.isfinite(lim) and lim > 0):
            return none, f"{none:g} {unit} (the URDF declares no {kind} limit)"
        top = max(LIMIT_FACTOR * lim, floor)
        return top, (f"{top:g} {unit} ({LIMIT_FACTOR:g} x the URDF's {kind} limit {lim:g})"
                     if top > floor else f"{top:g} {unit}")

    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nv != 1:
            continue
        name, iv = model.names[jid], j.idx_v
        if j.nq == 1 and j.shortname().startswith("JointModelR"):   # RX, RY, RZ, unaligned
            top = 2 * np.pi * MAX_TURNS
            checks.append(("q", j.idx_q, name, top, "rad", f"{MAX_TURNS:g} turns ({top:.4g} rad)"))
        linear = j.shortname().startswith("JointModelP")              # prismatic: m/s, N
        speed, force = ("m/s", "N") if linear else ("rad/s", "N m")
        top, what = limit("velocity", vel[iv], MIN_SPEED, NO_LIMIT_SPEED, speed)
        checks.append(("v", iv, name, top, speed, what))
        top, what = limit("effort", eff[iv], MIN_EFFORT, NO_LIMIT_EFFORT, force)
        checks.append(("tau", iv, name, top, force, what))
    word = {"q": "an angle", "v": "a speed", "tau": "a torque"}
    for key, col, name, top, unit, what in checks:
        a = getattr(log, key)[:, col]
        over = np.flatnonzero(np.abs(a) > top)
        if not over.size:
            continue
        k = int(over[0])
        hint = "check how the file was read"
        if files:
            sig = "current" if key == "tau" and "current" in files else key
            idx = files.get(sig, [])
            pos = names.index(name) if name in names else -1
            if isinstance(log.source.get("map_joint_names"), list) and \
                    name in log.source["map_joint_names"]:
                pos = log.source["map_joint_names"].index(name)
            file_col = f" (file column {idx[pos]}, 0-based)" if 0 <= pos < len(idx) else ""
            gain = ", torque_gain" if sig == "current" else ""
            hint = (f"check the column map's columns.{sig}{file_col}, units.{sig}{gain} against "
                    "the file (a shifted column, degrees read as radians)")
        exact = not log.source.get("repeats_dropped")
        raise LogError(f"{a[k]:.6g} {unit} at t = {log.t[k]:.6g} s is beyond {what}, as are "
                       f"{over.size - 1} more samples: not {word[key]} joint {name!r} can have; "
                       f"{hint}", column=f"{key}_{name}", row=k if exact else None)


def open_npz(path: Path) -> Any:
    """``np.load(path, allow_pickle=False)`` whose arrays raise :class:`LogError`, not ValueError.

    An array saved as Python objects (``dtype=object``, e.g. a list of strings of unequal
    lengths or a ragged list) cannot be read without unpickling, which forceobs never does: the
    error names the array and says how to save it instead.
    """
    if zipfile.is_zipfile(path):
        check_npz_sizes(path)
    else:
        try:
            with open(path, "rb") as fh:
                magic = fh.read(6)
        except OSError as exc:
            raise LogError(f"cannot be read ({exc.strerror or exc})", path=path) from None
        if magic == b"\x93NUMPY":           # refused before numpy allocates what it claims
            raise LogError("holds a single array (.npy), not named arrays; save it with "
                           "np.savez(path, t=..., q=...)", path=path)
        if magic.startswith(b"PK") or not magic:
            raise LogError("not a readable .npz file (a damaged or truncated zip archive); "
                           "write it again", path=path)
        raise LogError("not an .npz file (no zip archive inside); save logs with "
                       "np.savez(path, t=..., q=...) or forceobs", path=path)
    try:
        npz = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise LogError(f"not a readable .npz file ({exc})", path=path) from None
    if not hasattr(npz, "files"):
        raise LogError("holds a single array, not named arrays; save it with np.savez(path, "
                       "t=..., q=...)", path=path)
    return _SafeNpz(npz, path)


def check_npz_sizes(path: Path) -> None:
    """Before loading: every array's header against the bytes its member holds, and the
    decompressed total against :func:`forceobs.limits.memory_limit` (a small file whose header
    claims a huge shape, or a zip bomb, is refused instead of allocated).

    Raises:
        LogError: A damaged archive or header, or arrays larger than the limit (the figure named).
    """
    from forceobs.limits import human, memory_limit

    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            limit = memory_limit()
            if total > limit:
                raise LogError(f"its arrays take {human(total)} once decompressed, more than the "
                               f"limit of {human(limit)} (half the memory; "
                               "FORCEOBS_MEMORY_LIMIT sets it); cut the log into parts",
                               path=path)
            for info in infos:
                if not info.filename.endswith(".npy"):
                    continue
                name = info.filename[:-4]
                with zf.open(info) as fh:
                    try:
                        version = np.lib.format.read_magic(fh)
                        read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                else np.lib.format.read_array_header_2_0)
                        shape, _, dtype = read(fh)
                    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as exc:
                        raise LogError(f"array header cannot be read ({exc}); the file is "
                                       "damaged", path=path, column=name) from None
                    if dtype.hasobject:
                        continue                    # refused by name when it is read
                    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if need > info.file_size:
                        raise LogError(f"header claims shape {tuple(shape)} ({human(need)}) but "
                                       f"the file holds {human(info.file_size)}; the file is "
                                       "damaged or truncated", path=path, column=name)
    except zipfile.BadZipFile as exc:
        raise LogError(f"not a readable .npz file ({exc}); the file is damaged or truncated",
                       path=path) from None
    except (OSError, EOFError) as exc:
        raise LogError(f"cannot be read ({exc}); the file may be truncated", path=path) from None


class _SafeNpz:
    """An open NpzFile whose item access turns unreadable arrays into one-line LogErrors."""

    def __init__(self, npz: Any, path: Path) -> None:
        self._npz, self._path = npz, path
        self.files = list(npz.files)

    def __contains__(self, key: str) -> bool:
        return key in self._npz.files

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self._npz[key]
        except ValueError as exc:
            if "pickle" in str(exc) or "Object arrays" in str(exc):
                raise LogError("is saved as Python objects (dtype object), which forceobs does "
                               "not unpickle; save it as numbers (np.asarray(x, dtype=float)) "
                               "or strings (dtype=str)", path=self._path, column=key) from None
            raise LogError(f"cannot be read ({exc})", path=self._path, column=key) from None
        except (OSError, EOFError, zipfile.BadZipFile) as exc:
            raise LogError(f"cannot be read ({exc}); the file may be truncated",
                           path=self._path, column=key) from None

    def __enter__(self) -> _SafeNpz:
        return self

    def __exit__(self, *exc: object) -> None:
        self._npz.close()


def _read_npz(path: Path) -> JointLog:
    npz = open_npz(path)
    with npz:
        missing = [k for k in ("t", "q", "v", "tau") if k not in npz.files]
        if missing:
            raise LogError(f"missing arrays {missing}; a log needs t, q, v, tau", path=path,
                           column=missing[0])
        arrays = {k: _numeric(npz[k], k, path) for k in ("t", "q", "v", "tau")}
        for k in OPTIONAL_2D + OPTIONAL_1D:
            if k in npz.files:
                arrays[k] = _numeric(npz[k], k, path)
        names: list[str] = []
        if "joint_names" in npz.files:
            names = [str(s) for s in np.atleast_1d(npz["joint_names"])]
        frame = str(npz["frame"]) if "frame" in npz.files else ""
        settings: dict[str, Any] = {}
        if "settings" in npz.files:
            try:
                settings = json.loads(str(npz["settings"]))
            except json.JSONDecodeError:
                settings = {}
            except RecursionError:
                raise LogError("is nested too deeply to read; save the settings as a flat JSON "
                               "object", path=path, column="settings") from None
            if not isinstance(settings, dict):
                raise LogError(f"holds a JSON {type(settings).__name__}, not an object; save "
                               "settings as a JSON object ({...}) or leave the array out",
                               path=path, column="settings")
    return from_raw(arrays, joint_names=names, frame=frame, settings=settings,
                    source={"format": "npz"})


def _numeric(a: np.ndarray, name: str, path: Path) -> np.ndarray:
    """``a`` as floats, or a LogError naming the array (strings where numbers belong)."""
    if np.iscomplexobj(a):           # the cast would drop the imaginary part silently
        raise LogError("holds complex numbers; a log holds real numbers (save x.real if the "
                       "imaginary parts are zero)", path=path, column=name)
    try:
        return np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise LogError(f"is not numeric (dtype {a.dtype}); save numbers", path=path,
                       column=name) from None


def read_csv_table(path: str | Path, what: str = "a CSV log needs a header t,q_0..,v_0..,tau_0.."
                   ) -> tuple[list[str], np.ndarray, dict[str, Any]]:
    """A numeric CSV file with one header line, after optional ``#`` comment lines.

    A first line ``# settings: {json}`` (``forceobs simulate``/``observe``, :meth:`JointLog.save`)
    is returned as the settings (``{}`` without it); other comments are skipped. Returns the
    header names, the data (N, columns) and the settings.

    Raises:
        LogError: Empty file, no data, non-numeric value (with its row), ragged rows.
    """
    path = Path(path)
    check_text_table(path)
    settings: dict[str, Any] = {}
    skip = 0
    header = None
    with open(path, newline="") as fh:
        for line in fh:
            skip += 1
            if line.startswith(CSV_SETTINGS_PREFIX) and skip == 1:
                try:
                    got = json.loads(line[len(CSV_SETTINGS_PREFIX):])
                except json.JSONDecodeError:
                    raise LogError("the '# settings:' line is not valid JSON; fix or delete it",
                                   path=path) from None
                except RecursionError:
                    raise LogError("the '# settings:' line is nested too deeply to read; fix or "
                                   "delete it", path=path) from None
                settings = got if isinstance(got, dict) else {}
                continue
            if line.startswith("#") or not line.strip():
                continue
            header = next(csv.reader([line]))
            break
    if not header:
        raise LogError(f"empty file; {what}", path=path)
    header = [h.strip() for h in header]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body is reported below, in one line
            data = np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2, comments="#")
    except UnicodeDecodeError as exc:
        raise LogError(f"is not UTF-8 text ({exc.reason} at byte {exc.start + 1}); save it as "
                       "UTF-8 text", path=path) from None
    except ValueError as exc:
        raise _csv_value_error(str(exc), header, path) from None
    if data.size == 0:
        raise LogError("no data rows below the header", path=path)
    if data.shape[1] != len(header):
        raise LogError(f"{data.shape[1]} values per row but {len(header)} header columns",
                       path=path)
    return header, data, settings


def _csv_value_error(msg: str, header: list[str], path: Path) -> LogError:
    """numpy's loadtxt message as a LogError with the data row (from 1) and the column name."""
    import re

    m = re.search(r"could not convert string '(.*)' to \w+ at row (\d+), column (\d+)", msg, re.I)
    if m:                                   # numpy: row 0-based, column 1-based
        j = int(m.group(3)) - 1
        name = header[j] if 0 <= j < len(header) else None
        return LogError(f"non-numeric value {m.group(1)!r}; give numbers", path=path,
                        column=name, row=int(m.group(2)))
    m = re.search(r"number of columns changed from (\d+) to (\d+) at row (\d+)", msg)
    if m:                                   # numpy: row 1-based
        return LogError(f"{m.group(2)} values where the header has {len(header)} columns",
                        path=path, row=int(m.group(3)) - 1)
    return LogError(f"not a numeric CSV table ({msg})", path=path)


def _read_csv(path: Path) -> JointLog:
    header, data, meta = read_csv_table(path)
    col = {h: i for i, h in enumerate(header)}
    if "t" not in col:
        raise LogError("no 't' column; the header needs t,q_0..,v_0..,tau_0.. (a header-less "
                       "vendor CSV needs a column map: --columns MAP)", path=path, column="t")
    groups: dict[str, list[tuple[str, int]]] = {k: [] for k in ("q", "v", "tau", "tau_ext")}
    ignored = []
    for i, h in enumerate(header):
        for key in ("tau_ext", "tau", "q", "v"):
            if h.startswith(key + "_"):
                groups[key].append((h[len(key) + 1:], i))
                break
        else:
            if h not in ("t", "contact", "phase") and not h.startswith("wrench_"):
                ignored.append(h)
    for key in ("q", "v", "tau"):
        if not groups[key]:
            raise LogError(f"no '{key}_*' columns; header needs t,q_0..,v_0..,tau_0..",
                           path=path, column=f"{key}_0")
    vnames, vidx = _column_group(path, "v", groups["v"])
    blocks = {"v": data[:, vidx]}
    for key in ("q", "tau", "tau_ext"):
        if not groups[key]:
            continue
        names, idx = _column_group(path, key, groups[key])
        if names is None and vnames is not None and key != "q":
            raise LogError(f"'{key}_*' columns are numbered but 'v_*' are named; name both the "
                           "same way", path=path, column=f"{key}_0")
        if names is not None:
            if vnames is None:
                raise LogError(f"'{key}_*' columns are named but 'v_*' are numbered; name both "
                               "the same way", path=path, column=f"{key}_{names[0]}")
            if set(names) != set(vnames):
                odd = [f"{key}_{n}" for n in names if n not in vnames]
                lack = [f"{key}_{n}" for n in vnames if n not in names]
                what = [f"{', '.join(odd)} without a matching v_ column" if odd else "",
                        f"{', '.join(lack)} missing" if lack else ""]
                raise LogError("joint names differ between the column groups: "
                               + "; ".join(w for w in what if w)
                               + "; spell each joint the same in its q_, v_ and tau_ columns",
                               path=path, column=(odd or lack)[0])
            idx = [idx[names.index(n)] for n in vnames]
        blocks[key] = data[:, idx]
    names = vnames
    if names is None and len(meta.get("joint_names") or []) == blocks["v"].shape[1]:
        names = [str(n) for n in meta["joint_names"]]  # numbered columns, names in the settings
    wrench = None
    if all(f"wrench_{a}" in col for a in WRENCH_AXES):
        wrench = data[:, [col[f"wrench_{a}"] for a in WRENCH_AXES]]
    arrays = {"t": data[:, col["t"]], "q": blocks["q"], "v": blocks["v"], "tau": blocks["tau"],
              "tau_ext": blocks.get("tau_ext"), "wrench": wrench,
              "contact": data[:, col["contact"]] if "contact" in col else None,
              "phase": data[:, col["phase"]] if "phase" in col else None}
    source: dict[str, Any] = {"format": "csv"}
    if ignored:
        source["ignored_columns"] = ignored
    settings = meta.get("settings")
    return from_raw(arrays, joint_names=names or [], frame=str(meta.get("frame") or ""),
                    settings=settings if isinstance(settings, dict) else {}, source=source)


def _column_group(path: Path, key: str,
                  cols: list[tuple[str, int]]) -> tuple[list[str] | None, list[int]]:
    """Joint names (``None`` when numbered ``_0, _1, ..``) and column indices of a group."""
    suffixes = [s for s, _ in cols]
    if all(s.isdigit() for s in suffixes):
        if sorted(int(s) for s in suffixes) != list(range(len(cols))):
            raise LogError(f"numbered columns {', '.join(key + '_' + s for s in suffixes)} must "
                           f"run 0..{len(cols) - 1} without gaps or repeats", path=path,
                           column=f"{key}_*")
        return None, [i for _, i in sorted(cols, key=lambda c: int(c[0]))]
    return suffixes, [i for _, i in cols]
