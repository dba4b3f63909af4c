"""Excitation design: exact gradient, clearance to the floor and between links, the final check."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.identification import excitation as E
from forceobs.identification.clearance import Clearance


def _lowest_hull_point(chk: Clearance, q: np.ndarray) -> float:
    """Independent floor distance: the lowest world z of any moving convex hull's vertices."""
    model, data = chk.model, chk.model.createData()
    pin.forwardKinematics(model, data, q)
    low = np.inf
    for g in chk.geom.geometryObjects:
        if g.name == "floor" or g.parentJoint == 0:
            continue
        M = data.oMi[g.parentJoint] * g.placement
        if hasattr(g.geometry, "points"):
            pts = np.array(g.geometry.points(), float)
        else:          # a box: its eight corners
            hx, hy, hz = g.geometry.halfSide
            pts = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)])
        low = min(low, float((pts @ M.rotation.T + M.translation)[:, 2].min()))
    return low


def test_floor_distance_is_the_lowest_hull_vertex(panda, rng):
    chk = Clearance(panda, floor=0.1, self_pairs=False)
    lo, hi = panda.lower_limits, panda.upper_limits
    for _ in range(5):
        q = rng.uniform(lo, hi)
        _, df = chk.split(chk.distances(q))
        assert df.min() == pytest.approx(_lowest_hull_point(chk, q) - 0.1, abs=1e-6)


def test_self_pairs_from_the_srdf_or_without_adjacent_links(panda, ulna7):
    chk = Clearance(panda)
    assert chk.srdf is not None and chk.srdf.name == "panda.srdf"
    pairs = {(chk.names[p.first], chk.names[p.second]) for p in chk.geom.collisionPairs}
    assert ("panda_link0_0", "panda_link1_0") not in pairs     # the SRDF disables adjacent ones
    assert ("panda_link1_0", "panda_link5_0") in pairs
    u = Clearance(ulna7, self_pairs=True, with_floor=False)
    parents = ulna7.model.parents
    for p in u.geom.collisionPairs:
        ja = u.geom.geometryObjects[p.first].parentJoint
        jb = u.geom.geometryObjects[p.second].parentJoint
        assert ja != jb and parents[ja] != jb and parents[jb] != ja


def test_analytic_gradient_equals_finite_differences(panda):
    chk = Clearance(panda)
    prob = E._Design(panda, 4.0, 2, 12, 0.9, 8.0, True, chk, 0.06, 10.0)
    chk.drop_pairs_closer_than(prob.center, 0.03)
    x = np.random.default_rng(3).normal(size=2 * panda.nv * 2)
    f, g = prob.value_and_grad(x)
    h = 1e-6
    fd = np.array([(prob.value_and_grad(x + h * e)[0] - prob.value_and_grad(x - h * e)[0])
                   / (2 * h) for e in np.eye(len(x))])
    assert np.abs(g - fd).max() <= 1e-5 * np.abs(fd).max()


def test_design_keeps_clear_of_the_floor_and_itself(panda):
    """A floor raised to 0.1 m (link1 stands 0.14 m above the base plane): checked
    independently on a dense grid, the result stays the clearance above it and within limits."""
    clearance = 0.03
    ex = E.design_excitation(panda, period=4.0, harmonics=2, samples=20, maxiter=4,
                             floor=0.1, clearance=clearance)
    t = np.linspace(0, 4.0, 801)
    q, v, a = ex.trajectory.sample(t)
    chk = Clearance(panda, floor=0.1, self_pairs=False)
    low = min(_lowest_hull_point(chk, qk) for qk in q)
    assert low - 0.1 >= clearance - 1e-3            # grid of 801 vs the design's 2048
    assert ex.clearance.floor_min >= clearance
    assert ex.clearance.self_min >= clearance
    assert np.all(np.abs(v) <= 0.9 * panda.velocity_limits + 1e-9)
    assert np.all(np.abs(a) <= 8.0 + 1e-9)
    lo, hi = panda.lower_limits, panda.upper_limits
    assert np.all((q >= lo - 1e-9) & (q <= hi + 1e-9))
    # the unconstrained design of the same start goes below that floor: the check matters
    free = E.design_excitation(panda, period=4.0, harmonics=2, samples=20, maxiter=4,
                               floor=None, self_collision=False)
    qf, _, _ = free.trajectory.sample(t)
    assert min(_lowest_hull_point(chk, qk) for qk in qf) - 0.1 < clearance


def test_floor_above_the_middle_posture_is_refused(panda, tmp_path, capsys):
    out = tmp_path / "exc.npz"
    assert main(["excite", "--robot", "panda", "--floor", "0.9", "--maxiter", "1",
                 "--harmonics", "2", "--samples", "20", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "floor" in err and "--floor" in err and not out.exists()


def test_cli_reports_clearance_and_limits(ulna7, tmp_path, capsys):
    out = tmp_path / "exc.npz"
    assert main(["excite", "--robot", "ulna7", "--period", "3", "--harmonics", "2",
                 "--samples", "20", "--maxiter", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "floor z = 0 m: closest" in text and "self-collision: closest" in text
    log = forceobs.load_log(out, ulna7)
    design = log.settings["design"]
    assert design["clearance"]["floor_min_m"] >= 0.03
    assert max(design["limits_used"].values()) <= 1.0
