"""ROS 2 messages as Cyclone DDS types: ROS 2's DDS type names and XCDR1 layout.

A ROS 2 message ``pkg/msg/Name`` travels as the DDS type ``pkg::msg::dds_::Name_`` on the topic
``rt/<topic>``; the fields below are the ``.msg`` definitions' in their order, so the bytes on
the wire are those of a ROS 2 node (checked against rosbags' CDR in tests/test_live_messages.py).
"""


import functools  # noqa: I001  (no __future__ annotations: cyclonedds reads them at class creation)
import math
from dataclasses import dataclass, field
from struct import error as struct_error

from typing import TYPE_CHECKING

from cyclonedds.idl import IdlStruct

if TYPE_CHECKING:                 # what the IDL annotations hold, for the type checker
    from builtins import float as float64
    from builtins import int as int32
    from builtins import int as uint8
    from builtins import int as uint32
    from builtins import list as sequence
    from typing import Annotated as array  # noqa: F401
else:
    from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/msg/Time: seconds and nanoseconds."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/msg/Header."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """sensor_msgs/msg/JointState: rad (m), rad/s (m/s), N m (N), matched by name."""

    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """geometry_msgs/msg/Vector3."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    """geometry_msgs/msg/Wrench: force in N, torque in N m."""

    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    """geometry_msgs/msg/WrenchStamped."""

    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    """diagnostic_msgs/msg/KeyValue."""

    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    """diagnostic_msgs/msg/DiagnosticStatus; ``level`` 0 OK, 1 WARN, 2 ERROR, 3 STALE."""

    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    """diagnostic_msgs/msg/DiagnosticArray (the ``/diagnostics`` topic)."""

    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


#: Bytes of ``rmw_dds_common/msg/Gid``: ``char[24] data`` up to Humble, ``char[16]`` from Iron.
GID_BYTES = {"foxy": 24, "galactic": 24, "humble": 24, "iron": 16, "jazzy": 16, "kilted": 16,
             "rolling": 16}


@functools.cache
def discovery_types(gid_bytes: int) -> tuple[type, type, type]:
    """``rmw_dds_common/msg/Gid``, ``NodeEntitiesInfo`` and ``ParticipantEntitiesInfo`` (the
    ``ros_discovery_info`` topic through which ROS 2 nodes announce themselves) with a Gid of
    ``gid_bytes`` (:data:`GID_BYTES`: the layout changed in Iron, the type name did not).
    ``char`` travels as one byte, as ``uint8`` (the bytes are the same)."""
    if gid_bytes not in (16, 24):
        raise ValueError("a ROS 2 Gid has 16 or 24 bytes")

    @dataclass
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        """rmw_dds_common/msg/Gid: a DDS GUID (16 bytes), zero-padded."""

        data: array[uint8, gid_bytes] = field(  # type: ignore[assignment]
            default_factory=lambda: [0] * gid_bytes)

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        """rmw_dds_common/msg/NodeEntitiesInfo: a node's name and its readers and writers."""

        node_namespace: str = "/"
        node_name: str = ""
        reader_gid_seq: sequence[Gid] = field(default_factory=list)
        writer_gid_seq: sequence[Gid] = field(default_factory=list)

    @dataclass
    class ParticipantEntitiesInfo(
            IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
        """rmw_dds_common/msg/ParticipantEntitiesInfo: a participant's nodes."""

        gid: Gid = field(default_factory=Gid)
        node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)

    return Gid, NodeEntitiesInfo, ParticipantEntitiesInfo


def stamp(t: float) -> Time:
    """A time in s as ROS 2's Time (nanoseconds rounded; negative times floor the seconds)."""
    ns = round(t * 1e9)
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def seconds(time: Time) -> float:
    """ROS 2's Time in s."""
    return time.sec + time.nanosec * 1e-9


def wrench_message(t: float, frame: str, w, stamp_of: Time | None = None) -> WrenchStamped:
    """WrenchStamped of ``w = [fx, fy, fz, mx, my, mz]`` (N, N m) in ``frame`` at ``t``."""
    w = [float(x) for x in w]
    if len(w) == 3:
        w += [math.nan] * 3
    return WrenchStamped(Header(stamp_of if stamp_of is not None else stamp(t), frame),
                         Wrench(Vector3(*w[:3]), Vector3(*w[3:6])))


class Packed:
    """One message of fixed layout written many times: only the header's stamp (first 8 bytes
    after the encapsulation) and ``n`` trailing float64 values change, packed with ``struct``
    (the generic serializer costs ~100 us a message; this ~2 us). ``message`` is what to pass
    to ``DataWriter.write`` after :meth:`set`.

    Args:
        template: The message with its constant fields (names, frame) filled in; its last
            ``n`` fields' values are float64 (the layout is checked against the template's
            own XCDR1 bytes).
        n: Number of trailing float64 values.
    """

    def __init__(self, template, n: int) -> None:
        import copy
        import struct

        raw = template.serialize(use_version_2=False)
        head = raw[:12]
        if raw[:4] != b"\x00\x01\x00\x00" or head[4:12] != struct.pack(
                "<iI", template.header.stamp.sec, template.header.stamp.nanosec):
            raise ValueError("not a little-endian XCDR1 message starting with a header")
        self._enc, self._mid = raw[:4], raw[12:len(raw) - 8 * n]
        self._stamp = struct.Struct("<iI")
        self._values = struct.Struct(f"<{n}d")
        self.n = n
        self.message = copy.deepcopy(template)
        self._payload = raw
        self.message.serialize = self._serialize

    def _serialize(self, *args, **kwargs) -> bytes:
        return self._payload

    def set(self, time: Time, values) -> None:
        """The next message: ``time`` in the header, ``values`` (n floats) at the end."""
        self._payload = (self._enc + self._stamp.pack(time.sec, time.nanosec) + self._mid
                         + self._values.pack(*values))


class ReceivedJointState:
    """A JointState as :func:`parse_joint_state` reads it: ``stamp`` (Time), ``name`` (list of
    str), ``position``, ``velocity``, ``effort`` (float64 arrays)."""

    __slots__ = ("header", "name", "position", "velocity", "effort", "sample_info")

    def __init__(self, header, name, position, velocity, effort) -> None:
        self.header, self.name = header, name
        self.position, self.velocity, self.effort = position, velocity, effort


def parse_joint_state(data: bytes) -> ReceivedJointState:
    """A serialized ``sensor_msgs/msg/JointState`` (XCDR1, either byte order) read with
    ``struct`` and ``numpy.frombuffer`` (~5x faster than the generic deserializer).

    Raises:
        ValueError: ``data`` is not such a message (too short, a length past its end).
    """
    import struct

    import numpy as np

    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError("not an XCDR1 message")
    e = "<" if data[1] == 1 else ">"
    buf = memoryview(data)[4:]
    u32 = struct.Struct(e + "I")
    sec, nsec = struct.unpack_from(e + "iI", buf, 0)
    pos = 8

    def string(pos: int) -> tuple[str, int]:
        pos = (pos + 3) & ~3
        (n,) = u32.unpack_from(buf, pos)
        pos += 4
        if pos + n > len(buf) or n == 0:
            raise ValueError("string past the end")
        return bytes(buf[pos:pos + n - 1]).decode("utf-8"), pos + n

    frame, pos = string(pos)
    pos = (pos + 3) & ~3
    (count,) = u32.unpack_from(buf, pos)
    pos += 4
    if count > len(buf):
        raise ValueError("sequence past the end")
    names = []
    for _ in range(count):
        s, pos = string(pos)
        names.append(s)
    arrays = []
    dt = np.dtype(e + "f8")
    for _ in range(3):
        pos = (pos + 3) & ~3
        (n,) = u32.unpack_from(buf, pos)
        pos += 4
        if n:
            pos = (pos + 7) & ~7
        if pos + 8 * n > len(buf):
            raise ValueError("sequence past the end")
        arrays.append(np.frombuffer(buf, dt, n, pos).astype(float))
        pos += 8 * n
    return ReceivedJointState(Header(Time(sec, nsec), frame), names, *arrays)


@dataclass
class JointStateIn(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """sensor_msgs/msg/JointState for a reader: the same type, taken with
    :func:`parse_joint_state` (a :class:`ReceivedJointState`)."""

    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)

    @classmethod
    def deserialize(cls, data, has_header: bool = True, use_version_2=None):
        if has_header and use_version_2 is None:
            try:
                return parse_joint_state(bytes(data))
            except (ValueError, struct_error):
                pass
        return JointState.deserialize(data, has_header=has_header,
                                      use_version_2=use_version_2)
