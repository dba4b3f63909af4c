"""Three processes over loopback DDS: a JointState publisher replaying the real UR10e push run
(joints in reverse order), ``forceobs live ros2:/joint_states``, and a receiver of its outputs;
the outputs against ``forceobs observe`` on the same log. DDS stays on this machine: the
``lo`` interface, no multicast, unicast discovery to 127.0.0.1 (tests/live_loopback.xml)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

import forceobs  # noqa: E402
from forceobs.io.log import load_log  # noqa: E402

HERE = Path(__file__).resolve().parent
PUSH = Path("/work/shared/data/ur10e/ur-20_01_22-push_pose_1.csv")
FREE = PUSH.parent / "ur-20_01_17-ptp_10_points.csv"
COLUMNS = HERE.parent / "robots" / "ur10e" / "ur10e_csv.toml"


#: A DDS domain of this test run's own (two runs on one machine must not hear each other).
DOMAIN = 10 + os.getpid() % 100   # 10..109, and +100 for the second test: all <= 232


def loopback_env(offset: int = 0) -> dict[str, str]:
    env = dict(os.environ)
    env["CYCLONEDDS_URI"] = "file://" + str(HERE / "live_loopback.xml")
    env["ROS_DOMAIN_ID"] = str(DOMAIN + offset)
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


@pytest.mark.skipif(not PUSH.is_file(), reason="real UR10e logs not here")
def test_three_processes_equal_observe(tmp_path):
    robot = forceobs.load_robot("ur10e")
    log = load_log(PUSH, robot, columns=COLUMNS)
    np.savez(tmp_path / "push.npz", t=log.t, q=log.q, v=log.v, tau=log.tau,
             joint_names=np.array(list(robot.dof_names)))
    env = loopback_env()
    py = sys.executable
    recv = subprocess.Popen([py, str(HERE / "live_peer.py"), "receive", str(tmp_path / "rx.npz"),
                             "/forceobs", "4"], env=env, stdout=subprocess.PIPE, text=True)
    live = pub = None
    try:
        assert recv.stdout.readline().strip() == "ready"
        live = subprocess.Popen([py, "-m", "forceobs", "live", "ros2:/joint_states", "--robot",
                                 "ur10e", "--idle", "3", "--queue", "4000", "--out",
                                 str(tmp_path / "live.npz"), "--quiet", "--detect", "--free",
                                 str(FREE), "--columns", str(COLUMNS)], env=env, cwd=tmp_path,
                                stderr=subprocess.PIPE, text=True)
        pub = subprocess.run([py, str(HERE / "live_peer.py"), "publish",
                              str(tmp_path / "push.npz"), "4", "shuffle"], env=env, timeout=60)
        assert pub.returncode == 0
        _, err = live.communicate(timeout=30)
        assert live.returncode == 0, err
        recv.wait(timeout=30)
    finally:
        for p in (recv, live):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    obs = subprocess.run([py, "-m", "forceobs", "observe", str(tmp_path / "push.npz"),
                          "--robot", "ur10e", "--components", "wrench", "--out",
                          str(tmp_path / "obs.npz")], env=env, capture_output=True, text=True)
    assert obs.returncode == 0, obs.stderr
    ref = np.load(tmp_path / "obs.npz")
    rx = np.load(tmp_path / "rx.npz")
    mine = np.load(tmp_path / "live.npz")
    assert "1727 samples (1727 received, 0 dropped, 0 missing, 0 late, 0 repeated, 0 rejected" \
        in err
    # the stamps travel as sec + nanosec: the same sample to 1 ns
    assert len(rx["t"]) == len(ref["t"]) == 1727
    assert np.abs(rx["t"] - ref["t"]).max() < 1e-9
    scale_w = max(1.0, np.abs(ref["wrench"]).max())
    scale_r = max(1.0, np.abs(ref["residual"]).max())
    assert np.abs(rx["wrench"] - ref["wrench"]).max() <= 1e-9 * scale_w
    assert np.abs(rx["residual"] - ref["residual"]).max() <= 1e-9 * scale_r
    assert np.abs(mine["wrench"] - ref["wrench"]).max() <= 1e-9 * scale_w
    # the same events as forceobs detect (--merge 0): raised at the sample completing
    # --min-samples (2), released at the first sample after the batch's last flagged one
    det = subprocess.run([py, "-m", "forceobs", "detect", str(PUSH), "--columns", str(COLUMNS),
                          "--robot", "ur10e", "--free", str(FREE), "--merge", "0", "--out",
                          str(tmp_path / "det.npz")], env=env, capture_output=True, text=True)
    assert det.returncode == 0, det.stderr
    flag = np.load(tmp_path / "det.npz")["detected"].astype(int)
    on = np.flatnonzero(np.diff(np.r_[0, flag]) == 1)
    off = np.flatnonzero(np.diff(np.r_[flag, 0]) == -1) + 1
    ev = rx["events"]
    assert len(on) == 7
    # (stamps travel in whole nanoseconds)
    np.testing.assert_allclose(ev[ev[:, 1] == 1, 0], log.t[on + 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev[ev[:, 1] == 0, 0], log.t[off], rtol=0, atol=1e-9)


def test_full_queue_drops_are_counted(monkeypatch):
    """50 JointStates into a reader holding 5 while nothing takes them: the first 5 come out in
    order (joints reordered by name), the 45 others are counted as dropped."""
    for k, v in loopback_env(offset=100).items():
        monkeypatch.setenv(k, v)
    sys.path.insert(0, str(HERE))
    import live_peer as peer
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    from forceobs.live.dds import JointStateSource, participant
    from forceobs.live.stream import Counters

    robot = forceobs.load_robot("ur10e")
    counters = Counters()
    src = JointStateSource(participant(), "/joint_states", robot, depth=5, counters=counters)
    dp = DomainParticipant(DOMAIN + 100)
    w = DataWriter(dp, Topic(dp, "rt/joint_states", peer.JointState), qos=peer.QOS)
    import time

    t_end = time.monotonic() + 10
    while w.get_publication_matched_status().current_count < 1 and time.monotonic() < t_end:
        time.sleep(0.02)
    names = list(robot.dof_names)[::-1]
    for k in range(50):
        w.write(peer.JointState(peer.Header(peer.Time(k, 0), ""), names,
                                [float(i) for i in range(6)], [0.5] * 6, [k + 0.25] * 6))
    time.sleep(0.5)
    got = src.take(0.1)
    assert [s.t for s in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    np.testing.assert_array_equal(got[0].q, np.arange(6.0)[::-1])
    assert counters.dropped == 45
    src.close()


def test_node_announced_on_ros_discovery_info(monkeypatch):
    """The participant announces the node ``forceobs`` as rmw does (topic ros_discovery_info,
    transient local: a reader joining later still gets it); its Gids are the GUIDs that DDS'
    own discovery reports for the participant, the JointState reader and the five writers."""
    for k, v in loopback_env().items():
        monkeypatch.setenv(k, v)
    sys.path.insert(0, str(HERE))
    import time

    import live_peer as peer
    from cyclonedds.builtin import (
        BuiltinDataReader,
        BuiltinTopicDcpsParticipant,
        BuiltinTopicDcpsPublication,
        BuiltinTopicDcpsSubscription,
    )
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from forceobs.live.dds import DdsSink, JointStateSource, NodeAnnouncement, participant

    robot = forceobs.load_robot("ur10e")
    dp = participant()
    src = JointStateSource(dp, "/joint_states", robot)
    sink = DdsSink(dp, "/forceobs", robot, "tool0")
    ann = NodeAnnouncement(dp, "/arm", "forceobs", [src.reader], sink.writers, distro="humble")
    other = DomainParticipant(DOMAIN)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=0),
              Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    rd = DataReader(other, Topic(other, "ros_discovery_info", peer.ParticipantEntitiesInfo),
                    qos=qos)
    parts = BuiltinDataReader(other, BuiltinTopicDcpsParticipant)
    pubs = BuiltinDataReader(other, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(other, BuiltinTopicDcpsSubscription)
    infos, part_keys, endpoints = [], set(), {}
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and not (infos and len(endpoints) >= 7):
        infos += [m for m in rd.take(N=10) if isinstance(m, peer.ParticipantEntitiesInfo)]
        part_keys |= {p.key.bytes for p in parts.take(N=100)}
        for e in pubs.take(N=100) + subs.take(N=100):
            endpoints[e.key.bytes] = (e.participant_key.bytes, e.topic_name)
        time.sleep(0.05)
    assert infos, "no announcement received"
    info = infos[-1]
    gid = bytes(info.gid.data)
    assert gid[:16] in part_keys and gid[16:] == bytes(8)
    (node,) = info.node_entities_info_seq
    assert (node.node_namespace, node.node_name) == ("/arm", "forceobs")

    def topics(seq):
        out = set()
        for g in seq:
            g = bytes(g.data)
            assert g[16:] == bytes(8)
            owner, topic = endpoints[g[:16]]
            assert owner == gid[:16]
            out.add(topic)
        return out

    assert topics(node.reader_gid_seq) == {"rt/joint_states"}
    assert topics(node.writer_gid_seq) == {"rt/forceobs/wrench", "rt/forceobs/wrench_uncertainty",
                                           "rt/forceobs/residual", "rt/forceobs/contact",
                                           "rt/diagnostics"}
    ann.close()                          # the node leaves: the participant lists no node
    t_end = time.monotonic() + 10
    last = info
    while time.monotonic() < t_end and last.node_entities_info_seq:
        got = [m for m in rd.take(N=10) if isinstance(m, peer.ParticipantEntitiesInfo)]
        last = got[-1] if got else last
        time.sleep(0.05)
    assert last.node_entities_info_seq == [] and bytes(last.gid.data) == gid
    src.close()
