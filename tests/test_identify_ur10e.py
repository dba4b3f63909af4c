"""identify --with-inertia --validate on the real UR10e (issue 27), CLI only, from the nominal
URDF: the written model's ghost force on the ptp run at or below the published identified
model's figure on the same samples (9.2 N, issue 13), and every written parameter physical."""

from __future__ import annotations

import re

from forceobs.cli import main
from forceobs.model.description import RobotDescription
from forceobs.model.sources import shipped_robots_dir

#: The published identified model's ghost force while moving on the ptp run, N (issue 13).
PUBLISHED = 9.2


def test_identified_model_beats_the_published_one_on_the_held_out_run(ur10e_data, tmp_path,
                                                                     capsys):
    bare = tmp_path / "bare.toml"
    bare.write_text(f'urdf = "{(ur10e_data / "ur10e.urdf").as_posix()}"\n'
                    'tool_frame = "tool0"\nmissing_meshes = "ignore"\n')
    columns = shipped_robots_dir() / "ur10e" / "ur10e_csv.toml"
    assert main(["identify", str(ur10e_data / "ur-20_02_10-30sec_12harm.csv"), "--columns",
                 str(columns), "--robot", str(bare), "--with-inertia", "--out",
                 str(tmp_path / "fi.json"), "--validate",
                 str(ur10e_data / "ur-20_01_17-ptp_10_points.csv")]) == 0
    out = capsys.readouterr()
    rows = {m.group(1): float(m.group(2)) for m in re.finditer(
        r"^\s+(nominal model|nominal inertias|identified model).*?([\d.]+) N$", out.out, re.M)}
    assert "3632 of 5347 samples" in out.out       # the samples of the published figure
    assert rows["identified model"] <= PUBLISHED    # 8.44 N measured
    assert rows["nominal model"] > 5 * PUBLISHED    # the bare URDF without friction: 69.8 N
    desc = RobotDescription.load(tmp_path / "fi.toml")
    assert len(desc.links) == 6 and all(li.is_physical() for li in desc.links.values())
    assert all(a >= 0 for a in desc.armature.values())
    assert "physical body by construction" in out.err
