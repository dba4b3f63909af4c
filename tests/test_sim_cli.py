"""``forceobs simulate`` end to end (in process and once as a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from forceobs.cli import main
from forceobs.io.log import load_log


def short_task(tmp_path):
    path = tmp_path / "line.json"
    path.write_text(json.dumps({"waypoints": [[-0.05, 0.0], [0.05, 0.0]], "height": 0.05,
                                "durations": [0.1, 0.1, 0.2, 0.1, 0.1]}))
    return path


def test_cli_writes_a_log_with_ground_truth(tmp_path, ulna7, capsys):
    out = tmp_path / "run.npz"
    status = main(["simulate", "--robot", "ulna7", "--trajectory", str(short_task(tmp_path)),
                   "--force", "5", "--noise", "tau_std=0.01", "--seed", "1", "--no-progress",
                   "--out", str(out)])
    assert status == 0
    log = load_log(out, ulna7)
    assert len(log) == 601 and log.tau_ext.shape == (601, 7) and log.contact.any()
    fz = log.wrench[log.phase == 3, 2]
    assert np.all(np.abs(fz - 5.0) < 0.25)
    assert log.settings["trajectory"]["name"] == "line" and log.settings["force"] == 5.0
    assert "wrote" in capsys.readouterr().err


def test_cli_user_errors_exit_2_without_output(tmp_path, capsys):
    out = tmp_path / "bad.npz"
    assert main(["simulate", "--robot", "ulna7", "--dt", "3e-4", "--out", str(out)]) == 2
    assert "whole multiple" in capsys.readouterr().err and not out.exists()
    assert main(["simulate", "--robot", "ulna7", "--trajectory", "nowhere.json",
                 "--out", str(out)]) == 2
    assert "wipe1" in capsys.readouterr().err and not out.exists()
    assert main(["simulate", "--robot", "ulna7", "--out", str(tmp_path / "x.txt")]) == 2
    capsys.readouterr()
    # non-numeric values in the JSON files: one line naming the file, no traceback
    for opt, text in (("--trajectory", '{"waypoints": "abc"}'),
                      ("--trajectory", '{"waypoints": [[0, 0], [0.1, 0]], "height": "x"}'),
                      ("--table", '{"origin": "x"}')):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        assert main(["simulate", "--robot", "ulna7", opt, str(bad), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "bad.json: bad value" in err and len(err.strip().splitlines()) == 1
        assert not out.exists()


def test_cli_as_a_subprocess(tmp_path):
    out = tmp_path / "run.csv"
    proc = subprocess.run([sys.executable, "-m", "forceobs", "simulate", "--robot", "ulna7",
                           "--trajectory", str(short_task(tmp_path)), "--control-dt", "2e-3",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    first, header = out.read_text().splitlines()[:2]
    header = header.split(",")
    assert header[0] == "t" and "tau_ext_joint1" in header and "wrench_fz" in header
    # the settings travel on the first line, so `view run.csv` finds the robot and the table
    back = load_log(out)
    assert first.startswith("# settings: ") and back.settings["robot"] == "ulna7"
    assert "origin" in back.settings["table"] and back.frame == "tool"


def test_frame_typo_on_an_arm_with_an_automatic_table_names_the_frame(tmp_path, capsys):
    # z1 has no hand-picked set-up: the table search used to run first and report "no table"
    rc = main(["simulate", "--robot", "z1", "--frame", "lnk06", "--dt", "1e-3",
               "--no-progress", "--out", str(tmp_path / "z.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "no frame 'lnk06'" in err and "link06" in err and "table" not in err
