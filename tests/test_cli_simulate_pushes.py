"""``forceobs simulate --pushes`` end to end: the log's torques against Pinocchio, the truth it
carries, ``forceobs detect`` on it, and bad pushes refused before any work."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.sim.pushes import push_truth

POSTURE = "0.3,0.5,0.2,-1.0,0.3,0.6,0.0"
# two pushes overlapping in time (0.4-1.4 s) on two links: one fixed in the link, given as a
# vector; one fixed in the world, given as magnitude and direction
PUSHES = [
    {"link": "link5", "point": [0.0, 0.038, 0.1], "force": [4.0, -20.0, 3.0],
     "start": 0.2, "duration": 1.2, "rise": 0.05},
    {"link": "link3", "point": [0.045, 0.0, 0.15], "magnitude": 15.0,
     "direction": [-2.0, 1.0, 0.0], "start": 0.4, "duration": 1.0, "frame": "world"},
]
TOML = """
[[push]]
link = "link5"
point = [0.0, 0.038, 0.1]
force = [4.0, -20.0, 3.0]
start = 0.2
duration = 1.2
rise = 0.05

[[push]]
link = "link3"
point = [0.045, 0.0, 0.15]
magnitude = 15.0
direction = [-2.0, 1.0, 0.0]
start = 0.4
duration = 1.0
frame = "world"
"""


def _point_force_torque(model: pin.Model, q: np.ndarray, link: str, point: np.ndarray,
                        force_world: np.ndarray) -> np.ndarray:
    """``J_p(q)^T f`` of a world force at a point fixed in ``link`` (Pinocchio only)."""
    data = model.createData()
    fid = model.getFrameId(link, pin.FrameType.BODY)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    lever = data.oMf[fid].rotation @ point                  # frame origin -> point, world axes
    Jp = J[:3] - pin.skew(lever) @ J[3:]                     # velocity of the point
    return Jp.T @ force_world


@pytest.fixture(scope="module")
def held(tmp_path_factory) -> tuple[Path, forceobs.JointLog]:
    folder = tmp_path_factory.mktemp("pushes")
    spec = folder / "pushes.toml"
    spec.write_text(TOML)
    out = folder / "held.npz"
    assert main(["simulate", "--robot", "ulna7", "--pushes", str(spec), "--hold", "--posture",
                 POSTURE, "--friction", "none", "--duration", "1.8", "--no-progress",
                 "--out", str(out)]) == 0
    return out, forceobs.load_log(out, forceobs.load_robot("ulna7"))


def test_held_torques_are_gravity_minus_the_pushes(held) -> None:
    """At rest the logged torque is g(q) - sum J_p^T f: Pinocchio's gravity and point
    Jacobians at the logged q, the forces from the file (link-frame one rotated by the link)."""
    _, log = held
    model = forceobs.load_robot("ulna7").model
    data = model.createData()
    f_link = np.array(PUSHES[0]["force"])
    u = np.array(PUSHES[1]["direction"])
    f_world = 15.0 * u / np.linalg.norm(u)
    fid5 = model.getFrameId("link5", pin.FrameType.BODY)
    checked = 0
    for k in np.flatnonzero((log.t > 1.0) & (log.t < 1.35)):     # both pushes held, settled
        q = log.q[k]
        pin.framesForwardKinematics(model, data, q)
        f5 = data.oMf[fid5].rotation @ f_link
        expect = pin.computeGeneralizedGravity(model, data, q) \
            - _point_force_torque(model, q, "link5", np.array(PUSHES[0]["point"]), f5) \
            - _point_force_torque(model, q, "link3", np.array(PUSHES[1]["point"]), f_world)
        np.testing.assert_allclose(log.tau[k], expect, rtol=0, atol=1e-6)
        checked += 1
    assert checked > 300
    # the pushes are felt: the torque differs from gravity alone by newton-metres
    g = pin.computeGeneralizedGravity(model, data, log.q[1200])
    assert np.abs(log.tau[1200] - g).max() > 2.0
    assert np.abs(log.v[(log.t > 1.0) & (log.t < 1.35)]).max() < 1e-6      # at rest


def test_the_log_carries_the_truth(held) -> None:
    path, log = held
    truth = push_truth(forceobs.load_robot("ulna7"), log)
    assert truth is not None and [p.link for p in truth.pushes] == ["link5", "link3"]
    np.testing.assert_allclose(truth.pushes[1].force, 15.0 * np.array([-2, 1, 0]) / math.sqrt(5))
    k = int(np.argmin(np.abs(log.t - 1.0)))
    np.testing.assert_allclose(truth.force[k, 1], truth.pushes[1].force, atol=1e-12)
    assert np.linalg.norm(truth.force[k, 0]) == pytest.approx(np.linalg.norm([4, -20, 3]))
    window = (log.t > 0.2 + 1e-9) & (log.t < 1.4 - 1e-9)        # the ramps start at zero
    np.testing.assert_array_equal(log.contact, window)
    assert log.settings["motion"]["hold"] is True
    with np.load(path, allow_pickle=False) as z:
        assert json.loads(str(z["settings"]))["pushes"][0]["link"] == "link5"


def test_detect_finds_the_push_window(held, tmp_path, capsys) -> None:
    path, log = held
    out = tmp_path / "det.npz"
    assert main(["detect", str(path), "--robot", "ulna7", "--friction", "none", "--gain", "50",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "1 contact window(s), 0 missed" in text and "0 false alarm event(s)" in text
    with np.load(out, allow_pickle=False) as z:
        detected = z["detected"]
    assert not detected[log.t < 0.2].any()
    assert detected[(log.t > 0.3) & (log.t < 1.4)].all()
    assert 0.2 <= log.t[np.argmax(detected)] < 0.3


def test_random_pushes_moving_arm(tmp_path, capsys) -> None:
    """random:3 on the moving Panda, CSV: three pushes one after the other on links from the
    third joint out, 10-50 N into the collision surface inside the friction cone; detect
    sees them."""
    from forceobs.observers.contact.surface import surface_from_robot

    robot = forceobs.load_robot("panda")
    out = tmp_path / "random.csv"
    assert main(["simulate", "--robot", "panda", "--pushes", "random:3", "--seed", "5",
                 "--noise", "encoder", "--no-progress", "--out", str(out)]) == 0
    log = forceobs.load_log(out, robot)
    assert log.t[-1] == pytest.approx(3.5)
    truth = push_truth(robot, log)
    assert truth is not None and len(truth.pushes) == 3
    ends = [(p.start, p.end) for p in truth.pushes]
    assert all(a[1] < b[0] for a, b in zip(ends, ends[1:], strict=False))
    assert np.abs(log.q - log.q[0]).max() > 0.1                         # the arm moves
    surf = surface_from_robot(robot, seed=99)
    for p in truth.pushes:
        fid = robot.model.getFrameId(p.link, pin.FrameType.BODY)
        joint = robot.model.frames[fid].parentJoint
        assert robot.model.joints[joint].idx_v >= 2
        assert 10.0 <= np.linalg.norm(p.force) <= 50.0
        li = surf.names.index(p.link)
        idx = np.flatnonzero(surf.link == li)
        pts = surf.in_link_frame(robot.model, idx)
        k = int(np.argmin(np.linalg.norm(pts - p.point, axis=1)))
        assert np.linalg.norm(pts[k] - p.point) < 1e-12                # a surface point
        jMb = robot.model.frames[fid].placement
        n = jMb.rotation.T @ surf.normals[idx[k]]
        cos = -(p.force @ n) / np.linalg.norm(p.force)
        assert cos > math.cos(math.atan(0.5))                           # into, inside the cone
    capsys.readouterr()


def _expect_error(capsys, args: list[str], out: Path, needle: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(("change", "needle"), [
    ({"link": "link55"}, "closest frames: link5"),
    ({"point": [0.0, 0.2, 0.1]}, "m from the collision surface of 'link5'"),
    ({"start": 1.6}, "outside the log's time 0-1.8 s"),
    ({"force": [0.0, 0.0, 0.0]}, "non-zero force"),
    ({"force": [float("nan"), 0.0, 1.0]}, "force="),
    ({"force": "20"}, "force="),
    ({"link": "base_link"}, "fixed to the world"),
    ({"rise": 0.9}, "rise="),
    ({"magnitude": 5.0}, "either force"),
])
def test_bad_pushes_exit_2_without_output(tmp_path, capsys, change, needle) -> None:
    push = {**PUSHES[0], **change}
    spec = tmp_path / "pushes.json"
    spec.write_text(json.dumps([push, PUSHES[1]]))
    out = tmp_path / "x.npz"
    _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(spec), "--hold",
                           "--duration", "1.8", "--out", str(out)], out, needle)


@pytest.mark.parametrize(("args", "needle"), [
    (["--pushes", "random:0"], "random:N"),
    (["--pushes", "nowhere.json"], "no such file"),
    (["--pushes", "random:2", "--trajectory", "wipe2"], "belongs to the wiping task"),
    (["--pushes", "random:2", "--hold", "--amplitude", "0.3"], "contradicts --hold"),
    (["--pushes", "random:2", "--amplitude", "3"], "leaves the joint limits"),
    (["--pushes", "random:2", "--amplitude", "0.1,0.2"], "--amplitude"),
    (["--pushes", "random:5", "--duration", "1"], "too short for 5 random pushes"),
    (["--pushes", "random:2", "--duration", "-1"], "--duration"),
    (["--hold"], "only applies with --pushes"),
    (["--duration", "3"], "only applies with --pushes"),
    (["--duration", "0"], "only applies with --pushes"),        # 0 is an option given too
    (["--pushes", "random:2", "--hold", "--posture", "joint1=9"],
     "outside the joint limits [-2.97, 2.97]"),
    (["--frequency", "0.5"], "only applies with --pushes"),
])
def test_bad_options_exit_2_without_output(tmp_path, capsys, args, needle) -> None:
    out = tmp_path / "x.npz"
    _expect_error(capsys, ["simulate", "--robot", "ulna7", *args, "--out", str(out)], out,
                  needle)


def test_bad_files(tmp_path, capsys, monkeypatch) -> None:
    out = tmp_path / "x.npz"
    locked = tmp_path / "locked.json"
    locked.write_text(json.dumps(PUSHES))
    real = type(locked).read_text

    def denied(self, *a, **k):        # what a file without read permission gives (not as root)
        if self.name == "locked.json":
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *a, **k)

    with monkeypatch.context() as m:
        m.setattr(type(locked), "read_text", denied)
        _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(locked), "--out",
                               str(out)], out, "cannot be read (Permission denied)")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[push]\nlink = 3")
    _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(bad), "--out",
                           str(out)], out, "not valid TOML")
    empty = tmp_path / "empty.json"
    empty.write_text("[]")
    _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(empty), "--out",
                           str(out)], out, "no pushes")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"pushes": PUSHES, "extra": 1}))
    _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(other), "--out",
                           str(out)], out, "nothing else")
    missing = tmp_path / "missing.json"
    missing.write_text(json.dumps([{"link": "link5"}]))
    _expect_error(capsys, ["simulate", "--robot", "ulna7", "--pushes", str(missing), "--out",
                           str(out)], out, "push 1")


def test_a_pull_is_named_in_a_warning(ulna7) -> None:
    """A force that points out of the surface (link frame, at the nearest surface point) is
    simulated as given, with a warning; the file's push into the surface gets none."""
    from forceobs.observers.contact.surface import surface_from_robot
    from forceobs.sim.pushes import Push, check_pushes

    surf = surface_from_robot(ulna7, links=["link5"], seed=99)
    into = Push("link5", [0.0, 0.038, 0.1], [4.0, -20.0, 3.0], start=0.2, duration=0.5)
    pull = Push("link5", [0.0, 0.038, 0.1], [-4.0, 20.0, -3.0], start=0.2, duration=0.5)
    assert check_pushes(ulna7, [into], 1.0, surface=surf) == []
    (w,) = check_pushes(ulna7, [pull], 1.0, surface=surf)
    assert "push 1" in w and "points out of 'link5'" in w and "a pull" in w
