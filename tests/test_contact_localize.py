"""Contact localization (observers/contact): surface sampling, the cone least squares, the
particle filter against simulated pushes, ambiguity along a line of action, the CLI."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from groundtruth import ULNA7_MOTION as MOTION
from groundtruth import ULNA7_Q0 as Q0
from scipy.optimize import nnls

import forceobs
from forceobs.cli import main
from forceobs.errors import InvalidParameter
from forceobs.observers.contact.core import cone_generators
from forceobs.observers.contact.localize import (
    ContactLocalizer,
    cone_lsq,
    filter_log,
    finish_localization,
    localize_contact,
    settle_events,
)
from forceobs.observers.contact.surface import surface_from_robot
from forceobs.sim.pushes import Push, push_truth, simulate_pushes


# ---------------------------------------------------------------------- surface
def test_cylinder_surface_points_and_normals(ulna7):
    # ulna7 link5: cylinder r = 0.038 m, length 0.28 m, centred at z = 0.14 (URDF)
    s = surface_from_robot(ulna7, ["link5"], spacing=0.004, seed=1)
    p = s.in_link_frame(ulna7.model, np.arange(len(s)))
    rho = np.hypot(p[:, 0], p[:, 1])
    side = np.abs(rho - 0.038) < 1e-9
    cap = (np.abs(p[:, 2]) < 1e-9) | (np.abs(p[:, 2] - 0.28) < 1e-9)
    assert np.all(side | cap)
    # link4 (r = 0.042 m, z in [0, 0.08] about the same origin) hides the side below z = 0.08
    assert not np.any(side & (p[:, 2] > 1e-4) & (p[:, 2] < 0.08 - 1e-4))
    assert np.any(side & (p[:, 2] > 0.08)) and np.any(cap)
    # the bottom cap faces link3's top (link4's joint, same plane): covered, dropped
    assert not np.any(cap & (p[:, 2] < 0.14))
    # one point per spacing^2 of the kept area (side above 0.08 m and the top cap)
    area = 2 * np.pi * 0.038 * 0.20 + np.pi * 0.038 ** 2
    assert len(s) == pytest.approx(area / 0.004 ** 2, rel=0.15)
    n = s.normals
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    radial = np.column_stack([p[side, 0], p[side, 1], 0 * rho[side]]) / 0.038
    np.testing.assert_allclose(n[side], radial, atol=1e-9)


def test_mesh_surface_points_lie_on_the_convex_hull(panda):
    from scipy.spatial import ConvexHull

    geom = panda.collision_model()
    obj = next(o for o in geom.geometryObjects if o.name.startswith("panda_link4"))
    V = np.array(obj.geometry.vertices())
    s = surface_from_robot(panda, ["panda_link4"], spacing=0.01)
    x = (s.points - obj.placement.translation) @ obj.placement.rotation
    hull = ConvexHull(V)
    dist = x @ hull.equations[:, :3].T + hull.equations[:, 3]     # <= 0 inside
    # the URDF meshes are convex to 0.2 mm: every point lies on the hull within 0.5 mm
    assert np.all(np.abs(dist.max(axis=1)) < 5e-4)
    # normals point outwards: a small step along them leaves the hull
    out = x + 2e-3 * (s.normals @ obj.placement.rotation)
    assert np.all((out @ hull.equations[:, :3].T + hull.equations[:, 3]).max(axis=1) > 0)


def test_surface_errors_name_the_value(ulna7):
    # ulna7's link7 turns inside link6's shell: nothing can touch it
    assert "link7" not in surface_from_robot(ulna7).names
    with pytest.raises(InvalidParameter, match="link7"):
        surface_from_robot(ulna7, ["link6", "link7"])
    with pytest.raises(InvalidParameter, match="link9"):
        surface_from_robot(ulna7, ["link9"])
    with pytest.raises(InvalidParameter, match="spacing"):
        surface_from_robot(ulna7, spacing=-1.0)


# ---------------------------------------------------------------------- cone least squares
@pytest.mark.parametrize("jacobian", ["scaled", "rank two"])
def test_cone_lsq_equals_nnls_on_the_same_cone(rng, jacobian):
    """Random pushes' Jacobians, some ill-conditioned (columns scaled), or of rank two and
    nearly two (a link moved by two joints, a point near an axis): the cost equals nnls's on
    the same cone and the force gives nnls's torques. (Directions whose curvature is under
    1e-11 of the largest count as none: there nnls buys a rounding-sized gain with a force of
    millions of newtons.)"""
    P, nv = 200, 7
    if jacobian == "scaled":
        A = rng.normal(size=(P, nv, 3)) * rng.random((P, 1, 3))  # J_p^T, some ill-conditioned
    else:
        A = rng.normal(size=(P, nv, 2)) @ rng.normal(size=(P, 2, 3))          # rank 2
        A[: P // 2] += 1e-3 * rng.normal(size=(P // 2, nv, 3))                # nearly
    r = rng.normal(size=(P, nv)) * 3
    n = rng.normal(size=(P, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    D = cone_generators(n, 0.4, 6)
    H = np.einsum("pni,pnj->pij", A, A)
    b = np.einsum("pni,pn->pi", A, r)
    f, cost = cone_lsq(H, b, np.sum(r * r, axis=1), D)
    for p in range(P):
        lam, res = nnls(A[p] @ D[p].T, r[p])
        assert cost[p] == pytest.approx(res ** 2, rel=1e-7, abs=1e-7)
        np.testing.assert_allclose(A[p] @ f[p], A[p] @ (D[p].T @ lam), atol=1e-6)
    # the force stays in the cone: its angle to the inward normal is at most atan(mu)
    fn = np.linalg.norm(f, axis=1)
    ok = fn > 1e-9
    cosang = -np.sum(f[ok] * n[ok], axis=1) / fn[ok]
    assert np.all(cosang >= math.cos(math.atan(0.4)) - 1e-9)


# ---------------------------------------------------------------------- the filter
def test_a_push_at_a_known_point_is_found(ulna7, ulna7_push):
    push, log = ulna7_push
    res = localize_contact(ulna7, log, gain=200.0, detection="constant", threshold=1.0,
                           noise_std=0.2, seed=1)
    truth = push_truth(ulna7, log)
    t = log.t
    hold = (t > 0.25) & (t < 0.45)
    assert res.detected[hold].all()
    assert not res.detected[t < 0.09].any() and not res.detected[t > 0.55].any()
    assert set(np.array(res.link_names())[hold]) == {"link6"}
    err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
    assert np.median(err) < 0.01
    fe = np.linalg.norm(res.force[hold], axis=1) / np.linalg.norm(truth.force[hold, 0], axis=1)
    assert abs(np.median(fe) - 1) < 0.05
    # the point in the link frame is the one pushed (to the surface sampling)
    assert np.linalg.norm(np.median(res.point_link[hold], axis=0) - push.point) < 0.01
    # the stated uncertainty is the 95 % region under the default model-error bands (10 %
    # friction...), within the ambiguity radius
    assert np.median(res.uncertainty[hold]) < 0.02 and not res.ambiguous[hold].mean() > 0.5


def test_the_stages_settle_only_the_events_asked_for(ulna7, ulna7_push):
    """localize_contact's stages: an event outside the ranges given keeps the filter's answer
    (nothing settled, no event report); one inside is settled, at the pushed point."""
    push, log = ulna7_push
    run = filter_log(ulna7, log, gain=200.0, detection="constant", threshold=1.0,
                     noise_std=0.2, seed=1)
    (a, b, *_), = [e for e in run.events if e[1] - e[0] > 50]       # the push: 0.1-0.5 s
    assert 0.09 < log.t[a] < 0.15 and 0.45 < log.t[b - 1] < 0.56
    before = run.out.point_world[a:b].copy()
    settle_events(run, [(0, a)], force_smoothing=0.0)
    assert np.array_equal(run.out.point_world[a:b], before, equal_nan=True)
    settle_events(run, [(a, b)], force_smoothing=0.0)
    res = finish_localization(run)
    (ev,) = res.settings["events"]
    assert ev["link"] == "link6" and ev["start"] == log.t[a] and res.settings["refine_events"]
    truth = push_truth(ulna7, log)
    hold = (log.t > 0.25) & (log.t < 0.45)
    err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
    assert np.median(err) < 0.01
    fe = np.linalg.norm(res.force[hold], axis=1) / np.linalg.norm(truth.force[hold, 0], axis=1)
    assert abs(np.median(fe) - 1) < 0.05
    with pytest.raises(InvalidParameter, match="force_smoothing"):
        settle_events(run, force_smoothing=-1.0)


def test_streaming_update_finds_the_same_contact(ulna7, ulna7_push):
    push, log = ulna7_push
    loc = ContactLocalizer(ulna7, gain=200.0, threshold=1.0, noise_std=0.2, seed=2)
    truth = push_truth(ulna7, log)
    errs = []
    for k in range(len(log.t)):
        e = loc.update(log.t[k], log.q[k], log.v[k], log.tau[k])
        if 0.25 < log.t[k] < 0.45:
            assert e.detected and e.link_name == "link6"
            errs.append(np.linalg.norm(e.point_world - truth.point[k, 0]))
            assert loc.particle_positions.shape == (loc.n_particles, 3)
    assert np.median(errs) < 0.01
    assert not e.detected and len(loc.particle_positions) == 0      # the push has ended


def test_a_link_near_the_base_is_reported_ambiguous(ulna7):
    # link3 moves with joints 1-3: three residual equations cannot fix a 3-D force and a point
    push = Push("link3", [0.045, 0.0, 0.2], [-40.0, 8.0, 0.0], start=0.05, duration=0.25)
    log = simulate_pushes(ulna7, [push], q0=Q0, duration=0.35, noise="encoder", seed=4,
                          **MOTION)
    res = localize_contact(ulna7, log, gain=200.0, detection="constant", threshold=1.0,
                           noise_std=0.2, seed=1)
    hold = (log.t > 0.12) & (log.t < 0.25)
    assert res.detected[hold].all() and res.ambiguous[hold].mean() > 0.9
    assert np.median(res.uncertainty[hold]) > 0.02


def test_a_force_through_a_line_of_surface_points_is_ambiguous(tmp_path):
    """A plate beside link5: a push on it along -x has the same line of action as a push on the
    link's cylinder behind it (same link, same torques): both are reported, not one guessed."""
    from forceobs.model.sources import shipped_robots_dir

    text = (shipped_robots_dir() / "ulna7" / "ulna7.urdf").read_text()
    plate = ('<collision><origin xyz="0.12 0 0.14" rpy="0 0 0"/>'
             '<geometry><box size="0.02 0.08 0.08"/></geometry></collision>')
    pat = re.compile(r'(<link name="link5">.*?)(</link>)', re.S)
    text = pat.sub(lambda m: m.group(1) + plate + m.group(2), text, count=1)
    urdf = tmp_path / "ulna7_plate.urdf"
    urdf.write_text(text)
    robot = forceobs.load_robot(urdf)
    push = Push("link5", [0.13, 0.0, 0.14], [-25.0, 0.0, 0.0], start=0.05, duration=0.3)
    log = simulate_pushes(robot, [push], q0=Q0, duration=0.4, friction=None, **MOTION)
    loc = ContactLocalizer(robot, ["link4", "link5", "link6"], gain=200.0, friction=None,
                           threshold=1.0, noise_std=0.05, seed=0)
    truth = push_truth(robot, log)
    hits = 0
    for k in range(len(log.t)):
        e = loc.update(log.t[k], log.q[k], log.v[k], log.tau[k])
        if 0.15 < log.t[k] < 0.3:
            assert e.detected and e.ambiguous
            # the two candidates: the plate's face and the cylinder at x = 0.038 behind it
            pts = np.vstack([e.point_world[None], e.alternatives])
            fid = robot.frame_id("link5")
            oMf = robot.dynamics.frame_placement(log.q[k], fid)
            local = (pts - oMf.translation) @ oMf.rotation
            near_plate = np.linalg.norm(local - [0.13, 0, 0.14], axis=1).min()
            near_cyl = np.linalg.norm(local - [0.038, 0, 0.14], axis=1).min()
            hits += near_plate < 0.015 and near_cyl < 0.015
            # the force is the same for both: the push (to the surface sampling off the line)
            assert np.linalg.norm(e.force - truth.force[k, 0]) < 0.08 * 25
    assert hits >= 100
    # the batch says so too, with the reason: the plate and the cylinder on one line of action
    from forceobs.observers.contact.detect import Uncertainty

    res = localize_contact(robot, log, ["link4", "link5", "link6"], gain=200.0, friction=None,
                           detection="constant", threshold=1.0, noise_std=0.05, seed=0,
                           uncertainty=Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0,
                                                   armature=0.0))
    hold = (log.t > 0.15) & (log.t < 0.3)
    assert res.ambiguous[hold].all()
    (ev,) = [e for e in res.settings["events"] if e["start"] < 0.2 < e["end"]]
    assert ev["line_of_action"] >= 1 or ev["far_consistent"] >= 1


def test_localizer_options_are_checked(ulna7, ulna7_push):
    _, log = ulna7_push
    with pytest.raises(InvalidParameter, match="detection"):
        localize_contact(ulna7, log, detection="sometimes")
    with pytest.raises(InvalidParameter, match="force_smoothing"):
        localize_contact(ulna7, log, force_smoothing=-1.0)
    with pytest.raises(InvalidParameter, match="residual"):
        localize_contact(ulna7, log, residual=np.zeros((3, 7)), detection="constant")
    with pytest.raises(InvalidParameter, match="mu"):
        ContactLocalizer(ulna7, ["link6"], mu=0.0)
    with pytest.raises(InvalidParameter, match="n_particles"):
        ContactLocalizer(ulna7, ["link6"], n_particles=2)
    with pytest.raises(InvalidParameter, match="threshold"):
        ContactLocalizer(ulna7, ["link6"], threshold=[1.0, 2.0])


# ---------------------------------------------------------------------- CLI
def test_cli_localize_writes_per_sample_results(tmp_path, ulna7, ulna7_push, capsys):
    _, log = ulna7_push
    run = tmp_path / "push.npz"
    log.save(run)
    out = tmp_path / "loc.npz"
    assert main(["localize", str(run), "--robot", "ulna7", "--links", "link4,link5,link6",
                 "--detection", "constant", "--threshold", "1.0", "--noise-std", "0.2",
                 "--out", str(out)]) == 0
    assert "link6" in capsys.readouterr().err
    with np.load(out, allow_pickle=False) as z:
        assert list(z["links"]) == ["link4", "link5", "link6"]
        for key, shape in (("detected", (len(log),)), ("point_link", (len(log), 3)),
                           ("point_world", (len(log), 3)), ("force", (len(log), 3)),
                           ("uncertainty", (len(log),)), ("ambiguous", (len(log),))):
            assert z[key].shape == shape
        hold = (z["t"] > 0.25) & (z["t"] < 0.45)
        assert (z["link"][hold] == 2).all()
        # the body per sample: on ulna7 every link is its own joint's only body
        bodies = json.loads(str(z["settings"]))["bodies"]
        assert [bodies[b] for b in z["body"][hold]] == [["link6"]] * int(hold.sum())
        assert (z["body"][~z["detected"]] == -1).all()
    csv = tmp_path / "loc.csv"
    assert main(["localize", str(run), "--robot", "ulna7", "--links", "link6",
                 "--detection", "constant", "--threshold", "1.0", "--out", str(csv)]) == 0
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("# settings:") and lines[1].startswith("t,detected,link,")
    assert len(lines) == len(log) + 2


def test_cli_localize_user_errors_exit_2_without_output(tmp_path, ulna7_push, capsys):
    _, log = ulna7_push
    run = tmp_path / "push.npz"
    log.save(run)
    out = tmp_path / "loc.npz"
    for extra, word in ((["--links", "link99"], "link99"), (["--threshold", "1,2"], "threshold"),
                        (["--mu", "-1"], "mu"), (["--gain", "0"], "gain")):
        assert main(["localize", str(run), "--robot", "ulna7", *extra, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert word in err and len(err.strip().splitlines()) == 1 and not out.exists()
    assert main(["localize", str(run), "--robot", "ulna7", "--out", str(tmp_path / "x.txt")]) == 2
    assert main(["localize", str(run), "--robot", "ulna7", "--record-particles",
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists()


# ---------------------------------------------------------------------- with forceobs detect
def test_model_detection_and_isolation_bound_the_search(ulna7, ulna7_push):
    """The default batch: the uncertainty-aware thresholds of detect flag the push (and nothing
    before it), their isolation's candidate links bound the search, the point is found."""
    push, log = ulna7_push
    res = localize_contact(ulna7, log, gain=200.0, seed=1)
    truth = push_truth(ulna7, log)
    t = log.t
    hold = (t > 0.25) & (t < 0.45)
    assert res.settings["detection"] == "model"
    assert res.detected[hold].all() and not res.detected[t < 0.09].any()
    assert set(np.array(res.link_names())[hold]) == {"link6"}
    err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
    assert np.median(err) < 0.01


def test_streaming_with_a_contact_detector(ulna7, ulna7_push):
    from forceobs.observers.contact import ContactDetector

    push, log = ulna7_push
    free = log.slice(0, 90)                                  # before the push: contact-free
    det = ContactDetector(ulna7, free, gain=200.0)
    loc = ContactLocalizer(ulna7, gain=200.0, detector=det, seed=3)
    truth = push_truth(ulna7, log)
    errs = []
    for k in range(len(log.t)):
        e = loc.update(log.t[k], log.q[k], log.v[k], log.tau[k])
        if 0.3 < log.t[k] < 0.45:
            assert e.detected and e.link_name == "link6"
            errs.append(np.linalg.norm(e.point_world - truth.point[k, 0]))
        if log.t[k] < 0.09:
            assert not e.detected
    assert np.median(errs) < 0.01


# ---------------------------------------------------------------------- accuracy (issue 15)
def test_a_push_between_surface_samples_is_found_to_the_millimetre(panda, panda_hand_push):
    """The event's point slides along the surface to the least misfit with the force re-solved
    (variable projection): before, the best sample 3 mm away was kept and its force was 13.6 %
    off; link 7, the hand and its locked fingers are one rigid body, reported with all names."""
    push, log = panda_hand_push
    res = localize_contact(panda, log, gain=200.0, detection="constant", threshold=1.5, seed=1)
    truth = push_truth(panda, log)
    hold = (log.t > 0.25) & (log.t < 0.55)
    assert res.detected[hold].all()
    err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
    assert np.median(err) < 0.0015
    fe = np.linalg.norm(res.force[hold], axis=1) / np.linalg.norm(truth.force[hold, 0], axis=1)
    assert abs(np.median(fe) - 1) < 0.03
    assert res.body is not None
    body = set(res.bodies[int(np.median(res.body[hold]))])
    assert body == {"panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"}
    assert not res.ambiguous[hold].mean() > 0.5


def test_streaming_update_reports_the_rigid_body(panda, panda_hand_push):
    push, log = panda_hand_push
    loc = ContactLocalizer(panda, gain=200.0, threshold=1.5, noise_std=0.3, seed=2)
    names = []
    for k in range(len(log.t)):
        e = loc.update(log.t[k], log.q[k], log.v[k], log.tau[k])
        if 0.3 < log.t[k] < 0.55:
            assert e.detected
            names.append(set(e.body_links))
            assert e.link_name in e.body_links
    assert all(n == {"panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"}
               for n in names)


# ---------------------------------------------------------------------- the ambiguous flag
@pytest.fixture(scope="module")
def ulna7_link5_push(ulna7):
    """A radial push on ulna7's forearm (link5), benchmark case 12 shortened: the noise alone
    fixes its point to about 3 mm (the benchmark's truth), but its joints 4-5 carry only a few
    tenths of a N m, the size of a 10 % error of ulna7's 3 N m Coulomb friction."""
    push = Push("link5", [0.0379, 0.0028, 0.174], [-36.3, 2.88, 3.74], start=0.1,
                duration=0.45, rise=0.05)
    q0 = np.array([0.2307, -0.7691, 1.4573, 0.4698, 0.6908, -0.613, -0.5085])
    motion = {"amplitude": np.array([0.2, 0.23, 0.17, 0.15, 0.15, 0.12, 0.23]),
              "frequency": np.array([0.51, 0.48, 0.46, 0.37, 0.54, 0.39, 0.4]),
              "phase": np.array([5.89, 1.07, 2.33, 2.66, 5.58, 2.51, 3.15])}
    return push, q0, motion


def _hold_error(robot, log, res):
    truth = push_truth(robot, log)
    hold = (log.t > 0.2) & (log.t < 0.5)
    err = np.linalg.norm(res.point_world[hold] - truth.point[hold, 0], axis=1)
    return float(np.median(err)), float(res.ambiguous[hold].mean()), hold


def test_ambiguous_says_what_the_declared_model_error_can_do(ulna7, ulna7_link5_push):
    """Told the plant's actual error (only a stuck joint's static friction), the observable
    link5 push is found and not flagged; told the default bands (10 % friction...), it is
    flagged, and rightly: a plant whose Coulomb friction is 10 % above the model's (inside the
    band) moves the estimate by more than 1 cm."""
    from dataclasses import replace

    from forceobs.friction.presets import load_friction
    from forceobs.observers.contact.detect import Uncertainty

    push, q0, motion = ulna7_link5_push
    log = simulate_pushes(ulna7, [push], q0=q0, duration=0.65, noise="encoder", seed=1012,
                          **motion)
    plant = Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0, armature=0.0)
    kw = {"gain": 200.0, "detection": "constant", "threshold": 1.0, "seed": 1}
    res = localize_contact(ulna7, log, uncertainty=plant, **kw)
    err, amb, hold = _hold_error(ulna7, log, res)
    assert set(np.array(res.link_names())[hold]) == {"link5"}
    assert err < 0.005 and amb == 0.0
    (ev,) = [e for e in res.settings["events"] if e["start"] < 0.3 < e["end"]]
    assert ev["local_std"] < 0.01 and not ev["far_consistent"]
    # the default bands: the same log is flagged (the estimate itself stays where it was)
    res = localize_contact(ulna7, log, **kw)
    err_d, amb, _ = _hold_error(ulna7, log, res)
    assert amb == 1.0 and err_d < 0.005
    # ground truth for that flag: friction 10 % above the model's in the plant
    fr = load_friction("robot", ulna7)
    log = simulate_pushes(ulna7, [push], q0=q0, duration=0.65, noise="encoder", seed=1012,
                          friction=replace(fr, Fc=1.1 * fr.Fc), **motion)
    err_w, _, _ = _hold_error(ulna7, log, localize_contact(ulna7, log, **kw))
    assert err_w > 0.01



def test_the_refined_point_stays_on_the_surface(ulna7):
    """ulna7's link4 is a collar (radius 42 mm, 0-80 mm) that link5 (38 mm) leaves through its
    top cap: of that cap only the ring from 38 to 42 mm can be touched. A residual made (here,
    with Pinocchio's joint Jacobian, J_p = J_lin - [p - o]x J_ang) by a push at 28 mm on the
    cap's plane, inside link5, pulls a start on the ring towards it along the cap's tangent
    plane; the refined point stays within one spacing of the link's surface samples."""
    import pinocchio as pin

    loc = ContactLocalizer(ulna7)
    S = loc.surface
    li = S.names.index("link4")
    pts = S.points[S.link == li]
    ring = np.flatnonzero((S.link == li) & (np.abs(S.points[:, 2] - 0.08) < 1e-4))
    assert len(ring) and np.all(np.hypot(*S.points[ring, :2].T) > 0.0375)
    target = np.array([0.028, 0.0, 0.08])
    start = int(ring[np.argmin(np.linalg.norm(S.points[ring] - target, axis=1))])
    assert np.min(np.linalg.norm(pts - target, axis=1)) > 0.008   # nothing to touch there
    model, data = ulna7.model, ulna7.model.createData()
    j4 = model.getJointId("joint4")
    w = 2 * np.pi * MOTION["frequency"]
    Q = np.array([Q0 + MOTION["amplitude"] * np.sin(w * t + np.arange(model.nq))
                  for t in np.arange(0.0, 0.5, 0.005)])
    f_joint = np.array([0.0, 0.0, -20.0])                         # into the cap, joint axes
    Rr = np.zeros((len(Q), model.nv))
    for k, q in enumerate(Q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getJointJacobian(model, data, j4, pin.LOCAL_WORLD_ALIGNED)
        R = data.oMi[j4].rotation
        r = R @ target                          # from the joint's origin, world axes
        Jp = J[:3] - np.cross(r[:, None], J[3:], axis=0)
        Rr[k] = Jp.T @ (R @ f_joint)
    p, cost, _ = loc.event_refine(Q, Rr, np.full(model.nv, 0.02), start, stride=1)
    _, cost0, _ = loc.event_refine(Q, Rr, np.full(model.nv, 0.02), start, stride=1,
                                   iterations=0)
    assert cost < cost0                                            # it moved towards the push
    assert np.min(np.linalg.norm(pts - p, axis=1)) <= S.spacing + 1e-12


def test_stick_weight_counts_a_stick_of_a_moving_arm_once():
    """Joint 0 sticks for 100 samples while joint 1 moves, with a residual correlation of 4
    samples: one friction error for 25 correlation times, its band weighs sqrt(25) = 5 over the
    stick and after it until it sticks again (2 samples: sqrt(0.5) < 1, so 1). With the arm at
    rest (joint 1 stuck too) nothing changes: 1; a joint that never sticks: 1."""
    from forceobs.observers.contact.localize import stick_weight

    v = np.full((400, 2), 0.5)
    v[50:150, 0] = 0.001                    # below still = 0.01
    v[300:302, 0] = -0.002
    w = stick_weight(v, 0.01, 4.0)
    np.testing.assert_array_equal(w[:50, 0], 1.0)
    np.testing.assert_array_equal(w[50:300, 0], 5.0)
    np.testing.assert_array_equal(w[300:, 0], 1.0)
    np.testing.assert_array_equal(w[:, 1], 1.0)
    rest = v.copy()
    rest[40:160, 1] = 0.0                   # the other joint at rest over the stick
    np.testing.assert_array_equal(stick_weight(rest, 0.01, 4.0)[:, 0], 1.0)


def test_cone_reach_by_hand():
    """A push of 10 N along +z inside a cone of mu = 0.5 around +z (outward normal -z): along x
    it may go 10 mu = 5 N either way; in the whole x-y plane, 5 N; along (1, 0, 1) / sqrt(2)
    until f_z = f_x / mu, s = 10 sqrt(2) (the other way 10 sqrt(2) / 3); along z for ever."""
    from forceobs.observers.contact.localize import cone_reach

    f0, n = np.array([0.0, 0, 10]), np.array([0.0, 0, -1])
    assert cone_reach(f0, np.array([[1.0], [0], [0]]), n, 0.5) == pytest.approx(5.0, rel=1e-12)
    plane = np.array([[1.0, 0], [0, 1], [0, 0]])
    assert cone_reach(f0, plane, n, 0.5) == pytest.approx(5.0, rel=1e-12)
    tilt = np.array([[1.0], [0], [1]]) / np.sqrt(2)
    assert cone_reach(f0, tilt, n, 0.5) == pytest.approx(10 * np.sqrt(2), rel=1e-12)
    assert cone_reach(f0, np.array([[0.0], [0], [1]]), n, 0.5) == math.inf
    assert cone_reach(f0, np.eye(3), n, 0.5) == math.inf


def test_a_force_through_the_shoulder_has_a_finite_uncertainty(ulna7):
    """ulna7's first three axes meet at one point: a force on link3 along the line through it
    gives no torque, so the point's Jacobian reaches two force directions; the friction cone
    (mu = 0.5) bounds the third: the force's 95 % radius is finite, and at least how far the
    cone lets the force go along that line (hand: the cone_reach of the force along it)."""
    import pinocchio as pin

    from forceobs.observers.contact.localize import cone_reach

    loc = ContactLocalizer(ulna7)
    S = loc.surface
    li = S.names.index("link3")
    side = np.flatnonzero((S.link == li) & (np.abs(S.normals[:, 2]) < 1e-6)
                          & (S.points[:, 2] > 0.15))
    i = int(side[0])
    q = Q0.copy()
    kin = loc.core.kinematics(q)
    model, data = ulna7.model, ulna7.model.createData()
    pin.forwardKinematics(model, data, q)
    j3 = model.getJointId("joint3")
    R, o = data.oMi[j3].rotation, data.oMi[j3].translation
    centre = data.oMi[model.getJointId("joint1")].translation      # where the axes meet
    p = o + R @ S.points[i]
    f = 20.0 * -(R @ S.normals[i])                                  # straight into the surface
    A = loc.core.jacobians([loc.core.jslot[li]], kin, d=S.points[i],
                           sigma=np.full(model.nv, 0.02))[0]
    assert np.linalg.matrix_rank(A @ A.T) == 2                       # the line through it
    np.testing.assert_allclose(A.T @ ((p - centre) / 0.02), 0.0, atol=1e-9)
    radius = loc._force_extent(li, S.points[i], kin, np.full(model.nv, 0.02), f)
    along = (p - centre) / np.linalg.norm(p - centre)
    assert math.isfinite(radius)
    assert radius >= cone_reach(f, along[:, None], R @ S.normals[i], 0.5) - 1e-9
