"""ROS 2 over DDS without a ROS install: Cyclone DDS readers and writers with ROS 2's topic
names (``/joint_states`` -> ``rt/joint_states``), type names and XCDR1 layout
(:mod:`forceobs.live.messages`). The network is the user's Cyclone DDS configuration
(``CYCLONEDDS_URI``); the domain is ``ROS_DOMAIN_ID`` (0 without it).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.live.stream import Event, JointMatcher, Output, Sample
from forceobs.model.robot import Robot


def require_cyclonedds() -> None:
    """Raise a clear error when the ``cyclonedds`` wheel is missing."""
    try:
        import cyclonedds  # noqa: F401
    except ImportError:
        raise ForceobsError("forceobs live over DDS needs Eclipse Cyclone DDS' Python binding: "
                            "pip install 'forceobs[live]'") from None


def ros_topic(name: str) -> str:
    """The DDS topic of ROS 2 topic ``name`` (``/a/b`` -> ``rt/a/b``)."""
    name = str(name).strip()
    if not name or not name.lstrip("/") or " " in name:
        raise InvalidParameter("topic", name, "give a ROS 2 topic name such as /joint_states")
    return "rt/" + name.lstrip("/")


def participant(domain: int | None = None):
    """A DomainParticipant on ``domain`` (default ``ROS_DOMAIN_ID`` or 0)."""
    require_cyclonedds()
    from cyclonedds.domain import DomainParticipant

    if domain is None:
        text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        try:
            domain = int(text)
        except ValueError:
            raise InvalidParameter("ROS_DOMAIN_ID", text, "give an integer 0..232") from None
    if not 0 <= int(domain) <= 232:
        raise InvalidParameter("--domain", domain, "give a DDS domain id 0..232")
    from cyclonedds.core import Policy, Qos

    # a ROS 2 participant's user data names its security enclave (rmw_cyclonedds: "enclave=/;")
    return DomainParticipant(int(domain), qos=Qos(Policy.Userdata(b"enclave=/;")))


def reader_qos(depth: int):
    """Best effort (matches reliable and best-effort publishers), at most ``depth`` samples
    held: a sample arriving at a full queue is rejected and counted by DDS (never blocks)."""
    from cyclonedds.core import Policy, Qos

    return Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
               Policy.History.KeepAll,
               Policy.ResourceLimits(max_samples=int(depth), max_instances=-1,
                                     max_samples_per_instance=int(depth)),
               Policy.DataRepresentation(use_cdrv0_representation=True))


def writer_qos(depth: int = 10):
    """ROS 2's default publisher QoS: reliable, volatile, keep last 10; XCDR1."""
    from cyclonedds.core import Policy, Qos

    return Qos(Policy.Reliability.Reliable(max_blocking_time=0),
               Policy.Durability.Volatile, Policy.History.KeepLast(int(depth)),
               Policy.DataRepresentation(use_cdrv0_representation=True))


class JointStateSource:
    """``sensor_msgs/msg/JointState`` from ``topic``: each message's joints matched to the
    robot by name; a message lacking one of them, or its velocities or efforts, is rejected
    (counted, first one named on stderr).

    Args:
        dp: The DomainParticipant.
        topic: ROS 2 topic, e.g. ``/joint_states``.
        robot: The joints to read.
        depth: Samples the reader holds between two takes (more are rejected by DDS and
            counted as dropped).
        counters: The estimator's :class:`~forceobs.live.stream.Counters` (rejected messages
            are counted there as received and rejected).
    """

    def __init__(self, dp, topic: str, robot: Robot, depth: int = 256,
                 counters=None) -> None:
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from forceobs.live.messages import JointState, JointStateIn, ReceivedJointState

        self.topic = topic
        self._type = (ReceivedJointState, JointState)
        self.matcher = JointMatcher(robot)
        self._topic = Topic(dp, ros_topic(topic), JointStateIn)
        self.reader = DataReader(dp, self._topic, qos=reader_qos(depth))
        self._cond = ReadCondition(self.reader, SampleState.Any | ViewState.Any
                                   | InstanceState.Any)
        self._ws = WaitSet(dp)
        self._ws.attach(self._cond)
        self.depth = int(depth)
        self.done = False
        self.counters = counters
        self._told = False
        self.nv = robot.nv

    def take(self, timeout: float) -> list[Sample]:
        """The messages received so far (waits up to ``timeout`` s for one)."""
        from cyclonedds.util import duration

        msgs = self.reader.take(N=self.depth)
        if not msgs:
            self._ws.wait(duration(seconds=timeout))
            msgs = self.reader.take(N=self.depth)
        now = time.monotonic()
        if self.counters is not None:
            self.counters.dropped = (self.reader.get_sample_lost_status().total_count
                                     + self.reader.get_sample_rejected_status().total_count)
        out = []
        for m in msgs:
            if not isinstance(m, self._type):      # a writer left (InvalidSample)
                continue
            idx = self.matcher.order(m.name)
            n = len(m.name)
            if idx is None or len(m.position) != n or len(m.velocity) != n \
                    or len(m.effort) != n:
                self._reject(m)
                continue
            out.append(Sample(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                              np.asarray(m.position)[idx], np.asarray(m.velocity)[idx],
                              np.asarray(m.effort)[idx], now, m.header.stamp))
        return out

    def _reject(self, m) -> None:
        import sys

        if self.counters is not None:
            self.counters.received += 1
            self.counters.rejected += 1
        if not self._told:
            self._told = True
            missing = self.matcher.missing(m.name)
            why = (f"lacks the joints {', '.join(missing)}" if missing else
                   "has no velocity or effort for every joint")
            print(f"forceobs: warning: a JointState on {self.topic} {why}: such messages are "
                  "skipped (counted as rejected)", file=sys.stderr)

    def close(self) -> None:
        """Detach the wait set."""
        self._ws.detach(self._cond)


class DdsSink:
    """The estimates over DDS under ``prefix``: ``wrench``, ``wrench_uncertainty``
    (WrenchStamped, the input's stamp, ``frame``), ``residual`` (JointState, effort = residual
    in N m), ``contact`` (DiagnosticStatus per event) and ``/diagnostics``."""

    def __init__(self, dp, prefix: str, robot: Robot, frame: str) -> None:
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        from forceobs.live import messages as m

        base = "/" + str(prefix).strip("/") if str(prefix).strip("/") else ""
        self.frame = frame
        self.names = list(robot.dof_names)
        self.model = robot.name

        def writer(name: str, cls):
            return DataWriter(dp, Topic(dp, ros_topic(name), cls), qos=writer_qos())

        self.wrench = writer(base + "/wrench", m.WrenchStamped)
        self.band = writer(base + "/wrench_uncertainty", m.WrenchStamped)
        self.residual = writer(base + "/residual", m.JointState)
        self.contact = writer(base + "/contact", m.DiagnosticStatus)
        self.diagnostics = writer("/diagnostics", m.DiagnosticArray)
        self.writers = [self.wrench, self.band, self.residual, self.contact, self.diagnostics]
        self._m = m
        zero = m.Time(0, 0)
        self._wrench = m.Packed(m.wrench_message(0.0, frame, [0.0] * 6, zero), 6)
        self._band = m.Packed(m.wrench_message(0.0, frame, [0.0] * 6, zero), 6)
        self._residual = m.Packed(m.JointState(m.Header(zero, ""), self.names, [], [],
                                               [0.0] * len(self.names)), len(self.names))

    def write(self, out: Output) -> None:
        m = self._m
        st = out.stamp if isinstance(out.stamp, m.Time) else m.stamp(out.t)
        for packed, writer, values in ((self._wrench, self.wrench, out.wrench),
                                       (self._band, self.band, out.uncertainty),
                                       (self._residual, self.residual, out.residual)):
            packed.set(st, values)
            writer.write(packed.message)

    def event(self, ev: Event) -> None:
        m = self._m

        def vec(x) -> str:
            return "nan" if not np.isfinite(x).all() else ",".join(f"{float(v):.6g}" for v in x)

        values = [m.KeyValue("event", ev.kind), m.KeyValue("t", repr(float(ev.t))),
                  m.KeyValue("detected", "true" if ev.kind == "detected" else "false"),
                  m.KeyValue("link", ev.link), m.KeyValue("point", vec(ev.point)),
                  m.KeyValue("force", vec(ev.force)),
                  m.KeyValue("confidence", f"{ev.confidence:.3g}"),
                  m.KeyValue("ambiguous", "true" if ev.ambiguous else "false")]
        level = 1 if ev.kind == "detected" else 0
        msg = (f"contact on {ev.link or 'an unknown link'}" if ev.kind == "detected"
               else "contact released")
        self.contact.write(m.DiagnosticStatus(level, "forceobs contact", msg, self.model,
                                              values))

    def status(self, st) -> None:
        m = self._m
        now = time.time()
        s = m.DiagnosticStatus(st.level, "forceobs live", st.message, self.model,
                               [m.KeyValue(k, v) for k, v in st.values.items()])
        self.diagnostics.write(m.DiagnosticArray(m.Header(m.stamp(now), ""), [s]))

    def close(self) -> None:
        """Nothing beyond the participant's own clean-up."""




def ros_distro(text: str | None = None) -> str:
    """The ROS 2 distribution whose discovery layout to use: ``text``, else ``ROS_DISTRO`` (set
    by every ROS 2 set-up script), else ``humble``."""
    from forceobs.live.messages import GID_BYTES

    name = (text or os.environ.get("ROS_DISTRO") or "humble").strip().lower()
    if name not in GID_BYTES:
        raise InvalidParameter("--ros-distro", name, "give one of " + ", ".join(GID_BYTES))
    return name


def node_name(text: str) -> tuple[str, str]:
    """``/ns/name`` -> (``/ns``, ``name``); ``name`` -> (``/``, ``name``): ROS 2's rules (letters,
    digits, underscores; not starting with a digit)."""
    import re

    ns, _, name = ("/" + str(text).strip().strip("/")).rpartition("/")
    ok = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
    if not ok.fullmatch(name) or not all(ok.fullmatch(p) for p in ns.split("/")[1:]):
        raise InvalidParameter("--node", text, "give a ROS 2 node name such as forceobs or "
                               "/robot/forceobs (letters, digits, _)")
    return ns or "/", name


class NodeAnnouncement:
    """This participant as the ROS 2 node ``name`` in namespace ``namespace``: what every ROS 2
    node publishes on the DDS topic ``ros_discovery_info`` (type
    ``rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_``; reliable, transient local, keep
    last 1, as rmw's graph cache reads it), listing its readers' and writers' GUIDs, so that
    ``ros2 node list`` shows it and ``ros2 node info`` its topics.

    Args:
        dp: The participant.
        readers, writers: Its DDS readers and writers (their GUIDs are sent).
        distro: ROS 2 distribution (:func:`ros_distro`: the Gid has 24 bytes up to Humble, 16
            from Iron).
    """

    TOPIC = "ros_discovery_info"

    def __init__(self, dp, namespace: str, name: str, readers=(), writers=(),
                 distro: str = "humble") -> None:
        from cyclonedds.core import Policy, Qos
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        from forceobs.live.messages import GID_BYTES, discovery_types

        self.n = GID_BYTES[distro]
        self._Gid, self._Node, self._Info = discovery_types(self.n)
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=0),
                  Policy.Durability.TransientLocal, Policy.History.KeepLast(1),
                  Policy.DataRepresentation(use_cdrv0_representation=True))
        self.writer: Any = DataWriter(dp, Topic(dp, self.TOPIC, self._Info), qos=qos)
        self.gid = self._gid(dp)
        self.node = self._Node(namespace, name, [self._gid(r) for r in readers],
                               [self._gid(w) for w in writers])
        self.writer.write(self._Info(self.gid, [self.node]))

    def _gid(self, entity):
        """The entity's DDS GUID (16 bytes, network order as ``dds_get_guid`` gives it),
        zero-padded to the Gid's size, as rmw_cyclonedds converts it."""
        return self._Gid(list(entity.guid.bytes) + [0] * (self.n - 16))

    def close(self) -> None:
        """Announce that the node is gone (no nodes on this participant), as a node's
        destruction does."""
        self.writer.write(self._Info(self.gid, []))
