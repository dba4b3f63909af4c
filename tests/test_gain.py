"""``--gain auto``: noise estimate, predicted residual noise and the gain choice.

Ground truth: logs built in the test with known white noise, and the observer's own residual
measured over many samples (a Monte-Carlo check of the closed-form noise prediction).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.observers import estimate_residual
from forceobs.observers.gain import choose_gain, estimate_noise, predicted_noise

Q0 = np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])


def rest_log(robot, rng, sigma_v, sigma_tau, duration=4.0, dt=1e-3):
    """The arm holding still, torque = gravity: any residual is noise."""
    q0 = robot.neutral() + Q0
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    v = sigma_v * rng.standard_normal((n, robot.nv))
    tau = g + sigma_tau * rng.standard_normal((n, robot.nv))
    return forceobs.JointLog(t, np.tile(q0, (n, 1)), v, tau)


def moving_log(robot, rng, sigma_v, sigma_tau, dt=1e-3):
    """Smooth sinusoidal motion with white noise on v and tau (for the noise estimate)."""
    t = np.arange(4001) * dt
    w = 2 * np.pi * np.linspace(0.3, 0.9, robot.nv)
    q = robot.neutral() + Q0 + 0.3 * np.sin(np.outer(t, w))
    v = 0.3 * w * np.cos(np.outer(t, w)) + sigma_v * rng.standard_normal(q.shape)
    tau = 5 * np.sin(np.outer(t, 1.3 * w)) + sigma_tau * rng.standard_normal(q.shape)
    return forceobs.JointLog(t, q, v, tau)


def test_noise_estimate_recovers_white_noise_on_a_moving_log(ulna7, rng):
    log = moving_log(ulna7, rng, 0.003, 0.04)
    noise = estimate_noise(log, (0.0, 4.0))
    assert np.allclose(noise.sigma_v, 0.003, rtol=0.06)
    assert np.allclose(noise.sigma_tau, 0.04, rtol=0.06)
    assert noise.dt == pytest.approx(1e-3) and noise.samples == 4001


@pytest.mark.parametrize("K", [20.0, 300.0])
def test_predicted_noise_matches_the_observer(ulna7, rng, K):
    log = rest_log(ulna7, rng, 2e-3, 0.05)
    r = estimate_residual(ulna7, log, gain=K, friction=None)
    measured = r[len(r) // 4:].std(axis=0)          # after the start-up
    noise = estimate_noise(log, (0.0, 4.0))
    m = pin.crba(ulna7.model, ulna7.model.createData(), log.q[0])
    m = np.triu(m) + np.triu(m, 1).T
    pred = predicted_noise(noise, m ** 2, np.full(ulna7.nv, K))
    assert np.allclose(pred, measured, rtol=0.12), (pred, measured)


def test_noise_free_log_gets_the_asked_bandwidth(ulna7, rng):
    log = rest_log(ulna7, rng, 0.0, 0.0)
    choice = choose_gain(ulna7, log, bandwidth=8.0, friction=None)
    assert np.allclose(choice.gain, 2 * np.pi * 8.0)
    assert choice.ghost < 1e-6


def test_noisy_log_lowers_the_gain_until_noise_is_half_the_floor(ulna7, rng):
    log = rest_log(ulna7, rng, 2e-3, 0.05, duration=6.0)
    choice = choose_gain(ulna7, log, bandwidth=20.0, friction=None, free=(0.0, 6.0))
    k_max = 2 * np.pi * 20.0
    low = choice.gain < k_max
    assert low[:4].all()                   # velocity noise through the heavy joints' M dominates
    # independent check: the observer's own residual at the chosen gains
    r = estimate_residual(ulna7, log, gain=choice.gain, friction=None)
    measured = r[len(r) // 3:].std(axis=0)
    budget = 0.5 * np.maximum(choice.floor, choice.noise.sigma_tau)
    assert (measured < 1.15 * budget).all(), (measured, budget)
    # and at twice the gain the budget is exceeded: the choice is the largest one that fits
    r2 = estimate_residual(ulna7, log, gain=np.minimum(2 * choice.gain, k_max), friction=None)
    assert (r2[len(r2) // 3:].std(axis=0) > budget)[low].all()
    assert choice.ghost_requested > choice.ghost > 0
    assert "expected ghost force at tool" in choice.summary()


def test_bad_bandwidth_and_short_stretch(ulna7, rng):
    log = rest_log(ulna7, rng, 1e-3, 0.01, duration=1.0)
    with pytest.raises(forceobs.InvalidParameter, match="bandwidth"):
        choose_gain(ulna7, log, bandwidth=400.0)        # above a quarter of 1 kHz
    with pytest.raises(forceobs.InvalidParameter, match="free"):
        choose_gain(ulna7, log, free=(0.0, 0.01))
    with pytest.raises(forceobs.InvalidParameter, match="gain"):
        estimate_residual(ulna7, log, gain="fast")


def test_cli_gain_auto(ulna7, rng, tmp_path, capsys):
    path = rest_log(ulna7, rng, 1e-3, 0.02).save(tmp_path / "rest.npz")
    out = tmp_path / "est.npz"
    assert main(["observe", str(path), "--robot", "ulna7", "--friction", "none", "--gain", "auto",
                 "--bandwidth", "5", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "gain auto" in err and "expected ghost force" in err
    import json
    settings = json.loads(str(np.load(out)["settings"]))
    assert len(settings["gain"]) == 7 and settings["gain_auto"]["requested_hz"] == 5.0
    for bad, word in ((["--gain", "1000", "--bandwidth", "5"], "bandwidth"),
                      (["--gain", "1,2"], "gain"), (["--gain", "auto", "--free", "3"], "free"),
                      (["--deadband", "-1"], "deadband")):
        rc = main(["observe", str(path), "--robot", "ulna7", "--out", str(tmp_path / "x.npz"),
                   *bad])
        assert rc == 2 and word in capsys.readouterr().err
        assert not (tmp_path / "x.npz").exists()


def test_predicted_ghost_includes_the_model_error_on_a_held_out_stretch(ulna7):
    """A plant 15 % heavier than the model, a periodic motion (exact inverse dynamics of the
    plant, no noise): --gain auto on the first half predicts the ghost of the second half from
    the residual it measured (model error, not noise: the noise alone predicts ~0)."""
    from forceobs.observers import WrenchEstimator
    from forceobs.observers.gain import predicted_ghost

    plant = ulna7.copy()
    for j in range(1, plant.model.njoints):
        inertia = plant.model.inertias[j]
        plant.model.inertias[j] = pin.Inertia(1.15 * inertia.mass, inertia.lever,
                                              1.15 * inertia.inertia)
    dt = 2e-3
    t = np.arange(4001) * dt
    w = 2 * np.pi * np.array([0.5, 1.0, 0.5, 1.0, 1.5, 0.5, 1.0])   # all periodic in 2 s
    q = ulna7.neutral() + Q0 + 0.4 * np.sin(np.outer(t, w))
    v = 0.4 * w * np.cos(np.outer(t, w))
    a = -0.4 * w ** 2 * np.sin(np.outer(t, w))
    tau = plant.dynamics.rnea_batch(q, v, a)
    log = forceobs.JointLog(t, q, v, tau)
    choice = choose_gain(ulna7, log, free=(0.0, 4.0), friction=None, torque_hold="linear")
    # the innovations' noise estimate reads a smooth model error as a little noise (0.6 % of
    # the ghost here, measured): the noise alone is no prediction of the ghost
    assert choice.ghost_noise < 0.05 * choice.ghost
    r = estimate_residual(ulna7, log, gain=choice.gain, friction=None, torque_hold="linear")
    est = WrenchEstimator(ulna7)
    e = est.batch(q, r)
    held = (t > 4.0) & (e.condition < 20) & (np.abs(v).max(axis=1) > 0.01)
    measured = np.sqrt(np.mean(np.sum(e.values[held] ** 2, axis=1)))
    second = t > 4.0
    predicted = predicted_ghost(est, q[second], v[second], choice.model_error)
    assert predicted == pytest.approx(measured, rel=0.15)


def test_predicted_ghost_range_holds_the_ghost_of_another_stretch(ulna7):
    """A residual whose level wanders along the run (AR(1), correlation time 20 samples, a
    known covariance between joints): the range stated from one stretch holds the ghost
    measured on another stretch as long, with another draw, in 35 of 40 draws (95 % stated),
    and it is not vacuous (its half-width is about half the prediction)."""
    from forceobs.observers import WrenchEstimator
    from forceobs.observers.gain import predicted_ghost, predicted_ghost_range

    est = WrenchEstimator(ulna7)
    n = 240
    t = np.arange(n) * 0.01
    w = 2 * np.pi * np.array([0.5, 1.0, 0.5, 1.0, 1.5, 0.5, 1.0])
    q = ulna7.neutral() + Q0 + 0.4 * np.sin(np.outer(t, w))
    v = 0.4 * w * np.cos(np.outer(t, w))
    L = np.tril(np.full((7, 7), 0.3)) + np.diag(np.linspace(1.0, 0.3, 7))   # joints correlated
    rho = np.exp(-1 / 20)

    def draw(rng):
        e = rng.normal(size=(n, 7)) @ L.T
        r = np.empty_like(e)
        r[0] = e[0]
        for k in range(1, n):
            r[k] = rho * r[k - 1] + np.sqrt(1 - rho ** 2) * e[k]
        return r

    rng = np.random.default_rng(5)
    inside, widths = 0, []
    for _ in range(40):
        r1, r2 = draw(rng), draw(rng)
        lo, hi = predicted_ghost_range(est, q, v, r1)
        e = est.batch(q, r2)
        on = (e.condition < 20) & (np.abs(v).max(axis=1) > 0.01)
        measured = np.sqrt(np.mean(np.sum(e.values[on, :3] ** 2, axis=1)))
        inside += lo <= measured <= hi
        widths.append((hi - lo) / 2 / predicted_ghost(est, q, v, r1.T @ r1 / n))
    assert inside >= 33, inside                      # 35 measured
    assert np.median(widths) < 0.7, np.median(widths)  # 0.48 measured
