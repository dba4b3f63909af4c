"""URDF builder: inertias from pinocchio's shapes land in the file as a hand calculation says, the
shipped URDFs are what their make_urdf.py scripts write, and removing links keeps the rest."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import ForceobsError
from forceobs.model.urdf import UrdfBuilder, box, cylinder, offset, without_links

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def _script(folder: str):
    script = ROBOTS / folder / "make_urdf.py"
    spec = importlib.util.spec_from_file_location(f"make_{folder}", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _two_link(tmp_path: Path) -> Path:
    b = UrdfBuilder("two", comment="test")
    b.material("grey", (0.5, 0.5, 0.5, 1))
    b.link("base")
    rod = offset(pin.Inertia.FromCylinder(2.0, 0.05, 0.4), (0, 0, 0.2))
    b.joint("j1", "revolute", "base", "rod", xyz=(0, 0, 0.1), axis=(0, 1, 0),
            limit=(-1.5, 1.5, 30.0, 2.0))
    b.link("rod", rod, visuals=[cylinder(0.05, 0.4, (0, 0, 0.2), material="grey")],
           collisions=[cylinder(0.05, 0.4, (0, 0, 0.2))])
    b.frame("tip", "rod", (0, 0, 0.4), inertia=offset(pin.Inertia.FromBox(0.5, 0.1, 0.2, 0.3),
                                                       (0.01, 0, 0)),
            visuals=[box((0.1, 0.2, 0.3))])
    return b.write(tmp_path / "two.urdf")


def test_builder_inertias_match_the_hand_formulas(tmp_path):
    path = _two_link(tmp_path)
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 1 and model.names[1] == "j1"
    assert np.allclose(model.jointPlacements[1].translation, [0, 0, 0.1])
    assert np.allclose(model.lowerPositionLimit, [-1.5]) and np.allclose(model.effortLimit, [30])
    # joint 1 carries the rod and the tip box (fixed joint merged): total mass and COM by hand
    body = model.inertias[1]
    assert body.mass == pytest.approx(2.5)
    com = (2.0 * np.array([0, 0, 0.2]) + 0.5 * np.array([0.01, 0, 0.4])) / 2.5
    assert np.allclose(body.lever, com)
    # rod about its own COM: m (3 r^2 + l^2) / 12 transverse, m r^2 / 2 axial
    rod_t, rod_a = 2.0 * (3 * 0.05**2 + 0.4**2) / 12, 2.0 * 0.05**2 / 2
    bx = 0.5 * np.array([0.2**2 + 0.3**2, 0.1**2 + 0.3**2, 0.1**2 + 0.2**2]) / 12
    # parallel axis to the common COM
    d_rod, d_box = np.array([0, 0, 0.2]) - com, np.array([0.01, 0, 0.4]) - com
    def shift(m, d):
        return m * (d @ d * np.eye(3) - np.outer(d, d))
    expect = np.diag([rod_t, rod_t, rod_a]) + np.diag(bx) + shift(2.0, d_rod) + shift(0.5, d_box)
    assert np.allclose(body.inertia, expect, atol=1e-12)
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
    assert geom.ngeoms == 1


@pytest.mark.parametrize(("folder", "files"), [
    ("ulna7", {"ulna7.urdf": lambda m: m.build()}),
    ("cylindrical_pair", {"pair_tool.urdf": lambda m: m.tool(),
                          "pair_stage.urdf": lambda m: m.stage()}),
    ("flange_tool", {"flange_tool.urdf": lambda m: m.carrier(),
                     "ulna7_flange.urdf": lambda m: m.on_ulna7(ROBOTS / "flange_tool")}),
])
def test_shipped_urdfs_are_what_their_scripts_write(folder, files):
    mod = _script(folder)
    for name, make in files.items():
        assert (ROBOTS / folder / name).read_text() == make(mod), f"regenerate {folder}/{name}"


def test_stewart_urdf_is_its_script_at_the_shipped_shell_offset():
    mod = _script("stewart6")
    text = (ROBOTS / "stewart6" / "stewart6.urdf").read_text()
    model = pin.buildModelFromUrdf(str(ROBOTS / "stewart6" / "stewart6.urdf"))
    z = model.frames[model.getFrameId("shell")].placement.translation[2]
    assert text == mod.build(float(f"{z:.15g}"))


def test_without_links_removes_a_hand_and_keeps_the_rest(tmp_path):
    path = _two_link(tmp_path)
    out = tmp_path / "nohand.urdf"
    out.write_text(without_links(path.read_text(), ["tip"], name="two_nohand"))
    before, after = pin.buildModelFromUrdf(str(path)), pin.buildModelFromUrdf(str(out))
    assert after.name == "two_nohand" and not after.existFrame("tip")
    rod = offset(pin.Inertia.FromCylinder(2.0, 0.05, 0.4), (0, 0, 0.2))    # the tip box is gone
    assert np.allclose(after.inertias[1].toDynamicParameters(), rod.toDynamicParameters())
    assert after.jointPlacements[1].isApprox(before.jointPlacements[1])
    assert np.allclose(after.lowerPositionLimit, before.lowerPositionLimit)
    with pytest.raises(ForceobsError, match="no link 'tipp'"):
        without_links(path.read_text(), ["tipp"])
    with pytest.raises(ForceobsError, match="'tip' hangs from 'rod'"):
        without_links(path.read_text(), ["rod"])
