"""The contact overlay of the browser view (viz/contact.py): arrows end at their points, markers
follow the localization and the truth, the page shows them in headless Chromium."""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.cli import main
from forceobs.observers.contact.localize import localize_contact
from forceobs.sim.pushes import Push, push_truth, simulate_pushes
from forceobs.viz import View
from forceobs.viz.contact import NODE, show_localization
from forceobs.viz.errors import ViewerError

Q0 = np.array([0.3, 0.5, 0.2, -1.0, 0.3, 0.6, 0.0])


@pytest.fixture(scope="module")
def pushed(ulna7, tmp_path_factory):
    d = tmp_path_factory.mktemp("contact_view")
    push = Push("link6", [0.0331, 0.0114, 0.03], [-30.0, -4.0, 5.0], start=0.1, duration=0.4)
    log = simulate_pushes(ulna7, [push], q0=Q0, duration=0.6, noise="encoder", seed=3,
                          amplitude=0.2, frequency=0.5)
    res = localize_contact(ulna7, log, ["link4", "link5", "link6"], gain=200.0,
                           detection="constant", threshold=1.0, noise_std=0.2,
                           record_particles=True, seed=1)
    log.save(d / "push.npz")
    return {"dir": d, "log": log, "loc": res, "truth": push_truth(ulna7, log)}


def test_arrows_end_at_the_points_and_markers_follow(ulna7, pushed):
    view = View(ulna7)
    view.show_log(pushed["log"])
    ov = show_localization(view, pushed["loc"])
    m_per_n, _ = view._force_scale()
    loc, truth = pushed["loc"], pushed["truth"]
    k = int(np.argmin(np.abs(pushed["log"].t - 0.3)))
    arrows = ov.arrows(k, m_per_n)
    for key, point, force in ((f"{NODE}/est_force", loc.point_world[k], loc.force[k]),
                              (f"{NODE}/true_force0", truth.point[k, 0], truth.force[k, 0])):
        a = arrows[key]
        tip = a.group[:3, 3] + a.group[:3, :3] @ np.array([0.0, a.shaft_scale[1]
                                                           + a.head_scale[1], 0.0])
        np.testing.assert_allclose(tip, point, atol=1e-9)
        np.testing.assert_allclose(point - a.group[:3, 3], force * m_per_n, atol=1e-9)
    marks = ov.markers(k)
    np.testing.assert_allclose(marks[f"{NODE}/true_point0"], truth.point[k, 0])
    shown = [marks[f"{NODE}/est_point"], marks[f"{NODE}/est_amb"]]
    assert sum(x is not None for x in shown) == 1
    assert sum(key.startswith(f"{NODE}/particle") for key in marks) == 40
    # before the push: nothing shown
    quiet = ov.markers(5)
    assert all(v is None for v in quiet.values())
    anim = view.animate()
    assert f"/meshcat/{NODE}/est_point" in anim.clips
    assert "visible" in anim.clips[f"/meshcat/{NODE}/particle0"]


def test_the_true_pushes_alone_follow_the_truth(ulna7, pushed):
    """``forceobs view`` of a push log without a localization draws the pushes: the arrow ends
    at the true point with the true force; nothing before the push; a log without pushes gets
    no overlay."""
    from forceobs.viz.contact import show_pushes

    view = View(ulna7)
    view.show_log(pushed["log"])
    ov = show_pushes(view)
    assert ov is not None
    import pinocchio as pin

    log = pushed["log"]
    m_per_n, _ = view._force_scale()
    k = int(np.argmin(np.abs(log.t - 0.3)))
    # the push as the fixture declared it, placed by Pinocchio at that sample (link frame)
    model = ulna7.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, log.q[k])
    oMl = data.oMf[model.getFrameId("link6")]
    point = oMl.act(np.array([0.0331, 0.0114, 0.03]))
    force = oMl.rotation @ np.array([-30.0, -4.0, 5.0])          # full force at 0.3 s
    a = ov.arrows(k, m_per_n)[f"{NODE}/true_force0"]
    np.testing.assert_allclose(point - a.group[:3, 3], force * m_per_n, atol=1e-9)
    assert set(ov.markers(k)) == {f"{NODE}/true_point0"}
    np.testing.assert_allclose(ov.markers(k)[f"{NODE}/true_point0"], point, atol=1e-12)
    assert ov.markers(5)[f"{NODE}/true_point0"] is None
    plain = pushed["log"].slice(0, 100)
    plain.settings = {}
    bare = View(ulna7)
    bare.show_log(plain)
    assert show_pushes(bare) is None and not bare.overlays


def test_a_localization_of_another_log_is_refused(ulna7, pushed):
    view = View(ulna7)
    view.show_log(pushed["log"].slice(0, 100))
    with pytest.raises(ViewerError, match="samples"):
        show_localization(view, pushed["loc"])
    with pytest.raises(ViewerError, match="no such file"):
        show_localization(view, pushed["dir"] / "nothing.npz")


@pytest.mark.slow
def test_cli_view_with_localize_in_the_browser(ulna7, pushed):
    from browser import chromium_path, screenshot

    if chromium_path() is None:
        pytest.skip("chromium missing and apt-get not usable")
    d = pushed["dir"]
    assert main(["localize", str(d / "push.npz"), "--robot", "ulna7", "--links",
                 "link4,link5,link6", "--detection", "constant", "--threshold", "1.0",
                 "--noise-std", "0.2", "--record-particles", "--out", str(d / "loc.npz")]) == 0
    with_loc, without = d / "with.html", d / "without.html"
    assert main(["view", str(d / "push.npz"), "--localize", str(d / "loc.npz"),
                 "--html", str(with_loc)]) == 0
    assert main(["view", str(d / "push.npz"), "--html", str(without)]) == 0
    a = screenshot(f"{with_loc.as_uri()}#t=0.300", d / "with.png")
    b = screenshot(f"{without.as_uri()}#t=0.300", d / "without.png")

    def counts(img):
        r, g, bl = (img[..., i].astype(int) for i in range(3))
        magenta = (r > 150) & (bl > 120) & (g < r - 60) & (g < bl - 40)
        blue = (bl > r + 60) & (bl > g + 25)
        orange = (r > 200) & (g > 100) & (g < 200) & (bl < 80)
        return int(magenta.sum()), int(blue.sum()), int(orange.sum())

    (ma, ba, oa), (mb, bb, ob) = counts(a), counts(b)
    assert ma > mb + 30          # the estimated point and push arrow
    assert oa > ob               # the particles (or the ambiguity marker)
    assert ba > 100 and bb > 100     # the true point and force (wide, translucent): both


def test_a_malformed_localization_file_is_one_error(tmp_path):
    """An object array or settings that are not JSON: a ForceobsError naming the file."""
    from forceobs.errors import ForceobsError
    from forceobs.viz.contact import load_localization

    bad = tmp_path / "obj.npz"
    np.savez(bad, links=np.array(["a", None], dtype=object))
    with pytest.raises(ForceobsError, match="obj.npz"):
        load_localization(bad)
    # the CSV output of forceobs localize: told to write the .npz, not "not a readable .npz"
    csv = tmp_path / "loc.csv"
    csv.write_text("# settings: {}\nt,detected,link\n0,0,-1\n")
    with pytest.raises(ForceobsError, match=r"loc\.csv.*--out LOC\.npz"):
        load_localization(csv)
