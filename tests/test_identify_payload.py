"""``identify --payload``: a known load at the tool frame of ulna7, from a moving run and from
held poses.

Plants written here: the moving run is the RK4 simulation of ulna7 whose tool body carries the
load (added to the Pinocchio model in the test with ``pin.Inertia``); the held poses are
``g(q)`` of that loaded model plus noise. Targets (issue 27): mass within 3 %, COM within 1 cm.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from groundtruth import ULNA7_HZ, ULNA7_POSTURE, sum_of_sines

import forceobs
from forceobs.cli import main
from forceobs.identification.payload import payload_regressor

MASS = 1.6
COM = np.array([0.03, -0.02, 0.07])
# about the COM, frame axes: a 10 x 6 x 14 cm box of MASS
BOX = np.array([0.06, 0.10, 0.14])
I_COM = MASS / 12 * np.diag([BOX[1] ** 2 + BOX[2] ** 2, BOX[0] ** 2 + BOX[2] ** 2,
                             BOX[0] ** 2 + BOX[1] ** 2])


def loaded_robot():
    """ulna7 with the load at its tool frame (built here, not through a description)."""
    robot = forceobs.load_robot("ulna7")
    f = robot.model.frames[robot.frame_id(robot.tool_frame)]
    load = pin.Inertia(MASS, COM, I_COM)
    robot.model.inertias[f.parentJoint] = robot.model.inertias[f.parentJoint] + \
        f.placement.act(load)
    robot.data = robot.model.createData()
    return robot


def multisine(seconds: float):
    return sum_of_sines(seconds, ULNA7_HZ[:, :2], np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.9, 1.2]),
                        ULNA7_POSTURE)


def test_payload_regressor_is_the_torque_of_the_load():
    """Against RNEA of the loaded model minus the bare one (ground truth by Pinocchio)."""
    bare, loaded = forceobs.load_robot("ulna7"), loaded_robot()
    rng = np.random.default_rng(1)
    q, v, a = rng.uniform(-1, 1, (3, 5, 7))
    Y = payload_regressor(bare, bare.tool_frame, q, v, a)
    phi = pin.Inertia(MASS, COM, I_COM).toDynamicParameters()
    for i in range(5):
        d = pin.rnea(loaded.model, loaded.data, q[i], v[i], a[i]) - \
            pin.rnea(bare.model, bare.data, q[i], v[i], a[i])
        np.testing.assert_allclose(Y[i] @ phi, d, atol=1e-9)


def read_payload(path):
    import tomllib

    return tomllib.loads(path.read_text())["payload"]


def test_payload_from_a_moving_run(tmp_path, capsys):
    from forceobs.sim import simulate_reference

    log = simulate_reference(loaded_robot(), *multisine(4.0), dt=1e-3, integrator="rk4",
                             friction="ulna7")
    log.save(tmp_path / "run.npz")
    out = tmp_path / "loaded.toml"
    assert main(["identify", str(tmp_path / "run.npz"), "--robot", "ulna7", "--payload",
                 "--out", str(out)]) == 0
    table = capsys.readouterr().out
    p = read_payload(out)
    assert p["frame"] == "tool"
    assert abs(p["mass"] / MASS - 1) < 0.03
    assert np.linalg.norm(np.array(p["com"]) - COM) < 0.01
    assert "CI" in table and "extends = \"ulna7\"" in out.read_text()
    # the written description is the loaded robot: its torques are the plant's
    robot, truth = forceobs.load_robot(out), loaded_robot()
    rng = np.random.default_rng(2)
    err = []
    for q, v, a in rng.uniform(-1, 1, (50, 3, 7)):
        err.append(pin.rnea(robot.model, robot.data, q, v, a)
                   - pin.rnea(truth.model, truth.data, q, v, a))
    assert np.sqrt(np.mean(np.square(err))) < 0.05        # the load's own torque: several N m


POSES = np.array([[0.0, 0.6, 0.0, 1.2, 0.0, 0.5, 0.0],
                  [0.3, 0.4, 0.5, 1.0, 1.2, -0.6, 0.4],
                  [-0.4, 0.8, -0.3, 1.5, -1.0, 0.9, -0.8],
                  [0.2, 0.2, 1.0, 0.6, 0.4, 1.3, 1.5]])


def held_poses(poses, noise=0.02, seconds=1.0, seed=0):
    """Each pose held ``seconds`` (1 kHz), torque = g(q) of the loaded arm + white noise."""
    truth = loaded_robot()
    rng = np.random.default_rng(seed)
    n = int(seconds * 1000)
    q = np.repeat(poses, n, axis=0)
    tau = np.repeat(np.array([pin.computeGeneralizedGravity(truth.model, truth.data, p)
                              for p in poses]), n, axis=0)
    tau = tau + noise * rng.standard_normal(tau.shape)
    t = np.arange(len(q)) * 1e-3
    return forceobs.JointLog(t, q, np.zeros_like(q), tau)


@pytest.mark.parametrize("count", [3, 4])
def test_payload_from_held_poses(tmp_path, capsys, count):
    held_poses(POSES[:count]).save(tmp_path / "poses.npz")
    out = tmp_path / "p.toml"
    assert main(["identify", str(tmp_path / "poses.npz"), "--robot", "ulna7", "--payload",
                 "--out", str(out)]) == 0
    table = capsys.readouterr().out
    p = read_payload(out)
    assert abs(p["mass"] / MASS - 1) < 0.03
    assert np.linalg.norm(np.array(p["com"]) - COM) < 0.01
    assert p["inertia"] == [0.0] * 6 and "not excited" in table
    assert f"{count} held pose(s)" in table


def test_one_pose_cannot_tell_the_com_and_says_what_to_do(tmp_path, capsys):
    held_poses(POSES[:1], seconds=2.0).save(tmp_path / "one.npz")
    out = tmp_path / "p.toml"
    assert main(["identify", str(tmp_path / "one.npz"), "--robot", "ulna7", "--payload",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "at least two poses" in err and "Traceback" not in err
    assert not out.exists()


def test_payload_description_keeps_the_command_lines_rotor_inertias(tmp_path, capsys):
    """The model the load was fitted on is the one written: ``--armature`` goes into the file."""
    held_poses(POSES[:3]).save(tmp_path / "poses.npz")
    out = tmp_path / "p.toml"
    assert main(["identify", str(tmp_path / "poses.npz"), "--robot", "ulna7", "--armature",
                 "joint1=0.7", "--payload", "--out", str(out)]) == 0
    robot = forceobs.load_robot(out)
    assert robot.model.armature[0] == pytest.approx(0.7)
    assert robot.model.armature[1] == pytest.approx(0.4)          # ulna7's own


def test_payload_out_must_be_a_description(tmp_path, capsys):
    held_poses(POSES[:3]).save(tmp_path / "poses.npz")
    assert main(["identify", str(tmp_path / "poses.npz"), "--robot", "ulna7", "--payload",
                 "--out", str(tmp_path / "p.json")]) == 2
    assert ".toml" in capsys.readouterr().err and not (tmp_path / "p.json").exists()


def test_payload_while_moving_does_not_take_the_friction_the_model_misses(tmp_path, capsys):
    """The model's friction is missing altogether (a description extending ulna7 with friction
    "none"; the plant has Fc = Fv = 3): the per-joint friction correction keeps the load right."""
    from forceobs.sim import simulate_reference

    simulate_reference(loaded_robot(), *multisine(4.0), dt=1e-3, integrator="rk4",
                       friction="ulna7").save(tmp_path / "run.npz")
    (tmp_path / "nofriction.toml").write_text('extends = "ulna7"\nfriction = "none"\n')
    out = tmp_path / "p.toml"
    assert main(["identify", str(tmp_path / "run.npz"), "--robot",
                 str(tmp_path / "nofriction.toml"), "--payload", "--out", str(out)]) == 0
    p = read_payload(out)
    assert abs(p["mass"] / MASS - 1) < 0.03
    assert np.linalg.norm(np.array(p["com"]) - COM) < 0.01
