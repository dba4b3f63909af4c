"""A second and third DDS process for the live tests and benchmark: a JointState publisher and a
receiver of forceobs' outputs. Its message types are written here from the ROS 2 ``.msg``
definitions, apart from forceobs.live.messages (the check shares no code with what it checks).

    python live_peer.py publish LOG.npz SPEED [shuffle]   t, q, v, tau, joint_names of the NPZ
    python live_peer.py receive OUT.npz PREFIX SECONDS [fast]  until SECONDS of silence after
                                                           data (fast: residuals counted, not read)
    python live_peer.py stream LOG.npz RATE SECONDS        the log's samples (cycled) at RATE Hz
                                                           stamped with the wall clock

With FORCEOBS_PEER_PRIORITY=N in the environment the peer runs under SCHED_FIFO at N (as a
robot's driver does), for the benchmark's real-time runs.
"""

import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


# rmw_dds_common/msg (ROS 2 Humble): Gid is char[24] (one byte each, read here as uint8)
@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 24] = field(default_factory=lambda: [0] * 24)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: sequence[Gid] = field(default_factory=list)
    writer_gid_seq: sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(IdlStruct,
                              typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)


if os.environ.get("FORCEOBS_PEER_PRIORITY"):
    os.sched_setscheduler(0, os.SCHED_FIFO,
                          os.sched_param(int(os.environ["FORCEOBS_PEER_PRIORITY"])))

QOS = Qos(Policy.Reliability.Reliable(max_blocking_time=0), Policy.History.KeepLast(10),
          Policy.DataRepresentation(use_cdrv0_representation=True))
RQOS = Qos(Policy.Reliability.Reliable(max_blocking_time=0), Policy.History.KeepAll,
           Policy.DataRepresentation(use_cdrv0_representation=True))


class PackedJointState:
    """JointState bytes for the stream, packed with struct: the generic serializer costs
    ~130 us, which a robot's driver does not spend between its stamp and its write. The layout
    is taken from (and checked against) the generic serializer's bytes."""

    def __init__(self, names):
        import struct

        n = len(names)
        self.n = n
        msg = JointState(Header(Time(1, 2), ""), names, [0.25] * n, [0.5] * n, [0.75] * n)
        raw = msg.serialize()
        tail = 3 * 8 * n + 2 * 8                   # the arrays, each later one after n and pad
        k = len(raw) - tail
        self.head, self.mid = raw[12:k], raw[k + 8 * n:k + 8 * n + 8]
        self.enc = raw[:4]
        self.st = struct.Struct("<iI")
        self.arr = struct.Struct(f"<{n}d")
        self.message = msg
        self.payload = raw
        msg.serialize = lambda *a, **kw: self.payload
        self.set(Time(1, 2), [0.25] * n, [0.5] * n, [0.75] * n)
        if self.payload != raw:
            raise RuntimeError("the packed JointState is not the serializer's")

    def set(self, t, q, v, tau):
        a = self.arr
        self.payload = (self.enc + self.st.pack(t.sec, t.nanosec) + self.head + a.pack(*q)
                        + self.mid + a.pack(*v) + self.mid + a.pack(*tau))


class Got:
    """What the fast readers return: a stamp ``t`` (s) and values ``w``."""

    __slots__ = ("t", "w", "sample_info")

    def __init__(self, t, w=None):
        self.t, self.w = t, w


@dataclass
class WrenchIn(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    """WrenchStamped for the receiver, read with struct: (stamp in s, 6 values)."""

    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)

    @classmethod
    def deserialize(cls, data, has_header=True, use_version_2=None):
        import struct

        data = bytes(data)
        if data[:2] != b"\x00\x01" or not has_header:
            m = WrenchStamped.deserialize(data, has_header=has_header)
            f, tq = m.wrench.force, m.wrench.torque
            return Got(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                       [f.x, f.y, f.z, tq.x, tq.y, tq.z])
        sec, nsec, n = struct.unpack_from("<iII", data, 4)
        pos = 16 + n                              # past the frame's characters and its 0
        pos = 4 + ((pos - 4 + 7) & ~7)            # doubles align to 8 past the encapsulation
        return Got(sec + nsec * 1e-9, list(struct.unpack_from("<6d", data, pos)))


@dataclass
class JointStateCount(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """JointState for the receiver's fast mode: its stamp only (struct)."""

    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)

    @classmethod
    def deserialize(cls, data, has_header=True, use_version_2=None):
        import struct

        sec, nsec = struct.unpack_from("<iI", bytes(data[:12]), 4)
        return Got(sec + nsec * 1e-9)


def publish(path, speed, shuffle):
    d = np.load(path)
    t, q, v, tau = d["t"], d["q"], d["v"], d["tau"]
    names = [str(n) for n in d["joint_names"]]
    order = np.arange(len(names))[::-1] if shuffle else np.arange(len(names))
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=QOS)
    t_end = time.monotonic() + 20
    while w.get_publication_matched_status().current_count < 1 and time.monotonic() < t_end:
        time.sleep(0.05)
    time.sleep(0.5)
    start = time.monotonic()
    for k in range(len(t)):
        due = start + (t[k] - t[0]) / speed if speed > 0 else time.monotonic()
        while time.monotonic() < due:
            if due - time.monotonic() > 2e-4:
                time.sleep(1e-4)
        stamp = t[k]
        sec = int(np.floor(stamp))
        msg = JointState(Header(Time(sec, int(round((stamp - sec) * 1e9)) % 1_000_000_000), ""),
                         [names[i] for i in order], [float(x) for x in q[k, order]],
                         [float(x) for x in v[k, order]], [float(x) for x in tau[k, order]])
        w.write(msg)
    time.sleep(1.0)


def stream(path, rate, seconds):
    d = np.load(path)
    q, v, tau = d["q"], d["v"], d["tau"]
    names = [str(n) for n in d["joint_names"]]
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=QOS)
    t_end = time.monotonic() + 30
    while w.get_publication_matched_status().current_count < 1 and time.monotonic() < t_end:
        time.sleep(0.05)
    time.sleep(1.0)
    packed = PackedJointState(names)
    n = int(rate * seconds)
    start = time.monotonic()
    behind = 0.0                    # the sender's own worst lateness, s
    for k in range(n):
        due = start + k / rate
        left = due - time.monotonic()
        if left > 0:
            time.sleep(left)
        else:
            behind = max(behind, -left)
        i = k % len(q)
        stamp = time.time()
        sec = int(stamp)
        packed.set(Time(sec, int((stamp - sec) * 1e9)), q[i], v[i], tau[i])
        w.write(packed.message)
    print(n, behind, flush=True)
    time.sleep(1.0)


def receive(out, prefix, silence, fast=False):
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    base = "rt/" + prefix.strip("/")
    rw = DataReader(dp, Topic(dp, base + "/wrench", WrenchIn), qos=RQOS)
    rr = DataReader(dp, Topic(dp, base + "/residual", JointStateCount if fast else JointState),
                    qos=RQOS)
    rc = DataReader(dp, Topic(dp, base + "/contact", DiagnosticStatus), qos=RQOS)
    from cyclonedds.core import ReadCondition, SampleState, WaitSet
    from cyclonedds.util import duration

    ws = WaitSet(dp)
    ws.attach(ReadCondition(rw, SampleState.Any))
    print("ready", flush=True)
    tw, wrench, arrival, tr, residual, events = [], [], [], [], [], []
    last, t0 = None, time.monotonic()
    while True:
        got = False
        ws.wait(duration(milliseconds=20))
        now = time.time()           # before the batch's deserialization: its wake-up time
        for m in rw.take(N=1000):
            if not isinstance(m, Got):
                continue
            tw.append(m.t)
            wrench.append(m.w)
            arrival.append(now)
            got = True
        for m in rr.take(N=1000):
            if fast and isinstance(m, Got):
                tr.append(m.t)
                got = True
                continue
            if not isinstance(m, JointState):
                continue
            tr.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
            residual.append(list(m.effort))
            got = True
        for m in rc.take(N=100):
            if not isinstance(m, DiagnosticStatus):
                continue
            kv = {x.key: x.value for x in m.values}
            events.append([float(kv["t"]), 1.0 if kv["event"] == "detected" else 0.0])
        if got:
            last = time.monotonic()
        if last is not None and time.monotonic() - last > silence:
            break
        if last is None and time.monotonic() - t0 > 60:
            break
    np.savez(out, t=np.array(tw), wrench=np.array(wrench).reshape(-1, 6),
             arrival=np.array(arrival), t_residual=np.array(tr), residual=np.array(residual),
             events=np.array(events).reshape(-1, 2))


if __name__ == "__main__":
    if sys.argv[1] == "publish":
        publish(sys.argv[2], float(sys.argv[3]), len(sys.argv) > 4)
    elif sys.argv[1] == "stream":
        stream(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
    else:
        receive(sys.argv[2], sys.argv[3], float(sys.argv[4]), len(sys.argv) > 5)
