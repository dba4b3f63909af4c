"""The shipped ur10e against the real UR10e logs (../shared/data/ur10e; skipped when absent).

Torque = drive gain x actual current (README of the data). Ground truth is the real robot: the
published identified parameters must explain its torques better than the nominal URDF.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.signal import savgol_filter

import forceobs
from forceobs.identification.regressor import regressor_batch
from forceobs.model.sources import shipped_robots_dir

#: drvGains of UR10E_parameters.txt, N m/A.
GAINS = np.array([10.0000, 10.6956, 8.4566, 9.0029, 9.4800, 10.1232])


def _read(folder, name):
    """t, q, qd, tau of a header-less 31-column log, repeated time stamps dropped."""
    a = np.loadtxt(folder / name, delimiter=",")
    keep = np.r_[True, np.diff(a[:, 0]) > 0]
    a = a[keep]
    return a[:, 0], a[:, 1:7], a[:, 7:13], a[:, 13:19] * GAINS


@pytest.fixture(scope="module")
def models():
    ident = forceobs.load_robot("ur10e")
    with pytest.warns(forceobs.ForceobsWarning, match="mesh"):   # bare URDF: no meshes
        nominal = forceobs.load_robot(shipped_robots_dir() / "ur10e" / "ur10e.urdf",
                                      description=False)
    return ident, nominal


def test_shipped_urdf_is_the_data_urdf(ur10e_data):
    assert (shipped_robots_dir() / "ur10e" / "ur10e.urdf").read_bytes() == \
        (ur10e_data / "ur10e.urdf").read_bytes()


def test_static_torques_at_rest_lie_in_the_friction_band(ur10e_data, models):
    """At rest the drives hold g(q) plus a stiction torque in [-Fc - |F0|, Fc + |F0|].

    Rest poses: every stretch of >= 8 samples with all |qd| < 2e-3 rad/s in the two
    contact-free runs (start, end and one stop of the excitation; start and end of the
    point-to-point run). Measured with the published parameters the largest |tau - g| is 0.78 of
    the band; with the nominal URDF it is 1.18 (shoulder lift at the start of the
    point-to-point run, 16.5 N m against a 14.0 N m band). The two gravity models differ by only
    a few N m at these poses, so statics alone cannot tell them apart by more than this.
    """
    ident, nominal = models
    band = ident.friction.Fc + np.abs(ident.friction.F0)
    worst = {"ident": 0.0, "nominal": 0.0}
    poses = 0
    for name in ("ur-20_02_10-30sec_12harm.csv", "ur-20_01_17-ptp_10_points.csv"):
        _, q, qd, tau = _read(ur10e_data, name)
        still = np.flatnonzero(np.all(np.abs(qd) < 2e-3, axis=1))
        for seg in np.split(still, np.flatnonzero(np.diff(still) > 1) + 1):
            if len(seg) < 8:
                continue
            poses += 1
            x, t_hold = q[seg].mean(0), tau[seg].mean(0)
            for key, r in (("ident", ident), ("nominal", nominal)):
                g = pin.computeGeneralizedGravity(r.model, r.data, x)
                worst[key] = max(worst[key], float(np.max(np.abs(t_hold - g) / band)))
    assert poses == 5
    assert worst["ident"] < 0.85
    assert worst["nominal"] > 1.1


def _inverse_dynamics_error(robot, t, q, qd, tau, friction):
    """RMS per joint of tau - (RNEA(q, qd, qdd) + friction), on a 100 Hz resampled clock."""
    tu = np.arange(t[0], t[-1], 0.01)
    Q, V, T = (np.column_stack([np.interp(tu, t, x) for x in X.T]) for X in (q, qd, tau))
    A = savgol_filter(V, 11, 3, deriv=1, delta=0.01, axis=0)
    V = savgol_filter(V, 11, 3, axis=0)
    sl = slice(20, -20)
    rnea = np.array([pin.rnea(robot.model, robot.data, Q[k], V[k], A[k]) for k in range(len(tu))])
    e = (T - rnea - friction.torque(V))[sl]
    return np.sqrt((e ** 2).mean(0)), (Q[sl], V[sl], A[sl], T[sl])


def test_identified_parameters_explain_the_real_torques(ur10e_data, models):
    """Shoulder-lift RMS error (N m): published 4.95 vs nominal 8.38 on the identification run,
    6.39 vs 9.67 on the validation run; the published set is within 20 % of the best
    least-squares fit (4.23) on joints 1-3."""
    ident, nominal = models
    fr = ident.friction
    run = _read(ur10e_data, "ur-20_02_10-30sec_12harm.csv")
    e_id, (Q, V, A, T) = _inverse_dynamics_error(ident, *run, fr)
    e_nom, _ = _inverse_dynamics_error(nominal, *run, fr)
    assert e_id[1] < 0.65 * e_nom[1]
    assert e_id[1] == pytest.approx(4.95, abs=0.1)
    val = _read(ur10e_data, "ur-20_01_17-ptp_10_points.csv")
    v_id, _ = _inverse_dynamics_error(ident, *val, fr)
    v_nom, _ = _inverse_dynamics_error(nominal, *val, fr)
    assert v_id[1] < 0.7 * v_nom[1] and (v_id[:3] <= v_nom[:3] + 1e-9).all()
    # the best any parameter set can do on this run: free LS of all parameters + friction
    Y = regressor_batch(ident, Q, V, A)
    n, nv, P = Y.shape
    F = np.zeros((n, nv, 3 * nv))
    for j in range(nv):
        F[:, j, 3 * j], F[:, j, 3 * j + 1], F[:, j, 3 * j + 2] = np.sign(V[:, j]), V[:, j], 1.0
    X = np.concatenate([Y, F], axis=2).reshape(n * nv, -1)
    x = np.linalg.lstsq(X, T.reshape(-1), rcond=None)[0]
    best = np.sqrt(((T.reshape(-1) - X @ x).reshape(n, nv) ** 2).mean(0))
    assert (e_id[:3] < 1.2 * best[:3]).all()
    assert (e_nom[1] > 1.9 * best[1])


def test_ghost_force_on_the_validation_run_needs_the_ur10e_model(ur10e_data, models):
    """Contact-free point-to-point run, observer K = 50 1/s, force at tool0 on this test's own
    mask: every sample after 200 of start-up where the Jacobian condition is below 20, moving or
    not (not the moving-only ghost of `forceobs check` the docs quote). RMS |f| there is 15.0 N
    with the shipped ur10e, 24.4 N with its bare URDF (same friction) and 26.5 N with
    example-robot-data's UR10 carrying the ur10e friction."""
    import warnings

    from forceobs.observers import estimate_residual, estimate_wrench

    ident, nominal = models
    t, q, qd, tau = _read(ur10e_data, "ur-20_01_17-ptp_10_points.csv")
    log = forceobs.JointLog(t, q, qd, tau)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", forceobs.ForceobsWarning)   # ur10e friction on ur10
        ur10 = forceobs.load_robot("ur10")
        ur10_friction = forceobs.load_friction("ur10e", ur10)
    ghost = {}
    for key, robot, fr in (("ur10e", ident, ident.friction), ("bare", nominal, ident.friction),
                           ("ur10", ur10, ur10_friction)):
        r = estimate_residual(robot, log, gain=50.0, friction=fr)
        est = estimate_wrench(robot, log.q, r, "tool0")
        f = np.linalg.norm(est.values, axis=1)[200:]
        ok = est.condition[200:] < 20
        ghost[key] = float(np.sqrt(np.mean(f[ok] ** 2)))
    assert ghost["ur10e"] == pytest.approx(15.0, abs=0.5)
    assert ghost["ur10e"] < 0.65 * ghost["bare"] and ghost["ur10e"] < 0.6 * ghost["ur10"]


def test_identify_with_inertia_on_the_real_excitation_keeps_the_better_model(ur10e_data,
                                                                             tmp_path):
    """From the bare nominal URDF, CLI only, on the mask of the test above (settled samples,
    condition < 20, moving or not): friction alone leaves a 25.1 N ghost force on the validation
    run; `identify --with-inertia` writes a description whose model leaves 15.4 N, as good as
    the published identified model (15.0 N)."""
    from forceobs.cli import main
    from forceobs.observers import estimate_residual, estimate_wrench

    bare = tmp_path / "bare.toml"
    bare.write_text(f'urdf = "{(shipped_robots_dir() / "ur10e" / "ur10e.urdf").as_posix()}"\n'
                    'tool_frame = "tool0"\nmissing_meshes = "ignore"\n')
    columns = shipped_robots_dir() / "ur10e" / "ur10e_csv.toml"
    run = str(ur10e_data / "ur-20_02_10-30sec_12harm.csv")
    for extra, out in (([], "f.json"), (["--with-inertia"], "fi.json")):
        assert main(["identify", run, "--columns", str(columns), "--robot", str(bare), *extra,
                     "--out", str(tmp_path / out)]) == 0
    t, q, qd, tau = _read(ur10e_data, "ur-20_01_17-ptp_10_points.csv")
    log = forceobs.JointLog(t, q, qd, tau)
    ghost = {}
    for key, robot, friction in (("friction only", bare, tmp_path / "f.json"),
                                 ("with inertia", tmp_path / "fi.toml", None)):
        r = forceobs.load_robot(robot)
        fr = r.friction if friction is None else forceobs.load_friction(str(friction), r)
        est = estimate_wrench(r, log.q, estimate_residual(r, log, gain=50.0, friction=fr),
                              "tool0")
        f = np.linalg.norm(est.values, axis=1)[200:]
        ghost[key] = float(np.sqrt(np.mean(f[est.condition[200:] < 20] ** 2)))
    assert ghost["friction only"] > 23.0
    assert ghost["with inertia"] < 16.0 and ghost["with inertia"] < 0.65 * ghost["friction only"]
