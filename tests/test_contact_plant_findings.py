"""What the independent MuJoCo plant found (issue 24): a force uncertainty per sample, the
candidate surface at other postures, the stiction band of a smoothed friction law."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from forceobs.cli import main
from forceobs.observers.contact.localize import localize_contact
from forceobs.observers.contact.surface import surface_from_robot
from forceobs.sim.pushes import Push, push_truth, simulate_pushes


def _point_jacobian_fd(robot, q, frame, p_local, eps=1e-6):
    """d(world point)/dq (3, nv) of a point fixed in a frame, by central differences of the
    frame's placement (no Jacobian code of the estimator)."""
    model = robot.model
    data = model.createData()
    J = np.zeros((3, model.nv))
    for j in range(model.nv):
        dq = np.zeros(model.nv)
        dq[j] = eps
        x = []
        for s in (1.0, -1.0):
            pin.framesForwardKinematics(model, data, pin.integrate(model, q, s * dq))
            x.append(data.oMf[frame].act(p_local))
        J[:, j] = (x[0] - x[1]) / (2 * eps)
    return J


def test_localize_states_a_force_uncertainty_per_sample(tmp_path, ulna7, ulna7_push):
    """Every estimate has a force uncertainty (N): at least the 95 % radius of the noise
    through the true point's Jacobian (derived here by finite differences), and the true
    force lies within it on the hold."""
    push, log = ulna7_push
    sigma = 0.2
    res = localize_contact(ulna7, log, gain=200.0, detection="constant", threshold=1.0,
                           noise_std=sigma, seed=1)
    truth = push_truth(ulna7, log)
    fu = res.force_uncertainty
    assert fu is not None and fu.shape == (len(log),)
    assert np.isfinite(fu[res.detected]).all() and np.isnan(fu[~res.detected]).all()
    hold = np.flatnonzero((log.t > 0.25) & (log.t < 0.45))
    frame = ulna7.model.getFrameId("link6")
    for k in hold[::40]:
        J = _point_jacobian_fd(ulna7, log.q[k], frame, np.asarray(push.point))
        cov = np.linalg.inv(J @ J.T / sigma ** 2)
        r95 = 2.7955 * np.sqrt(np.linalg.eigvalsh(cov)[-1])     # sqrt(chi^2_3(0.95))
        assert fu[k] >= 0.9 * r95
        assert fu[k] < 10 * r95 + 5.0
    err = np.linalg.norm(res.force[hold] - truth.force[hold, 0], axis=1)
    assert np.mean(err <= fu[hold]) >= 0.9
    # the CLI writes it (npz and csv)
    run = tmp_path / "push.npz"
    log.save(run)
    out = tmp_path / "loc.npz"
    assert main(["localize", str(run), "--robot", "ulna7", "--links", "link5,link6",
                 "--detection", "constant", "--threshold", "1.0", "--noise-std", "0.2",
                 "--out", str(out)]) == 0
    with np.load(out, allow_pickle=False) as z:
        assert z["force_uncertainty"].shape == (len(log),)
        assert np.isfinite(z["force_uncertainty"][z["detected"]]).all()
    csv = tmp_path / "loc.csv"
    assert main(["localize", str(run), "--robot", "ulna7", "--links", "link6",
                 "--detection", "constant", "--threshold", "1.0", "--out", str(csv)]) == 0
    header = csv.read_text().splitlines()[1].split(",")
    assert "force_uncertainty" in header and header.index("force_uncertainty") == \
        header.index("cost") + 1


def _hull_in_joint_frame(obj):
    """A collision mesh's vertices in its joint's frame and scipy's convex hull of them."""
    V = np.array(obj.geometry.vertices(), float)
    V = V @ obj.placement.rotation.T + obj.placement.translation
    return V, ConvexHull(V)


def _depth(hull, x):
    """Depth in m of points ``x`` inside a convex hull (negative: outside), by its facets."""
    return -np.max(x @ hull.equations[:, :3].T + hull.equations[:, 3], axis=1)


def test_a_point_inside_the_neighbour_at_one_posture_is_a_candidate_at_others(panda):
    """A point of panda_link6's shell lies 10 mm and more inside link5's at the neutral posture
    and in the open at another angle of joint 6 (both by scipy's hulls of the meshes): the
    candidate surface holds a point within 5 mm of it (nothing outside link5 at the neutral
    posture lies closer than its depth there)."""
    model = panda.model
    geom = panda.collision_model()
    objs = {o.name: o for o in geom.geometryObjects}
    o6, o5, o7 = objs["panda_link6_0"], objs["panda_link5_0"], objs["panda_link7_0"]
    V6, h6 = _hull_in_joint_frame(o6)
    _, h5 = _hull_in_joint_frame(o5)
    _, h7 = _hull_in_joint_frame(o7)
    # points on link6's hull: uniform on its facets
    rng = np.random.default_rng(0)
    tri = V6[h6.simplices][rng.integers(len(h6.simplices), size=20000)]
    u = rng.random((20000, 2))
    u[u.sum(axis=1) > 1] = 1 - u[u.sum(axis=1) > 1]
    cand = tri[:, 0] + u[:, :1] * (tri[:, 1] - tri[:, 0]) + u[:, 1:] * (tri[:, 2] - tri[:, 0])
    j5, j6, j7 = (model.getJointId(f"panda_joint{i}") for i in (5, 6, 7))
    data = model.createData()

    def in_frame(q, j_to, x):
        pin.forwardKinematics(model, data, q)
        M = data.oMi[j_to].actInv(data.oMi[j6])
        return x @ M.rotation.T + M.translation

    q0 = panda.neutral()
    deep = _depth(h5, in_frame(q0, j5, cand)) > 0.010
    iq = model.joints[j6].idx_q
    found = None
    for a in np.linspace(model.lowerPositionLimit[iq], model.upperPositionLimit[iq], 40):
        q = q0.copy()
        q[iq] = a
        free = deep & (_depth(h5, in_frame(q, j5, cand)) < -0.005) \
            & (_depth(h7, in_frame(q, j7, cand)) < -0.005)
        if free.any():
            found = cand[np.flatnonzero(free)[np.argmax(_depth(h5, in_frame(q0, j5,
                                                                      cand[free])))]]
            break
    assert found is not None, "no such point on this model: the test needs another"
    surf = surface_from_robot(panda, ["panda_link6"])
    pts = surf.points[surf.link == surf.link_index("panda_link6")]
    assert np.min(np.linalg.norm(pts - found, axis=1)) < 0.005


def test_the_stiction_band_covers_a_smoothed_sign_just_above_still_velocity():
    """ulna7's model smooths the sign, 3 tanh(v / 0.01); a slipping joint feels the full 3 N m.
    At 0.012 rad/s (above still_velocity) the band holds the gap, 3 (1 - tanh(1.2)) = 0.499 N m;
    on an exact sign it adds nothing."""
    from forceobs.friction.law import CoulombViscous
    from forceobs.observers.contact.detect import FrictionBands, Uncertainty

    v = np.array([[0.012, 0.5, 0.0]])
    smooth = CoulombViscous(["a", "b", "c"], np.full(3, 3.0), np.full(3, 3.0),
                            velocity_scale=0.01)
    sliding, stuck = FrictionBands.resolve(smooth, 3, Uncertainty()).errors(v)
    np.testing.assert_allclose(stuck[0, 0], 0.4990, atol=2e-4)
    assert stuck[0, 1] < 1e-6                            # saturated: 3 (1 - tanh(50))
    assert stuck[0, 2] == pytest.approx(3.3)             # at rest: +-(Fc + dFc)
    exact = CoulombViscous(["a", "b", "c"], np.full(3, 3.0), np.full(3, 3.0))
    _, stuck = FrictionBands.resolve(exact, 3, Uncertainty()).errors(v)
    assert stuck[0, 0] == 0.0 and stuck[0, 1] == 0.0


def test_no_false_alarm_on_the_mujoco_plant_where_joints_slow_down(tmp_path):
    """A contact-free run of the independent MuJoCo plant (plain Coulomb friction) whose
    joints pass slowly through their turning points: `forceobs detect` with its defaults
    raises no alarm (it raised five in these 3 s when the band ignored the smoothed sign)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("trimesh")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from plant.model import build_plant
    from plant.run import Sensors, random_motion, settings_of, simulate

    plant = build_plant("ulna7")
    rng = np.random.default_rng(5000)            # the benchmark's second contact-free log
    motion = random_motion(plant, rng)
    run = simulate(plant, motion, [], duration=3.0, rate=1000.0, sensors=Sensors(), rng=rng)
    assert not run.tau_ext.any()
    log = tmp_path / "free.npz"
    run.write(log, plant, settings_of(plant, motion, Sensors(), 5000))
    out = tmp_path / "det.npz"
    assert main(["detect", str(log), "--robot", "ulna7", "--out", str(out)]) == 0
    with np.load(out, allow_pickle=False) as z:
        assert not z["detected"].any()


def test_the_point_uncertainty_is_a_95_percent_region(ulna7, ulna7_push):
    """The stated point uncertainty is the radius of the point's 95 % region: on pushes where
    the plant is the model (noise only) it holds the true point on at least 90 % of the hold's
    samples (a spread of one standard deviation would not)."""
    push5 = Push("link5", [0.0379, 0.0028, 0.174], [-36.3, 2.88, 3.74], start=0.1,
                 duration=0.45, rise=0.05)
    q5 = np.array([0.2307, -0.7691, 1.4573, 0.4698, 0.6908, -0.613, -0.5085])
    motion5 = {"amplitude": np.array([0.2, 0.23, 0.17, 0.15, 0.15, 0.12, 0.23]),
               "frequency": np.array([0.51, 0.48, 0.46, 0.37, 0.54, 0.39, 0.4]),
               "phase": np.array([5.89, 1.07, 2.33, 2.66, 5.58, 2.51, 3.15])}
    logs = [ulna7_push[1],
            simulate_pushes(ulna7, [push5], q0=q5, duration=0.65, noise="encoder", seed=1012,
                            **motion5)]
    from forceobs.observers.contact.detect import Uncertainty

    exact = Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0, armature=0.0)   # the plant's
    inside = []
    for log in logs:
        res = localize_contact(ulna7, log, gain=200.0, detection="constant", threshold=1.0, seed=1,
                               uncertainty=exact)
        truth = push_truth(ulna7, log)
        hold = (log.t > 0.25) & (log.t < 0.45)
        err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
        inside.append(err <= res.uncertainty[hold])
    assert np.mean(np.concatenate(inside)) >= 0.9
