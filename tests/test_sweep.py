"""Sweeps: superposition against brute-force observer re-runs, the study and its report.

Ground truth comes from a short forward simulation written here (``pinocchio.aba``, semi-implicit
Euler at 0.1 ms, PD control logged at 1 ms with the torque held, Coulomb + viscous joint friction
and a known force at the tool), so nothing is checked against the code under test itself.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import InvalidParameter
from forceobs.io.log import JointLog
from forceobs.sensitivity import metrics, perturb
from forceobs.sensitivity.report import write_report
from forceobs.sensitivity.superposition import Superposition, rerun
from forceobs.sensitivity.sweep import ParameterResult, SweepSettings, run_sweep

T_END, DT, SUB = 0.8, 1e-3, 10
CONTACT = (0.25, 0.7)


def _force(t: float) -> np.ndarray:
    """True contact force in N, world axes at the tool origin."""
    if not CONTACT[0] <= t <= CONTACT[1]:
        return np.zeros(3)
    return np.array([2.0 + np.sin(9 * t), -1.5 + np.cos(7 * t), -8.0 - 2.0 * np.sin(11 * t)])


def simulate_arm(robot) -> JointLog:
    """PD tracking of sines with joint friction and a tool force; log at 1 ms (tau held)."""
    model = robot.model
    data = model.createData()
    fid = robot.frame_id()
    fr = robot.friction
    q = pin.neutral(model) + 0.3
    v = np.zeros(model.nv)
    w = 2 * np.pi * np.array([0.9, 0.7, 1.1, 0.8, 1.3, 1.0, 0.6])
    amp = np.array([0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5])
    q0 = q.copy()
    kp, kd = 400.0, 40.0
    n = int(round(T_END / DT)) + 1
    rec = {k: [] for k in ("t", "q", "v", "tau", "tau_ext", "wrench", "contact")}
    h = DT / SUB
    for k in range(n):
        t = k * DT
        q_ref = q0 + amp * np.sin(w * t) + 0.05 * t
        v_ref = amp * w * np.cos(w * t) + 0.05
        tau = kp * (q_ref - q) + kd * (v_ref - v) + pin.computeGeneralizedGravity(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        F = _force(t)
        rec["t"].append(t)
        rec["q"].append(q.copy())
        rec["v"].append(v.copy())
        rec["tau"].append(tau.copy())
        rec["tau_ext"].append(J.T @ F)
        rec["wrench"].append(np.r_[F, 0.0, 0.0, 0.0])
        rec["contact"].append(bool(np.any(F != 0)))
        if k == n - 1:
            break
        for s in range(SUB):
            ts = t + s * h
            Js = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            tau_f = fr.Fc * np.sign(v) + fr.Fv * v
            a = pin.aba(model, data, q, v, tau + Js.T @ _force(ts) - tau_f)
            v = v + h * a
            q = pin.integrate(model, q, h * v)
    return JointLog(**{k: np.array(x) for k, x in rec.items()}, frame=robot.tool_frame,
                    joint_names=robot.dof_names, settings={"trajectory": "mine"})


@pytest.fixture(scope="module")
def arm_log(ulna7) -> JointLog:
    return simulate_arm(ulna7)


@pytest.fixture(scope="module")
def sup(ulna7, arm_log) -> Superposition:
    return Superposition(ulna7, arm_log)


def _rel(a: np.ndarray, b: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(ref).max())


@pytest.mark.parametrize("parameter,target,unit", [
    ("coulomb", "joint2", 1), ("coulomb", "all", None), ("viscous", "joint4", 3),
    ("mass", "joint3", 2), ("mass", "all", None), ("payload", "payload", 0),
])
def test_superposition_equals_brute_force(ulna7, arm_log, sup, parameter, target, unit) -> None:  # noqa: E501
    levels = np.array([-10.0, -3.0, 4.0, 10.0])
    R, F = sup.one_at_a_time(parameter, levels, unit)
    for k, lv in enumerate(levels):
        rb, fb = rerun(ulna7, arm_log, parameter, target, lv)
        # relative to the change the perturbation makes (a much stricter scale than |F|); the
        # rounding of C^T v's directional derivative (1e-11 of the whole arm's |M| |v|^2, from
        # two RNEA passes whose acceleration is v / e) is up to 1.5e-8 of a one-link change
        assert _rel(R[k], rb, rb - sup.r0) < 3e-8
        # F: measured up to 7.3e-9 (OpenBLAS unset/Haswell/Prescott alike): 10x margin
        assert _rel(F[k], fb, fb - sup.f0) < 1e-7


def test_nominal_superposition_is_the_momentum_observer_written_here(ulna7, arm_log, sup) -> None:
    """The unperturbed residual and force against the momentum observer written here with
    Pinocchio (thesis 001, eq. 2.5-2.13): ``p = M v``, ``w = C^T v - g - tau_f`` (the preset's
    Coulomb law with its tanh, viscous), the bracket ``p+ - p - tau h - (w + w+) h / 2`` (torque
    held), the exact first-order filter ``r+ = e^(-K h) r + (1 - e^(-K h)) bracket / h``, and
    the force by least squares on the tool's linear Jacobian rows."""
    model, data = ulna7.model, ulna7.model.createData()
    fr, fid, K = ulna7.friction, ulna7.frame_id(), 1000.0
    P, W, J = [], [], []
    for q, v in zip(arm_log.q, arm_log.v, strict=True):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, v)
        g = pin.computeGeneralizedGravity(model, data, q)
        tau_f = fr.Fc * np.tanh(v / fr.velocity_scale) + fr.Fv * v + fr.F0
        P.append(M @ v)
        W.append(C.T @ v - g - tau_f)
        J.append(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3])
    r = np.zeros_like(arm_log.v)
    for k in range(len(arm_log.t) - 1):
        h = arm_log.t[k + 1] - arm_log.t[k]
        y = (P[k + 1] - P[k]) / h - arm_log.tau[k] - (W[k] + W[k + 1]) / 2
        a = np.exp(-K * h)
        r[k + 1] = a * r[k] + (1 - a) * y
    # C^T v of the batch is a directional derivative (1e-10 of the arm's scale)
    np.testing.assert_allclose(sup.r0, r, atol=1e-8 * np.abs(r).max())
    f = np.array([np.linalg.lstsq(Jk.T, rk, rcond=None)[0] for Jk, rk in zip(J, r, strict=True)])
    np.testing.assert_allclose(sup.f0, f, atol=1e-7 * np.abs(f).max())


def test_ideal_case_tracks_the_true_force(arm_log, sup) -> None:
    # after the observer's time constant (1 ms) the residual follows J^T F of the simulation
    settle = arm_log.t > 0.01
    err = sup.r0[settle] - arm_log.tau_ext[settle]
    assert np.median(np.abs(err)) < 0.02                     # N m
    win = metrics.contact_window(arm_log.t, arm_log.contact, "contact", margin=0.05)
    # the force estimate too, except for spikes where a joint's friction sticks and slips
    ef = np.abs(sup.f0 - arm_log.wrench[:, :3])[win]
    assert np.all(np.median(ef, axis=0) < 0.05)              # N


def test_ten_percent_coulomb_shows_as_point_three_newton_metre(ulna7, arm_log, sup) -> None:  # noqa: E501
    R, _ = sup.one_at_a_time("coulomb", np.array([10.0]), None)
    err = metrics.moving_error(R[0] - arm_log.tau_ext, arm_log.v, arm_log.t, settle=0.01,
                               v_min=0.05)
    np.testing.assert_allclose(err, 0.1 * 3.0, atol=0.01)    # thesis: exactly 0.3 N m


def test_force_error_grows_linearly_with_one_joint(sup, arm_log) -> None:
    levels = np.arange(-10.0, 11.0, 2.0)
    _, F = sup.one_at_a_time("coulomb", levels, 1)
    mae = metrics.mae(F - arm_log.wrench[:, :3])
    fit = metrics.sensitivity(levels, mae[:, 2])
    assert fit["S"] > 0 and fit["r2"] > 0.99


def test_offset_moves_the_jacobian_point(ulna7, arm_log) -> None:
    moved = perturb.with_frame_offset(ulna7, None, np.array([0.0, 0.0, 0.02]))
    q = arm_log.q[100]
    p0 = ulna7.dynamics.frame_placement(q)
    p1 = moved.dynamics.frame_placement(q)
    np.testing.assert_allclose(p1.translation, p0.translation + p0.rotation @ [0, 0, 0.02],
                               atol=1e-12)
    r0, f0 = rerun(ulna7, arm_log, "offset", "z", 0.0)
    r1, f1 = rerun(ulna7, arm_log, "offset", "z", 20.0)
    np.testing.assert_allclose(r0, r1)                       # residual unchanged
    assert np.abs(f1 - f0).max() > 0.01                     # the force estimate is not


def test_mass_inertia_scales_consistently(ulna7) -> None:
    parts = perturb.link_parts(ulna7)
    pay = perturb.payload_part(ulna7)
    assert pay.mass == pytest.approx(1.0)                   # ulna7's 1 kg payload
    assert parts[6].mass == pytest.approx(0.6)              # link7 without the payload
    heavy = perturb.with_inertia_changes(ulna7, [(parts[2], 0.1)])
    a, b = ulna7.model.inertias[3], heavy.model.inertias[3]
    assert b.mass == pytest.approx(1.1 * a.mass)
    np.testing.assert_allclose(b.lever, a.lever, atol=1e-12)
    np.testing.assert_allclose(b.inertia, 1.1 * a.inertia, atol=1e-12)


def test_perturbation_errors(ulna7) -> None:
    with pytest.raises(InvalidParameter, match="parameter"):
        perturb.check_parameter("stiffness")
    with pytest.raises(InvalidParameter, match="target"):
        perturb.perturbed_observer(ulna7, ulna7.friction, "coulomb", "joint9", 1.0)
    with pytest.raises(InvalidParameter, match="coulomb-viscous"):
        perturb.perturbed_observer(ulna7, None, "coulomb", "joint1", 1.0)


# ------------------------------------------------------------------ study + report
@pytest.fixture(scope="module")
def study(ulna7, arm_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    s = SweepSettings(trajectories=("mine",), parameters=("coulomb",),
                      levels=(-4.0, -2.0, 0.0, 2.0, 4.0), window_margin=0.05)
    res = run_sweep(s, out, logs={"mine": arm_log}, robot=ulna7)
    summ = write_report(res, out, processes=2, run_page=None)
    return out, res, summ


def test_study_numbers(study, ulna7) -> None:
    _, res, summ = study
    pr = res.trajectories["mine"].parameters["coulomb"]
    assert pr.targets == ulna7.dof_names + ["all"] and pr.how == "superposition"
    assert pr.force_mae.shape == (8, 5, 3)
    zero = list(pr.levels).index(0.0)
    ideal = res.trajectories["mine"].ideal
    np.testing.assert_allclose(pr.force_mae[:, zero], np.broadcast_to(ideal.force_mae, (8, 3)))
    rc = summ["residual_check"]
    assert len(rc) == 7 and all(r["injected"] == pytest.approx(0.12) for r in rc)
    th = [r for r in summ["thresholds"] if r["parameter"] == "coulomb"]
    assert [r["axis"] for r in th] == ["x", "y", "z"]


def test_report_files(study) -> None:
    from PIL import Image

    out, res, summ = study
    names = {p.name for p in out.iterdir()}
    for f in ("metrics.csv", "summary.json", "index.html", "fig_4_10_estimate.png",
              "fig_4_21_coulomb_sensitivity.png", "fig_4_23_coulomb_mape.png"):
        assert f in names
    assert not [n for n in names if n.endswith(".tmp")]
    with open(out / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    force = [r for r in rows if r["parameter"] == "coulomb" and r["quantity"] == "force"]
    assert len(force) == 8 * 5 * 3
    ideal = [r for r in rows if r["parameter"] == "none" and r["quantity"] == "force"]
    assert float(ideal[2]["mae"]) == pytest.approx(res.trajectories["mine"].ideal.force_mae[2])
    data = json.loads((out / "summary.json").read_text())
    assert data["settings"]["levels"] == [-4.0, -2.0, 0.0, 2.0, 4.0]
    assert "table_4_1_residual" in data["ideal"]["mine"]
    html = (out / "index.html").read_text()
    for png in [n for n in names if n.endswith(".png")]:
        assert png in html
        with Image.open(out / png) as im:
            assert im.size[0] > 400 and im.size[1] > 200


def test_resume_reuses_parts(study, ulna7, arm_log, monkeypatch) -> None:
    out, res, _ = study
    from forceobs.sensitivity import sweep as sweep_mod

    def boom(*a, **k):
        raise AssertionError("recomputed a finished part")

    monkeypatch.setattr(sweep_mod.run, "sweep_parameter", boom)
    again = run_sweep(res.settings, out, resume=True, logs={"mine": arm_log}, robot=ulna7)
    a = res.trajectories["mine"].parameters["coulomb"]
    b = again.trajectories["mine"].parameters["coulomb"]
    np.testing.assert_array_equal(a.force_mape, b.force_mape)
    assert ParameterResult.load(next((out / "cache").glob("part-mine-coulomb-*.npz")),
                                "other settings") is None


def test_resume_from_python_refuses_another_log(study, ulna7, arm_log) -> None:
    """run_sweep records the given logs itself (not only the CLI does): resuming the study with
    a log whose torques differ is refused, not answered from the other log's parts."""
    out, _, _ = study
    other = type(arm_log)(arm_log.t, arm_log.q, arm_log.v, arm_log.tau + 0.01,
                          settings=dict(arm_log.settings))
    s = SweepSettings(trajectories=("mine",), parameters=("coulomb",),
                      levels=(-4.0, -2.0, 0.0, 2.0, 4.0), window_margin=0.05)
    with pytest.raises(InvalidParameter, match="other settings.*logs"):
        run_sweep(s, out, resume=True, logs={"mine": other}, robot=ulna7)


def test_interrupted_report_leaves_nothing(study, tmp_path, monkeypatch) -> None:
    from forceobs.sensitivity.report import figures

    _, res, _ = study

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "plot_estimate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(res, tmp_path, processes=1, run_page=None)
    assert list(tmp_path.iterdir()) == []


def test_exact_rerun_agrees(ulna7, arm_log) -> None:
    s = SweepSettings(trajectories=("mine",), parameters=("viscous", "offset"),
                      levels=(-5.0, 5.0), window_margin=0.05, exact_rerun=True)
    res = run_sweep(s, None, logs={"mine": arm_log}, robot=ulna7)
    pr = res.trajectories["mine"].parameters["viscous"]
    assert pr.how == "brute-force" and pr.rerun_deviation < 1e-9
    off = res.trajectories["mine"].parameters["offset"]
    assert off.how == "brute-force" and off.unit == "mm" and off.targets == ["x", "y", "z", "all"]


def test_report_without_matplotlib_says_how_to_get_the_figures(monkeypatch, tmp_path):
    """Without the plots extra the sweep still writes its tables, and says what is missing."""
    from forceobs.sensitivity.report import figures

    monkeypatch.setattr(figures, "plots_available", lambda: False)

    class _Result:
        trajectories: dict = {}
        notes: list = []

    res = _Result()
    names, page = figures.render_figures(res, tmp_path)
    assert names == [] and page is None
    assert any("forceobs[plots]" in n for n in res.notes)


def test_settings_take_numpy_numbers_and_refuse_non_numbers() -> None:
    s = SweepSettings(gain=np.int64(500), dt=np.float32(1e-4))
    assert s.gain == 500.0 and isinstance(s.gain, float)
    assert json.loads(json.dumps(s.to_dict()))["gain"] == 500.0
    for bad in ("500", True, np.nan, -1):
        with pytest.raises(InvalidParameter, match="gain"):
            SweepSettings(gain=bad)


def test_two_symmetric_levels_give_the_slope_through_the_ideal_case(ulna7, arm_log, tmp_path):
    """``--levels=-5,5``: |u| is 5 at both levels, so the fit takes the ideal case (level 0)
    as its third point; S is the hand-derived slope of brute-force observer runs (issue 22:
    all S and E0 were null)."""
    s = SweepSettings(trajectories=("mine",), parameters=("coulomb",), levels=(-5.0, 5.0),
                      window_margin=0.05)
    res = run_sweep(s, tmp_path / "sym", logs={"mine": arm_log}, robot=ulna7)
    truth = arm_log.wrench[:, :3]
    E = {lv: np.mean(np.abs(rerun(ulna7, arm_log, "coulomb", "all", lv)[1] - truth), axis=0)
         for lv in (-5.0, 0.0, 5.0)}
    rows = {r["axis"]: r for r in res.sensitivities()
            if r["target"] == "all" and r["metric"] == "mae"}
    for a, axis in enumerate("xyz"):
        row = rows[axis]
        # least squares through (0, E0), (5, E-5), (5, E+5): the mean of the two minus E0
        assert row["S"] == pytest.approx(((E[-5.0][a] + E[5.0][a]) / 2 - E[0.0][a]) / 5,
                                         rel=1e-6)
        assert row["S_neg"] == pytest.approx((E[-5.0][a] - E[0.0][a]) / 5, rel=1e-6)
        assert row["S_pos"] == pytest.approx((E[5.0][a] - E[0.0][a]) / 5, rel=1e-6)
        assert row["S"] > 0 and "undefined" not in row
    summ = write_report(res, tmp_path / "sym", processes=1, run_page=None)
    for row in summ["sensitivity"]:
        assert row["S"] is not None and row["E0"] is not None
        for key in ("r2", "S_neg", "S_pos"):          # null only with the reason in words
            assert row[key] is not None or key in row.get("undefined", {})


def test_one_sided_levels_say_why_the_other_slope_is_undefined(ulna7, arm_log) -> None:
    s = SweepSettings(trajectories=("mine",), parameters=("coulomb",), levels=(2.0, 4.0),
                      window_margin=0.05)
    res = run_sweep(s, None, logs={"mine": arm_log}, robot=ulna7)
    row = next(r for r in res.sensitivities() if r["target"] == "all")
    assert np.isnan(row["S_neg"]) and row["undefined"]["S_neg"] == "no level below 0"
    assert np.isfinite(row["S_pos"])


def test_offset_levels_beyond_a_metre_are_refused() -> None:
    with pytest.raises(InvalidParameter, match="-1000000.*within \\+-1000 mm"):
        SweepSettings(parameters=("offset",), levels=(-1e6, 1e6))
    SweepSettings(parameters=("offset",), levels=(-1000.0, 1000.0))
    SweepSettings(parameters=("mass",), levels=(-50.0, 1e4))   # % of a linear parameter


def test_two_symmetric_levels_interpolate_the_threshold_from_the_ideal_case(ulna7, arm_log):
    """With levels -5, 5 the MAPE limit is reached between the ideal case (level 0) and 5 %:
    halfway between their MAPEs it is at 2.5 % (it was 5 %, the innermost level, on any
    limit below the MAPE at 5 %)."""
    base = SweepSettings(trajectories=("mine",), parameters=("coulomb",), levels=(-5.0, 5.0),
                         window_margin=0.05)
    res = run_sweep(base, None, logs={"mine": arm_log}, robot=ulna7)
    tr = res.trajectories["mine"]
    pr = tr.parameters["coulomb"]
    at5 = pr.force_mape[pr.targets.index("all"), 1, 2]            # z, level +5 %
    ideal = tr.ideal.force_mape[2]
    assert at5 > 2 * ideal
    res.settings.mape_limit = (at5 + ideal) / 2
    (z,) = [r for r in res.thresholds() if r["axis"] == "z"]
    assert z["level_pos"] == pytest.approx(2.5, rel=1e-9)
