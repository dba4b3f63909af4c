"""Joint logs: NPZ/CSV round trips and validation errors that name the column and the row."""

from __future__ import annotations

import numpy as np
import pytest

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
    assert exc.value.column == "q" and exc.value.row == 7 and "row 8:" in str(exc.value)
    t = np.arange(10) * 1e-3
    t[4] = t[3]
    with pytest.raises(LogError, match="repeats the time stamp") as exc:
        JointLog(t, np.zeros((10, 7)), np.zeros((10, 7)), np.zeros((10, 7)))
    assert exc.value.row == 4 and "row 5:" in str(exc.value)
    with pytest.raises(LogError, match="robot 'ulna7' has 7"):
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


# ------------------------------------------------------------------ logs as they come
def _csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(x)) for x in r)
                                                      for r in rows) + "\n")
    return path


def _named_rows(n=6, nj=7):
    """Rows t, q_j, v_j, tau_j with values that say which joint and sample they are."""
    t = np.arange(n) * 0.01
    q = 1.0 + np.arange(nj)[None, :] + 0.001 * np.arange(n)[:, None]
    return t, q, q + 10.0, q + 20.0


def test_repeated_time_stamps_dropped_and_counted(tmp_path, ulna7):
    t, q, v, tau = _named_rows(8)
    # rows 3 and 4 repeat row 2's time; row 4 with other signals, row 3 an exact copy
    t2 = np.r_[t[:2], t[1], t[1], t[2:]]
    q2 = np.r_[q[:2], q[1:2], q[1:2] + 0.5, q[2:]]
    v2 = np.r_[v[:2], v[1:2], v[1:2], v[2:]]
    tau2 = np.r_[tau[:2], tau[1:2], tau[1:2], tau[2:]]
    header = ["t"] + [f"{k}_{i}" for k in ("q", "v", "tau") for i in range(7)]
    path = _csv(tmp_path / "rep.csv", header, np.column_stack([t2, q2, v2, tau2]))
    log = load_log(path, ulna7)
    assert len(log) == 8 and np.array_equal(log.t, t)
    assert np.array_equal(log.q, q) and np.array_equal(log.tau, tau)  # the first one kept
    assert log.repeats_dropped == 2 and log.source["repeats_differing"] == 1
    # same through the Python API, and in NPZ files
    back = JointLog.without_repeats(t2, q2, v2, tau2)
    assert back.repeats_dropped == 2 and np.array_equal(back.q, q)
    np.savez(tmp_path / "rep.npz", t=t2, q=q2, v=v2, tau=tau2)
    assert load_log(tmp_path / "rep.npz", ulna7).repeats_dropped == 2


def test_time_going_back_names_the_1_based_row(tmp_path, ulna7):
    t, q, v, tau = _named_rows(8)
    t = t.copy()
    t[5] = t[3] - 0.001  # data row 6 goes back
    header = ["t"] + [f"{k}_{i}" for k in ("q", "v", "tau") for i in range(7)]
    path = _csv(tmp_path / "back.csv", header, np.column_stack([t, q, v, tau]))
    with pytest.raises(LogError, match="time goes back") as exc:
        load_log(path, ulna7)
    assert exc.value.row == 5 and "row 6:" in str(exc.value) and "back.csv" in str(exc.value)
    # rows count the file's samples, repeats included
    t3 = np.r_[0.0, 0.0, 0.0, 0.01, 0.005]
    np.savez(tmp_path / "b.npz", t=t3, q=np.zeros((5, 7)), v=np.zeros((5, 7)),
             tau=np.zeros((5, 7)))
    with pytest.raises(LogError, match="time goes back") as exc:
        load_log(tmp_path / "b.npz")
    assert exc.value.row == 4 and "row 5:" in str(exc.value)  # index 4, the file's 5th row


def test_csv_header_names_matched_by_name(tmp_path, ulna7):
    t, q, v, tau = _named_rows()
    names = ulna7.dof_names
    perm = [3, 0, 6, 1, 5, 2, 4]  # columns in another order than the robot's
    header = (["t"] + [f"q_{names[j]}" for j in perm] + [f"tau_{names[j]}" for j in perm[::-1]]
              + [f"v_{names[j]}" for j in perm])
    rows = np.column_stack([t, q[:, perm], tau[:, perm[::-1]], v[:, perm]])
    log = load_log(_csv(tmp_path / "named.csv", header, rows), ulna7)
    assert np.array_equal(log.q, q) and np.array_equal(log.v, v) and np.array_equal(log.tau, tau)
    assert log.joint_names == names and log.source["joints"] == "matched by name"


def test_misspelled_joint_name_is_an_error_not_column_order(tmp_path, ulna7):
    t, q, v, tau = _named_rows()
    names = list(ulna7.dof_names)
    bad = names.copy()
    bad[2] = "jiont3"  # one misspelled name, consistently in q_, v_ and tau_
    header = ["t"] + [f"{k}_{n}" for k in ("q", "v", "tau") for n in bad]
    path = _csv(tmp_path / "typo.csv", header, np.column_stack([t, q, v, tau]))
    with pytest.raises(LogError) as exc:
        load_log(path, ulna7)
    msg = str(exc.value)
    assert "'jiont3' (closest: joint3" in msg and "missing from the log: joint3" in msg
    # a typo in one group only is caught without a robot
    header = ["t"] + [f"q_{n}" for n in names] + [f"v_{n}" for n in names] + \
             [f"tau_{n}" for n in bad]
    path = _csv(tmp_path / "typo2.csv", header, np.column_stack([t, q, v, tau]))
    with pytest.raises(LogError, match="tau_jiont3 without a matching v_ column"):
        load_log(path)


def test_log_of_another_robot_exits_with_names_or_counts(tmp_path, ulna7, panda):
    t, q, v, tau = _named_rows()
    ulna_log = JointLog(t, q, v, tau, joint_names=ulna7.dof_names)
    ulna_log.save(tmp_path / "ulna.npz")
    with pytest.raises(LogError) as exc:
        load_log(tmp_path / "ulna.npz", panda)
    msg = str(exc.value)
    assert "'joint1' (closest: panda_joint1" in msg and "panda_joint7" in msg
    # no names: the counts decide
    JointLog(t, q[:, :6], v[:, :6], tau[:, :6]).save(tmp_path / "six.npz")
    with pytest.raises(LogError, match="the log has 6 joints, robot 'ulna7' has 7"):
        load_log(tmp_path / "six.npz", ulna7)
    named6 = JointLog(t, q[:, :6], v[:, :6], tau[:, :6], joint_names=ulna7.dof_names[:6])
    named6.save(tmp_path / "named6.npz")
    with pytest.raises(LogError, match="6 joints, the robot 7.*missing from the log: joint7"):
        load_log(tmp_path / "named6.npz", ulna7)


def test_locked_joints_in_the_log_are_left_out(tmp_path, panda):
    names = panda.dof_names + list(panda.locked)  # a JointState with the fingers
    n = 5
    q = np.arange(n * 9, dtype=float).reshape(n, 9)
    log = JointLog(np.arange(n) * 0.01, q, q + 100, q + 200, joint_names=names)
    back = log.for_robot(panda)
    assert np.array_equal(back.q, q[:, :7]) and np.array_equal(back.tau, q[:, :7] + 200)
    assert back.source["ignored_joints"] == list(panda.locked)


def _still(n=50, nv=7):
    """A still ulna7 log (every joint limit in robots/ulna7/ulna7.urdf: velocity 2 rad/s; the
    effort limit of joint1 is 60 N m)."""
    z = np.zeros((n, nv))
    return np.arange(n) * 1e-3, z.copy(), z.copy(), z.copy()


@pytest.mark.parametrize("key, joint, value, ok, needle", [
    ("q", 2, 8 * np.pi + 0.01, 8 * np.pi - 0.01, "4 turns (25.13 rad)"),
    ("v", 2, 20.01, 19.99, "20 rad/s (10 x the URDF's velocity limit 2)"),
    ("tau", 0, 600.5, 599.5, "600 N m (10 x the URDF's effort limit 60)")])
def test_values_no_arm_reaches_are_named(tmp_path, ulna7, key, joint, value, ok, needle):
    """Issue 23: thresholds from the URDF's limits (hand-read from ulna7.urdf), the column, the
    1-based row and the value in the message; just below each threshold the log loads."""
    t, q, v, tau = _still()
    arrays = {"q": q, "v": v, "tau": tau}
    arrays[key][12, joint] = ok
    JointLog(t, **arrays).save(tmp_path / "ok.npz")
    load_log(tmp_path / "ok.npz", ulna7)
    arrays[key][30, joint] = value
    JointLog(t, **arrays).save(tmp_path / "bad.npz")
    name = ulna7.dof_names[joint]
    with pytest.raises(LogError, match=rf"column '{key}_{name}', row 31: .* is beyond "
                                       + needle.replace("(", r"\(").replace(")", r"\)")):
        load_log(tmp_path / "bad.npz", ulna7)


def test_a_shifted_vendor_csv_is_named_not_observed(tmp_path, ur10e_data, capsys):
    """Issue 23: the real UR10e log with a sample counter in front (32 columns) under the UR10e
    map without its row_width: t is the counter, q the time stamps (1141 rad)."""
    from pathlib import Path

    from forceobs.cli import main

    shipped = Path(__file__).resolve().parents[1] / "robots" / "ur10e" / "ur10e_csv.toml"
    cmap = tmp_path / "map.toml"
    cmap.write_text("\n".join(x for x in shipped.read_text().splitlines()
                              if not x.startswith("row_width")))
    lines = (ur10e_data / "ur-20_01_17-ptp_10_points.csv").read_text().splitlines()[:500]
    path = tmp_path / "counted.csv"
    path.write_text("\n".join(f"{k + 1},{x}" for k, x in enumerate(lines)) + "\n")
    out = tmp_path / "est.npz"
    rc = main(["observe", str(path), "--columns", str(cmap), "--robot", "ur10e", "--out",
               str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists() and err.count("\n") == 1
    assert "column 'q_shoulder_pan_joint', row 1: 1141.59 rad" in err
    assert "columns.q (file column 1, 0-based)" in err
def _tiny(n: int = 4, **extra) -> dict:
    t = np.arange(n) * 0.01
    return {"t": t, "q": np.zeros((n, 1)), "v": np.zeros((n, 1)), "tau": np.zeros((n, 1)),
            **extra}


def test_complex_arrays_in_an_npz_are_refused(tmp_path):
    """Casting to float dropped the imaginary part silently (issue 22)."""
    arrays = _tiny()
    arrays["tau"] = arrays["tau"] + 1j
    np.savez(tmp_path / "c.npz", **arrays)
    with pytest.raises(LogError, match="'tau'.*complex"):
        load_log(tmp_path / "c.npz")
    arrays = _tiny(wrench=np.zeros((4, 6), complex))
    np.savez(tmp_path / "w.npz", **arrays)
    with pytest.raises(LogError, match="'wrench'.*complex"):
        load_log(tmp_path / "w.npz")


@pytest.mark.parametrize("name, values, row", [
    ("phase", [0, 1, np.nan, 2], 3), ("phase", [0, 1.5, 1, 2], 2), ("phase", [0, np.inf, 1, 2], 2),
    ("contact", [0, 1, np.nan, 1], 3), ("contact", [0, 0.5, 1, 1], 2),
])
def test_a_phase_or_contact_that_is_no_whole_number_is_refused(tmp_path, name, values, row):
    """NaN cast to int is a huge negative phase and to bool a contact: refused naming the row."""
    np.savez(tmp_path / "p.npz", **_tiny(**{name: np.array(values, float)}))
    with pytest.raises(LogError, match=rf"'{name}', row {row}:") as exc:
        load_log(tmp_path / "p.npz")
    assert exc.value.row == row - 1
    good = _tiny(**{name: np.array([0.0, 1.0, 1.0, 0.0])})
    log = JointLog(**good)
    assert getattr(log, name).tolist() == ([0, 1, 1, 0] if name == "phase"
                                           else [False, True, True, False])
