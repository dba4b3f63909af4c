"""``identify A --validate B``: the ghost force on a run the fit has not seen.

Plant: the true ulna7 (RK4 simulation of its exact model, the ulna7 friction); the observer's
model is ulna7 with link 3 at 2.5 kg instead of 1.7 kg. Ground truth: ``forceobs observe`` on B
with the true and the wrong model at the same gain, its force through ``ghost_figure`` (a path
that shares no code with ``identify``'s validation but the one ghost definition).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from groundtruth import ULNA7_HZ, ULNA7_POSTURE, sum_of_sines

import forceobs
from forceobs.cli import main
from forceobs.observers.uncertainty import ghost_figure
from forceobs.observers.wrench import WrenchEstimate

WRONG = """urdf = "{urdf}"
tool_frame = "tool"
friction = "ulna7"
[armature]
joint1 = 0.4
joint2 = 0.4
joint3 = 0.25
joint4 = 0.25
joint5 = 0.1
joint6 = 0.05
joint7 = 0.05
[inertia]
reference = "com"
[inertia.links.link3]
mass = 2.5
com = [0.0, 0.0, 0.14]
inertia = [0.02, 0.0, 0.0, 0.02, 0.0, 0.003]
"""
K = 50.0


def multisine(seconds: float, scale: float, phase: float):
    return sum_of_sines(seconds, scale * ULNA7_HZ[:, :2],
                        np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.7, 0.8]), ULNA7_POSTURE, phase)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from forceobs.model.sources import shipped_robots_dir
    from forceobs.sim import simulate_reference

    d = tmp_path_factory.mktemp("validate")
    true = forceobs.load_robot("ulna7")
    for name, (seconds, scale, phase) in {"a": (3.0, 1.0, 0.0), "b": (3.0, 0.8, 1.0)}.items():
        log = simulate_reference(true, *multisine(seconds, scale, phase), dt=1e-3,
                                 integrator="rk4", friction="ulna7")
        log.save(d / f"{name}.npz")
    (d / "wrong.toml").write_text(WRONG.format(
        urdf=(shipped_robots_dir() / "ulna7" / "ulna7.urdf").as_posix()))
    return d


def observed_ghost(d, robot: str) -> float:
    """Ghost on run b from `forceobs observe` at gain K, the settled samples (t >= 3 / K)."""
    est = d / f"est-{abs(hash(robot))}.npz"
    assert main(["observe", str(d / "b.npz"), "--robot", robot, "--gain", str(K),
                 "--out", str(est)]) == 0
    e = np.load(est)
    v = forceobs.load_log(d / "b.npz").v
    t = e["t"] - e["t"][0]
    w = WrenchEstimate(e["force"], e["condition"], "tool", "local_world_aligned", "force")
    return ghost_figure(w, v, "moving", t >= 3.0 / K).value


def printed(out: str) -> dict[str, float]:
    rows = {}
    for line in out.splitlines():
        m = re.match(r"\s+(nominal model|nominal inertias|identified model).*?([\d.]+) N$", line)
        if m:
            rows[m.group(1)] = float(m.group(2))
    return rows


def test_validate_prints_what_the_fit_buys_on_the_other_run(runs, capsys):
    d = runs
    assert main(["identify", str(d / "a.npz"), "--robot", str(d / "wrong.toml"),
                 "--with-inertia", "--out", str(d / "fi.json"), "--validate",
                 str(d / "b.npz"), "--validate-gain", str(K)]) == 0
    rows = printed(capsys.readouterr().out)
    assert set(rows) == {"nominal model", "nominal inertias", "identified model"}
    wrong = observed_ghost(d, str(d / "wrong.toml"))
    true = observed_ghost(d, "ulna7")
    ident = observed_ghost(d, str(d / "fi.toml"))
    assert wrong > 5 * true                        # the wrong link mass shows on run b
    assert rows["nominal model"] == pytest.approx(wrong, rel=0.01, abs=0.01)
    assert rows["identified model"] == pytest.approx(ident, rel=0.01, abs=0.01)
    # friction alone cannot make up for a wrong link mass; the identified model can
    assert rows["nominal inertias"] > 0.5 * rows["nominal model"]
    assert rows["identified model"] < 1.2 * true     # measured 0.050 N against 0.052 N


def test_validate_log_of_another_robot_is_a_user_error(runs, tmp_path, capsys):
    other = tmp_path / "short.npz"
    log = forceobs.load_log(runs / "b.npz")
    forceobs.JointLog(log.t, log.q[:, :6], log.v[:, :6], log.tau[:, :6]).save(other)
    out = tmp_path / "f.json"
    assert main(["identify", str(runs / "a.npz"), "--robot", "ulna7", "--out", str(out),
                 "--validate", str(other)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "6" in err
    assert not out.exists()


def test_validate_run_without_a_moving_sample_is_refused_before_any_output(runs, tmp_path,
                                                                          capsys):
    """A validation run at standstill has no sample for the ghost: one line, exit 2, no file
    (its figure would be the mean over nothing)."""
    log = forceobs.load_log(runs / "b.npz")
    still = tmp_path / "still.npz"
    forceobs.JointLog(log.t[:400], np.repeat(log.q[:1], 400, axis=0), np.zeros((400, 7)),
                      np.repeat(log.tau[:1], 400, axis=0)).save(still)
    out = tmp_path / "fi.json"
    assert main(["identify", str(runs / "a.npz"), "--robot", "ulna7", "--out", str(out),
                 "--validate", str(still), "--validate-gain", str(K)]) == 2
    err = capsys.readouterr().err
    assert "--validate" in err and "none of its 400 samples" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("extra", [["--inertia-fit", "projection"],
                                   ["--inertia-fit", "log-cholesky", "--with-inertia",
                                    "--model", "tanh"]])
def test_inertia_fit_without_its_fit_is_refused(runs, tmp_path, capsys, extra):
    """--inertia-fit chooses how inertias are fitted: without --with-inertia, or with a model
    the log-Cholesky fit does not take, it would be silently ignored."""
    out = tmp_path / "fi.json"
    assert main(["identify", str(runs / "a.npz"), "--robot", "ulna7", "--out", str(out),
                 *extra]) == 2
    assert "--inertia-fit" in capsys.readouterr().err
    assert not out.exists()
