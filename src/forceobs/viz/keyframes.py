"""The view's stills and keyframes: one sample as a still, the camera, the animation.

A mixin of :class:`forceobs.viz.view.View` (the scene state lives there).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from forceobs.viz import shapes
from forceobs.viz.animation import SceneAnimation, SetSceneAnimation, sample_times
from forceobs.viz.errors import ViewerError
from forceobs.viz.state import ViewState

ROOT = "/meshcat"
CAMERA_DIRECTION = np.array([0.45, -1.0, 0.5])  # eye offset direction from the scene centre


class Keyframes(ViewState):
    """Stills, camera and animation of a :class:`~forceobs.viz.view.View`."""

    # methods of the View (display, _visual_paths) and of Overlays (_arrow_keys, _marker_keys,
    # _legend)
    display: Callable[[np.ndarray], None]
    _visual_paths: Callable[[], list[tuple[str, int]]]
    _arrow_keys: Callable[[int], dict[str, shapes.ArrowPose]]
    _marker_keys: Callable[[int], dict[str, np.ndarray | None]]
    _legend: Callable[..., None]

    def show_sample(self, k: int) -> None:
        """Show log sample ``k`` as a still: robot, tool marker and arrows."""
        if self.log is None or self._tool is None:
            raise ViewerError("show_log(log) first")
        k = int(np.clip(k, 0, len(self.log.t) - 1))
        self.display(self.log.q[k])
        self.vis["tool"].set_transform(shapes.homogeneous(None, self._tool[k]))
        for path, p in self._arrow_keys(k).items():
            node = self.vis[path]
            node.set_transform(p.group)
            node["shaft"].set_transform(shapes.homogeneous(None, p.shaft_position, p.shaft_scale))
            node["head"].set_transform(shapes.homogeneous(None, p.head_position, p.head_scale))
        for path, x in self._marker_keys(k).items():
            self.vis[path].set_property("visible", x is not None)
            if x is not None:
                self.vis[path].set_transform(shapes.homogeneous(None, x))
        self._legend()

    def _frame_camera(self) -> None:
        """Centre the content on the orbit target and put the camera at a distance that fits."""
        assert self._tool is not None
        pts = [self._tool, np.zeros((1, 3))]
        tab = self.log.settings.get("table") if self.log is not None else None
        if tab:
            try:
                o = np.asarray(tab["origin"], float)
                R = np.asarray(tab["rotation"], float).reshape(3, 3)
                lx, ly = np.asarray(tab["size"], float)
                pts.append(np.array([o + R @ [sx * lx / 2, sy * ly / 2, 0]
                                     for sx in (-1, 1) for sy in (-1, 1)]))
            except (KeyError, ValueError, TypeError):
                pass
        self.frame_points(np.vstack(pts))

    def frame_points(self, points: np.ndarray, margin: float = 1.15) -> None:
        """Point the camera at the box around ``points`` (m, world)."""
        P = np.asarray(points, float).reshape(-1, 3)
        lo, hi = P.min(axis=0), P.max(axis=0)
        c = (lo + hi) / 2
        c[2] = max(c[2], 0.3 * hi[2])
        radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.3)
        dist = margin * radius / math.tan(math.radians(75 / 2)) + radius * 0.6
        shift = shapes.homogeneous(None, -c)
        self.vis[ROOT].set_transform(shift)
        self.vis["/Axes"].set_property("visible", False)
        # Meshcat's own grid does not follow the shift: draw a floor grid in the content instead
        self.vis["/Grid"].set_property("visible", False)
        reach = max(abs(lo[0]), abs(hi[0]), abs(lo[1]), abs(hi[1]))
        half = max(1.0, math.ceil(reach * 1.5 * 2) / 2)  # m, a whole half-metre
        ticks = np.arange(-half, half + 1e-9, 0.1)
        zero, edge = np.zeros_like(ticks), np.full_like(ticks, half)
        starts = np.vstack([np.column_stack([ticks, -edge, zero]),
                            np.column_stack([-edge, ticks, zero])])
        ends = np.vstack([np.column_stack([ticks, edge, zero]),
                          np.column_stack([edge, ticks, zero])])
        self.vis["floor"].set_object(shapes.segments(starts, ends, 0xB0B0B0))
        d = CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION) * dist
        # the camera sits in Meshcat's Y-up "rotated" frame: (x, y, z)_world -> (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])])

    def animate(self, speed: float = 1.0, fps: float = 30.0, *, play: bool = True,
                repetitions: int = 1, max_frames: int = 1500) -> SceneAnimation:
        """Load the whole run as a Meshcat animation; returns the keyframes sent.

        ``speed``: 1 real time, 0.25 four times slower; ``fps`` is lowered to stay under
        ``max_frames`` (keeps the HTML small).
        """
        if self.log is None or self._tool is None or self.robot is None:
            raise ViewerError("show_log(log) must come before animate")
        if not speed > 0 or not math.isfinite(speed):
            from forceobs.errors import InvalidParameter

            raise InvalidParameter("speed", speed, "must be > 0 (1 = real time, 0.5 = half speed)")
        if not fps > 0 or not math.isfinite(fps):
            from forceobs.errors import InvalidParameter

            raise InvalidParameter("fps", fps, "must be a finite number > 0 (30 is smooth)")
        idx, fps = sample_times(self.log.t, fps, speed, max_frames)
        anim = SceneAnimation(fps)
        model, viz = self.robot.model, self._viz
        vpaths = self._visual_paths()
        for f, k in enumerate(idx):
            pin.forwardKinematics(model, viz.data, self.log.q[k])
            pin.updateGeometryPlacements(model, viz.data, viz.visual_model, viz.visual_data)
            for path, gid in vpaths:
                anim.set_pose(path, f, viz.visual_data.oMg[gid].homogeneous)
            anim.set_value(f"{ROOT}/tool", f, "position", "vector3", self._tool[k])
            for rel, p in self._arrow_keys(k).items():
                base = f"{ROOT}/{rel}"
                anim.set_pose(base, f, p.group)
                anim.set_value(f"{base}/shaft", f, "position", "vector3", p.shaft_position)
                anim.set_scale(f"{base}/shaft", f, p.shaft_scale)
                anim.set_value(f"{base}/head", f, "position", "vector3", p.head_position)
                anim.set_scale(f"{base}/head", f, p.head_scale)
            for rel, x in self._marker_keys(k).items():
                anim.set_visible(f"{ROOT}/{rel}", f, x is not None)
                if x is not None:
                    anim.set_value(f"{ROOT}/{rel}", f, "position", "vector3", x)
        for c, start in enumerate(self._chunks):
            path = f"{ROOT}/trail/c{c:03d}"
            first = int(np.searchsorted(idx, start))
            anim.set_visible(path, 0, first == 0)
            if 0 < first < len(idx):
                anim.set_visible(path, first, True)
        self.recorder.send(SetSceneAnimation(anim, play=play, repetitions=repetitions))
        self._legend(speed)
        return anim

