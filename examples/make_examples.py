"""Writes the example inputs of the README's tour from forceobs' own simulator (no real data).

- ``ur10e_vendor.csv``: a UR10e holding still then moving, pushed once on the forearm (40 N),
  as a controller writes it: no header, columns t, q (6, rad), qd (6, rad/s), motor current
  (6, A) at 125 Hz, the current being the torque divided by the drive gains of
  ``ur10e_vendor_csv.toml``; encoder-like noise.
- ``panda_bag/``: a ROS 2 bag (sqlite3) of ``sensor_msgs/msg/JointState`` on ``/joint_states``
  from a moving Panda pushed once on link 5 (20 N), 250 Hz, with the joints published in a driver's order (not the URDF's).

Run from the repository root: ``python examples/make_examples.py`` (about 20 s).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
POSTURE = "shoulder_lift_joint=-1.2,elbow_joint=1.5,wrist_1_joint=-1.9,wrist_2_joint=-1.57"
PUSH = [{"link": "forearm_link", "point": [0.0, 0.0, 0.3], "magnitude": 40.0,
         "direction": [1.0, 0.0, 0.0], "start": 2.0, "duration": 1.0, "frame": "world"}]

PANDA_PUSH = [{"link": "panda_link5", "point": [0.0, 0.1063, -0.1102], "magnitude": 20.0,
               "direction": [0.0, -1.0, 0.0], "start": 1.0, "duration": 0.8}]


def _simulate(tmp: Path, name: str, *args: str) -> dict[str, np.ndarray]:
    out = tmp / f"{name}.npz"
    subprocess.run([sys.executable, "-m", "forceobs", "simulate", *args, "--no-progress",
                    "--out", str(out)], check=True)
    with np.load(out, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def vendor_csv(tmp: Path) -> None:
    (tmp / "push.json").write_text(json.dumps(PUSH))
    d = _simulate(tmp, "ur10e", "--robot", "ur10e", "--pushes", str(tmp / "push.json"),
                  "--duration", "5", "--control-dt", "0.008", "--noise", "encoder",
                  "--seed", "7", "--posture", POSTURE)
    cmap = tomllib.loads((HERE / "ur10e_vendor_csv.toml").read_text())
    current = d["tau"] / np.asarray(cmap["torque_gain"])
    rows = np.column_stack([d["t"], d["q"], d["v"], current])
    np.savetxt(HERE / "ur10e_vendor.csv", rows, delimiter=",", fmt="%.7g")


def panda_bag(tmp: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    (tmp / "panda_push.json").write_text(json.dumps(PANDA_PUSH))
    d = _simulate(tmp, "panda", "--robot", "panda", "--pushes", str(tmp / "panda_push.json"),
                  "--duration", "2.5", "--control-dt", "0.004", "--noise", "encoder",
                  "--seed", "11")
    names = [str(n) for n in d["joint_names"]]
    order = names[::-1]  # a driver's order, not the URDF's: the reader matches by name
    idx = [names.index(n) for n in order]
    ts = get_typestore(Stores.LATEST)
    js = ts.types["sensor_msgs/msg/JointState"]
    header, time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    bag = HERE / "panda_bag"
    if bag.exists():
        shutil.rmtree(bag)
    t0 = 1_735_000_000_000_000_000
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/joint_states", js.__msgtype__, typestore=ts)
        for k, t in enumerate(d["t"]):
            ns = t0 + int(round(t * 1e9))
            msg = js(header=header(stamp=time(sec=ns // 10**9, nanosec=ns % 10**9),
                                   frame_id=""), name=order,
                     position=d["q"][k, idx], velocity=d["v"][k, idx],
                     effort=d["tau"][k, idx])
            w.write(conn, ns, ts.serialize_cdr(msg, js.__msgtype__))


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        vendor_csv(Path(tmp))
        panda_bag(Path(tmp))
    print(f"wrote {HERE / 'ur10e_vendor.csv'} and {HERE / 'panda_bag'}")


if __name__ == "__main__":
    main()
