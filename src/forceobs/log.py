"""Joint logs: the time series every observer reads and the simulator writes (DESIGN.md format).

NPZ: arrays ``t (N,)``, ``q (N, nq)``, ``v (N, nv)``, ``tau (N, nv)``; optional ground truth
``tau_ext (N, nv)``, ``wrench (N, 6)``, ``contact (N,)``, ``phase (N,)``; strings ``joint_names``,
``frame`` and ``settings`` (JSON). CSV: header ``t,q_0..,v_0..,tau_0..`` (or with joint names,
``q_panda_joint1``), extra columns ``tau_ext_*``, ``wrench_*``, ``contact``.
"""

from __future__ import annotations

import csv
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import LogError
from .files import atomic_path

if TYPE_CHECKING:
    from .robot import Robot

WRENCH_AXES = ("fx", "fy", "fz", "mx", "my", "mz")
_OPTIONAL_2D = ("tau_ext", "wrench")
_OPTIONAL_1D = ("contact", "phase")


@dataclass
class JointLog:
    """Measured joint signals of one run, with optional ground truth.

    Attributes:
        t: Time in s, shape (N,), strictly increasing.
        q: Joint positions (rad or m), shape (N, nq).
        v: Joint velocities (rad/s), shape (N, nv).
        tau: Joint torques in N m applied by the actuators, shape (N, nv). Sample ``k`` is the
            torque held over ``[t_k, t_k+1)`` when logged by a controller (``zoh``).
        tau_ext: True external joint torque ``J^T w_ext`` in N m, shape (N, nv), or ``None``.
        wrench: True contact wrench at :attr:`frame` in N, N m (world axes at the frame origin),
            shape (N, 6), or ``None``.
        contact: True contact flag, shape (N,), or ``None``.
        phase: Trajectory phase index per sample, shape (N,), or ``None``.
        joint_names: Names of the velocity coordinates, or empty.
        frame: Name of the contact frame of :attr:`wrench`, or empty.
        settings: What produced the log (robot, trajectory, parameters), JSON-serialisable.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_ext: np.ndarray | None = None
    wrench: np.ndarray | None = None
    contact: np.ndarray | None = None
    phase: np.ndarray | None = None
    joint_names: list[str] = field(default_factory=list)
    frame: str = ""
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, float)
        self.q = np.atleast_2d(np.asarray(self.q, float))
        self.v = np.atleast_2d(np.asarray(self.v, float))
        self.tau = np.atleast_2d(np.asarray(self.tau, float))
        for name in _OPTIONAL_2D:
            val = getattr(self, name)
            if val is not None:
                setattr(self, name, np.atleast_2d(np.asarray(val, float)))
        if self.contact is not None:
            self.contact = np.asarray(self.contact).astype(bool)
        if self.phase is not None:
            self.phase = np.asarray(self.phase).astype(int)
        self.joint_names = [str(n) for n in self.joint_names]
        self.validate()

    def __len__(self) -> int:
        return len(self.t)

    @property
    def dt(self) -> np.ndarray:
        """Sample intervals in s, shape (N - 1,)."""
        return np.diff(self.t)

    def validate(self, robot: Robot | None = None) -> None:
        """Check shapes, finiteness and time; against ``robot``'s nq/nv when given.

        Raises:
            LogError: Names the column and the first offending row.
        """
        t = self.t
        if t.ndim != 1:
            raise LogError(f"must be 1-D, got shape {t.shape}", column="t")
        n = len(t)
        if n < 2:
            raise LogError(f"needs at least 2 samples, got {n}", column="t")
        if not np.isfinite(t).all():
            raise LogError("NaN or infinite time", column="t", row=int(np.argmax(~np.isfinite(t))))
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise LogError("time must strictly increase; sort or de-duplicate the samples",
                           column="t", row=int(bad[0]) + 1)
        widths = {"q": robot.nq if robot else None, "v": robot.nv if robot else None,
                  "tau": robot.nv if robot else None, "tau_ext": robot.nv if robot else None,
                  "wrench": 6}
        for name, width in widths.items():
            a = getattr(self, name)
            if a is None:
                continue
            if a.ndim != 2 or a.shape[0] != n:
                raise LogError(f"shape {a.shape} does not match {n} time samples", column=name)
            if width is not None and a.shape[1] != width:
                what = f"robot {robot.name!r}" if robot and name != "wrench" else "the format"
                raise LogError(f"has {a.shape[1]} columns, {what} needs {width}", column=name)
            finite = np.isfinite(a).all(axis=1)
            if not finite.all():
                raise LogError("NaN or infinite value; clean or drop those samples", column=name,
                               row=int(np.argmax(~finite)))
        if self.v.shape[1] != self.tau.shape[1]:
            raise LogError(f"has {self.tau.shape[1]} columns but v has {self.v.shape[1]}",
                           column="tau")
        for name in _OPTIONAL_1D:
            a = getattr(self, name)
            if a is not None and a.shape != (n,):
                raise LogError(f"shape {a.shape} does not match {n} time samples", column=name)

    def slice(self, start: int, stop: int) -> JointLog:
        """Samples ``start:stop`` as a new log (same settings)."""
        sl = np.s_[start:stop]
        pick = lambda a: None if a is None else a[sl]  # noqa: E731
        return JointLog(self.t[sl], self.q[sl], self.v[sl], self.tau[sl], pick(self.tau_ext),
                        pick(self.wrench), pick(self.contact), pick(self.phase),
                        list(self.joint_names), self.frame, dict(self.settings))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write as ``.npz`` or ``.csv`` (by suffix), atomically. Returns the path."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".csv"):
            raise LogError(f"unknown log format {path.suffix!r}; use .npz or .csv", path=path)
        with atomic_path(path) as tmp:
            if suffix == ".npz":
                arrays: dict[str, Any] = {"t": self.t, "q": self.q, "v": self.v, "tau": self.tau}
                for name in _OPTIONAL_2D + _OPTIONAL_1D:
                    if getattr(self, name) is not None:
                        arrays[name] = getattr(self, name)
                arrays["joint_names"] = np.array(self.joint_names, dtype=str)
                arrays["frame"] = np.array(self.frame)
                arrays["settings"] = np.array(json.dumps(self.settings, default=_json_default))
                with open(tmp, "wb") as fh:
                    np.savez(fh, **arrays)
            else:
                self._write_csv(tmp)
        return path

    def _write_csv(self, path: Path) -> None:
        cols: list[str] = ["t"]
        blocks: list[np.ndarray] = [self.t[:, None]]
        names = self.joint_names if len(self.joint_names) == self.v.shape[1] else None
        qnames = names if names and self.q.shape[1] == len(names) else None
        for key, arr, nm in (("q", self.q, qnames), ("v", self.v, names), ("tau", self.tau, names),
                             ("tau_ext", self.tau_ext, names)):
            if arr is None:
                continue
            cols += [f"{key}_{nm[i]}" if nm else f"{key}_{i}" for i in range(arr.shape[1])]
            blocks.append(arr)
        if self.wrench is not None:
            cols += [f"wrench_{a}" for a in WRENCH_AXES]
            blocks.append(self.wrench)
        for key in _OPTIONAL_1D:
            arr = getattr(self, key)
            if arr is not None:
                cols.append(key)
                blocks.append(arr.astype(float)[:, None])
        data = np.hstack(blocks)
        with open(path, "w", newline="") as fh:
            write_csv_settings(fh, {"joint_names": list(self.joint_names), "frame": self.frame,
                                    "settings": self.settings})
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def load_log(path: str | Path, robot: Robot | None = None) -> JointLog:
    """Read a ``.npz`` or ``.csv`` joint log and validate it (against ``robot`` when given).

    Raises:
        LogError: Missing file, unknown format, missing column, wrong shape, NaN, time not
            increasing; the message names the file, the column and the row.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError("no such file", path=path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            log = _read_npz(path)
        elif suffix == ".csv":
            log = _read_csv(path, robot)
        else:
            raise LogError(f"unknown log format {path.suffix!r}; use .npz or .csv", path=path)
        if robot is not None:
            log.validate(robot)
    except LogError as exc:
        if exc.path is None:
            raise LogError(getattr(exc, "message", str(exc)), column=exc.column, row=exc.row,
                           path=path) from None
        raise
    return log


#: First line of a CSV file that carries its settings (``log.py`` and ``observe`` write it).
CSV_SETTINGS_PREFIX = "# settings: "


def write_csv_settings(fh: Any, settings: dict[str, Any]) -> None:
    """Write the ``# settings: {json}`` comment line that :func:`read_csv_table` reads back."""
    fh.write(CSV_SETTINGS_PREFIX + json.dumps(settings, default=_json_default) + "\n")


def open_npz(path: Path) -> Any:
    """``np.load(path, allow_pickle=False)`` whose arrays raise :class:`LogError`, not ValueError.

    An array saved as Python objects (``dtype=object``, e.g. a list of strings of unequal
    lengths or a ragged list) cannot be read without unpickling, which forceobs never does: the
    error names the array and says how to save it instead.
    """
    try:
        npz = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise LogError(f"not a readable .npz file ({exc})", path=path) from None
    if not hasattr(npz, "files"):
        raise LogError("holds a single array, not named arrays; save it with np.savez(path, "
                       "t=..., q=...)", path=path)
    return _SafeNpz(npz, path)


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
        except (OSError, EOFError) as exc:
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
        kw: dict[str, Any] = {k: _numeric(npz[k], k, path) for k in ("t", "q", "v", "tau")}
        for k in _OPTIONAL_2D + _OPTIONAL_1D:
            if k in npz.files:
                kw[k] = _numeric(npz[k], k, path)
        if "joint_names" in npz.files:
            kw["joint_names"] = [str(s) for s in np.atleast_1d(npz["joint_names"])]
        if "frame" in npz.files:
            kw["frame"] = str(npz["frame"])
        if "settings" in npz.files:
            try:
                kw["settings"] = json.loads(str(npz["settings"]))
            except json.JSONDecodeError:
                kw["settings"] = {}
    return JointLog(**kw)


def _numeric(a: np.ndarray, name: str, path: Path) -> np.ndarray:
    """``a`` as floats, or a LogError naming the array (strings where numbers belong)."""
    try:
        return np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise LogError(f"is not numeric (dtype {a.dtype}); save numbers", path=path,
                       column=name) from None


def read_csv_table(path: str | Path, what: str = "a CSV log needs a header t,q_0..,v_0..,tau_0.."
                   ) -> tuple[list[str], np.ndarray, dict[str, Any]]:
    """A numeric CSV file with one header line, after optional ``#`` comment lines.

    A first line ``# settings: {json}`` (written by ``forceobs simulate``/``observe`` and
    :meth:`JointLog.save`) is returned as the settings; other comment lines are skipped.

    Args:
        path: The file.
        what: What the header should be, for the messages.

    Returns:
        The header names, the data (N, columns) and the settings (``{}`` without the line).

    Raises:
        LogError: Empty file, no data, non-numeric value (with its row), ragged rows.
    """
    path = Path(path)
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


def _read_csv(path: Path, robot: Robot | None) -> JointLog:
    header, data, meta = read_csv_table(path)
    col = {h: i for i, h in enumerate(header)}
    if "t" not in col:
        raise LogError("no 't' column", path=path, column="t")

    def block(prefix: str, width: int | None, names: list[str] | None) -> np.ndarray | None:
        keys = [h for h in header if h.startswith(prefix + "_")
                and not (prefix == "tau" and h.startswith("tau_ext_"))]
        if not keys:
            return None
        if names is not None and all(f"{prefix}_{n}" in col for n in names):
            idx = [col[f"{prefix}_{n}"] for n in names]
        else:
            numbered = [f"{prefix}_{i}" for i in range(len(keys))]
            if all(k in col for k in numbered):
                idx = [col[k] for k in numbered]
            else:
                idx = [col[k] for k in keys]
        if width is not None and len(idx) != width:
            raise LogError(f"{len(idx)} '{prefix}_*' columns, robot needs {width}", path=path,
                           column=f"{prefix}_*")
        return data[:, idx]

    dof = robot.dof_names if robot else None
    qn = dof if robot is not None and robot.nq == robot.nv else None
    arrays = {}
    for key, width, names in (("q", robot.nq if robot else None, qn),
                              ("v", robot.nv if robot else None, dof),
                              ("tau", robot.nv if robot else None, dof)):
        arr = block(key, width, names)
        if arr is None:
            raise LogError(f"no '{key}_*' columns; header needs t,q_0..,v_0..,tau_0..",
                           path=path, column=f"{key}_0")
        arrays[key] = arr
    tau_ext = block("tau_ext", robot.nv if robot else None, dof)
    wrench = None
    if all(f"wrench_{a}" in col for a in WRENCH_AXES):
        wrench = data[:, [col[f"wrench_{a}"] for a in WRENCH_AXES]]
    contact = data[:, col["contact"]] if "contact" in col else None
    phase = data[:, col["phase"]] if "phase" in col else None
    names = list(dof) if dof else [str(n) for n in meta.get("joint_names") or []]
    settings = meta.get("settings")
    return JointLog(data[:, col["t"]], arrays["q"], arrays["v"], arrays["tau"], tau_ext, wrench,
                    contact, phase, joint_names=names, frame=str(meta.get("frame") or ""),
                    settings=settings if isinstance(settings, dict) else {})
