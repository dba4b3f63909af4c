"""Friction identifier against logs from an independent forward simulation with known friction.

The ground truth is simulated here: Pinocchio ABA, explicit midpoint (RK2) steps of 1 ms, a
computed-torque PD around an excitation trajectory, the torque held over each step (zoh, as the
identifier assumes) and a known friction model. Nothing of the identifier is reused in it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.identification.excitation import FourierTrajectory, design_excitation
from forceobs.identification.friction_id import identify_friction
from forceobs.identification.momentum_id import identify_friction_momentum

NOISE = (1e-4, 2e-3, 0.05)  # q rad, v rad/s, tau N m (encoder, velocity estimate, torque sensor)


def simulate_free(robot, traj, duration, friction, *, dt=1e-3, wn=30.0, noise=None, seed=0,
                  tau_ext=None):
    """Free-motion log: RK2 plant, computed-torque PD on ``traj``; tau[k] held over the step."""
    model = robot.model
    data = model.createData()
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    qr, vr, ar = traj.sample(t)
    q, v = qr[0].copy(), vr[0].copy()
    Q, V, T = (np.empty((n, robot.nv)) for _ in range(3))
    E = np.zeros((n, robot.nv))
    for k in range(n):
        Q[k], V[k] = q, v
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = M @ (ar[k] + wn**2 * (qr[k] - q) + 2 * wn * (vr[k] - v)) + \
            pin.nonLinearEffects(model, data, q, v)
        T[k] = tau
        ext = tau_ext(t[k]) if tau_ext is not None else np.zeros(robot.nv)
        E[k] = ext
        a1 = pin.aba(model, data, q, v, tau + ext - friction.torque(v))
        qm, vm = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = pin.aba(model, data, qm, vm, tau + ext - friction.torque(vm))
        q, v = q + dt * vm, v + dt * a2
    if noise is not None:
        rng = np.random.default_rng(seed)
        Q = Q + rng.normal(0, noise[0], Q.shape)
        V = V + rng.normal(0, noise[1], V.shape)
        T = T + rng.normal(0, noise[2], T.shape)
    contact = np.abs(E).sum(1) > 0 if tau_ext is not None else None
    return forceobs.JointLog(t, Q, V, T, tau_ext=E if tau_ext is not None else None,
                             contact=contact, joint_names=robot.dof_names)


_TRAJ: dict[str, FourierTrajectory] = {}


def excitation(robot, seed=0) -> FourierTrajectory:
    key = f"{robot.name}-{seed}"
    if key not in _TRAJ:
        _TRAJ[key] = design_excitation(robot, period=4.0, harmonics=3, samples=60, maxiter=3,
                                       seed=seed).trajectory
    return _TRAJ[key]


@pytest.fixture(scope="module")
def ulna_logs(ulna7):
    traj = excitation(ulna7)
    clean = simulate_free(ulna7, traj, 4.0, ulna7.friction)
    noisy = simulate_free(ulna7, traj, 4.0, ulna7.friction, noise=NOISE, seed=1)
    return clean, noisy


@pytest.fixture(scope="module")
def panda_logs(panda):
    traj = excitation(panda)
    clean = simulate_free(panda, traj, 4.0, panda.friction)
    noisy = simulate_free(panda, traj, 4.0, panda.friction, noise=NOISE, seed=1)
    return clean, noisy


def rel_err(fit, truth, name):
    return np.abs(fit.params[name] - getattr(truth, name)) / getattr(truth, name)


def coverage(fit, truth):
    inside = []
    for p in ("Fc", "Fv"):
        x = getattr(truth, p)
        inside.append((fit.ci_low[p] <= x) & (x <= fit.ci_high[p]))
    return np.concatenate(inside)


@pytest.mark.parametrize("name", ["ulna7", "panda"])
def test_clean_log_within_two_percent(name, ulna_logs, panda_logs, ulna7, panda) -> None:
    robot, (clean, _) = (ulna7, ulna_logs) if name == "ulna7" else (panda, panda_logs)
    fit = identify_friction(robot, clean)
    assert rel_err(fit, robot.friction, "Fc").max() < 0.02
    assert rel_err(fit, robot.friction, "Fv").max() < 0.02
    np.testing.assert_allclose(fit.params["F0"], robot.friction.F0, atol=0.02)
    # the velocity range covers the excitation (90 % of the limits)
    assert (fit.velocity_range[:, 1] > 1.0).all() and (fit.velocity_range[:, 0] < -1.0).all()


@pytest.mark.parametrize("name", ["ulna7", "panda"])
def test_noisy_log_inside_own_intervals(name, ulna_logs, panda_logs, ulna7, panda) -> None:
    robot, (_, noisy) = (ulna7, ulna_logs) if name == "ulna7" else (panda, panda_logs)
    fit = identify_friction(robot, noisy)
    inside = coverage(fit, robot.friction)
    # 95 % intervals: with 14 parameters, at most one may miss by chance, and not by much
    assert inside.sum() >= 13, inside
    for p in ("Fc", "Fv"):
        half = fit.ci_high[p] - fit.params[p]
        assert (np.abs(fit.params[p] - getattr(robot.friction, p)) < 1.5 * half).all()
    assert (fit.stderr["Fc"] > 0).all() and (fit.residual_rms > 0).all()


def test_with_inertia_recovers_friction_despite_a_wrong_urdf(ulna7, ulna_logs) -> None:
    clean, _ = ulna_logs
    wrong = ulna7.copy()
    for j in range(1, wrong.model.njoints):
        I = wrong.model.inertias[j]
        wrong.model.inertias[j] = pin.Inertia(1.3 * I.mass, I.lever * 0.9, I.inertia * 1.3)
    wrong.dynamics.invalidate()
    naive = identify_friction(wrong, clean)
    fit = identify_friction(wrong, clean, with_inertia=True)
    assert rel_err(naive, ulna7.friction, "Fc").max() > 0.05  # the wrong URDF does show
    assert rel_err(fit, ulna7.friction, "Fc").max() < 0.02
    assert rel_err(fit, ulna7.friction, "Fv").max() < 0.02
    assert fit.inertia.rank == fit.inertia.structural_rank == 48
    assert fit.inertia.n_params == 10 * 7 + 7
    assert 1 < fit.inertia.condition < 1e3
    assert "base parameters excited" in fit.table()


def test_momentum_method_needs_no_acceleration(ulna7, ulna_logs, panda, panda_logs) -> None:
    for robot, (clean, _) in ((ulna7, ulna_logs), (panda, panda_logs)):
        fit = identify_friction_momentum(robot, clean)
        assert rel_err(fit, robot.friction, "Fc").max() < 0.02
        assert rel_err(fit, robot.friction, "Fv").max() < 0.02
    fit = identify_friction_momentum(ulna7, ulna_logs[1])
    assert coverage(fit, ulna7.friction).sum() >= 12


def test_bad_logs_raise_clear_errors(ulna7, ulna_logs) -> None:
    clean, _ = ulna_logs
    with pytest.raises(forceobs.LogError, match="samples"):
        identify_friction(ulna7, clean.slice(0, 20))
    still = forceobs.JointLog(clean.t, np.tile(clean.q[0], (len(clean), 1)),
                              np.zeros_like(clean.v), clean.tau)
    with pytest.raises(forceobs.LogError, match="never moves"):
        identify_friction(ulna7, still)
    with pytest.raises(forceobs.LogError, match="never moves"):
        identify_friction_momentum(ulna7, still)
    with pytest.raises(forceobs.InvalidParameter, match="model"):
        identify_friction(ulna7, clean, model="lugre")


def _write_npz(path: Path, log: forceobs.JointLog, **override) -> None:
    arrays = {"t": log.t, "q": log.q, "v": log.v, "tau": log.tau,
              "joint_names": np.array(log.joint_names)}
    arrays.update(override)
    np.savez(path, **arrays)


def test_cli_identify_writes_json_that_the_observer_loads(tmp_path, ulna7, ulna_logs,
                                                          capsys) -> None:
    _, noisy = ulna_logs
    log_path = tmp_path / "free.npz"
    noisy.save(log_path)
    out = tmp_path / "friction.json"
    assert main(["identify", str(log_path), "--robot", "ulna7", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "Fc  [95% CI]" in table and "joint7" in table
    data = json.loads(out.read_text())
    assert data["kind"] == "coulomb-viscous" and "identification" in data
    model = forceobs.load_friction(str(out), ulna7)
    np.testing.assert_allclose(model.Fc, 3.0, rtol=0.02)
    lo, hi = data["identification"]["joints"]["joint1"]["Fc_ci"]
    assert lo < model.Fc[0] < hi
    est = tmp_path / "est.npz"
    assert main(["observe", str(log_path), "--robot", "ulna7", "--friction", str(out),
                 "--out", str(est)]) == 0


def test_cli_bad_logs_exit_2_without_output(tmp_path, ulna_logs, capsys) -> None:
    clean, _ = ulna_logs
    out = tmp_path / "f.json"
    cases = {
        "short.npz": clean.slice(0, 20),
        "still.npz": forceobs.JointLog(clean.t, np.tile(clean.q[0], (len(clean), 1)),
                                       np.zeros_like(clean.v), clean.tau),
    }
    for name, log in cases.items():
        log.save(tmp_path / name)
    bad_v = clean.v.copy()
    bad_v[100, 2] = np.nan
    _write_npz(tmp_path / "nan.npz", clean, v=bad_v)
    for name in ("short.npz", "still.npz", "nan.npz", "missing.npz"):
        capsys.readouterr()
        rc = main(["identify", str(tmp_path / name), "--robot", "ulna7", "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2, name
        assert err.startswith("forceobs: error:") and err.count("\n") == 1, err
        assert not out.exists()
    assert "row 101" in _run_cli_nan(tmp_path, out)


def _run_cli_nan(tmp_path, out) -> str:
    proc = subprocess.run([sys.executable, "-m", "forceobs", "identify", str(tmp_path / "nan.npz"),
                           "--robot", "ulna7", "--out", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    return proc.stderr


def test_cli_identify_options_name_the_real_cause(tmp_path, ulna_logs, capsys) -> None:
    clean, _ = ulna_logs
    clean.save(tmp_path / "free.npz")
    out = tmp_path / "f.json"
    cases = (
        (["--window", "0"], "--window=0.0"),          # was silently the default window
        (["--method", "momentum", "--window", "0"], "--window=0.0"),
        (["--order", "0"], "--order=0"),
        (["--v-min", "-1"], "--v-min=-1.0"),
        (["--confidence", "1.5"], "--confidence=1.5"),
        # order 20 on a 51-sample window: scipy's fit is ill-conditioned and the "smoothed"
        # velocity is about zero; the error says so instead of "fewer than 30 usable samples"
        (["--order", "20"], "ill-conditioned"),
    )
    for args, needle in cases:
        rc = main(["identify", str(tmp_path / "free.npz"), "--robot", "ulna7", *args,
                   "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and needle in err, (args, err)
        assert "usable samples" not in err
        assert not out.exists()
    # an order that fits the window still identifies the simulated friction (Fc = 3 N m)
    assert main(["identify", str(tmp_path / "free.npz"), "--robot", "ulna7", "--order", "5",
                 "--out", str(out)]) == 0
    np.testing.assert_allclose(forceobs.load_friction(str(out), forceobs.load_robot("ulna7")).Fc,
                               3.0, rtol=0.02)


def test_with_inertia_never_overwrites_a_description_it_did_not_write(tmp_path, capsys):
    from forceobs.io.log import JointLog
    from forceobs.model.sources import shipped_robots_dir

    own = tmp_path / "arm.toml"
    text = (shipped_robots_dir() / "ulna7" / "ulna7.toml").read_text()
    own.write_text(text.replace('urdf = "', f'urdf = "{shipped_robots_dir() / "ulna7"}/'))
    log = tmp_path / "free.npz"
    n = 50
    JointLog(t=np.arange(n) * 1e-3, q=np.zeros((n, 7)), v=np.zeros((n, 7)),
             tau=np.zeros((n, 7))).save(log)
    before = own.read_text()
    for extra in ([], ["--description", str(own)]):      # beside --out, or named: both refused
        assert main(["identify", str(log), "--robot", str(own), "--with-inertia",
                     "--out", str(tmp_path / "arm.json"), *extra]) == 2
        assert "description" in capsys.readouterr().err
    assert own.read_text() == before and not (tmp_path / "arm.json").exists()


@pytest.fixture(scope="module")
def mismatched_runs(ulna7):
    """Two excitation runs of a plant whose friction is Stribeck (a static peak the
    Coulomb-viscous model cannot follow), identified with a URDF whose masses are 20 % off:
    the fit residual is model error, correlated along each trajectory."""
    from forceobs.friction.models import StribeckFriction

    fr = ulna7.friction
    plant = StribeckFriction(ulna7.dof_names, Fc=fr.Fc, Fs=2.0 * fr.Fc,
                             vs=np.full(7, 0.3), Fv=fr.Fv, F0=fr.F0)
    wrong = ulna7.copy()
    for j in range(1, wrong.model.njoints):
        inertia = wrong.model.inertias[j]
        wrong.model.inertias[j] = pin.Inertia(1.2 * inertia.mass, inertia.lever,
                                              1.2 * inertia.inertia)
    runs = [simulate_free(ulna7, excitation(ulna7, seed), 4.0, plant, noise=NOISE, seed=seed)
            for seed in (0, 1)]
    return wrong, runs


@pytest.mark.parametrize("intervals, at_least", [("blocks", 0.9), ("hac", None)])
def test_intervals_hold_on_another_run_despite_model_error(mismatched_runs, intervals,
                                                           at_least):
    """Identify on one run, check on the other: >= 90 % of the other run's Fc and Fv inside
    the stated 95 % intervals with the model-error (blocks) intervals (26 of 28; the nearest
    inside is at 0.8 of its half-width, the nearest outside at 1.03); the noise-only (hac)
    ones hold 19 of 28."""
    robot, runs = mismatched_runs
    fits = [identify_friction(robot, log, intervals=intervals) for log in runs]
    inside = []
    for a, b in ((0, 1), (1, 0)):
        for p in ("Fc", "Fv"):
            x = fits[b].params[p]
            inside.append((fits[a].ci_low[p] <= x) & (x <= fits[a].ci_high[p]))
    share = np.concatenate(inside).mean()
    if at_least is not None:
        assert share >= at_least, share
    else:
        assert share < 0.8, share      # 68 %: the other run's values outside the noise band


class _SlowSine:
    """q_j = q0_j + A_j sin(w_j t + phi_j): every joint slower than ``peak`` rad/s."""

    def __init__(self, nv: int, peak: float, seed: int = 3):
        rng = np.random.default_rng(seed)
        self.w = rng.uniform(1.5, 3.0, nv)
        self.phi = rng.uniform(0, 2 * np.pi, nv)
        self.A = peak / self.w
        self.q0 = rng.uniform(-0.5, 0.5, nv)

    def sample(self, t):
        x = t[:, None] * self.w + self.phi
        return (self.q0 + self.A * np.sin(x), self.A * self.w * np.cos(x),
                -self.A * self.w ** 2 * np.sin(x))


def test_default_v_min_is_three_sigma_of_the_logs_velocity_noise(ulna7, ulna_logs) -> None:
    _, noisy = ulna_logs
    # the log's velocity noise is the 2e-3 rad/s simulated above; with the exact sign nothing
    # else sets the threshold
    fit = identify_friction(ulna7, noisy, velocity_scale=0)
    np.testing.assert_allclose(fit.settings["v_min"], 3 * NOISE[1], rtol=0.15)
    assert fit.settings["v_min_rule"] == "3 x velocity noise"
    assert "left out: samples slower than 0.00" in fit.table()
    # ulna7's preset smooths the sign over 0.01 rad/s: not below twice that
    fit = identify_friction(ulna7, noisy)
    np.testing.assert_allclose(fit.settings["v_min"], 0.02)


def test_slow_motion_well_above_the_noise_is_identified(ulna7) -> None:
    # every joint slower than 0.04 rad/s (below the 0.05 rad/s a fixed threshold would need),
    # 20 times its 2e-3 rad/s velocity noise: the friction of this slow sliding is in the fit
    # (a stiff PD keeps the light joints sliding: Fc = 0.5 N m, wn = 60 rad/s)
    exact = forceobs.CoulombViscous(ulna7.dof_names, 0.5, 0.5)
    log = simulate_free(ulna7, _SlowSine(ulna7.nv, 0.04), 6.0, exact, noise=NOISE, seed=4,
                        wn=60.0)
    fit = identify_friction(ulna7, log, velocity_scale=0)
    assert (fit.samples > 3000).all()
    assert np.abs(fit.params["Fc"] / 0.5 - 1).max() < 0.03, fit.params["Fc"]   # 0.4 % measured
