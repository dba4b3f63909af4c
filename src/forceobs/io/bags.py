"""ROS 2 bags (a bag folder, ``.db3`` or ``.mcap``) of ``sensor_msgs/msg/JointState`` as joint logs,
read with ``rosbags`` (no ROS install). Joints are taken by name from each message; time in s from
the first message, by ``header.stamp`` (the driver's clock) or the receive time (``receive``, or
automatically when the stamps are zero); the absolute start in ``source['t0_ns']``. docs/logs.md.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from forceobs.errors import LogError

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

    from forceobs.io.series import JointLog

JOINT_STATE = "sensor_msgs/msg/JointState"
STAMPS = ("header", "receive")


class _Stamp(Protocol):
    sec: int
    nanosec: int


class _Header(Protocol):
    stamp: _Stamp


class _JointState(Protocol):
    """The fields of ``sensor_msgs/msg/JointState`` read here (any rosbags type store)."""

    header: _Header
    name: Sequence[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def _reader(path: Path) -> AnyReader:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ModuleNotFoundError:
        raise LogError("reading ROS 2 bags needs the 'rosbags' package: pip install rosbags",
                       path=path) from None
    return AnyReader([path], default_typestore=get_typestore(Stores.LATEST))


def joint_state_topics(path: str | Path) -> list[str]:
    """The ``sensor_msgs/msg/JointState`` topics of a bag, sorted."""
    path = Path(path)
    with _open(path) as reader:
        return sorted({c.topic for c in reader.connections if c.msgtype == JOINT_STATE})


class _open:
    """Open a bag with one-line errors."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.reader: Any = None

    def __enter__(self) -> AnyReader:
        try:
            self.reader = _reader(self.path)
            self.reader.open()
        except LogError:
            raise
        except Exception as exc:  # rosbags raises its own, OSError, ValueError, KeyError
            raise LogError(f"not a readable ROS 2 bag ({type(exc).__name__}: {exc}); give a bag "
                           "folder with metadata.yaml, or a .db3 / .mcap storage file",
                           path=self.path) from None
        return self.reader

    def __exit__(self, *exc: object) -> None:
        self.reader.close()


def read_joint_states(path: str | Path, *, topic: str | None = None, stamp: str = "header",
                      drop: tuple[str, ...] = ()) -> JointLog:
    """Read the JointState messages of one topic into a :class:`~forceobs.JointLog`.

    Args:
        path: Bag folder, ``.db3`` or ``.mcap`` file.
        topic: The topic; optional when the bag has one JointState topic.
        stamp: ``header`` (``header.stamp``, default) or ``receive`` (recorder time).
        drop: Joints to leave out (locked ones, e.g. NaN gripper fingers); listed in
            ``source['ignored_joints']``.

    Returns:
        The log (``t`` from 0 s, joints in the first message's order; repeated stamps dropped and
        counted in ``source``).

    Raises:
        LogError: No JointState topic, several without ``topic``, an unknown topic, messages
            without velocity or effort, another joint set than the first, time going back.
    """
    from forceobs.io.series import from_raw

    path = Path(path)
    if stamp not in STAMPS:
        raise LogError(f"stamp={stamp!r}: use one of {', '.join(STAMPS)}", path=path)
    with _open(path) as reader:
        conns = [c for c in reader.connections if c.msgtype == JOINT_STATE]
        topics = sorted({c.topic for c in conns})
        if not topics:
            found = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            raise LogError(f"no {JOINT_STATE} topic; the bag has: "
                           f"{', '.join(found) or 'no topics'}", path=path)
        if topic is None:
            if len(topics) > 1:
                raise LogError(f"{len(topics)} {JOINT_STATE} topics: {', '.join(topics)}; choose "
                               "one with --topic", path=path)
            topic = topics[0]
        elif topic not in topics:
            close = difflib.get_close_matches(topic, topics, n=1, cutoff=0.3)
            hint = f" (closest: {close[0]})" if close else ""
            raise LogError(f"no {JOINT_STATE} topic {topic!r}{hint}; the bag has "
                           f"{', '.join(topics)}", path=path)
        conns = [c for c in conns if c.topic == topic]
        names: list[str] | None = None
        rows: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]] = []
        total = sum(int(c.msgcount) for c in conns)
        bar = None
        if total > 20000 and sys.stderr.isatty():  # ~60 us per message: a bar past ~1 s
            from tqdm import tqdm

            bar = tqdm(total=total, file=sys.stderr, unit="msg", desc=f"reading {topic}",
                       mininterval=0.5, leave=False)
        try:
            for k, (conn, t_recv, raw) in enumerate(reader.messages(connections=conns)):
                if bar is not None:
                    bar.update()
                msg = cast(_JointState, reader.deserialize(raw, conn.msgtype))
                msg_names = list(msg.name)
                if names is None:
                    names = msg_names
                    if not names:
                        raise LogError(f"message 1 on {topic} names no joints", path=path)
                    order = np.arange(len(names))
                elif msg_names != names:
                    if sorted(msg_names) != sorted(names):
                        extra = sorted(set(msg_names) - set(names))
                        lack = sorted(set(names) - set(msg_names))
                        raise LogError(
                            f"message {k + 1} on {topic} has other joints than message 1 "
                            f"(extra {extra}, missing {lack}); record one publisher per topic or "
                            "choose another --topic", path=path)
                    order = np.array([msg_names.index(n) for n in names])
                else:
                    order = np.arange(len(names))
                n = len(names)
                for field, arr in (("position", msg.position), ("velocity", msg.velocity),
                                   ("effort", msg.effort)):
                    if len(arr) != n:
                        what = "no" if len(arr) == 0 else f"{len(arr)} values of"
                        raise LogError(f"message {k + 1} on {topic} carries {what} {field} "
                                       f"for its {n} joints; forceobs needs position, velocity "
                                       "and measured effort (joint torque) of every joint",
                                       path=path,
                                       column={"position": "q", "velocity": "v",
                                               "effort": "tau"}[field])
                t_head = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
                rows.append((t_head, int(t_recv), np.asarray(msg.position, float)[order],
                             np.asarray(msg.velocity, float)[order],
                             np.asarray(msg.effort, float)[order]))
        finally:
            if bar is not None:
                bar.close()
    if len(rows) < 2:
        raise LogError(f"{len(rows)} JointState message on {topic}; a log needs at least 2",
                       path=path)
    head = np.array([r[0] for r in rows], np.int64)
    recv = np.array([r[1] for r in rows], np.int64)
    source: dict[str, Any] = {"format": "ros2 bag", "topic": topic, "stamp": stamp}
    ns = head if stamp == "header" else recv
    if stamp == "header" and not head.any():
        ns = recv
        source["stamp"] = "receive"
        source["note"] = "header stamps are all zero; used the receive time"
    source["t0_ns"] = int(ns[0])
    t = (ns - ns[0]).astype(float) * 1e-9
    keep = [j for j, n in enumerate(names or []) if n not in drop]
    if names and len(keep) < len(names):
        source["ignored_joints"] = [n for n in names if n in drop]
        names = [names[j] for j in keep]
    q = np.array([r[2][keep] for r in rows])
    v = np.array([r[3][keep] for r in rows])
    tau = np.array([r[4][keep] for r in rows])
    try:
        return from_raw({"t": t, "q": q, "v": v, "tau": tau}, joint_names=names or [],
                        source=source)
    except LogError as exc:
        if exc.column == "t" and source["stamp"] == "header":  # rows are message numbers
            raise LogError(f"{exc.message} (messages in the order recorded; --stamp receive "
                           "uses the recorder's clock)", column="t", row=exc.row,
                           path=path) from None
        raise
