"""The DDS types of ``forceobs live`` against ROS 2's message definitions (rosbags' typestore).

No ROS 2 distribution installs from the package registries here (no ``rclpy`` wheel), so the wire
format is checked byte for byte against the CDR that rosbags serializes from the ``.msg``
definitions of ROS 2 Humble, the DDS type names against ROS 2's naming rule
(``pkg/msg/Name`` -> ``pkg::msg::dds_::Name_``).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from forceobs.live import messages as m  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)


def _ros(typename, /, **fields):
    return TS.types[typename](**fields)


def _time(sec, nsec):
    return _ros("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)


def _header(sec, nsec, frame):
    return _ros("std_msgs/msg/Header", stamp=_time(sec, nsec), frame_id=frame)


def _cdr(msg, name) -> bytes:
    return bytes(TS.serialize_cdr(msg, name))


def test_joint_state_bytes():
    names = ["shoulder_pan_joint", "elbow_joint", "j"]
    pos, vel, eff = [0.1, -2.5, 3e-7], [1.0, 2.0, -3.0], [12.5, -0.25, 1e3]
    ours = m.JointState(m.Header(m.Time(1700000000, 123456789), "base"), names, pos, vel, eff)
    ros = _ros("sensor_msgs/msg/JointState", header=_header(1700000000, 123456789, "base"),
               name=names, position=np.array(pos), velocity=np.array(vel), effort=np.array(eff))
    assert ours.serialize() == _cdr(ros, "sensor_msgs/msg/JointState")
    back = m.JointState.deserialize(_cdr(ros, "sensor_msgs/msg/JointState"))
    assert back.name == names and back.position == pos and back.header.stamp.nanosec == 123456789


def test_joint_state_empty_velocity_bytes():
    """A driver that sends no velocities (empty arrays) has the same layout."""
    ours = m.JointState(m.Header(m.Time(3, 4), ""), ["a"], [1.5], [], [])
    ros = _ros("sensor_msgs/msg/JointState", header=_header(3, 4, ""), name=["a"],
               position=np.array([1.5]), velocity=np.array([]), effort=np.array([]))
    assert ours.serialize() == _cdr(ros, "sensor_msgs/msg/JointState")


def test_wrench_stamped_bytes():
    w = [1.0, -2.0, 3.5, 0.125, -0.5, 7.0]
    ours = m.wrench_message(0.0, "tool0", w, stamp_of=m.Time(5, 6))
    v3 = "geometry_msgs/msg/Vector3"
    ros = _ros("geometry_msgs/msg/WrenchStamped", header=_header(5, 6, "tool0"),
               wrench=_ros("geometry_msgs/msg/Wrench", force=_ros(v3, x=1.0, y=-2.0, z=3.5),
                           torque=_ros(v3, x=0.125, y=-0.5, z=7.0)))
    assert ours.serialize() == _cdr(ros, "geometry_msgs/msg/WrenchStamped")


def test_diagnostics_bytes():
    kv = "diagnostic_msgs/msg/KeyValue"
    status = m.DiagnosticStatus(1, "forceobs live", "2 samples dropped", "ur10e",
                                [m.KeyValue("rate_hz", "100"), m.KeyValue("dropped", "2")])
    ours = m.DiagnosticArray(m.Header(m.Time(9, 10), ""), [status])
    ros_status = _ros("diagnostic_msgs/msg/DiagnosticStatus", level=1, name="forceobs live",
                      message="2 samples dropped", hardware_id="ur10e",
                      values=[_ros(kv, key="rate_hz", value="100"),
                              _ros(kv, key="dropped", value="2")])
    ros = _ros("diagnostic_msgs/msg/DiagnosticArray", header=_header(9, 10, ""),
               status=[ros_status])
    assert ours.serialize() == _cdr(ros, "diagnostic_msgs/msg/DiagnosticArray")
    assert status.serialize() == _cdr(ros_status, "diagnostic_msgs/msg/DiagnosticStatus")


@pytest.mark.parametrize("cls, ros", [
    (m.Time, "builtin_interfaces/msg/Time"), (m.Header, "std_msgs/msg/Header"),
    (m.JointState, "sensor_msgs/msg/JointState"), (m.Vector3, "geometry_msgs/msg/Vector3"),
    (m.Wrench, "geometry_msgs/msg/Wrench"), (m.WrenchStamped, "geometry_msgs/msg/WrenchStamped"),
    (m.KeyValue, "diagnostic_msgs/msg/KeyValue"),
    (m.DiagnosticStatus, "diagnostic_msgs/msg/DiagnosticStatus"),
    (m.DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray")])
def test_type_names_and_fields(cls, ros):
    pkg, _, name = ros.split("/")
    assert cls.__idl_typename__ == f"{pkg}::msg::dds_::{name}_"
    assert list(cls.__dataclass_fields__) == [f for f in TS.types[ros].__dataclass_fields__
                                             if not f.startswith("__") and not f.isupper()]


def test_stamp_round_trip():
    assert (m.stamp(1.5).sec, m.stamp(1.5).nanosec) == (1, 500_000_000)
    assert (m.stamp(-0.25).sec, m.stamp(-0.25).nanosec) == (-1, 750_000_000)
    assert m.seconds(m.Time(2, 1)) == 2.000000001


def test_packed_messages_bytes():
    """The struct fast path gives rosbags' bytes for new stamps and values."""
    v3 = "geometry_msgs/msg/Vector3"
    w = [1.0, -2.0, 3.5, 0.125, -0.5, 7.0]
    p = m.Packed(m.wrench_message(0.0, "tool0", [0.0] * 6, stamp_of=m.Time(0, 0)), 6)
    p.set(m.Time(77, 999_999_999), w)
    ros = _ros("geometry_msgs/msg/WrenchStamped", header=_header(77, 999_999_999, "tool0"),
               wrench=_ros("geometry_msgs/msg/Wrench", force=_ros(v3, x=1.0, y=-2.0, z=3.5),
                           torque=_ros(v3, x=0.125, y=-0.5, z=7.0)))
    assert p.message.serialize() == _cdr(ros, "geometry_msgs/msg/WrenchStamped")
    names = ["a", "bb", "ccc", "dddd", "e", "f", "g"]
    r = [0.5, -1.5, 2.0, 1e-3, -7.0, 3.0, 9.0]
    p = m.Packed(m.JointState(m.Header(m.Time(0, 0), ""), names, [], [], [0.0] * 7), 7)
    p.set(m.Time(5, 6), r)
    ros = _ros("sensor_msgs/msg/JointState", header=_header(5, 6, ""), name=names,
               position=np.array([]), velocity=np.array([]), effort=np.array(r))
    assert p.message.serialize() == _cdr(ros, "sensor_msgs/msg/JointState")


@pytest.mark.parametrize("little", [True, False])
def test_parse_joint_state_of_ros_bytes(little):
    """The reader's fast parse of rosbags' CDR, both byte orders, names of every length."""
    names = ["", "a", "bb", "ccc", "panda_joint1"][1:] + ["x" * 13]
    pos = np.linspace(-1, 1, len(names))
    ros = _ros("sensor_msgs/msg/JointState", header=_header(-3, 999, "odd_frame"), name=names,
               position=pos, velocity=np.array([]), effort=-2 * pos)
    data = bytes(TS.serialize_cdr(ros, "sensor_msgs/msg/JointState", little_endian=little))
    got = m.JointStateIn.deserialize(data)
    assert got.name == names and got.header.frame_id == "odd_frame"
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (-3, 999)
    np.testing.assert_array_equal(got.position, pos)
    assert got.velocity.shape == (0,)
    np.testing.assert_array_equal(got.effort, -2 * pos)
    with pytest.raises(ValueError):
        m.parse_joint_state(data[:-8])


@pytest.mark.parametrize("store, n", [(Stores.ROS2_HUMBLE, 24), (Stores.ROS2_JAZZY, 16)])
def test_participant_entities_info_bytes(store, n):
    """The node announcement (ros_discovery_info) in the layout of rmw_dds_common's .msg
    definitions: the Gid has 24 bytes up to Humble and 16 from Iron."""
    ts = get_typestore(store)
    T = ts.types
    Gid, Node, Info = m.discovery_types(n)
    assert m.GID_BYTES["humble"] == 24 and m.GID_BYTES["jazzy"] == 16
    assert Info.__idl_typename__ == "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
    g = list(range(1, 17)) + [0] * (n - 16)
    ours = Info(Gid(g), [Node("/arm", "forceobs", [Gid([7] * n)],
                              [Gid([9] * n), Gid([250] * n)])]).serialize()

    def gid(x):
        return T["rmw_dds_common/msg/Gid"](data=np.array(x, np.uint8))

    ros = T["rmw_dds_common/msg/ParticipantEntitiesInfo"](
        gid=gid(g), node_entities_info_seq=[T["rmw_dds_common/msg/NodeEntitiesInfo"](
            node_namespace="/arm", node_name="forceobs", reader_gid_seq=[gid([7] * n)],
            writer_gid_seq=[gid([9] * n), gid([250] * n)])])
    assert ours == bytes(ts.serialize_cdr(ros, "rmw_dds_common/msg/ParticipantEntitiesInfo"))
