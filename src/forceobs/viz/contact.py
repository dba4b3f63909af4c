"""Contact localization in the browser view: particles, estimated point and force, the truth.

``show_localization`` draws the filter's particles, the estimated point (magenta, orange when
``ambiguous``) with its force arrow ending there and, from ``settings["pushes"]``, the true
points and forces (translucent blue); ``show_pushes`` the truth alone. Positions in m, world
axes; markers follow the animation and hide without contact (docs/view.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import meshcat.geometry as mg
import numpy as np

from forceobs.viz import colors, shapes
from forceobs.viz.errors import ViewerError

if TYPE_CHECKING:
    from forceobs.observers.contact.localize import Localization
    from forceobs.sim.pushes import PushTruth
    from forceobs.viz.view import View

NODE = "overlay/contact"
PARTICLE = 0xFF8C00
AMBIGUOUS = 0xFFBF00


def load_localization(path: str | Path) -> Localization:
    """A :class:`~forceobs.observers.contact.localize.Localization` from ``forceobs localize``'s
    ``.npz`` output.

    Raises:
        ViewerError: Not such a file (missing arrays are named).
    """

    from forceobs.observers.contact.localize import Localization

    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"{path}: no such file; give the .npz of forceobs localize")
    if path.suffix.lower() != ".npz":
        raise ViewerError(f"{path}: the view reads forceobs localize's .npz output (it keeps "
                          "the links and the particles); run it with --out LOC.npz")
    from forceobs.io.log import open_npz

    z = open_npz(path)                  # object arrays: a LogError naming them, not unpickling
    need = ("t", "detected", "link", "links", "point_link", "point_world", "force",
            "uncertainty", "ambiguous")
    with z:
        missing = [k for k in need if k not in z.files]
        if missing:
            raise ViewerError(f"{path}: missing arrays {missing}; is it forceobs localize "
                              "output (.npz)?")
        return Localization(
            z["t"], z["detected"].astype(bool), z["link"].astype(int), [str(s) for s in
                                                                         z["links"]],
            z["point_link"], z["point_world"], z["force"], z["uncertainty"],
            z["ambiguous"].astype(bool), z["cost"] if "cost" in z.files else
            np.full(len(z["t"]), np.nan), z["residual"] if "residual" in z.files else
            np.zeros((len(z["t"]), 0)), z["particles"] if "particles" in z.files else None,
            _settings(path, z))


def _settings(path: Path, z: Any) -> dict:
    if "settings" not in z.files:
        return {}
    try:
        data = json.loads(str(z["settings"]))
    except json.JSONDecodeError as exc:
        raise ViewerError(f"{path}: its settings are not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ViewerError(f"{path}: its settings are a JSON {type(data).__name__}, not an object")
    return data


class ContactOverlay:
    """The localizer's output (``loc``; ``None``: the truth alone) and the pushes' truth as
    arrows and markers of a view."""

    def __init__(self, view: View, loc: Localization | None, *, truth: bool = True,
                 max_particles: int = 40) -> None:
        if view.log is None or view.robot is None:
            raise ViewerError("show_log(log) must come before show_localization")
        log = view.log
        if loc is not None and (len(loc.t) != len(log.t)
                                or not np.allclose(loc.t, log.t, atol=1e-9)):
            raise ViewerError(f"the localization has {len(loc.t)} samples, the log "
                              f"{len(log.t)}; give the localization of this log")
        self.view, self.loc = view, loc
        vis = view.vis[NODE]
        self.vis = vis
        self.detected = (np.zeros(len(log.t), bool) if loc is None
                         else np.asarray(loc.detected, bool))
        self.truth: PushTruth | None = None
        if truth:
            from forceobs.sim.pushes import push_truth

            self.truth = push_truth(view.robot, log)
        if loc is not None:
            shapes.set_arrow(vis["est_force"], colors.ESTIMATE, radius=0.006)
            vis["est_point"].set_object(mg.Sphere(0.014), shapes.material(colors.ESTIMATE))
            vis["est_amb"].set_object(mg.Sphere(0.016), shapes.material(AMBIGUOUS))
        self.n_true = 0
        if self.truth is not None:
            self.n_true = self.truth.force.shape[1]
            for i in range(self.n_true):
                shapes.set_arrow(vis[f"true_force{i}"], colors.TRUE_FORCE, radius=0.011,
                                 opacity=0.45)
                vis[f"true_point{i}"].set_object(mg.Sphere(0.02),
                                                 shapes.material(colors.TRUE_FORCE, 0.45))
        self.particles: np.ndarray | None = None
        if loc is not None and loc.particles is not None:
            P = loc.particles.shape[1]
            self.pick = np.linspace(0, P - 1, min(P, max_particles)).round().astype(int)
            self.particles = loc.particles[:, self.pick]
            for j in range(len(self.pick)):
                vis[f"particle{j}"].set_object(mg.Sphere(0.004), shapes.material(PARTICLE))

    def force_peak(self) -> float:
        """Largest force drawn in N (for the view's arrow scale)."""
        peaks = [0.0]
        if self.loc is not None and self.detected.any():
            peaks.append(float(np.percentile(np.linalg.norm(self.loc.force[self.detected],
                                                            axis=1), 99.5)))
        if self.truth is not None:
            peaks.append(float(np.linalg.norm(self.truth.force, axis=2).max()))
        return max(peaks)

    def arrows(self, k: int, m_per_n: float) -> dict[str, shapes.ArrowPose]:
        """Arrow poses at sample ``k``; each force arrow ends at its point (a push)."""
        out = {}
        rel = NODE
        if self.loc is not None:
            f = self.loc.force[k] * m_per_n if self.detected[k] else np.zeros(3)
            p = self.loc.point_world[k] if self.detected[k] else np.zeros(3)
            out[f"{rel}/est_force"] = shapes.arrow_pose(p - f, f)
        if self.truth is not None:
            for i in range(self.n_true):
                ft = self.truth.force[k, i] * m_per_n
                out[f"{rel}/true_force{i}"] = shapes.arrow_pose(self.truth.point[k, i] - ft, ft)
        return out

    def markers(self, k: int) -> dict[str, np.ndarray | None]:
        """Marker positions at sample ``k`` (None: hidden)."""
        out: dict[str, np.ndarray | None] = {}
        if self.loc is not None:
            det = bool(self.detected[k])
            amb = det and bool(self.loc.ambiguous[k])
            p = self.loc.point_world[k]
            out[f"{NODE}/est_point"] = p if det and not amb else None
            out[f"{NODE}/est_amb"] = p if amb else None
        if self.truth is not None:
            for i in range(self.n_true):
                out[f"{NODE}/true_point{i}"] = (self.truth.point[k, i]
                                                if self.truth.active[k, i] else None)
        if self.particles is not None:
            for j in range(self.particles.shape[1]):
                x = self.particles[k, j]
                out[f"{NODE}/particle{j}"] = (x if self.detected[k] and np.isfinite(x).all()
                                              else None)
        return out


def show_localization(view: View, loc: Localization | str | Path, *, truth: bool = True,
                      max_particles: int = 40) -> ContactOverlay:
    """Add a localization (a ``Localization`` or the ``.npz`` of ``forceobs localize``) to a
    view that shows its log; returns the overlay.

    Args:
        view: The :class:`~forceobs.viz.view.View` (``show_log`` done).
        loc: The localization, same samples as the log.
        truth: Also draw the pushes recorded in the log's settings.
        max_particles: Particles drawn (an evenly spaced subset).
    """
    if isinstance(loc, (str, Path)):
        loc = load_localization(loc)
    ov = ContactOverlay(view, loc, truth=truth, max_particles=max_particles)
    view.overlays.append(ov)
    rows = [(colors.ESTIMATE, "estimated contact point and push force"),
            (AMBIGUOUS, "estimate that cannot be told apart from other points")]
    if ov.particles is not None:
        rows.append((PARTICLE, "particles of the contact filter"))
    if ov.n_true:
        rows.append((colors.TRUE_FORCE, "true push point and force (log)"))
    for color, text in rows:
        view._extra_rows.append((color, text))
    k = np.flatnonzero(ov.detected)
    assert view._tool is not None               # set by show_log
    pts = [view._tool, np.zeros((1, 3)), loc.point_world[ov.detected]]
    if ov.truth is not None and ov.n_true:
        pts.append(ov.truth.point[ov.truth.active])
    view.frame_points(np.vstack(pts))
    view.show_sample(int(k[len(k) // 2]) if k.size else 0)
    return ov


def show_pushes(view: View) -> ContactOverlay | None:
    """Draw the true pushes of the view's log (``settings["pushes"]`` of ``forceobs simulate
    --pushes``): their points and forces, while they act. ``None`` when the log has none."""
    if view.log is None or view.robot is None:
        raise ViewerError("show_log(log) must come before show_pushes")
    if not (view.log.settings or {}).get("pushes"):
        return None
    ov = ContactOverlay(view, None, truth=True)
    view.overlays.append(ov)
    view._extra_rows.append((colors.TRUE_FORCE, "true push point and force (log)"))
    assert ov.truth is not None and view._tool is not None
    view.frame_points(np.vstack([view._tool, np.zeros((1, 3)),
                                 ov.truth.point[ov.truth.active]]))
    k = np.flatnonzero(ov.truth.active.any(axis=1))
    view.show_sample(int(k[len(k) // 2]) if k.size else 0)
    return ov
