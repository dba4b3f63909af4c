"""Fourier excitation: derivatives, limits, conditioning and the `forceobs excite` command."""

from __future__ import annotations

import numpy as np

import forceobs
from forceobs.cli import main
from forceobs.identification.excitation import FourierTrajectory, design_excitation


def test_fourier_derivatives_by_finite_differences() -> None:
    rng = np.random.default_rng(0)
    traj = FourierTrajectory(np.array([0.1, -0.2]), rng.normal(size=(2, 3)),
                             rng.normal(size=(2, 3)), 2.5)
    t = np.linspace(0, 5, 20001)
    q, v, a = traj.sample(t)
    h = t[1] - t[0]
    # central differences' truncation h^2/6 |x'''|: measured 7.5e-7 and 5.3e-6; 10x margin
    np.testing.assert_allclose(np.gradient(q, h, axis=0)[1:-1], v[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(v, h, axis=0)[1:-1], a[1:-1], atol=1e-4)
    # periodic, centred on q0
    np.testing.assert_allclose(traj.sample([0.0])[0], traj.sample([2.5])[0], atol=1e-12)
    np.testing.assert_allclose(q[t < 2.5].mean(0), [0.1, -0.2], atol=1e-3)


def test_design_respects_limits_and_improves_conditioning(panda) -> None:
    # without the clearance checks every joint reaches one of its limits
    ex = design_excitation(panda, period=4.0, harmonics=2, samples=30, maxiter=2, a_max=8.0,
                           floor=None, self_collision=False)
    q, v, a = ex.trajectory.sample(np.linspace(0, 4, 4001))
    lo, hi = panda.lower_limits, panda.upper_limits
    mid, half = 0.5 * (lo + hi), 0.45 * (hi - lo)
    assert (np.abs(q - mid) <= half + 1e-9).all()
    assert (np.abs(v) <= 0.9 * panda.velocity_limits + 1e-9).all()
    assert (np.abs(a) <= 8.0 + 1e-9).all()
    # every joint reaches one of its limits (the amplitude is used, not wasted)
    used = np.max(np.stack([np.abs(q - mid).max(0) / half,
                            np.abs(v).max(0) / (0.9 * panda.velocity_limits),
                            np.abs(a).max(0) / 8.0]), axis=0)
    np.testing.assert_allclose(used, 1.0, rtol=3e-3)
    assert ex.condition <= ex.initial_condition
    assert ex.condition < 500 and ex.base_rank == 48


def test_cli_excite_writes_a_log_the_identifier_reads(tmp_path, ulna7, capsys) -> None:
    out = tmp_path / "exc.npz"
    rc = main(["excite", "--robot", "ulna7", "--period", "3", "--harmonics", "2",
               "--samples", "30", "--maxiter", "1", "--out", str(out)])
    assert rc == 0
    assert "condition number" in capsys.readouterr().out
    log = forceobs.load_log(out, ulna7)
    traj = FourierTrajectory.from_dict(log.settings["trajectory"])
    q, v, a = traj.sample(log.t)
    np.testing.assert_allclose(log.q, q)
    np.testing.assert_allclose(np.load(out)["a"], a)
    # tau is the rigid-body feedforward M a + C v + g of the reference
    k = 123
    np.testing.assert_allclose(log.tau[k], ulna7.dynamics.inverse_dynamics(q[k], v[k], a[k]),
                               atol=1e-9)
    assert main(["excite", "--robot", "ulna7", "--period", "-1", "--out", str(out)]) == 2
    # a bad --simulate name is refused before anything is written
    other = tmp_path / "other.npz"
    assert main(["excite", "--robot", "ulna7", "--period", "3", "--harmonics", "2",
                 "--samples", "30", "--maxiter", "1", "--out", str(other),
                 "--simulate", str(tmp_path / "meas.txt")]) == 2
    assert "--simulate" in capsys.readouterr().err and not other.exists()


def test_cli_excite_simulate_identify_loop(tmp_path, ulna7, capsys) -> None:
    """excite -> the project's simulator (forceobs.sim, RK4) -> identify, all from the CLI."""
    ref, meas, out = tmp_path / "ref.npz", tmp_path / "meas.npz", tmp_path / "f.json"
    assert main(["excite", "--robot", "ulna7", "--period", "3", "--harmonics", "3",
                 "--samples", "40", "--maxiter", "2", "--out", str(ref), "--simulate", str(meas),
                 "--sim-dt", "1e-3", "--integrator", "rk4"]) == 0
    assert main(["identify", str(meas), "--robot", "ulna7", "--out", str(out)]) == 0
    fit = forceobs.load_friction(str(out), ulna7)
    np.testing.assert_allclose(fit.Fc, ulna7.friction.Fc, rtol=0.02)
    np.testing.assert_allclose(fit.Fv, ulna7.friction.Fv, rtol=0.02)


def test_excite_options_are_checked_before_any_work(tmp_path, capsys) -> None:
    out = tmp_path / "exc.npz"
    for opt, value, needle in (("--seed", "-1", "--seed=-1"), ("--a-max", "0", "--a-max=0.0"),
                               ("--duration", "0", "--duration=0.0"),
                               ("--a-max", "nan", "--a-max=nan"), ("--dt", "0", "--dt=0.0"),
                               ("--period", "-2", "--period=-2.0"),
                               ("--margin", "1.5", "--margin=1.5")):
        rc = main(["excite", "--robot", "ur5", opt, value, "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and needle in err, err
        assert not out.exists()


def test_excite_refuses_a_trajectory_that_cannot_move(tmp_path, capsys) -> None:
    # example-robot-data's double pendulum has position limits [0, 0]: any admissible trajectory
    # is still, so the regressor is singular; this must not be written as an excitation
    robot = forceobs.load_robot("double_pendulum")
    assert (robot.upper_limits == robot.lower_limits).all()
    out = tmp_path / "exc.npz"
    rc = main(["excite", "--robot", "double_pendulum", "--harmonics", "2", "--samples", "20",
               "--maxiter", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "does not excite" in err and "no position range" in err
    assert not out.exists()
