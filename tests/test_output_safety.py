"""No command loses a user's file (issue 22): an output equal to an input, a file forceobs did not
write (or that was changed since), another command's output folder, an untrusted marker, and an
output location that cannot be written are refused with exit 2 before any work; a failing sweep
leaves nothing behind."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

import forceobs
from forceobs.cli import main
from forceobs.io.files import FILES_MARKER, MARKER, output_folder


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """A 0.3 s log of ulna7 held still (gravity torques), written by JointLog.save."""
    from forceobs.io.log import JointLog

    robot = forceobs.load_robot("ulna7")
    n = 300
    t = np.arange(n) * 1e-3
    q = np.tile(np.array([0.0, 0.3, 0.0, 0.8, 0.0, 0.4, 0.0]), (n, 1))
    tau = np.array([robot.gravity(qk) for qk in q]) if hasattr(robot, "gravity") else \
        np.zeros((n, robot.nv))
    path = tmp_path_factory.mktemp("log") / "run.npz"
    JointLog(t=t, q=q, v=np.zeros((n, robot.nv)), tau=tau).save(path)
    return path


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


# ------------------------------------------------------------------ output == input
def test_observe_refuses_to_overwrite_its_own_log(run_log, tmp_path, capsys):
    log = _copy(run_log, tmp_path / "run.npz")
    before = log.read_bytes()
    assert main(["observe", str(log), "--robot", "ulna7", "--out", str(log)]) == 2
    msg = _one_error_line(capsys)
    assert "same file as the input LOG" in msg and "run.npz" in msg
    assert log.read_bytes() == before
    assert main(["observe", str(log), "--robot", "ulna7", "--out", str(log),
                 "--overwrite"]) == 2                   # not even with --overwrite
    assert log.read_bytes() == before


@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_an_output_linked_to_the_input_is_the_input(run_log, tmp_path, capsys, link):
    log = _copy(run_log, tmp_path / "run.npz")
    other = tmp_path / "other.npz"
    (os.symlink if link == "symlink" else os.link)(log, other)
    before = log.read_bytes()
    assert main(["observe", str(log), "--robot", "ulna7", "--out", str(other),
                 "--overwrite"]) == 2
    assert "same file as the input LOG" in _one_error_line(capsys)
    assert log.read_bytes() == before


@pytest.mark.parametrize("argv", [
    ["localize", "{log}", "--robot", "ulna7", "--particles", "20", "--out", "{log}"],
    ["detect", "{log}", "--robot", "ulna7", "--out", "{log}"],
    ["pair", "estimate", "{log}", "--out", "{log}"],
])
def test_other_commands_refuse_to_overwrite_their_input(argv, run_log, tmp_path, capsys):
    log = _copy(run_log, tmp_path / "run.npz")
    if argv[0] == "pair":                               # an F/T log: 20 readings of 50 N down
        reading = np.tile([0.0, 0.0, -50.0, 0.0, 0.0, 0.0], (20, 1))
        np.savez(log, t=np.arange(20) * 1e-3, reading=reading)
    before = log.read_bytes()
    assert main([a.format(log=log) for a in argv]) == 2
    assert "same file as the input" in _one_error_line(capsys)
    assert log.read_bytes() == before


def test_view_html_takes_an_html_name_only(run_log, tmp_path, capsys):
    log = _copy(run_log, tmp_path / "run.npz")
    before = log.read_bytes()
    assert main(["view", str(log), "--robot", "ulna7", "--html", str(log)]) == 2
    assert ".html" in _one_error_line(capsys)
    assert log.read_bytes() == before


def test_identify_refuses_to_replace_the_column_map(free_log, tmp_path, capsys):
    """A header-less CSV of a free motion that identify fits: only the map name is wrong."""
    with np.load(free_log) as d:
        table = np.column_stack([d["t"], d["q"], d["v"], d["tau"]])
    csv = tmp_path / "vendor.csv"
    np.savetxt(csv, table, delimiter=",")
    cmap = tmp_path / "map.json"
    text = json.dumps({"columns": {"t": 0, "q": "1:8", "v": "8:15", "tau": "15:22"}})
    cmap.write_text(text)
    argv = ["identify", str(csv), "--robot", "ulna7", "--columns", str(cmap), "--v-min", "0"]
    assert main([*argv, "--out", str(cmap)]) == 2
    assert "same file as the input --columns" in _one_error_line(capsys)
    assert cmap.read_text() == text
    assert main([*argv, "--out", str(tmp_path / "f.json")]) == 0   # the map itself is fine
    capsys.readouterr()


# ------------------------------------------------------------------ the single-file rule
def test_a_users_file_is_replaced_only_with_overwrite(run_log, tmp_path, capsys):
    out = tmp_path / "est.npz"
    out.write_text("mine")
    argv = ["observe", str(run_log), "--robot", "ulna7", "--out", str(out)]
    assert main(argv) == 2
    msg = _one_error_line(capsys)
    assert "est.npz" in msg and "did not write" in msg and "--overwrite" in msg
    assert out.read_text() == "mine" and not (tmp_path / FILES_MARKER).exists()
    assert main([*argv, "--overwrite"]) == 0
    with np.load(out) as d:
        assert d["residual"].shape == (300, 7)
    capsys.readouterr()


def test_our_file_is_replaced_but_not_once_the_user_changed_it(run_log, tmp_path, capsys):
    out = tmp_path / "est.csv"
    argv = ["observe", str(run_log), "--robot", "ulna7", "--out", str(out)]
    assert main(argv) == 0
    marker = json.loads((tmp_path / FILES_MARKER).read_text())
    assert marker["files"]["est.csv"] == {"command": "observe", "sha256": _sha(out)}
    assert main(argv) == 0                              # ours, unchanged: replaced
    with out.open("a") as fh:                           # the user's edit
        fh.write("# my note\n")
    edited = out.read_text()
    capsys.readouterr()
    assert main(argv) == 2
    assert "changed since" in _one_error_line(capsys)
    assert out.read_text() == edited


def test_a_marker_not_ours_makes_nothing_ours(run_log, tmp_path, capsys):
    """A user's own marker file, or ours edited by hand (a file added with its true digest), does
    not let a command replace the file; the marker file itself is left alone."""
    out = tmp_path / "est.npz"
    out.write_text("mine")
    hand = {"written_by": "forceobs", "format": 2,
            "files": {"est.npz": {"command": "observe", "sha256": _sha(out)}}, "check": "0" * 64}
    for text in ("my notes", json.dumps(hand)):
        (tmp_path / FILES_MARKER).write_text(text)
        assert main(["observe", str(run_log), "--robot", "ulna7", "--out", str(out)]) == 2
        assert "did not write" in _one_error_line(capsys)
        assert out.read_text() == "mine" and (tmp_path / FILES_MARKER).read_text() == text


def test_tilde_is_the_home_folder(run_log, tmp_path, monkeypatch, capsys):
    home = tmp_path / "home"
    home.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(work)
    assert main(["observe", str(run_log), "--robot", "ulna7", "--out=~/x.npz"]) == 0
    assert (home / "x.npz").is_file() and not (work / "~").exists()
    capsys.readouterr()


def test_an_output_under_a_file_or_a_dangling_link_is_refused(run_log, tmp_path, capsys):
    (tmp_path / "f").write_text("keep")
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    for out, why in ((tmp_path / "f" / "est.npz", "which is a file"),
                     (tmp_path / "dangling" / "est.npz", "symlink to nothing")):
        assert main(["observe", str(run_log), "--robot", "ulna7", "--out", str(out)]) == 2
        assert why in _one_error_line(capsys)
    assert (tmp_path / "f").read_text() == "keep" and not (tmp_path / "nowhere").exists()


def test_excite_checks_the_simulator_step_before_writing(tmp_path, capsys, monkeypatch):
    def _must_not_run(*a, **k):
        raise AssertionError("the excitation was designed although --sim-dt is bad")

    monkeypatch.setattr("forceobs.identification.excitation.design_excitation", _must_not_run)
    out = tmp_path / "exc.npz"
    assert main(["excite", "--robot", "ulna7", "--out", str(out), "--simulate",
                 str(tmp_path / "sim.npz"), "--sim-dt", "0.003", "--dt", "0.01"]) == 2
    assert "--sim-dt" in _one_error_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ------------------------------------------------------------------ identify --with-inertia
@pytest.fixture(scope="module")
def free_log(tmp_path_factory):
    """2 s of two-sine free motion of ulna7 (RK4 simulation, its friction preset)."""
    from forceobs.sim import simulate_reference

    robot = forceobs.load_robot("ulna7")
    t = np.arange(0, 2.0, 1e-3)
    w = 2 * np.pi * np.array([0.7, 0.9, 0.6, 0.8, 1.1, 1.2, 1.3])
    amp = np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.7, 0.8])
    q = amp * np.sin(np.outer(t, w)) + np.array([0, 0.3, 0, 0.8, 0, 0.4, 0])
    v = amp * w * np.cos(np.outer(t, w))
    a = -amp * w**2 * np.sin(np.outer(t, w))
    log = simulate_reference(robot, t, q, v, a, dt=1e-3, integrator="rk4", friction="ulna7")
    path = tmp_path_factory.mktemp("free") / "free.npz"
    log.save(path)
    return path


def test_with_inertia_owns_a_description_by_its_digest_not_its_text(free_log, tmp_path, capsys):
    desc = tmp_path / "fi.toml"
    users = '# made by hand, not by "forceobs identify --with-inertia"\nurdf = "x.urdf"\n'
    desc.write_text(users)
    argv = ["identify", str(free_log), "--robot", "ulna7", "--with-inertia", "--v-min", "0",
            "--out", str(tmp_path / "fi.json")]
    assert main(argv) == 2
    msg = _one_error_line(capsys)
    assert "--description" in msg and "fi.toml" in msg
    assert desc.read_text() == users and not (tmp_path / "fi.json").exists()
    desc.unlink()
    assert main(argv) == 0                               # written by us ...
    marker = json.loads((tmp_path / FILES_MARKER).read_text())
    assert marker["files"]["fi.toml"]["sha256"] == _sha(desc)
    assert main(argv) == 0                               # ... so replaced by a re-run
    capsys.readouterr()


# ------------------------------------------------------------------ output folders
def _ours(folder: Path, command: str, files: dict[str, str]) -> None:
    with output_folder(folder, command=command) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text)


def test_one_folder_command_does_not_take_anothers_folder(tmp_path, capsys, monkeypatch):
    out = tmp_path / "D"
    _ours(out, "sweep", {"summary.json": "{}", "index.html": "<html/>", "a.png": "png"})
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def _must_not_run(*a, **k):
        raise AssertionError("the demo ran although --out is a sweep's folder")

    monkeypatch.setattr("forceobs.sim.rigs.pair.simulate", _must_not_run)
    assert main(["pair", "demo", "--phase-duration", "0.4", "--environment", "static",
                 "--no-plots", "--out", str(out)]) == 2
    assert "forceobs sweep" in _one_error_line(capsys)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_changed_file_of_ours_is_neither_replaced_nor_removed(tmp_path):
    out = tmp_path / "D"
    _ours(out, "sweep", {"a.png": "1", "b.png": "1"})
    (out / "b.png").write_text("my annotated figure")
    with pytest.raises(forceobs.errors.InvalidParameter, match="b.png.*changed since"):
        _ours(out, "sweep", {"a.png": "2"})            # b.png would be stale: not removed
    assert (out / "b.png").read_text() == "my annotated figure"
    assert (out / "a.png").read_text() == "1"


@pytest.mark.parametrize("marker", [
    "not json",
    json.dumps({"written_by": "forceobs", "files": ["n.txt"]}),        # old or hand-made
    "hand-edited",
])
def test_an_untrusted_folder_marker_deletes_nothing(tmp_path, marker):
    out = tmp_path / "D"
    _ours(out, "sweep", {"a.png": "1"})
    (out / "n.txt").write_text("keep")
    if marker == "hand-edited":                        # our marker with the user's file added
        data = json.loads((out / MARKER).read_text())
        data["files"]["n.txt"] = _sha(out / "n.txt")
        marker = json.dumps(data)
    (out / MARKER).write_text(marker)
    with pytest.raises(forceobs.errors.InvalidParameter, match="will not trust"):
        _ours(out, "sweep", {"b.png": "1"})
    assert (out / "n.txt").read_text() == "keep" and (out / MARKER).read_text() == marker


def test_a_folder_command_finds_a_clash_before_any_work(tmp_path, capsys, monkeypatch):
    out = tmp_path / "D"
    out.mkdir()
    (out / "summary.json").write_text("mine")

    def _must_not_run(*a, **k):
        raise AssertionError("the study ran although summary.json is in the way")

    monkeypatch.setattr("forceobs.sensitivity.sweep.run_sweep", _must_not_run)
    assert main(["sweep", "--trajectory", "wipe1", "--levels", "-2:2:2", "--quiet",
                 "--out", str(out)]) == 2
    assert "summary.json" in _one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


@pytest.mark.parametrize("name", ["campaign", "flange"])
def test_an_unwritable_folder_location_is_found_before_any_work(name, tmp_path, capsys,
                                                                 monkeypatch):
    (tmp_path / "f").write_text("keep")
    if name == "campaign":
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps({"robots": ["ulna7"], "trajectories": ["wipe1"],
                                    "parameters": ["coulomb"], "draws": 2}))
        argv, work = ["campaign", str(spec), "--in-process"], \
            "forceobs.sensitivity.campaign.run_campaign"
    else:
        argv, work = ["flange", "demo", "--duration", "0.6"], \
            "forceobs.sim.rigs.flange.run_experiment"

    def _must_not_run(*a, **k):
        raise AssertionError(f"{work} ran although --out cannot be written")

    monkeypatch.setattr(work, _must_not_run)
    assert main([*argv, "--out", str(tmp_path / "f" / "sub")]) == 2
    assert "which is a file" in _one_error_line(capsys)


# ------------------------------------------------------------------ sweep leaves nothing
SWEEP = ["sweep", "--trajectory", "wipe1", "--levels", "-2:2:2", "--quiet", "--jobs", "1",
         "--no-view"]


@pytest.mark.parametrize("bad", [["--dt", "3e-4"], ["--window-margin", "nan"]])
def test_a_sweep_failing_on_its_settings_leaves_no_folder(bad, tmp_path, capsys):
    out = tmp_path / "D"
    assert main([*SWEEP, *bad, "--out", str(out)]) == 2
    assert not out.exists()
    assert bad[0] in _one_error_line(capsys)


def test_a_sweep_failing_in_the_study_removes_the_cache_it_made(tmp_path, capsys):
    out = tmp_path / "D"
    out.mkdir()
    (out / "n.txt").write_text("keep")
    # a window outside the simulated log is found only once the simulation is there
    assert main([*SWEEP, "--dt", "1e-3", "--window", "100:200", "--out", str(out)]) == 2
    _one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["n.txt"]


def test_a_sweep_refuses_a_log_without_ground_truth_before_any_folder(run_log, tmp_path, capsys):
    out = tmp_path / "D"
    assert main([*SWEEP[:1], *SWEEP[3:], "--log", str(run_log), "--out", str(out)]) == 2
    assert not out.exists()
    assert "ground-truth" in _one_error_line(capsys)


def test_an_interrupted_sweep_leaves_settings_json_describing_the_report(tmp_path, capsys,
                                                                          monkeypatch):
    out = tmp_path / "D"
    base = [*SWEEP, "--dt", "1e-3", "--out", str(out)]
    assert main([*base, "--levels", "-1,1"]) == 0

    def _interrupt(*a, **k):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr("forceobs.sensitivity.sweep.run.sweep_parameter", _interrupt)
        assert main([*base, "--levels", "-2,2"]) == 130
    report = json.loads((out / "summary.json").read_text())["settings"]
    cached = json.loads((out / "cache" / "settings.json").read_text())
    assert report["levels"] == cached["levels"] == [-1.0, 1.0]
    capsys.readouterr()
    assert main([*base, "--levels", "-2,2", "--resume"]) == 0      # the interrupted study
    cached = json.loads((out / "cache" / "settings.json").read_text())
    assert cached["levels"] == [-2.0, 2.0] and not (out / "cache" / "running.json").exists()
    capsys.readouterr()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root writes into read-only folders")
def test_a_read_only_folder_is_found_before_any_work(tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)

    def _must_not_run(*a, **k):
        raise AssertionError("the study ran although --out cannot be written")

    monkeypatch.setattr("forceobs.sensitivity.sweep.run_sweep", _must_not_run)
    try:
        assert main([*SWEEP, "--out", str(ro / "D")]) == 2
        assert "cannot be written" in _one_error_line(capsys)
    finally:
        ro.chmod(0o755)
