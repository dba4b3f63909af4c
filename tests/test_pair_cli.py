"""``forceobs pair estimate`` reads the logs the CLI writes (NPZ and CSV) and their settings."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forceobs.cli import main
from forceobs.io.series import write_csv_settings


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("pair") / "demo"
    assert main(["pair", "demo", "--environment", "both", "--phase-duration", "0.5",
                 "--no-plots", "--out", str(out)]) == 0
    return out


def _estimate(tmp_path, log, *extra):
    out = tmp_path / "est.npz"
    assert main(["pair", "estimate", str(log), "--out", str(out), *extra]) == 0
    with np.load(out) as z:
        return z["state"], json.loads(str(z["settings"]))


def test_csv_log_gives_the_npz_estimate(demo, tmp_path):
    with np.load(demo / "static.npz") as z:
        arrays = {k[5:]: z[k] for k in z.files if k.startswith("open_")}
        settings = json.loads(str(z["settings"]))
    cols, blocks = ["t"], [arrays["t"][:, None]]
    for name, width in (("reading", 6), ("platform_acc", 3), ("sensor_rotation", 9)):
        cols += [f"{name}_{i}" for i in range(width)]
        blocks.append(arrays[name].reshape(len(arrays["t"]), width))
    cols.append("ee_z_acc")
    blocks.append(arrays["ee_z_acc"][:, None])
    path = tmp_path / "ft.csv"
    with open(path, "w") as fh:
        write_csv_settings(fh, settings)
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.hstack(blocks), delimiter=",", fmt="%.17g")
    from_csv, _ = _estimate(tmp_path, path)
    from_npz, _ = _estimate(tmp_path, demo / "static.npz", "--prefix", "open_")
    assert (from_csv == from_npz).all()
    # against the simulation's true contact states: 97 % with the demo's 2 s phases; with 0.5 s
    # phases the state transitions weigh four times more
    assert (from_csv == arrays["state"]).mean() > 0.8


def test_alpha_beta_come_from_the_log_settings(demo, tmp_path):
    with np.load(demo / "dynamic.npz") as z:
        scenario = json.loads(str(z["settings"]))["scenario"]
    assert scenario["environment"] == "dynamic" and scenario["alpha"] != 0
    _, used = _estimate(tmp_path, demo / "dynamic.npz", "--prefix", "open_")
    assert used["environment"] == "dynamic"
    assert used["alpha"] == scenario["alpha"] and used["beta"] == scenario["beta"]
    _, used = _estimate(tmp_path, demo / "dynamic.npz", "--prefix", "open_", "--alpha-deg", "0",
                        "--beta-deg", "10")
    assert used["alpha"] == 0.0 and used["beta"] == pytest.approx(np.radians(10.0))
    _, used = _estimate(tmp_path, demo / "static.npz", "--prefix", "open_")
    assert (used["environment"], used["alpha"], used["beta"]) == ("static", 0.0, 0.0)


def test_unreadable_pair_logs_exit_2_with_one_line(tmp_path, capsys):
    np.savez(tmp_path / "obj.npz", reading=np.array([[1.0] * 6, [2.0]], dtype=object))
    (tmp_path / "bad.csv").write_text("t,reading_0\n0,1\n")
    for name, needle in (("obj.npz", "dtype object"), ("bad.csv", "reading_5")):
        rc = main(["pair", "estimate", str(tmp_path / name), "--out", str(tmp_path / "e.npz")])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and needle in err, err
    assert not (tmp_path / "e.npz").exists()
