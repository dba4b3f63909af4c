"""Joint logs: NPZ/CSV round trips and validation errors that name the column and the row."""

from __future__ import annotations

import numpy as np
import pytest

import forceobs
from forceobs import JointLog, LogError, load_log


def _log(n=20, nq=7, rng=None):
    rng = rng or np.random.default_rng(0)
    return JointLog(np.arange(n) * 1e-3, rng.normal(size=(n, nq)), rng.normal(size=(n, nq)),
                    rng.normal(size=(n, nq)), tau_ext=rng.normal(size=(n, nq)),
                    wrench=rng.normal(size=(n, 6)), contact=np.arange(n) % 3 == 0,
                    phase=np.arange(n) // 5, joint_names=[f"joint{i + 1}" for i in range(nq)],
                    frame="tool", settings={"robot": "ulna7", "dt": 1e-4})


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_round_trip(tmp_path, ulna7, suffix):
    log = _log()
    path = log.save(tmp_path / f"run{suffix}")
    back = load_log(path, ulna7)
    for name in ("t", "q", "v", "tau", "tau_ext", "wrench", "contact", "phase"):
        assert np.array_equal(getattr(back, name), getattr(log, name)), name
    if suffix == ".npz":
        assert back.settings == log.settings and back.frame == "tool"
    header = path.read_text().splitlines()[1] if suffix == ".csv" else ""  # after # settings
    if suffix == ".csv":
        assert header.startswith("t,q_joint1,")


def test_csv_with_numbered_columns(tmp_path, ulna7):
    log = _log()
    cols = ["t"] + [f"{k}_{i}" for k in ("q", "v", "tau") for i in range(7)]
    data = np.column_stack([log.t, log.q, log.v, log.tau])
    path = tmp_path / "numbered.csv"
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{x:.17g}" for x in row)
                                                      for row in data) + "\n")
    back = load_log(path, ulna7)
    assert np.array_equal(back.tau, log.tau)


def test_validation_names_column_and_row(tmp_path, ulna7):
    log = _log()
    log.q[7, 2] = np.nan
    with pytest.raises(LogError) as exc:
        log.validate()
    assert exc.value.column == "q" and exc.value.row == 7
    t = np.arange(10) * 1e-3
    t[4] = t[3]
    with pytest.raises(LogError, match="strictly increase") as exc:
        JointLog(t, np.zeros((10, 7)), np.zeros((10, 7)), np.zeros((10, 7)))
    assert exc.value.row == 4
    with pytest.raises(LogError, match="needs 7"):
        JointLog(t + np.arange(10), np.zeros((10, 6)), np.zeros((10, 6)),
                 np.zeros((10, 6))).validate(ulna7)
    with pytest.raises(LogError, match="shape"):
        JointLog(np.arange(5.0), np.zeros((4, 7)), np.zeros((5, 7)), np.zeros((5, 7)))


def test_file_errors(tmp_path, ulna7):
    with pytest.raises(LogError, match="no such file"):
        load_log(tmp_path / "missing.npz")
    (tmp_path / "x.txt").write_text("1")
    with pytest.raises(LogError, match="format"):
        load_log(tmp_path / "x.txt")
    np.savez(tmp_path / "partial.npz", t=np.arange(3.0), q=np.zeros((3, 7)))
    with pytest.raises(LogError, match="missing arrays"):
        load_log(tmp_path / "partial.npz")
    (tmp_path / "empty.csv").write_text("t,q_0,v_0,tau_0\n")
    with pytest.raises(LogError, match="no data rows"):
        load_log(tmp_path / "empty.csv")
    (tmp_path / "text.csv").write_text("t,q_0,v_0,tau_0\n0,a,1,1\n")
    with pytest.raises(LogError, match="non-numeric"):
        load_log(tmp_path / "text.csv")


def test_failed_save_leaves_no_file(tmp_path):
    log = _log()
    log.settings["bad"] = object()  # not JSON serialisable
    with pytest.raises(TypeError):
        log.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []
    assert isinstance(forceobs.JointLog, type)


def test_npz_with_an_object_array_is_a_log_error(tmp_path, capsys):
    from forceobs.cli import main

    log = _log()
    arrays = {"t": log.t, "q": np.array([list(r) for r in log.q] + [[1.0]], dtype=object)[:-1],
              "v": log.v, "tau": log.tau}
    np.savez(tmp_path / "obj.npz", **arrays)       # numpy pickles an object array
    with pytest.raises(LogError) as exc:
        load_log(tmp_path / "obj.npz")
    assert exc.value.column == "q" and "dtype object" in str(exc.value)
    rc = main(["observe", str(tmp_path / "obj.npz"), "--robot", "ulna7",
               "--out", str(tmp_path / "e.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "obj.npz" in err and "'q'" in err
    assert not (tmp_path / "e.npz").exists()
    np.savez(tmp_path / "text.npz", t=log.t, q=log.q.astype(str).astype(object).astype(str),
             v=log.v, tau=log.tau)
    # strings are not pickled: they are read and rejected as non-numeric, naming the array
    back = load_log(tmp_path / "text.npz")          # numeric strings convert exactly
    assert np.array_equal(back.q, log.q)
    np.savez(tmp_path / "word.npz", t=log.t, q=np.full(log.q.shape, "abc"), v=log.v, tau=log.tau)
    with pytest.raises(LogError, match="'q'.*not numeric"):
        load_log(tmp_path / "word.npz")


def test_csv_carries_the_settings_frame_and_joint_names(tmp_path):
    log = _log()
    log.settings["table"] = {"origin": [0.5, 0.0, 0.1]}
    path = log.save(tmp_path / "run.csv")
    back = load_log(path)                            # no robot: names come from the file
    assert back.settings == log.settings and back.frame == "tool"
    assert back.joint_names == log.joint_names


def test_csv_errors_count_rows_as_the_file_shows_them(tmp_path):
    path = tmp_path / "nan.csv"
    good = _log()
    good.save(path)
    lines = path.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    cells = lines[header + 8].split(",")                # the 8th data row (index 7)
    col = lines[header].split(",").index("v_joint3")
    cells[col] = "nan"
    lines[header + 8] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="row 8:") as exc:
        load_log(path)
    assert exc.value.row == 7 and exc.value.column == "v"
    cells[col] = "abc"
    lines[header + 8] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="column 'v_joint3', row 8: non-numeric value 'abc'"):
        load_log(path)
    lines[header + 8] = ",".join(cells[:5])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="row 8: 5 values"):
        load_log(path)
