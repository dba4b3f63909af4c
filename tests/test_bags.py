"""ROS 2 bags: small bags written with rosbags' own writer (sqlite3 and MCAP), read by name."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from forceobs import LogError, load_log
from forceobs.cli import main

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.LATEST)
JS = TS.types["sensor_msgs/msg/JointState"]
HEADER = TS.types["std_msgs/msg/Header"]
TIME = TS.types["builtin_interfaces/msg/Time"]
STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
T0 = 1_700_000_000_123_000_000  # ns


def _msg(ns, names, q, v, tau):
    return JS(header=HEADER(stamp=TIME(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
              name=list(names), position=np.array(q, float), velocity=np.array(v, float),
              effort=np.array(tau, float))


def write_bag(path, storage, topics):
    """topics: {topic: [(header_ns, receive_ns, names, q, v, tau), ...]}."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as w:
        conns = {tp: w.add_connection(tp, JS.__msgtype__, typestore=TS) for tp in topics}
        rows = sorted((r[1], tp, r) for tp, rs in topics.items() for r in rs)
        for recv, tp, (ns, _, names, q, v, tau) in rows:
            w.write(conns[tp], recv, TS.serialize_cdr(_msg(ns, names, q, v, tau), JS.__msgtype__))
    return path


def _samples():
    """Uneven header stamps (1, 1.4, 0.6 ms steps, one repeat), joints in changing order."""
    steps = [0, 1_000_000, 2_400_000, 3_000_000, 3_000_000, 4_000_000]
    out = []
    for k, dt in enumerate(steps):
        q, v, tau = [0.1 * k, -0.2 * k], [1.0 + k, 2.0 + k], [10.0 + k, 20.0 + k]
        if k % 2:  # the driver publishes joint2 first in odd messages
            out.append((T0 + dt, T0 + dt + 777_000 + 1000 * k, ["joint2", "joint1"],
                        q[::-1], v[::-1], tau[::-1]))
        else:
            out.append((T0 + dt, T0 + dt + 777_000 + 1000 * k, ["joint1", "joint2"], q, v, tau))
    return out


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_read_by_joint_name(tmp_path, pendulum, storage):
    bag = write_bag(tmp_path / "run", storage, {"/joint_states": _samples()})
    log = load_log(bag, pendulum)
    # by hand: header stamps from 0, the repeat at 3 ms dropped, joints in the robot's order
    np.testing.assert_allclose(log.t, [0.0, 0.001, 0.0024, 0.003, 0.004], rtol=0, atol=1e-15)
    k = np.array([0, 1, 2, 3, 5])
    np.testing.assert_allclose(log.q, np.column_stack([0.1 * k, -0.2 * k]))
    np.testing.assert_allclose(log.v, np.column_stack([1.0 + k, 2.0 + k]))
    np.testing.assert_allclose(log.tau, np.column_stack([10.0 + k, 20.0 + k]))
    assert log.repeats_dropped == 1 and log.source["topic"] == "/joint_states"
    assert log.source["t0_ns"] == T0 and log.source["stamp"] == "header"
    # receive time instead: 777 us later plus 1 us per message
    rec = load_log(bag, pendulum, stamp="receive")
    assert len(rec) == 6 and rec.t[1] == pytest.approx(0.001001, abs=1e-12)
    # the storage file alone reads the same
    store = next(bag.glob("*.db3" if storage == "sqlite3" else "*.mcap"))
    assert np.array_equal(load_log(store, pendulum).q, log.q)


def test_bag_topics_and_missing_fields(tmp_path, pendulum):
    s = _samples()
    bag = write_bag(tmp_path / "two", "sqlite3", {"/arm/joint_states": s,
                                                  "/gripper/joint_states": s})
    with pytest.raises(LogError) as exc:
        load_log(bag, pendulum)
    assert "/arm/joint_states, /gripper/joint_states" in str(exc.value)
    assert "--topic" in str(exc.value)
    assert len(load_log(bag, pendulum, topic="/gripper/joint_states")) == 5
    with pytest.raises(LogError, match="closest: /arm/joint_states"):
        load_log(bag, pendulum, topic="/arm/joint_state")
    no_effort = [(a, b, n, q, v, []) for a, b, n, q, v, _ in s]
    bag = write_bag(tmp_path / "noeff", "mcap", {"/joint_states": no_effort})
    with pytest.raises(LogError, match="carries no effort") as exc:
        load_log(bag)
    assert exc.value.column == "tau"
    zero = [(0, b, n, q, v, tau) for _, b, n, q, v, tau in s]
    log = load_log(write_bag(tmp_path / "zero", "mcap", {"/joint_states": zero}))
    assert log.source["stamp"] == "receive" and len(log) == 6
    wrong = [(a, b, ["shoulder", "elbow"], q, v, tau) for a, b, _, q, v, tau in s]
    bag = write_bag(tmp_path / "other", "sqlite3", {"/joint_states": wrong})
    with pytest.raises(LogError, match="'shoulder'.*missing from the log: joint1, joint2"):
        load_log(bag, pendulum)


def test_observe_a_bag_at_rest(tmp_path, pendulum, capsys):
    """A pendulum held still by its gravity torque: the residual is zero (hand-checked truth)."""
    model = pin.buildModelFromUrdf(str(pendulum.urdf_path))
    q = np.array([0.3, -0.7])
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    rows = [(T0 + k * 2_000_000 + (k % 3) * 300_000, T0 + k * 2_000_000 + 5000,
             ["joint2", "joint1"], q[::-1], [0.0, 0.0], g[::-1]) for k in range(200)]
    bag = write_bag(tmp_path / "rest", "mcap", {"/a/joint_states": rows, "/b/joint_states": rows})
    out = tmp_path / "est.npz"
    rc = main(["observe", str(bag), "--robot", "double_pendulum", "--topic", "/b/joint_states",
               "--friction", "none", "--gain", "50", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    with np.load(out) as est:
        assert np.abs(est["residual"]).max() < 1e-9
        settings = json.loads(str(est["settings"]))
    assert settings["log_source"]["topic"] == "/b/joint_states"


def test_header_stamps_that_go_back(tmp_path):
    s = _samples()
    s[3] = (s[3][0] - 2_000_000, *s[3][1:])  # message 4 stamped before message 3
    bag = write_bag(tmp_path / "back", "sqlite3", {"/joint_states": s})
    with pytest.raises(LogError, match="row 4: time goes back.*--stamp receive") as exc:
        load_log(bag)
    assert exc.value.row == 3
    assert len(load_log(bag, stamp="receive")) == 6  # the recorder's clock is in order


def test_locked_joints_with_nan_effort_are_left_out(tmp_path, panda):
    """A Panda JointState with its fingers, which carry no effort sensor (NaN)."""
    names = panda.dof_names + list(panda.locked)
    rows = [(T0 + k * 1_000_000, T0 + k * 1_000_000, names, np.r_[np.full(7, 0.1 * k), 0.02, 0.02],
             np.r_[np.ones(7), 0.0, 0.0], np.r_[np.arange(7.0), np.nan, np.nan]) for k in range(5)]
    log = load_log(write_bag(tmp_path / "panda", "mcap", {"/joint_states": rows}), panda)
    assert log.q.shape == (5, 7) and np.array_equal(log.tau[3], np.arange(7.0))
    assert log.source["ignored_joints"] == list(panda.locked)
    with pytest.raises(LogError, match="NaN"):  # without the robot nothing is left out
        load_log(tmp_path / "panda")
