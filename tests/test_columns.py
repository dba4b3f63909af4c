"""Column maps: header-less vendor CSVs read by hand-written maps, values checked by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from forceobs import LogError, load_log
from forceobs.cli import main
from forceobs.io.columns import ColumnMapError, load_column_map

UR10E_MAP = Path(__file__).resolve().parents[1] / "robots" / "ur10e" / "ur10e_csv.toml"

# a vendor file: time in ms, then for 2 joints (written in the order joint2, joint1):
# position in deg, velocity in deg/s, an unused column, motor current in mA
VENDOR = """\
# exported by a controller
time_ms;p2;p1;v2;v1;junk;i2;i1
0;90;-45;10;20;7;1000;-500
10;90.5;-44;10;20;7;1000;-500
10;90.5;-44;10;20;7;1000;-500
21;91;-43;10;20;7;2000;-250
"""

MAP = """\
delimiter = ";"
skip_rows = 2
joint_names = ["joint2", "joint1"]
torque_gain = [3.0, 2.0]

[columns]
t = 0
q = [1, 2]
v = "3:5"
current = "6:8"

[units]
t = "ms"
q = "deg"
v = "deg/s"
current = "mA"
"""


def test_vendor_csv_by_map(tmp_path, pendulum):
    (tmp_path / "run.csv").write_text(VENDOR)
    (tmp_path / "map.toml").write_text(MAP)
    log = load_log(tmp_path / "run.csv", pendulum, columns=tmp_path / "map.toml")
    d = math.pi / 180
    # by hand: rows 2 and 3 repeat t = 10 ms (one dropped); columns swapped into joint1, joint2
    np.testing.assert_allclose(log.t, [0.0, 0.010, 0.021], rtol=0, atol=1e-15)
    np.testing.assert_allclose(log.q, [[-45 * d, 90 * d], [-44 * d, 90.5 * d],
                                       [-43 * d, 91 * d]], rtol=1e-15)
    np.testing.assert_allclose(log.v, np.tile([20 * d, 10 * d], (3, 1)), rtol=1e-15)
    # tau = gain x current: joint1 2 N m/A x -0.5 A, joint2 3 N m/A x 1 A
    np.testing.assert_allclose(log.tau, [[-1.0, 3.0], [-1.0, 3.0], [-0.5, 6.0]], rtol=1e-15)
    assert log.repeats_dropped == 1 and log.source["torque"] == "current x torque_gain"
    # the same map as JSON
    import tomllib

    (tmp_path / "map.json").write_text(json.dumps(tomllib.loads(MAP)))
    back = load_log(tmp_path / "run.csv", pendulum, columns=tmp_path / "map.json")
    assert np.array_equal(back.tau, log.tau)
    # the map's joint names are checked against the robot like any other
    (tmp_path / "other.toml").write_text(MAP.replace('"joint2", "joint1"', '"elbow", "joint1"'))
    with pytest.raises(LogError, match="'elbow'.*missing from the log: joint2"):
        load_log(tmp_path / "run.csv", pendulum, columns=tmp_path / "other.toml")


@pytest.mark.parametrize("edit, key, value", [
    (('current = "6:8"', 'current = "6:9"'), "columns.current", "6:9"),  # 3 for 2 joints
    (('v = "3:5"', 'v = "3-5"'), "columns.v", "3-5"),
    (('q = "deg"', 'q = "degree"'), "units.q", "degree"),
    (("torque_gain = [3.0, 2.0]", "torque_gain = [3.0]"), "torque_gain", [3.0]),
    (("torque_gain = [3.0, 2.0]", "torque_gain = [3.0, -2.0]"), "torque_gain", [3.0, -2.0]),
    (("torque_gain = [3.0, 2.0]", "torque_gain = [0.0, 2.0]"), "torque_gain", [0.0, 2.0]),
    (("skip_rows = 2", "skip_row = 2"), "skip_row", 2),
    (('current = "6:8"\n', 'current = "6:8"\ntau = "8:10"\n'), "columns.tau", "8:10"),
    (('v = "3:5"', 'v = "2:4"'), "columns.v", "2:4"),  # column 2 is q's too
])
def test_map_errors_name_file_key_value(tmp_path, edit, key, value):
    text = MAP.replace(*edit)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ColumnMapError) as exc:
        load_column_map(path)
    assert exc.value.key == key and exc.value.value == value
    assert str(path) in str(exc.value) and repr(key) in str(exc.value)


def test_map_and_file_that_disagree(tmp_path, pendulum, capsys):
    (tmp_path / "run.csv").write_text("0,1,2\n1,1,2\n")
    (tmp_path / "map.toml").write_text(MAP.replace('delimiter = ";"\nskip_rows = 2\n', ""))
    with pytest.raises(LogError, match=r"3 columns per row.*'columns.current' needs column 7"):
        load_log(tmp_path / "run.csv", pendulum, columns=tmp_path / "map.toml")
    rc = main(["observe", str(tmp_path / "run.csv"), "--robot", "double_pendulum",
               "--columns", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "nope.toml" in err and err.count("\n") == 1
    np.savez(tmp_path / "x.npz", t=[0.0, 1.0])
    with pytest.raises(LogError, match="reads .csv files only"):
        load_log(tmp_path / "x.npz", columns=tmp_path / "map.toml")


def test_ur10e_map_on_the_real_log(ur10e_data):
    path = ur10e_data / "ur-20_01_17-ptp_10_points.csv"
    log = load_log(path, columns=UR10E_MAP)
    first = np.array(path.read_text().splitlines()[0].split(","), float)
    gains = np.array([10.0000, 10.6956, 8.4566, 9.0029, 9.4800, 10.1232])  # drvGains, README
    # time counts from the first sample; the controller's clock is kept in source['t0']
    assert log.t[0] == 0.0 and log.source["t0"] == first[0]
    assert np.array_equal(log.q[0], first[1:7])
    np.testing.assert_allclose(log.tau[0], gains * first[13:19], rtol=1e-15)
    assert log.joint_names[0] == "shoulder_pan_joint" and log.q.shape[1] == 6
    h = np.diff(log.t)
    assert 0.0079 < h.min() and h.max() < 0.0131  # the uneven ~100 Hz clock of the README


def _ur10e_head(ur10e_data, tmp_path, n, tail=""):
    """The first n rows of the real ptp log in a tmp file, then ``tail`` (no newline after)."""
    lines = (ur10e_data / "ur-20_01_17-ptp_10_points.csv").read_text().splitlines()
    path = tmp_path / "cut.csv"
    path.write_text("\n".join(lines[:n]) + "\n" + tail)
    return path, lines


def test_a_last_row_cut_short_is_dropped_and_counted(ur10e_data, tmp_path, capsys):
    """Issue 23: a controller log stopped mid-write (the 301st row cut after 12 values)."""
    path, lines = _ur10e_head(ur10e_data, tmp_path, 300)
    path.write_text(path.read_text() + ",".join(lines[300].split(",")[:12]))
    log = load_log(path, columns=UR10E_MAP)
    assert len(log) == 300 and log.source["truncated_rows"] == 1
    last = np.array(lines[299].split(","), float)
    first = np.array(lines[0].split(","), float)
    assert log.t[-1] == last[0] - first[0] and np.array_equal(log.v[-1], last[7:13])
    # all 31 fields but the last value cut to nothing, right after its comma
    path.write_text("\n".join(lines[:300]) + "\n" + lines[300][:lines[300].rindex(",") + 1])
    assert len(load_log(path, columns=UR10E_MAP)) == 300
    rc = main(["observe", str(path), "--columns", str(UR10E_MAP), "--robot", "ur10e", "--out",
               str(tmp_path / "est.npz")])
    err = capsys.readouterr().err
    assert rc == 0 and "dropped the last row, cut short" in err, err


def test_a_bad_row_before_the_last_is_named(ur10e_data, tmp_path):
    path, lines = _ur10e_head(ur10e_data, tmp_path, 0)
    short = ",".join(lines[149].split(",")[:12])
    path.write_text("\n".join(lines[:149] + [short] + lines[150:200]) + "\n")
    with pytest.raises(LogError, match=r"row 150: 12 values where the rows above have 31 "
                                       r"\(file line 150") as exc:
        load_log(path, columns=UR10E_MAP)
    assert "usecols" not in str(exc.value)
    word = lines[9].split(",")
    word[4] = "1.2.3"
    path.write_text("\n".join(lines[:9] + [",".join(word)] + lines[10:50]) + "\n")
    with pytest.raises(LogError, match=r"row 10: value '1.2.3' in column 4 \(0-based\) is not "
                                       "a number"):
        load_log(path, columns=UR10E_MAP)


def test_a_file_of_another_width_is_refused_by_the_map(ur10e_data, tmp_path):
    """The map says 31 values per row: a 25-column export is named, not read as garbage."""
    lines = (ur10e_data / "ur-20_01_17-ptp_10_points.csv").read_text().splitlines()[:100]
    path = tmp_path / "narrow.csv"
    path.write_text("\n".join(",".join(x.split(",")[:25]) for x in lines) + "\n")
    with pytest.raises(LogError, match=r"25 values per row.*row_width = 31"):
        load_log(path, columns=UR10E_MAP)
