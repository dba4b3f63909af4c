"""The joint log container: :class:`JointLog` (t in s, q, v, tau in SI units, optional ground
truth) with its checks (increasing time, shapes, finite values, joint names matched to a robot),
and the pieces every reader shares (:func:`from_raw`, :func:`check_text_table`). The readers are
in :mod:`.log` (NPZ, CSV), :mod:`.columns` (vendor CSVs) and :mod:`.bags` (ROS 2); docs/logs.md.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import LogError, first_nonfinite_row
from forceobs.io.files import atomic_path, to_json

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

WRENCH_AXES = ("fx", "fy", "fz", "mx", "my", "mz")
#: Optional ground-truth series: (N, n) arrays and (N,) flags.
OPTIONAL_2D = ("tau_ext", "wrench")
OPTIONAL_1D = ("contact", "phase")
_SERIES = ("t", "q", "v", "tau") + OPTIONAL_2D + OPTIONAL_1D


@dataclass
class JointLog:
    """Measured joint signals of one run, with optional ground truth.

    Attributes:
        t: Time in s, (N,), strictly increasing (steps may be uneven).
        q, v: Joint positions (rad or m), (N, nq), and velocities (rad/s), (N, nv).
        tau: Actuator torques in N m, (N, nv); sample ``k`` held over ``[t_k, t_k+1)`` when a
            controller logged it (``zoh``).
        tau_ext: True external joint torque ``J^T w_ext`` in N m, (N, nv), or ``None``.
        wrench: True contact wrench at :attr:`frame`, N, N m (world axes at the frame origin),
            (N, 6), or ``None``.
        contact, phase: True contact flag and trajectory phase per sample, (N,), or ``None``.
        joint_names: Names of the velocity coordinates, or empty (the robot's order).
        settings: What produced the log, JSON-serialisable.
        source: How the log was read (file, format, column map, bag, dropped stamps, joint
            matching), JSON-serialisable; not saved.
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
    source: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, float)
        self.q = np.atleast_2d(np.asarray(self.q, float))
        self.v = np.atleast_2d(np.asarray(self.v, float))
        self.tau = np.atleast_2d(np.asarray(self.tau, float))
        for name in OPTIONAL_2D:
            val = getattr(self, name)
            if val is not None:
                setattr(self, name, np.atleast_2d(np.asarray(val, float)))
        if self.contact is not None:
            self.contact = _flags(self.contact, "contact", "0 or 1 (no contact / contact)")
        if self.phase is not None:
            self.phase = _flags(self.phase, "phase", "a whole number (the phase index)").astype(
                int)
        self.joint_names = [str(n) for n in self.joint_names]
        self.validate()

    def __len__(self) -> int:
        return len(self.t)

    @property
    def dt(self) -> np.ndarray:
        """Sample intervals in s, shape (N - 1,)."""
        return np.diff(self.t)

    @property
    def repeats_dropped(self) -> int:
        """Samples dropped on loading because they repeated the time stamp before them."""
        return int(self.source.get("repeats_dropped", 0))

    def validate(self, robot: Robot | None = None) -> None:
        """Check shapes, finiteness and time; against ``robot``'s nq/nv when given.

        Raises:
            LogError: Names the column and the first offending row (counted from 1 in the
                message; :attr:`LogError.row` is the 0-based sample index).
        """
        _check_arrays({k: getattr(self, k) for k in _SERIES}, robot, repeats_ok=False)
        if self.joint_names and len(self.joint_names) != self.v.shape[1]:
            raise LogError(f"{len(self.joint_names)} joint names for {self.v.shape[1]} columns "
                           "of v; give one name per velocity coordinate", column="joint_names")

    @classmethod
    def without_repeats(cls, t: ArrayLike, q: ArrayLike, v: ArrayLike, tau: ArrayLike, *,
                        tau_ext: ArrayLike | None = None, wrench: ArrayLike | None = None,
                        contact: ArrayLike | None = None, phase: ArrayLike | None = None,
                        joint_names: Sequence[str] = (), frame: str = "",
                        settings: dict[str, Any] | None = None,
                        source: dict[str, Any] | None = None) -> JointLog:
        """Build a log from arrays whose time may repeat: exact repeats are dropped (first kept).

        Takes the arguments of :class:`JointLog`; the counts go to ``source``
        (``repeats_dropped``, ``repeats_differing``: repeats whose q, v or tau differ from the kept
        sample).

        Raises:
            LogError: Time goes back, NaN, wrong shapes (rows of the arrays as given, 1-based).
        """
        given = {"t": t, "q": q, "v": v, "tau": tau, "tau_ext": tau_ext, "wrench": wrench,
                 "contact": contact, "phase": phase}
        arrays = {k: None if a is None else np.asarray(a) for k, a in given.items()}
        arrays = {k: np.atleast_2d(a) if k in ("q", "v", "tau") + OPTIONAL_2D and a is not None
                  else a for k, a in arrays.items()}
        _check_arrays({k: arrays.get(k) for k in _SERIES}, None, repeats_ok=True)
        kept, info = drop_repeats(arrays)
        source = dict(source or {})
        source.update(info)
        return cls(**kept, joint_names=list(joint_names), frame=frame,
                   settings={} if settings is None else settings, source=source)

    def slice(self, start: int, stop: int) -> JointLog:
        """Samples ``start:stop`` as a new log (same settings)."""
        sl = np.s_[start:stop]
        pick = lambda a: None if a is None else a[sl]  # noqa: E731
        return JointLog(self.t[sl], self.q[sl], self.v[sl], self.tau[sl], pick(self.tau_ext),
                        pick(self.wrench), pick(self.contact), pick(self.phase),
                        list(self.joint_names), self.frame, dict(self.settings),
                        dict(self.source))

    def for_robot(self, robot: Robot) -> JointLog:
        """This log with its joint columns in ``robot``'s order, checked against the robot.

        A log with joint names is matched by name (any column order; joints the robot locks,
        such as gripper fingers, are left out and listed in ``source['ignored_joints']``). A log
        without names must have the robot's number of joints, in its order.

        Raises:
            LogError: A joint name the robot does not have (with the closest of its joints), a
                robot joint the log lacks, or another number of joints (both counts named).
        """
        dof = robot.dof_names
        names = self.joint_names
        source = dict(self.source)
        if not names:
            _check_counts(self, robot)
            self.validate(robot)
            source["joints"] = "column order (the log names no joints)"
            out = self._replace(joint_names=list(dof), source=source)
            return out
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise LogError(f"joint names {dup} appear more than once; each joint needs one column",
                           column="joint_names")
        locked = set(getattr(robot, "locked", ()))
        unknown = [n for n in names if n not in dof and n not in locked]
        missing = [n for n in dof if n not in names]
        if unknown or missing:
            raise LogError(_mismatch_message(robot, names, unknown, missing),
                           column="joint_names")
        idx = [names.index(n) for n in dof]
        ignored = [n for n in names if n not in dof]
        reorder = lambda a: None if a is None else a[:, idx]  # noqa: E731
        if self.q.shape[1] == len(names) and robot.nq == robot.nv:
            q = self.q[:, idx]
        elif idx == list(range(len(names))) and not ignored:
            q = self.q  # nq != nv: q is in the model's configuration order already
        else:
            raise LogError(f"q has {self.q.shape[1]} columns for the {len(names)} named joints; "
                           f"robot {robot.name!r} has nq={robot.nq}, nv={robot.nv}: write q in "
                           "the robot's configuration order with v, tau in its joint order",
                           column="q")
        source["joints"] = "matched by name"
        if ignored:
            source["ignored_joints"] = list(source.get("ignored_joints", [])) + ignored
        out = self._replace(q=q, v=self.v[:, idx], tau=self.tau[:, idx],
                            tau_ext=reorder(self.tau_ext), joint_names=list(dof), source=source)
        out.validate(robot)
        return out

    def _replace(self, **kw: Any) -> JointLog:
        fields = {k: getattr(self, k) for k in _SERIES}
        fields.update(joint_names=list(self.joint_names), frame=self.frame,
                      settings=dict(self.settings), source=dict(self.source))
        fields.update(kw)
        return JointLog(**fields)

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
                for name in OPTIONAL_2D + OPTIONAL_1D:
                    if getattr(self, name) is not None:
                        arrays[name] = getattr(self, name)
                arrays["joint_names"] = np.array(self.joint_names, dtype=str)
                arrays["frame"] = np.array(self.frame)
                arrays["settings"] = np.array(to_json(self.settings))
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
        for key in OPTIONAL_1D:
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


# ---------------------------------------------------------------------- checks shared by readers
def _check_arrays(arrays: dict[str, Any], robot: Robot | None, *, repeats_ok: bool) -> None:
    """Shapes, finiteness and time of a log's arrays (``row=`` the 0-based sample index)."""
    t = arrays["t"]
    if t is None:
        raise LogError("no time column", column="t")
    t = np.asarray(t, float)
    if t.ndim != 1:
        raise LogError(f"must be 1-D, got shape {t.shape}", column="t")
    n = len(t)
    if n < 2:
        raise LogError(f"needs at least 2 samples, got {n}", column="t")
    if not np.isfinite(t).all():
        raise LogError("NaN or infinite time", column="t",
                       row=int(np.argmax(~np.isfinite(t))))
    h = np.diff(t)
    back = np.flatnonzero(h < 0)
    if back.size:
        k = int(back[0])
        raise LogError(f"time goes back (t = {t[k + 1]:.9g} s after {t[k]:.9g} s in row {k + 1});"
                       " sort the samples by time or cut the log there", column="t", row=k + 1)
    if not repeats_ok:
        rep = np.flatnonzero(h == 0)
        if rep.size:
            k = int(rep[0])
            raise LogError(f"repeats the time stamp t = {t[k]:.9g} s of row {k + 1}; "
                           "forceobs.load_log drops repeated samples, or build the log with "
                           "JointLog.without_repeats(...)", column="t", row=k + 1)
    widths = {"q": robot.nq if robot else None, "v": robot.nv if robot else None,
              "tau": robot.nv if robot else None, "tau_ext": robot.nv if robot else None,
              "wrench": 6}
    for name, width in widths.items():
        a = arrays.get(name)
        if a is None:
            if name in ("q", "v", "tau"):
                raise LogError("missing; a log needs t, q, v, tau", column=name)
            continue
        a = np.asarray(a, float)
        if a.ndim != 2 or a.shape[0] != n:
            raise LogError(f"shape {a.shape} does not match {n} time samples", column=name)
        if width is not None and a.shape[1] != width:
            if name == "wrench":
                raise LogError(f"has {a.shape[1]} columns, the format needs 6", column=name)
            what = "joints" if name != "q" else "configuration coordinates"
            owner = f"robot {robot.name!r}" if robot is not None else "the format"
            raise LogError(f"the log has {a.shape[1]} {what}, {owner} has "
                           f"{width}; is this log from another robot?", column=name)
        row = first_nonfinite_row(a)
        if row is not None:
            raise LogError("NaN or infinite value; clean or drop those samples", column=name,
                           row=row)
    if arrays["v"].shape[1] != arrays["tau"].shape[1]:
        raise LogError(f"has {arrays['tau'].shape[1]} columns but v has {arrays['v'].shape[1]}",
                       column="tau")
    for name in OPTIONAL_1D:
        a = arrays.get(name)
        if a is not None and np.shape(a) != (n,):
            raise LogError(f"shape {np.shape(a)} does not match {n} time samples", column=name)


def _check_counts(log: JointLog, robot: Robot) -> None:
    if log.v.shape[1] != robot.nv:
        raise LogError(f"the log has {log.v.shape[1]} joints, robot {robot.name!r} has "
                       f"{robot.nv} ({', '.join(robot.dof_names)}); is this log from another "
                       "robot?", column="v")


def _mismatch_message(robot: Robot, names: list[str], unknown: list[str],
                      missing: list[str]) -> str:
    dof = robot.dof_names
    parts = [f"joint names do not match robot {robot.name!r}"]
    if len(names) != len(dof):
        parts[0] += f" (the log has {len(names)} joints, the robot {len(dof)})"
    if unknown:
        hints = []
        for n in unknown:
            close = difflib.get_close_matches(n, dof, n=2, cutoff=0.3)
            hints.append(f"{n!r} (closest: {', '.join(close)})" if close else repr(n))
        parts.append("not joints of the robot: " + ", ".join(hints))
    if missing:
        parts.append("robot joints missing from the log: " + ", ".join(missing))
    parts.append(f"the robot's joints are {', '.join(dof)}; rename the log's joints "
                 "(CSV header, joint_names, column map) or pass the robot it was recorded on")
    return "; ".join(parts)


def drop_repeats(arrays: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Drop samples whose time stamp equals the one before (the first of a run is kept).

    Args:
        arrays: ``t`` and the per-sample arrays (``q, v, tau`` and any optional series; ``None``
            values are passed through).

    Returns:
        The arrays without the repeats, and ``{"repeats_dropped": n, "repeats_differing": m}``
        where ``m`` counts the dropped samples whose q, v or tau differ from the kept one.
    """
    t = np.asarray(arrays["t"], float)
    rep = np.concatenate([[False], np.diff(t) == 0])
    n_rep = int(rep.sum())
    info: dict[str, Any] = {"repeats_dropped": n_rep, "repeats_differing": 0}
    if not n_rep:
        return dict(arrays), info
    keep = ~rep
    first = np.flatnonzero(keep)[np.cumsum(keep) - 1]  # index of the kept sample of each run
    differ = np.zeros(len(t), bool)
    for k in ("q", "v", "tau"):
        a = np.asarray(arrays[k], float).reshape(len(t), -1)
        differ |= (a != a[first]).any(axis=1)
    info["repeats_differing"] = int((differ & rep).sum())
    return {k: None if a is None else np.asarray(a)[keep] for k, a in arrays.items()}, info


def from_raw(arrays: dict[str, Any], *, joint_names: Sequence[str] = (), frame: str = "",
             settings: dict[str, Any] | None = None,
             source: dict[str, Any] | None = None) -> JointLog:
    """A log from freshly read arrays (``t, q, v, tau`` and any optional series, by name):
    checked with file rows, then repeats dropped."""
    return JointLog.without_repeats(**arrays, joint_names=joint_names, frame=frame,
                                    settings=settings, source=source)


#: First line of a CSV file that carries its settings (``log.py`` and ``observe`` write it).
CSV_SETTINGS_PREFIX = "# settings: "


def write_csv_settings(fh: Any, settings: dict[str, Any]) -> None:
    """Write the ``# settings: {json}`` comment line that :func:`read_csv_table` reads back."""
    fh.write(CSV_SETTINGS_PREFIX + to_json(settings) + "\n")


def _flags(values: ArrayLike, name: str, what: str) -> np.ndarray:
    """A per-sample column of whole numbers (``contact``, ``phase``): NaN, an infinity or a
    fraction would cast to a wrong flag or index silently; a LogError names its first row."""
    a = np.asarray(values)
    if a.dtype == bool:
        return a
    if a.dtype.kind not in "iuf":
        raise LogError(f"is not numeric (dtype {a.dtype}); each value is {what}", column=name)
    bad = (np.flatnonzero(~np.isfinite(a) | (a != np.round(a))) if a.dtype.kind == "f"
           else np.zeros(0, int))
    if len(bad):
        k = int(bad[0])
        raise LogError(f"holds {float(a.flat[k]):g}; each value is {what}", column=name, row=k)
    return a.astype(bool) if name == "contact" else a


def check_text_table(path: Path) -> None:
    """Before parsing a CSV: a regular file, UTF-8 text (no NUL byte, no UTF-16), and small
    enough that its numbers (up to 4 bytes of memory per byte of text) fit the memory limit.

    Raises:
        LogError: Naming what the file is instead.
    """
    from forceobs.limits import human, memory_limit

    if not path.is_file():
        raise LogError("is not a regular file (a FIFO or a device would block or never end); "
                       "give a CSV file", path=path)
    size = path.stat().st_size
    limit = memory_limit()
    if 4 * size > limit:
        raise LogError(f"holds {human(size)} of text, whose numbers take up to {human(4 * size)},"
                       f" more than the limit of {human(limit)} (half the memory; "
                       "FORCEOBS_MEMORY_LIMIT sets it); cut the log into parts", path=path)
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    if head.startswith((b"\xff\xfe", b"\xfe\xff")) or b"\0" in head:
        what = "UTF-16 text" if head[:2] in (b"\xff\xfe", b"\xfe\xff") else "binary data"
        raise LogError(f"holds {what}, not a UTF-8 CSV table; save it as UTF-8 text",
                       path=path)
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:               # not a character cut at the 64 kB mark
            raise LogError(f"is not UTF-8 text (byte {exc.start + 1}); save it as UTF-8 text",
                           path=path) from None
