"""Browser view without a browser: geometry of arrows, animation keys, HTML export, server, CLI."""

from __future__ import annotations

import socket
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from browser import synthetic_log

import forceobs
from forceobs.cli import main
from forceobs.viz import PortInUse, View, save_run_html, start_server
from forceobs.viz.animation import sample_times
from forceobs.viz.overlays import nice_step
from forceobs.viz.shapes import arrow_pose, homogeneous, rotation_y_to


def _decoded(view: View) -> list[dict]:
    return [umsgpack.unpackb(c) for c in view.recorder.packed_commands()]


def test_rotation_y_to_is_a_rotation_onto_the_direction(rng):
    for _ in range(20):
        d = rng.normal(size=3)
        R = rotation_y_to(d)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 1], d / np.linalg.norm(d), atol=1e-12)


def test_arrow_spans_origin_to_tip(rng):
    for _ in range(10):
        o, v = rng.normal(size=3), rng.normal(size=3) * 0.2
        p = arrow_pose(o, v)
        G = p.group
        # the unit cylinders are centred on their origin and Y-aligned
        tail = G @ homogeneous(None, p.shaft_position, p.shaft_scale) @ [0, -0.5, 0, 1]
        tip = G @ homogeneous(None, p.head_position, p.head_scale) @ [0, 0.5, 0, 1]
        np.testing.assert_allclose(tail[:3], o, atol=1e-12)
        np.testing.assert_allclose(tip[:3], o + v, atol=1e-12)
    hidden = arrow_pose(np.zeros(3), np.zeros(3))
    assert hidden.shaft_scale.max() < 1e-5 and hidden.head_scale.max() < 1e-5


def test_nice_step_is_the_next_1_2_5_number():
    assert [nice_step(x) for x in (0.7, 1.0, 1.3, 3.0, 7.0, 12.0, 0.004)] == \
        [1.0, 1.0, 2.0, 5.0, 10.0, 20.0, 0.005]


def test_sample_times_real_speed_and_slow_motion():
    t = np.arange(0, 2.0005, 1e-3)
    idx, fps = sample_times(t, 30.0, 1.0, 10_000)
    assert fps == 30.0 and len(idx) == 61
    np.testing.assert_allclose(t[idx], np.arange(61) / 30.0, atol=5e-4)
    idx, fps = sample_times(t, 30.0, 0.5, 10_000)  # half speed: twice the frames
    assert len(idx) == 121
    np.testing.assert_allclose(t[idx], np.arange(121) * 0.5 / 30.0, atol=5e-4)
    idx, fps = sample_times(t, 30.0, 1.0, 11)  # capped: fps lowered to fit
    assert len(idx) == 11 and fps == pytest.approx(5.0)


@pytest.fixture(scope="module")
def ulna_log(ulna7):
    return synthetic_log(ulna7, duration=2.0, dt=0.01)


def test_scene_has_robot_table_trail_and_arrows(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    paths = {c["path"] for c in _decoded(view) if c["type"] == "set_object"}
    n_visuals = ulna7.visual_model().ngeoms
    assert sum(p.startswith("/meshcat/robot/visuals/") for p in paths) == n_visuals
    assert {"/meshcat/table", "/meshcat/forces/true/shaft", "/meshcat/tool"} <= paths
    assert any(p.startswith("/meshcat/trail/") for p in paths)
    # the trail is red exactly where the log is in contact (thesis fig. 3.2)
    dots = [c for c in _decoded(view) if c["path"].endswith("/dots")]
    colors = np.concatenate([np.frombuffer(c["object"]["geometries"][0]["data"]["attributes"]
                                           ["color"]["array"].data, np.float32).reshape(-1, 3)
                             for c in dots])
    red = colors[:, 0] > 0.6
    assert 0.2 < red.mean() < 0.45  # contact is the middle third of the run (chunk ends repeat)
    # table: top face at the settings' origin
    table = next(c for c in _decoded(view) if c["path"] == "/meshcat/table"
                 and c["type"] == "set_transform")
    T = np.array(table["matrix"]).reshape(4, 4).T
    top = T @ [0, 0, 0.01, 1]
    np.testing.assert_allclose(top[:3], ulna_log.settings["table"]["origin"], atol=1e-9)


def test_animation_keys_follow_the_forward_kinematics(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    anim = view.animate(speed=0.5, fps=20.0)
    clip = anim.clips["/meshcat/tool"]["position"]
    assert anim.fps == 20.0 and len(clip.times) == int(np.floor(ulna_log.t[-1] / 0.5 * 20)) + 1
    data = ulna7.model.createData()
    fid = ulna7.frame_id()
    for f in (0, 7, len(clip.times) - 1):
        k = int(np.argmin(np.abs(ulna_log.t - f * 0.5 / 20.0)))
        pin.framesForwardKinematics(ulna7.model, data, ulna_log.q[k])
        np.testing.assert_allclose(clip.values[3 * f:3 * f + 3], data.oMf[fid].translation,
                                   atol=1e-12)
    # every robot visual is animated, and the page gets a set_animation command
    vis = [p for p in anim.clips if p.startswith("/meshcat/robot/visuals/")]
    assert len(vis) == ulna7.visual_model().ngeoms
    assert any(c["type"] == "set_animation" for c in _decoded(view))


def test_estimate_in_local_axes_is_drawn_in_world_axes(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    f_world = ulna_log.wrench[:, :3] + np.array([1.0, -2.0, 0.5])
    data = ulna7.model.createData()
    fid = ulna7.frame_id()
    f_local = np.empty_like(f_world)
    for k, q in enumerate(ulna_log.q):
        pin.framesForwardKinematics(ulna7.model, data, q)
        f_local[k] = data.oMf[fid].rotation.T @ f_world[k]
    est = forceobs.viz.EstimateTrack(ulna_log.t, f_local, reference="local")
    view.show_estimate(est)
    np.testing.assert_allclose(view._est_force, f_world, atol=1e-9)


def test_estimate_file_at_other_times_is_resampled(ulna7, ulna_log, tmp_path):
    t2 = ulna_log.t[::2]
    force = np.column_stack([t2, 2 * t2, np.ones_like(t2)])
    np.savez(tmp_path / "est.npz", t=t2, force=force, residual=np.zeros((len(t2), 7)),
             condition=np.ones(len(t2)), settings='{"frame": "tool"}')
    view = View(ulna7)
    view.show_log(ulna_log)
    view.show_estimate(tmp_path / "est.npz", residual_arrows=True)
    np.testing.assert_allclose(view._est_force[:-1, 0], np.minimum(ulna_log.t[:-1], t2[-1]))
    assert any(c["path"].startswith("/meshcat/residual/j6") for c in _decoded(view))


def test_save_html_is_self_contained(ulna7, ulna_log, tmp_path):
    out = save_run_html(ulna7, ulna_log, ulna_log.wrench * 1.1, path=tmp_path / "r" / "run.html")
    text = out.read_text()
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert "src=\"main.min.js\"" not in text and "http://" not in text.split("<script>")[0]
    assert "estimated contact force" not in text  # legend travels as an embedded command
    assert not list(out.parent.glob(".*"))  # atomic: no temporary left behind


def test_server_binds_loopback_only_and_reports_taken_ports():
    def listeners(port):
        rows = []
        for name in ("/proc/net/tcp", "/proc/net/tcp6"):
            with open(name) as fh:
                for line in fh.readlines()[1:]:
                    local, state = line.split()[1], line.split()[3]
                    addr, p = local.rsplit(":", 1)
                    if state == "0A" and int(p, 16) == port:
                        rows.append(addr)
        return rows

    with start_server() as srv:
        assert srv.web_url.startswith("http://127.0.0.1:")
        assert listeners(srv.port) == ["0100007F"]  # 127.0.0.1, no 0.0.0.0 or ::
        zport = int(srv.zmq_url.rsplit(":", 1)[1])
        assert listeners(zport) == ["0100007F"]
        with pytest.raises(PortInUse, match=str(srv.port)):
            start_server(port=srv.port)
        with start_server() as other:  # default: the next free port
            assert other.port != srv.port and other.alive
    assert not srv.alive


def test_view_sends_to_a_live_server(ulna7, ulna_log):
    with View(ulna7, serve=True) as view:
        assert view.url.startswith("http://127.0.0.1:")
        view.show_log(ulna_log)
        with socket.create_connection(("127.0.0.1", view.server.port), timeout=5) as s:
            s.sendall(b"GET /static/ HTTP/1.0\r\n\r\n")
            page = s.recv(65536).decode(errors="replace")
        assert "200 OK" in page and "forceobs-legend" in page
    with pytest.raises(forceobs.viz.ViewerError, match="no Meshcat server"):
        from forceobs.viz.recorder import ZmqLink

        ZmqLink("tcp://127.0.0.1:5", timeout=0.3)


def test_cli_html_and_errors(ulna7, ulna_log, tmp_path, capsys):
    ulna_log.save(tmp_path / "run.npz")
    out = tmp_path / "run.html"
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(out), "--speed", "0.5"]) == 0
    assert out.stat().st_size > 100_000
    capsys.readouterr()
    assert main(["view", str(tmp_path / "missing.npz"), "--html", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.npz" in err[0]
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(out), "--port", "7000"]) == 2
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(out), "--speed", "0"]) == 2
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(out), "--fps", "inf"]) == 2
    assert "fps" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "run.npz"), "--html", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    np.savez(tmp_path / "flat.npz", force=np.zeros((len(ulna_log.t), 2)))
    np.savez(tmp_path / "back.npz", force=np.zeros((3, 3)), t=[0.2, 0.1, 0.0])
    for bad, why in (("flat.npz", "needs (N, 3)"), ("back.npz", "must increase")):
        assert main(["view", str(tmp_path / "run.npz"), "--estimate", str(tmp_path / bad),
                     "--html", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and why in err[0]
    bare = forceobs.JointLog(ulna_log.t, ulna_log.q, ulna_log.v, ulna_log.tau)
    bare.save(tmp_path / "bare.npz")
    assert main(["view", str(tmp_path / "bare.npz"), "--html", str(out)]) == 2
    assert "--robot" in capsys.readouterr().err
    proc = subprocess.run([sys.executable, "-m", "forceobs", "view", str(tmp_path / "bare.npz"),
                           "--robot", "ulna7", "--html", str(tmp_path / "bare.html")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "bare.html").is_file()


def test_cli_connects_to_a_running_server(ulna7, ulna_log, tmp_path, capsys):
    ulna_log.save(tmp_path / "run.npz")
    with start_server() as srv:
        assert main(["view", str(tmp_path / "run.npz"), "--zmq-url", srv.zmq_url]) == 0
        assert srv.web_url in capsys.readouterr().out
        # the server now holds the scene: a page load gets the robot over the websocket
        assert srv.alive
    assert main(["view", str(tmp_path / "run.npz"), "--zmq-url", "tcp://127.0.0.1:9"]) == 2


def test_estimate_at_another_frame_is_drawn_at_that_frame(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    other = ulna7.model.frames[ulna7.model.getFrameId("link5")].name
    est = forceobs.viz.EstimateTrack(None, ulna_log.wrench[:, :3] + 1.0, frame=other)
    view.show_estimate(est)
    data = ulna7.model.createData()
    k = len(ulna_log.t) // 2
    pin.framesForwardKinematics(ulna7.model, data, ulna_log.q[k])
    p = view._arrow_keys(k)["forces/estimate"]
    np.testing.assert_allclose(p.group[:3, 3], data.oMf[ulna7.frame_id(other)].translation,
                               atol=1e-12)


def test_force_error_in_legend_is_rms_over_contact(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    view.show_estimate(ulna_log.wrench[:, :3] + np.array([3.0, 4.0, 0.0]))  # |error| = 5 N
    assert view.force_error() == pytest.approx(5.0)
    legend = next(c for c in _decoded(view) if c["path"] == "/forceobs/legend")
    assert "RMS force error in contact: 5 N" in legend["value"]


def test_server_start_up_times_out_instead_of_hanging(monkeypatch):
    import time

    from forceobs.viz import ViewerError, server

    silent = [sys.executable, "-c", "import time; time.sleep(60)"]
    monkeypatch.setattr(server, "_bridge_command", lambda port, zmq_port: silent)
    t0 = time.monotonic()
    with pytest.raises(ViewerError, match="no address within 1 s"):
        start_server(timeout=1.0)
    assert time.monotonic() - t0 < 10.0
    dead = [sys.executable, "-c", "import sys; sys.stderr.write('boom'); sys.exit(1)"]
    monkeypatch.setattr(server, "_bridge_command", lambda port, zmq_port: dead)
    with pytest.raises(ViewerError, match="did not start.*boom"):
        start_server(timeout=5.0)


def test_a_second_run_does_not_keep_the_first_runs_estimate(ulna7, ulna_log):
    view = View(ulna7)
    view.show_log(ulna_log)
    view.show_estimate(ulna_log.wrench[:, :3] + 1.0, residual=np.ones((len(ulna_log.t), 7)),
                       residual_arrows=True)
    short = synthetic_log(ulna7, duration=1.0, dt=0.01)
    view.show_log(short, trail=False)      # used to keep drawing the old run's arrows
    view.animate()
    paths = {c["path"] for c in _decoded(view)}
    assert view.estimate is None and view.force_error() is None
    assert not any(p.startswith(("/meshcat/forces/estimate", "/meshcat/residual",
                                 "/meshcat/trail")) for p in paths)
    assert "/meshcat/forces/true/shaft" in paths


def test_view_reads_the_csv_estimates_and_logs_the_cli_writes(ulna7, ulna_log, tmp_path):
    # an observe-format CSV written here by hand: the force the view draws is the file's
    from forceobs.io.series import write_csv_settings

    t2 = ulna_log.t[::2]
    force = np.column_stack([t2, 2 * t2, np.ones_like(t2)])
    with open(tmp_path / "est.csv", "w") as fh:
        write_csv_settings(fh, {"frame": "tool", "reference": "local_world_aligned"})
        fh.write("t," + ",".join(f"residual_{n}" for n in ulna7.dof_names)
                 + ",force_fx,force_fy,force_fz,condition\n")
        np.savetxt(fh, np.column_stack([t2, np.zeros((len(t2), 7)), force, np.ones(len(t2))]),
                   delimiter=",")
    view = View(ulna7)
    view.show_log(ulna_log)
    view.show_estimate(tmp_path / "est.csv")
    np.testing.assert_allclose(view._est_force[:-1, 1], 2 * np.minimum(ulna_log.t[:-1], t2[-1]))
    # the CLI's own CSVs: a CSV run keeps its table, and observe's CSV is drawn
    ulna_log.save(tmp_path / "run.csv")
    view = View(ulna7)
    view.show_log(forceobs.load_log(tmp_path / "run.csv"))
    assert any(c["path"] == "/meshcat/table" for c in _decoded(view))
    assert main(["observe", str(tmp_path / "run.csv"), "--robot", "ulna7",
                 "--out", str(tmp_path / "obs.csv")]) == 0
    assert main(["view", str(tmp_path / "run.csv"), "--estimate", str(tmp_path / "obs.csv"),
                 "--html", str(tmp_path / "v.html")]) == 0


def _listening_ports(pid):
    """TCP ports process ``pid`` listens on (its socket inodes matched in /proc/net/tcp)."""
    import os

    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    ports = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(name) as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:
                    ports.add(int(cols[1].rsplit(":", 1)[1], 16))
    return ports


def _listening(port):
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(name) as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port:
                    return True
    return False


def _gone(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.startswith("State:") and "Z" in line.split()[1] for line in fh)
    except FileNotFoundError:
        return True


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGKILL"])
def test_view_killed_by_a_signal_stops_its_meshcat_server(ulna_log, tmp_path, sig):
    import signal
    import time

    ulna_log.save(tmp_path / "run.npz")
    proc = subprocess.Popen([sys.executable, "-m", "forceobs", "view", str(tmp_path / "run.npz"),
                             "--no-play"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline()                     # "open http://127.0.0.1:P/static/"
        assert line.startswith("open http://127.0.0.1:"), proc.stderr.read()
        with open(f"/proc/{proc.pid}/task/{proc.pid}/children") as fh:
            (child,) = [int(x) for x in fh.read().split()]
        ports = _listening_ports(child)
        assert len(ports) == 2                            # web and ZMQ
        proc.send_signal(getattr(signal, sig))
        rc = proc.wait(timeout=20)
        if sig != "SIGKILL":
            assert rc == 128 + getattr(signal, sig)
            assert f"stopped ({sig})" in proc.stderr.read()
        deadline = time.monotonic() + 10                  # SIGKILL: the child notices in 0.5 s
        while time.monotonic() < deadline and not (_gone(child) and
                                                   not any(map(_listening, ports))):
            time.sleep(0.1)
        assert _gone(child) and not any(map(_listening, ports))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_an_estimate_of_another_run_is_refused(ulna7, ulna_log, tmp_path):
    """Times that do not cover the log (another run, or a part of this one) are an error, not a
    drawing with its ends held (which gave an 'RMS force error' for an unrelated estimate)."""
    from forceobs.viz import ViewerError

    view = View(ulna7)
    view.show_log(ulna_log)
    n = len(ulna_log.t)
    for t in (ulna_log.t + 100.0, ulna_log.t[: n // 3]):
        est = {"t": t, "force": np.zeros((len(t), 3))}
        np.savez(tmp_path / "e.npz", t=t, force=est["force"], residual=np.zeros((len(t), 7)),
                 condition=np.ones(len(t)), settings='{"frame": "tool"}')
        with pytest.raises(ViewerError, match="give the estimate of this log"):
            view.show_estimate(tmp_path / "e.npz")


def test_a_robot_without_meshes_is_drawn_along_its_chain(ur10e_data, recwarn):
    """The shipped UR10e has no meshes: each moving link becomes a capsule from its joint to
    the next joint, whose length is that joint's offset in the URDF (read here as XML)."""
    import xml.etree.ElementTree as ET

    from forceobs.viz.shapes import stand_in_visuals

    robot = forceobs.load_robot("ur10e")
    empty = pin.GeometryModel()
    objects, links = stand_in_visuals(robot.model, empty)
    moving = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
              "wrist_2_link", "wrist_3_link"]
    assert links == moving
    root = ET.parse(ur10e_data / "ur10e.urdf").getroot()
    offset = {j.find("parent").get("link"): np.array(j.find("origin").get("xyz").split(), float)
              for j in root.iter("joint") if j.get("type") == "revolute"}
    caps = {robot.model.names[o.parentJoint]: o for o in objects}
    for joint, link in (("shoulder_lift_joint", "upper_arm_link"),
                        ("elbow_joint", "forearm_link")):
        length = 2.0 * caps[joint].geometry.halfLength
        assert length == pytest.approx(np.linalg.norm(offset[link]), abs=1e-9)
        # centred half-way along the offset, in the joint frame
        centre = caps[joint].placement.translation
        end = robot.model.jointPlacements[robot.model.getJointId(joint) + 1].translation
        np.testing.assert_allclose(centre, 0.5 * end, atol=1e-12)
    # the view draws them and says so; a robot with its meshes gets none
    view = View(robot)
    paths = {c["path"] for c in _decoded(view) if c["type"] == "set_object"}
    assert sum("stand_in_" in p for p in paths) == len(objects)
    assert any("drawn as grey capsules" in str(w.message) and "upper_arm_link" in str(w.message)
               for w in recwarn)
    panda = forceobs.load_robot("panda")
    assert stand_in_visuals(panda.model, panda.visual_model())[1] == []
def test_a_log_given_as_the_estimate_is_refused(ulna_log, tmp_path, capsys):
    """A simulated log's 'wrench' is the true force: drawn as the estimate it showed a perfect
    estimator (issue 22). Refused, as .npz and .csv, in one line."""
    ulna_log.save(tmp_path / "run.npz")
    ulna_log.save(tmp_path / "run.csv")
    for name in ("run.npz", "run.csv"):
        assert main(["view", str(tmp_path / "run.npz"), "--estimate", str(tmp_path / name),
                     "--html", str(tmp_path / "v.html")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0] and "is a joint log" in err[0]
        assert "forceobs observe" in err[0]
    assert not (tmp_path / "v.html").exists()
