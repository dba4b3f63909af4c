"""``forceobs sweep`` end to end with tiny settings (coarse step, short level lists)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from forceobs.cli import build_parser, main

TINY = ["--dt", "1e-3", "--levels", "-2:2:2", "--quiet", "--jobs", "2"]


@pytest.fixture(scope="module")
def sim_log(ulna7, tmp_path_factory) -> Path:
    """One coarse simulation of wipe1, shared by the tests of this module."""
    from forceobs.sim import simulate

    path = tmp_path_factory.mktemp("sim") / "wipe1.npz"
    simulate(ulna7, "wipe1", dt=1e-3, control_dt=1e-3, force=10.0, friction="robot",
             progress=False).save(path)
    return path


@pytest.fixture(scope="module")
def simulated_run(tmp_path_factory) -> tuple[Path, str]:
    """A sweep that simulates by itself (ground truth cached in its out folder)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("run") / "sweep"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["sweep", "--trajectory", "wipe1", *TINY, "--no-view", "--out",
                     str(out)]) == 0
    return out, buf.getvalue()


def test_defaults_are_the_thesis_study() -> None:
    from forceobs.cli.sweep import settings_from_args

    args = build_parser().parse_args(["sweep"])
    s = settings_from_args(args)
    assert s.robot == "ulna7" and s.trajectories == ("wipe1", "wipe2")
    assert s.parameters == ("coulomb",) and s.levels == tuple(float(x) for x in range(-10, 11))
    assert (s.dt, s.control_dt, s.force, s.gain) == (1e-4, 1e-3, 10.0, 1000.0)
    assert 7 * len(s.levels) == 147                      # per-joint runs per trajectory
    args = build_parser().parse_args(["sweep", "--parameter", "all", "--levels", "-20:20:2"])
    s = settings_from_args(args)
    assert set(s.parameters) == {"coulomb", "viscous", "mass", "payload", "offset"}
    assert len(s.levels) == 21 and s.levels[0] == -20.0


def test_help_shows_single_percent_signs(capsys) -> None:
    # argparse %-formats help strings but not the description: neither may show "%%"
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = capsys.readouterr().out
    assert "MAPE reaches 10 % (thesis" in text and "%%" not in text


def test_cli_simulates_and_reports(simulated_run) -> None:
    out, stdout = simulated_run
    for name in ("metrics.csv", "summary.json", "index.html", "fig_4_23_coulomb_mape.png"):
        assert (out / name).is_file()
    assert len(list((out / "cache").glob("sim-wipe1-*.npz"))) == 1
    assert "sensitivity S_mae to coulomb" in stdout and f"report: {out}" in stdout
    summ = json.loads((out / "summary.json").read_text())
    assert summ["settings"]["dt"] == 1e-3 and summ["settings"]["levels"] == [-2.0, 0.0, 2.0]
    # the residual error equals the injected Coulomb error (2 % of 3 N m) on every joint
    for row in summ["residual_check"]:
        assert row["residual_error"] == pytest.approx(0.06, abs=0.005)


@pytest.mark.slow
def test_cli_resume_reuses_simulation_and_parts(simulated_run, monkeypatch, capsys) -> None:  # noqa: E501
    from forceobs.sensitivity import sweep as sweep_mod

    out, _ = simulated_run

    def nope(*a, **k):
        raise AssertionError("recomputed")

    monkeypatch.setattr(sweep_mod.cache, "simulate_ground_truth", nope)
    monkeypatch.setattr(sweep_mod.run, "sweep_parameter", nope)
    assert main(["sweep", "--trajectory", "wipe1", *TINY, "--no-view", "--out", str(out),
                 "--resume"]) == 0
    assert "report:" in capsys.readouterr().out


def test_cli_options_with_a_log(sim_log, tmp_path, capsys) -> None:
    out = tmp_path / "opts"
    assert main(["sweep", "--log", str(sim_log), "--parameter", "payload,mass",
                 "--levels=-4,0,4", "--window", "1.5:3.5", "--joint", "joint3",
                 "--quiet", "--jobs", "1", "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["settings"]["parameters"] == ["payload", "mass"]
    assert summ["settings"]["window"] == [1.5, 3.5]
    assert summ["parts"]["wipe1"]["mass"]["featured"] == "joint3"
    # a payload error shows in z as its weight: S_z about 1 kg x g per 100 %
    s_z = next(r["S"] for r in summ["sensitivity"] if r["parameter"] == "payload"
               and r["axis"] == "z" and r["metric"] == "mae")
    assert s_z == pytest.approx(9.81 / 100, rel=0.1)
    w = summ["ideal"]["wipe1"]["mape_window_s"]
    assert w[0] >= 1.5 and w[1] <= 3.5
    # the nominal run's browser view, or a note saying why it was skipped
    assert (out / "run_wipe1.html").is_file() or any("skipped" in n for n in summ["notes"])
    assert "payload" in capsys.readouterr().out


@pytest.mark.parametrize("argv,word", [
    (["--levels", "5:1:1"], "--levels"),
    (["--levels", "3"], "--levels"),
    (["--parameter", "stiffness"], "stiffness"),
    (["--robot", "nosuchbot"], "nosuchbot"),
    (["--window", "3:1"], "--window"),
    (["--joint", "joint99"], "joint99"),
    (["--gain", "-1"], "--gain"),
    (["--log", "missing.npz"], "missing.npz"),
    (["--method", "rk9"], "rk9"),
    (["--trajectory", "nosuch,wipe1", "--dt", "1e-3", "--levels", "-1,1"], "nosuch"),
])
def test_cli_bad_options_exit_2_with_one_line(argv, word, tmp_path, capsys) -> None:  # noqa: E501
    code = main(["sweep", *argv, "--quiet", "--no-view", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("forceobs") and word in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_cli_subprocess(sim_log, tmp_path) -> None:
    out = tmp_path / "sub"
    p = subprocess.run([sys.executable, "-m", "forceobs", "sweep", "--log", str(sim_log),
                        "--levels", "-2:2:2", "--quiet", "--no-view", "--jobs", "1",
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "report:" in p.stdout and (out / "index.html").is_file()


@pytest.mark.slow
def test_cli_default_out_and_resume_without_out(sim_log, tmp_path, monkeypatch, capsys) -> None:  # noqa: E501
    monkeypatch.chdir(tmp_path)
    args = ["sweep", "--log", str(sim_log), "--levels", "-1,1", "--quiet", "--no-view"]
    assert main(args) == 0
    made = sorted(Path("results").glob("sweep-ulna7-*"))
    assert len(made) == 1 and (made[0] / "summary.json").is_file()
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0               # picks the newest folder
    assert f"report: {made[0]}" in capsys.readouterr().out
    assert sorted(Path("results").glob("sweep-ulna7-*")) == made


@pytest.mark.slow
def test_resume_refuses_a_study_with_other_settings(sim_log, tmp_path, capsys) -> None:  # noqa: E501
    out = tmp_path / "s1"
    base = ["sweep", "--log", str(sim_log), "--quiet", "--no-view", "--jobs", "1"]
    assert main([*base, "--levels", "-1,1", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert main([*base, "--levels", "-2,2", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "other settings" in err and "levels" in err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before                              # the first study is untouched
    assert main([*base, "--levels", "-1,1", "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "no earlier sweep" in capsys.readouterr().err
    assert main([*base, "--levels", "-1,1", "--out", str(out), "--resume"]) == 0


@pytest.mark.slow
def test_resume_without_out_takes_the_newest_matching_folder(sim_log, tmp_path, monkeypatch,
                                                             capsys) -> None:
    import os
    import time

    monkeypatch.chdir(tmp_path)
    base = ["sweep", "--log", str(sim_log), "--quiet", "--no-view", "--jobs", "1"]
    assert main([*base, "--levels", "-1,1", "--out", "results/sweep-ulna7-a"]) == 0
    assert main([*base, "--levels", "-3,3", "--out", "results/sweep-ulna7-b"]) == 0
    now = time.time()
    os.utime("results/sweep-ulna7-a", (now - 100, now - 100))   # b is the newest
    capsys.readouterr()
    assert main([*base, "--levels", "-1,1", "--resume"]) == 0    # matches a, not b
    assert "report: results/sweep-ulna7-a" in capsys.readouterr().out
    assert main([*base, "--levels", "-5,5", "--resume"]) == 2    # matches neither
    err = capsys.readouterr().err
    assert "2 earlier" in err and "other settings" in err
    assert json.loads(Path("results/sweep-ulna7-b/summary.json").read_text())[
        "settings"]["levels"] == [-3.0, 3.0]


def test_json_trajectory_names_the_cache_files(ulna7, tmp_path) -> None:
    from forceobs.sim import WipingTask, simulate

    task = WipingTask([[-0.05, 0.0], [0.05, 0.0]], height=0.1,
                      durations=[0.4, 0.3, 0.5, 0.3, 0.3], name="my_traj")
    log = simulate(ulna7, task, dt=1e-3, control_dt=1e-3, progress=False)
    assert isinstance(log.settings["trajectory"], dict)  # a JSON task is stored whole
    log.save(tmp_path / "mt.npz")
    out = tmp_path / "s"
    assert main(["sweep", "--log", str(tmp_path / "mt.npz"), "--levels", "-1,1", "--quiet",
                 "--no-view", "--jobs", "1", "--window-margin", "0.1", "--out", str(out)]) == 0
    names = [p.name for p in (out / "cache").glob("part-*.npz")]
    assert len(names) == 1 and names[0].startswith("part-my_traj-coulomb-"), names
    assert json.loads((out / "summary.json").read_text())["settings"]["trajectories"] == [
        "my_traj"]


def test_printed_and_reported_timings_agree(sim_log, tmp_path, capsys) -> None:
    import re

    out = tmp_path / "t"
    assert main(["sweep", "--log", str(sim_log), "--levels", "-1,1", "--quiet", "--no-view",
                 "--jobs", "1", "--out", str(out)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("time: "))
    printed = {k: float(v) for k, v in re.findall(r"(\w+) ([\d.]+) s", line)}
    timings = json.loads((out / "summary.json").read_text())["timings"]
    assert set(printed) == {k[:-2] for k in timings}
    for key, value in timings.items():
        assert printed[key[:-2]] == pytest.approx(value, abs=0.006)
    assert timings["total_s"] >= timings["sweep_s"] + timings["report_s"] - 1e-6
    html = (out / "index.html").read_text()
    assert f"total_s {timings['total_s']:.2f} s" in html


def test_friction_studies_on_a_robot_without_preset_say_what_to_pass(tmp_path, capsys) -> None:  # noqa: E501
    assert main(["sweep", "--robot", "double_pendulum", "--quiet", "--no-view",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'double_pendulum' has no friction preset" in err
    assert "--parameter mass" in err and "e.g. --friction robot on ulna7" not in err
    assert not (tmp_path / "x").exists()


def test_sweep_refuses_a_diverging_forward_euler(tmp_path, capsys) -> None:
    assert main(["sweep", "--method", "euler", "--gain", "10000", "--quiet", "--no-view",
                 "--out", str(tmp_path / "x")]) == 2
    assert "K h = 10" in capsys.readouterr().err


def test_an_unknown_trajectory_leaves_no_folder(tmp_path, monkeypatch, capsys):
    """The name is checked before the output folder (and its cache) is made."""
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", "--trajectory", "wipe9", "--quiet"]) == 2
    assert "wipe9" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_users_cache_folder_is_never_written_into(tmp_path, capsys):
    """`--out` holding a cache/ of the user's: refused before any work, the file unchanged."""
    out = tmp_path / "mine"
    (out / "cache").mkdir(parents=True)
    (out / "cache" / "settings.json").write_text("my precious")
    assert main(["sweep", "--trajectory", "wipe1", *TINY, "--no-view", "--out", str(out)]) == 2
    assert "cache/" in capsys.readouterr().err
    assert (out / "cache" / "settings.json").read_text() == "my precious"
    assert sorted(p.name for p in out.rglob("*")) == ["cache", "settings.json"]


@pytest.mark.parametrize("levels", ["-200,-100,0", "-100:0:50"])
def test_levels_at_or_below_minus_100_percent_are_refused(levels, capsys):
    """-100 % of a link mass is no link; below it a negative mass (was: a normal-looking report)."""
    assert main(["sweep", "--parameter", "mass", "--levels", levels, "--quiet"]) == 2
    assert "-100" in capsys.readouterr().err


def test_resume_refuses_the_study_of_another_log(sim_log, tmp_path, capsys) -> None:
    """The same trajectory name, other signals (a 30 % heavier push): --resume must not reuse
    the parts of the first log (it did: the settings held only the trajectory's name)."""
    from forceobs.io.log import load_log

    other = tmp_path / "b" / "wipe1.npz"
    other.parent.mkdir()
    log = load_log(sim_log)
    log.tau = log.tau * 1.3
    log.save(other)
    out = tmp_path / "s"
    base = ["--levels", "-1,1", "--quiet", "--no-view", "--jobs", "1", "--out", str(out)]
    assert main(["sweep", "--log", str(sim_log), *base]) == 0
    capsys.readouterr()
    assert main(["sweep", "--log", str(other), *base, "--resume"]) == 2
    assert "logs" in capsys.readouterr().err


def _ideal_force_mae(out: Path) -> list[float]:
    force = json.loads((out / "summary.json").read_text())["ideal"]["wipe1"]["table_4_2_force"]
    return [force[a]["mae"] for a in "xyz"]


def test_a_friction_file_edited_in_place_is_simulated_again(ulna7, tmp_path, capsys) -> None:
    """The cache follows the friction's numbers, not the file's name (issue 22)."""
    friction = tmp_path / "f.json"
    data = ulna7.friction.to_dict()
    friction.write_text(json.dumps(data))
    argv = ["sweep", "--trajectory", "wipe1", *TINY, "--no-view", "--friction", str(friction)]
    out = tmp_path / "D"
    assert main([*argv, "--out", str(out)]) == 0
    for joint in data["joints"].values():         # twice the friction, same file name
        joint["Fc"] *= 2.0
        joint["Fv"] *= 2.0
    friction.write_text(json.dumps(data))
    # --resume continues only the same study: the friction's numbers differ, refused
    assert main([*argv, "--out", str(out), "--resume"]) == 2
    assert "friction" in capsys.readouterr().err
    assert main([*argv, "--out", str(out)]) == 0
    assert len(list((out / "cache").glob("sim-wipe1-*.npz"))) == 2
    fresh = tmp_path / "E"
    assert main([*argv, "--out", str(fresh)]) == 0
    # the observer's friction is the simulation's: the ideal case tracks within centinewtons
    # (a stale simulation with half the friction: errors of several newtons)
    again, new = _ideal_force_mae(out), _ideal_force_mae(fresh)
    assert max(new) < 0.1
    assert again == pytest.approx(new, rel=1e-9, abs=1e-12)
