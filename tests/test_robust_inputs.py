"""Hostile inputs: damaged, huge, nested or non-regular files give one line and exit 2, before
anything is allocated or written; a full disk fails every writer whole (issue 22)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from forceobs.cli import main


@pytest.fixture(scope="module")
def good_npz(tmp_path_factory) -> Path:
    """A valid ulna7 log, written by numpy here (not by forceobs)."""
    n, nj = 50, 7
    t = np.arange(n) * 1e-3
    path = tmp_path_factory.mktemp("good") / "run.npz"
    np.savez(path, t=t, q=np.zeros((n, nj)), v=np.zeros((n, nj)), tau=np.zeros((n, nj)),
             settings=np.array(json.dumps({"robot": "ulna7"})))
    return path


def _one_line_exit_2(argv, capsys, *words):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("forceobs: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err
    return err


def _commands(log: Path, out: Path) -> dict[str, list]:
    return {"observe": ["observe", log, "--robot", "ulna7", "--out", out / "est.npz"],
            "check": ["check", log, "--robot", "ulna7"],
            "detect": ["detect", log, "--robot", "ulna7", "--out", out / "det.npz"]}


def _npy_bytes(shape, dtype="<f8", body=b"") -> bytes:
    """An .npy member written by hand: magic, a v1.0 header claiming ``shape``, ``body``."""
    header = repr({"descr": dtype, "fortran_order": False, "shape": tuple(shape)}).encode()
    header += b" " * (63 - (10 + len(header)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header + body


def _bad_npz(kind: str, good: Path, tmp: Path) -> Path:
    path = tmp / f"{kind}.npz"
    raw = good.read_bytes()
    if kind == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
    elif kind == "garbage":
        path.write_bytes(b"PK\x03\x04" + os.urandom(2000))
    elif kind == "huge-header":                    # 1 kB claiming 7e11 elements (5.6 TB)
        with zipfile.ZipFile(path, "w") as zf:
            for k in ("t", "q", "v", "tau"):
                zf.writestr(f"{k}.npy", _npy_bytes((700_000_000_000,), body=b"\0" * 64))
    elif kind == "bomb":                           # 64 MB of zeros in ~70 kB
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
            for k in ("t", "q", "v", "tau"):
                zf.writestr(f"{k}.npy", _npy_bytes((8 * 2 ** 20 // 4,), body=bytes(2 ** 24)))
    elif kind.startswith("settings-"):
        what = kind.split("-", 1)[1]
        text = {"list": "[1, 2]", "string": '"ulna7"', "deep": "[" * 100_000 + "]" * 100_000}
        with np.load(good) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["settings"] = np.array(text[what])
        np.savez(path, **arrays)
    else:
        raise AssertionError(kind)
    return path


NPZ_CASES = ["truncated", "garbage", "huge-header", "bomb", "settings-list", "settings-string",
             "settings-deep"]


@pytest.mark.parametrize("command", ["observe", "check", "detect"])
@pytest.mark.parametrize("kind", NPZ_CASES)
def test_damaged_or_hostile_npz_logs_give_one_line(good_npz, tmp_path, capsys, monkeypatch,
                                                   kind, command):
    monkeypatch.setenv("FORCEOBS_MEMORY_LIMIT", "16M")   # the bomb's 64 MB is over it
    log = _bad_npz(kind, good_npz, tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    err = _one_line_exit_2(_commands(log, out)[command], capsys, str(log))
    if kind in ("huge-header", "bomb"):
        assert "MB" in err or "TB" in err or "GB" in err   # the figure is named
    assert list(out.iterdir()) == []


def test_the_good_log_passes_the_same_command(good_npz, tmp_path, capsys):
    """The cases above fail because of the damage, not the command line."""
    out = tmp_path / "out"
    out.mkdir()
    assert main([str(a) for a in _commands(good_npz, out)["observe"]]) == 0
    assert (out / "est.npz").is_file()


def _bad_csv(kind: str, tmp: Path) -> Path:
    path = tmp / f"{kind}.csv"
    text = "t,q_0,v_0,tau_0\n0,0,0,0\n0.001,0,0,0\n"
    if kind == "utf16":
        path.write_bytes(text.encode("utf-16"))
    elif kind == "binary":
        path.write_bytes(b"t,q_0\n" + bytes(range(256)) * 8)
    elif kind == "latin1":
        path.write_bytes(("# caf\xe9\n" + text).encode("latin-1"))
    elif kind == "dev-zero":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "settings-deep":
        path.write_text("# settings: " + "[" * 100_000 + "]" * 100_000 + "\n" + text)
    else:
        raise AssertionError(kind)
    return path


@pytest.mark.parametrize("kind", ["utf16", "binary", "latin1", "dev-zero",
                                  "settings-deep"])
def test_csv_that_is_not_a_text_table_gives_one_line(tmp_path, capsys, kind):
    log = _bad_csv(kind, tmp_path)
    _one_line_exit_2(["check", log, "--robot", "ulna7"], capsys, str(log))


def test_a_fifo_log_does_not_block(tmp_path):
    """In a subprocess with a time limit: a FIFO nobody writes used to block forever."""
    fifo = tmp_path / "log.npz"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "forceobs", "check", str(fifo), "--robot",
                           "ulna7"], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")})
    assert proc.returncode == 2 and "not a regular file" in proc.stderr


@pytest.mark.parametrize("value, word", [('"15:2000000000"', "limit of 10000"),
                                         ("[" * 50_000 + "]" * 50_000, "nested too deeply")])
def test_column_maps_too_wide_or_too_deep_are_refused(tmp_path, capsys, value, word):
    csv = tmp_path / "vendor.csv"
    csv.write_text("0,0,0,0\n0.001,0,0,0\n")
    cmap = tmp_path / "map.json"
    cmap.write_text('{"columns": {"t": 0, "q": "1:2", "v": "2:3", "tau": ' + value + "}}")
    _one_line_exit_2(["check", csv, "--columns", cmap, "--robot", "ulna7"], capsys, word)


def test_a_deeply_nested_friction_file_is_one_line(good_npz, tmp_path, capsys):
    fr = tmp_path / "friction.json"
    fr.write_text('{"coulomb": ' + "[" * 100_000 + "]" * 100_000 + "}")
    _one_line_exit_2(["observe", good_npz, "--robot", "ulna7", "--friction", fr, "--out",
                      tmp_path / "e.npz"], capsys,
                     "nested too deeply")


def test_a_damaged_sweep_cache_is_simulated_again(tmp_path, capsys):
    """A truncated simulation or part in D/cache used to crash every later sweep there."""
    argv = ["sweep", "--trajectory", "wipe1", "--dt", "1e-3", "--levels", "0,1", "--quiet",
            "--no-view", "--jobs", "1", "--out", str(tmp_path / "D")]
    assert main(argv) == 0
    first = (tmp_path / "D" / "metrics.csv").read_text()
    damaged = sorted((tmp_path / "D" / "cache").glob("*-wipe1-*.npz"))
    assert {p.name.split("-")[0] for p in damaged} == {"sim", "part"}
    for p in damaged:
        p.write_bytes(p.read_bytes()[:300])
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0, capsys.readouterr().err
    assert (tmp_path / "D" / "metrics.csv").read_text() == first   # the same study, recomputed


def test_a_single_npy_claiming_a_huge_shape_is_refused_unread(tmp_path, capsys):
    path = tmp_path / "one.npz"
    path.write_bytes(_npy_bytes((700_000_000_000,), body=b"\0" * 64))
    _one_line_exit_2(["check", path, "--robot", "ulna7"], capsys, "single array")


def test_a_dangling_link_as_out_folder_is_refused_and_kept(tmp_path, capsys):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    _one_line_exit_2(["flange", "demo", "--no-plots", "--out", link], capsys, "symlink to nothing")
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()
