"""The README's identify -> observe loop on ulna7, end to end through the CLI.

Ground truth is the simulator's contact wrench (Hunt-Crossley table, stick/slip joint friction
with the ``ulna7`` preset's smoothed sign): the identified friction must give the same force
accuracy as the true model, which needs ``identify`` to keep the preset's sign smoothing.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from forceobs.cli import main


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    d = tmp_path_factory.mktemp("loop")
    assert main(["excite", "--robot", "ulna7", "--out", str(d / "exc.npz"),
                 "--simulate", str(d / "free.npz"), "--period", "4", "--harmonics", "3",
                 "--maxiter", "3", "--samples", "30", "--dt", "0.002",
                 "--sim-dt", "5e-4"]) == 0
    assert main(["simulate", "--robot", "ulna7", "--trajectory", "wipe1", "--dt", "2e-4",
                 "--no-progress", "--out", str(d / "run.npz")]) == 0
    return d


def _force_rmse(d, friction_json):
    out = d / f"est-{friction_json.stem}.npz"
    assert main(["observe", str(d / "run.npz"), "--robot", "ulna7", "--friction",
                 str(friction_json), "--out", str(out)]) == 0
    run, est = np.load(d / "run.npz"), np.load(out)
    c = run["contact"]
    return np.sqrt(np.mean((est["force"][c] - run["wrench"][c, :3]) ** 2, axis=0))


def test_identified_friction_keeps_the_preset_shape(loop):
    fr = loop / "friction.json"
    assert main(["identify", str(loop / "free.npz"), "--robot", "ulna7", "--out", str(fr)]) == 0
    data = json.loads(fr.read_text())
    assert data["velocity_scale"] == 0.01          # the ulna7 preset's tanh(qd / 0.01 rad/s)
    Fc = [j["Fc"] for j in data["joints"].values()]
    assert np.allclose(Fc, 3.0, rtol=5e-3)         # thesis sec. 3.1.4
    rmse = _force_rmse(loop, fr)
    # the README's figures for the true model: 0.0088 / 0.0057 / 0.0122 N
    assert (rmse < 0.03).all(), rmse


def test_exact_sign_is_what_breaks_the_loop(loop):
    fr = loop / "exact.json"
    assert main(["identify", str(loop / "free.npz"), "--robot", "ulna7", "--velocity-scale", "0",
                 "--out", str(fr)]) == 0
    assert json.loads(fr.read_text())["velocity_scale"] == 0.0
    assert (_force_rmse(loop, fr) > 1.0).all()      # issue 13: 2.7 / 2.3 / 5.3 N


def test_bad_velocity_scale_is_a_user_error(loop, capsys):
    rc = main(["identify", str(loop / "free.npz"), "--robot", "ulna7", "--velocity-scale",
               "-1", "--out", str(loop / "x.json")])
    assert rc == 2 and "velocity_scale" in capsys.readouterr().err
    assert not (loop / "x.json").exists()


def test_friction_level_is_pinned_down_where_fc_and_fv_trade_off(loop):
    from forceobs import load_log, load_robot
    from forceobs.identification.friction_id import identify_friction

    robot = load_robot("ulna7")
    fit = identify_friction(robot, load_log(loop / "free.npz", robot))
    # true friction: Fc = Fv = 3 with tanh(qd / 0.01): level = mean(3 |tanh| + 3 |qd|)
    assert np.allclose(fit.level, 3.0 + 3.0 * fit.level_velocity, rtol=5e-3)
    assert (fit.correlation < -0.9).all()
    rel_level = fit.level_stderr / fit.level
    rel_fc = fit.stderr["Fc"] / fit.params["Fc"]
    assert (rel_level < 0.5 * rel_fc).all()
    assert "corr(Fc, Fv)" in fit.table()


def test_fitted_sign_smoothing_is_near_the_simulated_one(loop):
    fr = loop / "fit.json"
    assert main(["identify", str(loop / "free.npz"), "--robot", "ulna7", "--velocity-scale", "fit",
                 "--out", str(fr)]) == 0
    data = json.loads(fr.read_text())
    # the plant's friction is tanh(qd / 0.01); the exact sign would sit at the 1e-4 bound. On
    # this short log the fit lands within a factor of 3 (docs/friction.md: prefer the preset)
    assert 0.0033 < data["velocity_scale"] < 0.03
    assert data["identification"]["settings"]["velocity_scale"] == "fit"
    assert np.allclose([j["Fc"] for j in data["joints"].values()], 3.0, rtol=5e-3)
