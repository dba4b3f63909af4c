"""Requests too large for memory are refused before any allocation, with the figure and the
limit; bad numbers in options and specs give one line (issue 22)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from forceobs.cli import main


def _one_line(argv, capsys, *words) -> str:
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [x for x in err.splitlines() if x.strip() and "warning" not in x]
    assert len(lines) == 1 and lines[0].startswith("forceobs: error:"), err
    for w in words:
        assert w in err, err
    return err


@pytest.fixture(scope="module")
def still_log(tmp_path_factory) -> Path:
    """10 s of a moving ulna7 at 1 kHz, written by numpy here."""
    t = np.arange(10_001) * 1e-3
    q = 0.3 * np.sin(np.outer(t, np.linspace(0.5, 1.5, 7)))
    v = np.gradient(q, t, axis=0)
    path = tmp_path_factory.mktemp("log") / "run.npz"
    np.savez(path, t=t, q=q, v=v, tau=np.zeros_like(q),
             settings=np.array(json.dumps({"robot": "ulna7"})))
    return path


EXCITE = ["excite", "--robot", "ulna7", "--no-progress"]


@pytest.mark.parametrize("extra, word", [
    (["--dt", "1e-9"], "samples"),
    (["--duration", "1e7"], "samples"),
    (["--harmonics", "100000"], "terms"),
    (["--samples", "100000000"], "samples"),
])
def test_excite_refuses_what_would_not_fit(tmp_path, capsys, extra, word):
    err = _one_line([*EXCITE, *extra, "--out", tmp_path / "x.npz"], capsys, word, "limit of")
    assert "TB" in err or "GB" in err or "PB" in err
    assert not list(tmp_path.iterdir())


def test_momentum_window_below_the_sample_period_is_refused(still_log, tmp_path, capsys):
    _one_line(["identify", still_log, "--robot", "ulna7", "--method", "momentum",
               "--window", "1e-9", "--out", tmp_path / "f.json"], capsys,
              "sample period 0.001 s")


def test_localize_refuses_a_surface_grid_too_fine(still_log, tmp_path, capsys):
    _one_line(["localize", still_log, "--robot", "ulna7", "--spacing", "1e-5",
               "--out", tmp_path / "loc.npz"], capsys, "surface points", "limit of")


def test_sweep_refuses_two_hundred_thousand_levels(capsys):
    _one_line(["sweep", "--levels", "-10:10:0.0001"], capsys, "200001 levels",
              "limit of 1000")


@pytest.mark.parametrize("extra, word", [(["--duration", "1e9"], "samples"),
                                         (["--seed", "-1"], "seed")])
def test_flange_demo_bad_sizes_and_seeds(tmp_path, capsys, extra, word):
    _one_line(["flange", "demo", "--no-plots", "--out", tmp_path / "f", *extra], capsys, word)
    assert not (tmp_path / "f").exists()


@pytest.mark.parametrize("posture", ["nan,0,0,0,0,0,0", "joint2=nan", "inf,0,0,0,0,0,0"])
def test_simulate_refuses_a_non_finite_posture(tmp_path, capsys, posture):
    _one_line(["simulate", "--robot", "ulna7", "--pushes", "random:1", "--posture", posture,
               "--out", tmp_path / "s.npz"], capsys, "--posture")


def test_simulate_refuses_a_push_run_too_long(tmp_path, capsys):
    _one_line(["simulate", "--robot", "ulna7", "--pushes", "random:1", "--duration", "1e9",
               "--out", tmp_path / "s.npz"], capsys, "--duration", "limit of")


@pytest.mark.parametrize("line, word", [("seeds = [-1]", "seeds"),
                                        ("draws = true", "draws"),
                                        ("seeds = [true]", "seeds"),
                                        ('cache = "FILE"', "is a file")])
def test_campaign_specs_with_bad_values(tmp_path, capsys, line, word):
    (tmp_path / "FILE").write_text("mine\n")
    spec = tmp_path / "spec.toml"
    line = line.replace("FILE", str(tmp_path / "FILE"))
    spec.write_text(f'robots = ["ulna7"]\ntrajectories = ["wipe1"]\n{line}\n')
    _one_line(["campaign", spec, "--in-process", "--quiet", "--out", tmp_path / "c"], capsys,
              word)
    assert (tmp_path / "FILE").read_text() == "mine\n"


def test_campaign_refuses_draws_that_would_not_fit(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("FORCEOBS_MEMORY_LIMIT", "64M")
    spec = tmp_path / "spec.toml"
    spec.write_text('robots = ["ulna7"]\ntrajectories = ["wipe1"]\ndraws = 100000000\n'
                    f'cache = "{tmp_path / "cache"}"\n[sim]\ndt = 2e-3\ncontrol_dt = 2e-3\n')
    _one_line(["campaign", spec, "--in-process", "--quiet", "--out", tmp_path / "c"], capsys,
              "100000000 draws", "limit of 64 MB")


@pytest.mark.parametrize("locked", ['"joint3"', "3", "[1, 2]"])
def test_view_with_robot_locked_not_a_table(still_log, tmp_path, capsys, locked):
    with np.load(still_log) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["settings"] = np.array('{"robot": "ulna7", "robot_locked": ' + locked + "}")
    np.savez(tmp_path / "run.npz", **arrays)
    _one_line(["view", tmp_path / "run.npz", "--html", tmp_path / "v.html"], capsys,
              "robot_locked")


@pytest.mark.parametrize("text, expected", [("2G", 2 * 2 ** 30), ("500M", 500 * 2 ** 20),
                                            ("64k", 64 * 2 ** 10), ("1e6", 10 ** 6),
                                            ("3GB", 3 * 2 ** 30)])
def test_the_memory_limit_reads_the_environment(monkeypatch, text, expected):
    from forceobs.limits import memory_limit

    monkeypatch.setenv("FORCEOBS_MEMORY_LIMIT", text)
    assert memory_limit() == expected


def test_a_bad_memory_limit_is_named(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("FORCEOBS_MEMORY_LIMIT", "lots")
    _one_line([*EXCITE, "--dt", "1e-9", "--out", tmp_path / "x.npz"], capsys,
              "FORCEOBS_MEMORY_LIMIT='LOTS'")


def test_the_default_limit_is_half_the_physical_memory(monkeypatch):
    import os

    from forceobs.limits import memory_limit

    monkeypatch.delenv("FORCEOBS_MEMORY_LIMIT", raising=False)
    if not os.path.exists("/proc/meminfo"):
        pytest.skip("needs /proc/meminfo")
    with open("/proc/meminfo") as fh:                       # MemTotal in kB, read by hand
        total = int(next(x for x in fh if x.startswith("MemTotal:")).split()[1]) * 1024
    assert abs(memory_limit() - total / 2) < 0.01 * total
