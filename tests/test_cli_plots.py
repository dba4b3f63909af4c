"""Commands that draw figures, on an install without matplotlib (the ``plots`` extra)."""

from __future__ import annotations

import sys

import pytest

from forceobs.cli import main


@pytest.fixture
def no_matplotlib(monkeypatch):
    # a None entry makes `import matplotlib` raise ImportError and find_spec return None
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)


@pytest.mark.parametrize("group", ["flange", "pair", "stewart"])
def test_demos_name_their_real_skip_option_before_any_work(no_matplotlib, group, tmp_path,
                                                           capsys):
    out = tmp_path / "demo"
    rc = main([group, "demo", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "pip install 'forceobs[plots]'" in err and "pass --no-plots" in err
    assert "the command's option" not in err
    assert not out.exists()


def test_flange_demo_runs_without_plots(no_matplotlib, tmp_path, capsys):
    out = tmp_path / "flange"
    assert main(["flange", "demo", "--duration", "0.5", "--no-plots", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "report.md", "runs.npz", "summary.json"]
    assert ".png" not in capsys.readouterr().err


@pytest.mark.slow
def test_stewart_demo_lists_the_figures_it_wrote(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "st"
    assert main(["stewart", "demo", "--impedance", "eq17", "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    written = sorted(p.name for p in out.glob("*.png"))
    assert written == ["fig8_normal.png", "fig9_arbitrary.png"]   # eq17: no identification
    assert line == f"wrote {out}/summary.json, runs.npz, {', '.join(written)}"
