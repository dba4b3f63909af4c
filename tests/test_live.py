"""``forceobs live replay:LOG`` against ``forceobs observe`` on the same log, and the stream's
counters on a stream whose faults are known by construction."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import forceobs
from forceobs.io.log import JointLog, load_log
from forceobs.live.stream import LiveEstimator, Sample

ROOT = Path(__file__).resolve().parents[1]
UR = Path("/work/shared/data/ur10e")
PUSH = UR / "ur-20_01_22-push_pose_1.csv"
COLUMNS = ROOT / "robots" / "ur10e" / "ur10e_csv.toml"
needs_data = pytest.mark.skipif(not PUSH.is_file(), reason="real UR10e logs not here")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "forceobs", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@needs_data
def test_replay_equals_observe(tmp_path):
    live = _cli("live", f"replay:{PUSH}", "--columns", COLUMNS, "--robot", "ur10e",
                "--speed", "0", "--out", tmp_path / "live.npz", "--quiet", cwd=tmp_path)
    assert live.returncode == 0, live.stderr
    obs = _cli("observe", PUSH, "--columns", COLUMNS, "--robot", "ur10e", "--components",
               "wrench", "--out", tmp_path / "obs.npz", cwd=tmp_path)
    assert obs.returncode == 0, obs.stderr
    a, b = np.load(tmp_path / "live.npz"), np.load(tmp_path / "obs.npz")
    assert len(a["t"]) == len(b["t"]) == 1727
    np.testing.assert_array_equal(a["t"], b["t"])
    # measured 2.0e-10 N m and 3.9e-10 N (per-sample C^T v vs the batch's directional
    # derivative), on residuals up to 86 N m
    assert np.abs(a["residual"] - b["residual"]).max() <= 1e-9 * max(1, np.abs(b["residual"]).max())
    assert np.abs(a["wrench"] - b["wrench"]).max() <= 1e-9 * max(1, np.abs(b["wrench"]).max())
    assert not a["reset"][1:].any() and a["reset"][0]


@pytest.fixture(scope="module")
def ur():
    robot = forceobs.load_robot("ur10e")
    return robot, load_log(PUSH, robot, columns=COLUMNS)


@needs_data
def test_counters_on_a_faulty_stream(ur, tmp_path):
    """Known faults: sample 100 sent twice, 201 before 200, 300..302 missing, a 0.5 s gap
    before sample 1000 (the stamps of all later samples moved by 0.5 s)."""
    robot, log = ur
    t = log.t.copy()
    t[1000:] += 0.5
    order = list(range(len(t)))
    order.insert(101, 100)                        # repeated
    i = order.index(200)
    order[i], order[i + 1] = 201, 200             # 200 arrives late: dropped as late
    for k in (300, 301, 302):
        order.remove(k)
    est = LiveEstimator(robot, rate=None, gap=0.1)
    outs = {}
    for k in order:
        o, _ = est.process(Sample(t[k], log.q[k], log.v[k], log.tau[k]))
        if o is not None:
            outs[k] = o
    c = est.counters
    assert c.received == len(order)
    assert c.repeated == 1 and c.late == 1 and c.gaps == 1 and c.resets == 1
    # the nominal period is the mean step of the first 100 (~10 ms): 200 (late) and 300..302
    # are missing from the accepted stamps, the 0.5 s gap holds ~50 samples more
    dt = float(np.mean(np.diff(log.t[:101])))
    assert c.dropped == 0
    assert abs(c.missing - (4 + round(0.5 / dt))) <= 2
    assert outs[1000].reset
    # after the gap the observer starts over: forceobs observe on the log from sample 1000
    tail = JointLog(t=t[1000:], q=log.q[1000:], v=log.v[1000:], tau=log.tau[1000:],
                    joint_names=log.joint_names)
    np.savez(tmp_path / "tail.npz", t=tail.t, q=tail.q, v=tail.v, tau=tail.tau,
             joint_names=np.array(list(robot.dof_names)))
    obs = _cli("observe", tmp_path / "tail.npz", "--robot", "ur10e", "--components", "wrench",
               "--out", tmp_path / "obs.npz", cwd=tmp_path)
    assert obs.returncode == 0, obs.stderr
    ref = np.load(tmp_path / "obs.npz")["residual"]
    got = np.array([outs[k].residual for k in range(1000, len(t))])
    assert np.abs(got - ref).max() <= 1e-9 * max(1, np.abs(ref).max())


@pytest.mark.parametrize("args, needle", [
    (["nowhere:x"], "SOURCE"),
    (["replay:x.csv", "--speed", "-1"], "--speed"),
    (["replay:x.csv", "--out", "x.txt"], "--out"),
    (["replay:x.csv", "--detect"], "--detect"),
    (["replay:x.csv", "--gap", "0"], "--gap"),
    (["replay:x.csv", "--localize"], "--localize"),
    (["replay:x.csv", "--priority", "0"], "--priority"),
    (["replay:x.csv", "--publish", "/f", "--node", "9lives"], "--node"),
    (["replay:x.csv", "--publish", "/f", "--ros-distro", "noetic"], "--ros-distro"),
])
def test_bad_options_one_line(tmp_path, args, needle):
    (tmp_path / "x.csv").write_text("t,q_0\n")
    r = _cli("live", *args, "--robot", "ur10e", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


FREE = UR / "ur-20_01_17-ptp_10_points.csv"


@needs_data
def test_detection_events_equal_detect(tmp_path, ur):
    """``live --detect`` against ``forceobs detect --merge 0`` on the real push run: the same
    alarm events, each raised online at the sample that completes ``--min-samples`` (the batch
    marks from the first sample outside), released at the first sample after the batch's end;
    the band is force_band of the batch's bounds and the model error."""
    from forceobs.observers.uncertainty import force_band
    from forceobs.observers.wrench import WrenchEstimator

    common = ["--columns", COLUMNS, "--robot", "ur10e", "--free", FREE]
    live = _cli("live", f"replay:{PUSH}", *common, "--speed", "0", "--detect",
                "--model-error", "0.5", "--out", tmp_path / "live.npz", "--quiet", cwd=tmp_path)
    assert live.returncode == 0, live.stderr
    det = _cli("detect", PUSH, *common, "--merge", "0", "--out", tmp_path / "det.npz",
               cwd=tmp_path)
    assert det.returncode == 0, det.stderr
    a, b = np.load(tmp_path / "live.npz"), np.load(tmp_path / "det.npz")
    on_b = np.flatnonzero(np.diff(np.r_[0, b["detected"].astype(int)]) == 1)
    off_b = np.flatnonzero(np.diff(np.r_[b["detected"].astype(int), 0]) == -1) + 1
    assert len(on_b) == 7                                   # forceobs detect's count here
    np.testing.assert_array_equal(np.flatnonzero(a["onset"]), on_b + 1)
    on_a = np.flatnonzero(np.diff(np.r_[0, a["detected"].astype(int)]) == 1)
    off_a = np.flatnonzero(np.diff(np.r_[a["detected"].astype(int), 0]) == -1) + 1
    np.testing.assert_array_equal(on_a, on_b + 1)
    np.testing.assert_array_equal(off_a, off_b)
    assert live.stderr.count("contact at t =") == 7
    assert live.stderr.count("contact released") == 7
    robot, log = ur
    ref = force_band(WrenchEstimator(robot, components="wrench"), log.q, b["bound"],
                     np.full(6, 0.5))
    # measured 2.6e-11 N on bands up to 100 N (the online bounds against the batch's)
    assert np.abs(a["wrench_uncertainty"] - ref).max() <= 1e-8 * np.abs(ref).max()


@needs_data
@pytest.mark.parametrize("absent", [0, 10])
def test_missing_count_on_a_bursty_clock(ur, absent):
    """A 1 kHz sender whose stamps come in bursts (a late stamp, then one early) loses nothing
    but ``absent`` samples taken out of the middle: missing counts those alone."""
    robot, log = ur
    n = 400
    k = np.arange(n)
    t = 1e-3 * k + np.where(k % 3 == 1, 0.9e-3, 0.0)        # every third step 1.9 ms, then 0.1
    keep = np.ones(n, bool)
    keep[200:200 + absent] = False
    est = LiveEstimator(robot, rate=1000.0)
    for i in np.flatnonzero(keep):
        j = i % len(log)
        est.process(Sample(t[i], log.q[j], log.v[j], log.tau[j]))
    assert est.counters.missing == absent
    assert est.counters.accepted == keep.sum()


@needs_data
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_signal_stops_cleanly_with_the_stream_so_far(tmp_path, sig):
    """SIGTERM or Ctrl-C mid-replay: exit 0, no traceback, the file holds the samples
    processed until then (a prefix of forceobs observe's)."""
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-m", "forceobs", "live", f"replay:{PUSH}",
                          "--columns", COLUMNS, "--robot", "ur10e", "--speed", "1", "--out",
                          tmp_path / "live.npz", "--quiet"], cwd=tmp_path,
                         stderr=subprocess.PIPE, text=True)
    out = tmp_path / "live.npz"
    time.sleep(6.0)                                   # start-up, then a few s of the 17 s run
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    assert "Traceback" not in err
    a = np.load(out)
    n = len(a["t"])
    assert 0 < n < 1727
    obs = _cli("observe", PUSH, "--columns", COLUMNS, "--robot", "ur10e", "--components",
               "wrench", "--out", tmp_path / "obs.npz", cwd=tmp_path)
    assert obs.returncode == 0, obs.stderr
    ref = np.load(tmp_path / "obs.npz")
    np.testing.assert_array_equal(a["t"], ref["t"][:n])
    assert np.abs(a["residual"] - ref["residual"][:n]).max() <= 1e-9 * 100


def test_localizer_beside_the_loop_finds_a_simulated_push(tmp_path, panda, panda_hand_push):
    """A push simulated on the Panda's hand (docs/contact.md's accuracy case) replayed at half
    its clock with --localize: the localizer's points, each tagged with the stamp of the sample
    it was computed from (never later than the row's), lie within 1 cm of the simulated point
    at that stamp; no point outside a contact; the estimate itself is the one without the
    localizer (the worker changes no number of the loop)."""
    from forceobs.sim.pushes import push_truth

    push, log = panda_hand_push
    truth = push_truth(panda, log)
    np.savez(tmp_path / "push.npz", t=log.t, q=log.q, v=log.v, tau=log.tau,
             joint_names=np.array(list(panda.dof_names)))
    common = [f"replay:{tmp_path / 'push.npz'}", "--robot", "panda", "--speed", "0.5", "--gain",
              "200", "--detect", "--noise", "0.3", "--quiet"]
    with_loc = _cli("live", *common, "--localize", "--out", tmp_path / "loc.npz", cwd=tmp_path)
    assert with_loc.returncode == 0, with_loc.stderr
    without = _cli("live", *common, "--out", tmp_path / "plain.npz", cwd=tmp_path)
    assert without.returncode == 0, without.stderr
    a, b = np.load(tmp_path / "loc.npz"), np.load(tmp_path / "plain.npz")
    assert len(a["t"]) == len(log.t)
    np.testing.assert_array_equal(a["wrench"], b["wrench"])
    np.testing.assert_array_equal(a["detected"], b["detected"])
    det, pt = a["detected"], a["point_t"]
    has = np.isfinite(pt)
    assert not has[~det].any() and np.isnan(a["point"][~det]).all()
    assert (pt[has] <= a["t"][has]).all()
    k = np.searchsorted(log.t, pt[has])
    err = np.linalg.norm(a["point"][has] - truth.point[k, 0], axis=1)
    late = log.t[k] > 0.25                        # once the push is established
    assert late.any() and np.median(err[late]) < 0.01
    assert "localizer:" in with_loc.stderr


def test_node_names_split_as_ros2_does():
    from forceobs.errors import InvalidParameter
    from forceobs.live.dds import node_name

    assert node_name("forceobs") == ("/", "forceobs")
    assert node_name("/robot/arm/forceobs") == ("/robot/arm", "forceobs")
    for bad in ("", "/", "a-b", "/1ns/x", "x/"):
        if bad == "x/":                         # a trailing slash is stripped: name x
            assert node_name(bad) == ("/", "x")
            continue
        with pytest.raises(InvalidParameter):
            node_name(bad)
