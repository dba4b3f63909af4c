"""The one rule for output folders (issue 12): no command removes or overwrites a file it did not
write. A user's file and sub-folder in ``--out`` survive every command; a file given as a folder
(or a folder given as a file) is refused with exit 2 before any work."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from forceobs.cli import main
from forceobs.errors import InvalidParameter
from forceobs.io.files import MARKER, atomic_path, output_folder


def _users_things(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "n.txt").write_text("keep")
    (folder / "sub").mkdir(exist_ok=True)
    (folder / "sub" / "k.txt").write_text("keep too")


def _still_there(folder: Path) -> bool:
    return ((folder / "n.txt").read_text() == "keep"
            and (folder / "sub" / "k.txt").read_text() == "keep too")


# ------------------------------------------------------------------ the helper itself
def test_new_folder_appears_whole_with_a_marker(tmp_path):
    with output_folder(tmp_path / "new") as tmp:
        (tmp / "a.json").write_text("{}")
        (tmp / "figs").mkdir()
        (tmp / "figs" / "f.png").write_bytes(b"png")
        assert not (tmp_path / "new").exists()          # nothing visible before the end
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == [MARKER, "a.json", "figs"]
    marker = json.loads((tmp_path / "new" / MARKER).read_text())
    sha = {f: hashlib.sha256(data).hexdigest() for f, data in (("a.json", b"{}"),
                                                              ("figs/f.png", b"png"))}
    assert marker["written_by"] == "forceobs" and marker["files"] == sha
    assert marker["command"] is None


def test_existing_folder_keeps_the_users_files_and_loses_only_our_stale_ones(tmp_path):
    out = tmp_path / "out"
    _users_things(out)
    with output_folder(out) as tmp:
        (tmp / "a.png").write_text("1")
        (tmp / "b.png").write_text("1")
    assert _still_there(out) and (out / "a.png").read_text() == "1"
    with output_folder(out) as tmp:                       # a later run writes a.png only
        (tmp / "a.png").write_text("2")
    assert _still_there(out) and (out / "a.png").read_text() == "2"
    assert not (out / "b.png").exists()                   # ours, no longer written: gone
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "a.png", "n.txt", "sub"]


def test_a_users_file_with_our_name_is_never_overwritten(tmp_path):
    out = tmp_path / "out"
    _users_things(out)
    (out / "summary.json").write_text("mine")
    with pytest.raises(InvalidParameter, match="summary.json.*did not write"):
        with output_folder(out) as tmp:
            (tmp / "summary.json").write_text("ours")
            (tmp / "other.txt").write_text("ours")
    assert (out / "summary.json").read_text() == "mine" and _still_there(out)
    assert sorted(p.name for p in out.iterdir()) == ["n.txt", "sub", "summary.json"]


def test_a_users_file_in_the_way_of_our_sub_folder_is_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "cache").write_text("mine")
    with pytest.raises(InvalidParameter, match="cache/x.npz"):
        with output_folder(out) as tmp:
            (tmp / "cache").mkdir()
            (tmp / "cache" / "x.npz").write_text("ours")
    assert (out / "cache").read_text() == "mine"


def test_the_marker_is_what_makes_a_file_ours_not_the_folder_name(tmp_path):
    out = tmp_path / "sweep-ulna7-20260101-000000"       # looks like ours; has no marker
    out.mkdir()
    (out / "metrics.csv").write_text("mine")
    with pytest.raises(InvalidParameter):
        with output_folder(out) as tmp:
            (tmp / "metrics.csv").write_text("ours")
    assert (out / "metrics.csv").read_text() == "mine"


def test_failure_moves_nothing(tmp_path):
    out = tmp_path / "out"
    _users_things(out)
    with pytest.raises(RuntimeError):
        with output_folder(out) as tmp:
            (tmp / "half.npz").write_text("half")
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in out.iterdir()) == ["n.txt", "sub"]
    with pytest.raises(RuntimeError):
        with output_folder(tmp_path / "fresh"):
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_file_is_not_a_folder_and_a_folder_not_a_file(tmp_path):
    (tmp_path / "f").write_text("keep")
    with pytest.raises(InvalidParameter, match="is a file"):
        with output_folder(tmp_path / "f"):
            pass
    with pytest.raises(InvalidParameter, match="is a folder"):
        with atomic_path(tmp_path):
            pass
    assert (tmp_path / "f").read_text() == "keep"


# ------------------------------------------------------------------ every command with --out
#: Folder-writing commands in their quick forms, and a function of theirs that does the work (it
#: must not be reached when --out is refused).
FOLDER_COMMANDS = {
    "stewart": (["stewart", "demo", "--impedance", "eq17", "--no-plots"],
                "forceobs.demos.stewart.simulate_stewart"),
    "pair": (["pair", "demo", "--phase-duration", "0.4", "--environment", "static",
              "--no-plots"], "forceobs.sim.rigs.pair.simulate"),
    "flange": (["flange", "demo", "--duration", "0.6"],
               "forceobs.sim.rigs.flange.run_experiment"),
    "sweep": (["sweep", "--trajectory", "wipe1", "--dt", "1e-3", "--levels", "-2:2:2",
               "--quiet", "--jobs", "1", "--no-view"],
              "forceobs.sensitivity.sweep.run_sweep"),
}


@pytest.mark.slow                       # each runs a whole demo or sweep
@pytest.mark.parametrize("name", sorted(FOLDER_COMMANDS))
def test_folder_commands_keep_the_users_files(name, tmp_path):
    argv, _ = FOLDER_COMMANDS[name]
    out = tmp_path / "results"
    _users_things(out)
    assert main([*argv, "--out", str(out)]) == 0
    assert _still_there(out)
    ours = json.loads((out / MARKER).read_text())["files"]
    assert ours and all((out / f).is_file() for f in ours)
    assert not {"n.txt", "sub/k.txt"} & set(ours)
    assert main([*argv, "--out", str(out)]) == 0             # a second run into it, too
    assert _still_there(out)


@pytest.mark.parametrize("name", sorted(FOLDER_COMMANDS))
def test_folder_commands_refuse_a_file_before_any_work(name, tmp_path, capsys, monkeypatch):
    argv, work = FOLDER_COMMANDS[name]
    module, func = work.rsplit(".", 1)

    def _must_not_run(*a, **k):
        raise AssertionError(f"{work} ran although --out is a file")

    monkeypatch.setattr(module + "." + func, _must_not_run)
    taken = tmp_path / "taken"
    taken.write_text("keep")
    assert main([*argv, "--out", str(taken)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "is a file" in err[0]
    assert taken.read_text() == "keep" and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_campaign_keeps_the_users_files(tmp_path):
    spec = {"robots": ["ulna7"], "trajectories": ["wipe1"], "parameters": ["coulomb"],
            "draws": 2, "spread": 5.0, "seeds": [1], "sim": {"dt": 1e-3},
            "cache": str(tmp_path / "cache")}
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out"
    _users_things(out)
    rc = main(["campaign", str(path), "--in-process", "--quiet", "--out", str(out)])
    assert rc == 0 and _still_there(out) and (out / "campaign.json").is_file()
    (tmp_path / "f").write_text("keep")
    assert main(["campaign", str(path), "--in-process", "--quiet", "--out",
                 str(tmp_path / "f")]) == 2
    assert (tmp_path / "f").read_text() == "keep"


def test_file_commands_refuse_a_folder_and_leave_it_alone(tmp_path, ulna7, capsys):
    from forceobs.io.log import JointLog

    n = 200
    t = np.arange(n) * 1e-3
    q = np.tile(ulna7.neutral(), (n, 1)) if hasattr(ulna7, "neutral") else np.zeros((n, ulna7.nq))
    log = JointLog(t=t, q=q, v=np.zeros((n, ulna7.nv)), tau=np.zeros((n, ulna7.nv)))
    log.save(tmp_path / "run.npz")
    out = tmp_path / "dir.npz"
    _users_things(out)
    for argv in (["observe", str(tmp_path / "run.npz"), "--robot", "ulna7"],
                 ["simulate", "--robot", "ulna7", "--duration", "0.2"],
                 ["view", str(tmp_path / "run.npz"), "--robot", "ulna7", "--html"]):
        rc = main([*argv, str(out)] if argv[-1] == "--html" else [*argv, "--out", str(out)])
        assert rc == 2, argv
        assert _still_there(out) and sorted(p.name for p in out.iterdir()) == ["n.txt", "sub"]
    capsys.readouterr()


@pytest.mark.parametrize("with_check", [False, True])
def test_an_edited_marker_never_reaches_outside_the_folder(tmp_path, with_check):
    """A marker naming '../x' or an absolute path must not make a later run delete those: the
    marker is refused, also when its check sum was recomputed to match the edit."""
    out = tmp_path / "res"
    out.mkdir()
    (tmp_path / "victim.txt").write_text("keep")
    (tmp_path / "abs.txt").write_text("keep")
    sha = hashlib.sha256(b"keep").hexdigest()
    marker = {"written_by": "forceobs", "format": 2, "command": None,
              "files": {"../victim.txt": sha, str(tmp_path / "abs.txt"): sha}}
    if with_check:      # the check sum: SHA-256 of the rest, as sorted-key JSON
        marker["check"] = hashlib.sha256(json.dumps(marker, sort_keys=True).encode()).hexdigest()
    (out / MARKER).write_text(json.dumps(marker))
    with pytest.raises(InvalidParameter, match="will not trust"):
        with output_folder(out) as tmp:
            (tmp / "a.txt").write_text("ours")
    assert (tmp_path / "victim.txt").read_text() == "keep"
    assert (tmp_path / "abs.txt").read_text() == "keep"
    assert not (out / "a.txt").exists()

