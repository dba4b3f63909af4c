"""The browser view: a robot run with its table, tool trail and force arrows, on Meshcat.

``View`` draws into a :class:`~forceobs.viz.recorder.SceneRecorder`, so every scene can be saved
as a self-contained HTML page; with ``serve=True`` (or ``zmq_url=``) the same commands also go
to a live Meshcat server bound to 127.0.0.1.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from ..files import write_text_atomic
from ..log import JointLog
from ..robot import Robot, load_robot
from . import colors, shapes
from .animation import SceneAnimation, SetSceneAnimation, sample_times
from .errors import ViewerError
from .estimate import EstimateTrack, as_estimate, resample
from .page import LEGEND_PATH, legend_html, static_page
from .recorder import SceneRecorder, ZmqLink
from .server import ViewerServer, start_server

ROOT = "/meshcat"
ROBOT_NODE = "robot"
TRAIL_CHUNKS = 60
MAX_TRAIL_POINTS = 3000
ARROW_TARGET = 0.25  # m: length of the largest force arrow
RESIDUAL_TARGET = 0.15  # m: length of the largest residual arrow
RESIDUAL_OFFSET = 0.08  # m: residual arrows start this far along the joint axis
CAMERA_DIRECTION = np.array([0.45, -1.0, 0.5])  # eye offset direction from the scene centre


def nice_step(x: float) -> float:
    """The 1-2-5 number closest above ``x`` (legend units)."""
    if x <= 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**e >= x * 0.999:
            return m * 10**e
    return 10.0 ** (e + 1)


def load_visuals(vis: meshcat.Visualizer, robot: Robot, node: str) -> Any:
    """Pinocchio's ``MeshcatVisualizer`` of ``robot`` with its URDF visuals under ``node``."""
    from pinocchio.visualize import MeshcatVisualizer

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        viz = MeshcatVisualizer(robot.model, None, robot.visual_model())
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=node)
    return viz


class View:
    """A Meshcat scene of one robot run, usable from scripts and notebooks.

    Args:
        robot: The robot (or a name / URDF path); default: the log's ``settings["robot"]``.
        serve: Start a Meshcat server on 127.0.0.1 and send the scene to it live.
        zmq_url: Connect to a running Meshcat server instead (``tcp://127.0.0.1:6000``).
        port: Web port of the started server (``None``: the first free one from 7000).

    Example:
        >>> view = View(robot)
        >>> view.show_log(log); view.show_estimate("est.npz"); view.animate(speed=0.5)
        >>> view.save_html("run.html")
    """

    def __init__(self, robot: Robot | str | None = None, *, serve: bool = False,
                 zmq_url: str | None = None, port: int | None = None) -> None:
        self.server: ViewerServer | None = None
        link = None
        if zmq_url is not None:
            link = ZmqLink(zmq_url)
        elif serve:
            self.server = start_server(port)
            try:
                link = ZmqLink(self.server.zmq_url)
            except BaseException:
                self.server.close()
                raise
        self.recorder = SceneRecorder(link)
        self.vis = meshcat.Visualizer(window=self.recorder)
        self.vis.delete()
        self.set_background()
        self.robot: Robot | None = None
        self._viz: Any = None
        self.log: JointLog | None = None
        self.frame: str | None = None
        self.estimate: EstimateTrack | None = None
        self._est_force: np.ndarray | None = None  # (N_log, 3) world axes
        self._est_residual: np.ndarray | None = None  # (N_log, nv)
        self._est_origin: np.ndarray | None = None  # (N_log, 3) where the estimate is drawn
        self._tool: np.ndarray | None = None  # (N_log, 3) tool positions
        self._rot: np.ndarray | None = None  # (N_log, 3, 3) tool rotations
        self._chunks: list[int] = []
        self._extra_rows: list[tuple[int | None, str]] = []
        self.overlays: list[Any] = []   # e.g. viz.contact.ContactOverlay: arrows and markers
        self.title = "forceobs view"
        if robot is not None:
            self.set_robot(robot)

    # ------------------------------------------------------------------ set-up
    def set_background(self, top: tuple[float, float, float] = (0.98, 0.98, 0.98),
                       bottom: tuple[float, float, float] = (0.80, 0.83, 0.87)) -> None:
        """Background gradient, RGB in [0, 1] (light by default, so arrows and trail stand out)."""
        self.vis["/Background"].set_property("top_color", [float(c) for c in top])
        self.vis["/Background"].set_property("bottom_color", [float(c) for c in bottom])

    @property
    def url(self) -> str | None:
        """The page of the live server, or ``None`` when offline."""
        return self.recorder.web_url

    def set_robot(self, robot: Robot | str) -> Robot:
        """Load the robot's URDF visuals (meshes or primitives) into the scene."""
        if not isinstance(robot, Robot):
            robot = load_robot(robot)
        self.robot = robot
        self._viz = load_visuals(self.vis, robot, ROBOT_NODE)
        self.display(robot.neutral())
        return robot

    def display(self, q: np.ndarray) -> None:
        """Place the robot at configuration ``q`` (nq,)."""
        if self._viz is None:
            raise ViewerError("no robot in the view; pass robot= or call set_robot first")
        self._viz.display(np.asarray(q, float))

    def _visual_paths(self) -> list[tuple[str, int]]:
        viz = self._viz
        return [(f"{ROOT}/{viz.getViewerNodeName(g, pin.GeometryType.VISUAL)}", i)
                for i, g in enumerate(viz.visual_model.geometryObjects)]

    # ------------------------------------------------------------------ log
    def show_log(self, log: JointLog, *, frame: str | None = None, table: bool = True,
                 trail: bool = True, true_force: bool = True) -> None:
        """Draw a run: robot, table, tool trail (green free, red contact) and the true force.

        Args:
            log: The joint log (its ``settings["table"]`` gives the table).
            frame: Contact frame (default: the log's ``frame``, else the robot's tool frame).
            table: Draw the table of ``settings["table"]`` when present.
            trail: Draw the tool trail (thesis fig. 3.2).
            true_force: Draw the logged ground-truth force when present.
        """
        if self.robot is None:
            name = log.settings.get("robot")
            if not name:
                raise ViewerError("the log names no robot (settings['robot']); pass robot=")
            self.set_robot(str(name))
        robot = self.robot
        assert robot is not None
        log.validate(robot)
        # a new run: nothing of the previous run's trail, arrows or estimate stays behind
        for node in ("table", "trail", "forces", "residual", "overlay"):
            self.vis[node].delete()
        self.overlays = []
        self._chunks = []
        self.estimate = None
        self._est_force = self._est_residual = self._est_origin = None
        self.log = log
        self.frame = frame or log.frame or robot.tool_frame
        n = len(log.t)
        self._tool, self._rot = robot.dynamics.frame_placement_batch(log.q, self.frame)
        tab = log.settings.get("table") if table else None
        if tab:
            try:
                shapes.set_table(self.vis["table"], tab["origin"], tab["rotation"], tab["size"])
            except (KeyError, ValueError, TypeError) as exc:
                raise ViewerError(f"settings['table']={tab!r} is not usable ({exc}); it needs "
                                  "origin [x,y,z], rotation 3x3 and size [lx, ly]") from None
        self._contact = (np.asarray(log.contact, bool) if log.contact is not None
                         else np.zeros(n, bool))
        if trail:
            self._draw_trail()
        self.vis["tool"].set_object(mg.Sphere(0.012), shapes.material(0x222222))
        if true_force and log.wrench is not None:
            shapes.set_arrow(self.vis["forces/true"], colors.TRUE_FORCE, radius=0.011, opacity=0.45)
        self.title = f"forceobs view: {robot.name}"
        self._frame_camera()
        self.show_sample(self._default_sample())

    def _draw_trail(self) -> None:
        assert self._tool is not None
        n = len(self._tool)
        step = max(1, int(math.ceil(n / MAX_TRAIL_POINTS)))
        keep = np.arange(0, n, step)
        if keep[-1] != n - 1:
            keep = np.append(keep, n - 1)
        cols = shapes.state_colors(self._contact[keep], colors.CONTACT, colors.FREE)
        n_chunks = min(TRAIL_CHUNKS, len(keep) - 1)
        bounds = np.linspace(0, len(keep) - 1, n_chunks + 1).round().astype(int)
        self._chunks = []
        for c in range(len(bounds) - 1):
            a, b = bounds[c], bounds[c + 1]
            sel = slice(a, b + 1)
            node = self.vis[f"trail/c{c:03d}"]
            node["line"].set_object(shapes.polyline(self._tool[keep][sel], cols[sel]))
            node["dots"].set_object(shapes.colored_points(self._tool[keep][sel], cols[sel], 0.012))
            self._chunks.append(int(keep[a]))

    def _default_sample(self) -> int:
        c = np.flatnonzero(self._contact)
        return int(c[len(c) // 2]) if c.size else 0

    # ------------------------------------------------------------------ estimate
    def show_estimate(self, estimate: Any, *, t: np.ndarray | None = None,
                      residual: np.ndarray | None = None, residual_arrows: bool = False) -> None:
        """Add the estimated force (and optionally the residual per joint) to the run.

        Args:
            estimate: ``EST.npz`` path, a ``WrenchEstimate`` (``values``, ``reference``), an
                :class:`EstimateTrack`, an array (N, 3 | 6), or ``None`` with ``residual``.
            t: Sample times in s when they differ from the log's.
            residual: Momentum residual (N, nv) in N m (overrides the file's).
            residual_arrows: Draw the residual as arrows along the joint axes.
        """
        if self.log is None or self.robot is None or self._rot is None:
            raise ViewerError("show_log(log) must come before show_estimate")
        track = as_estimate(estimate, t, residual)
        self.estimate = track
        log_t = self.log.t
        self._est_force = None
        self._est_origin = self._tool
        rot = self._rot
        if track.frame and track.frame != self.frame:  # estimated at another frame: draw it there
            self._est_origin, rot = self.robot.dynamics.frame_placement_batch(self.log.q,
                                                                              track.frame)
        if track.force is not None:
            f = resample(track.force, track.t, log_t)
            ref = track.reference.lower()
            if ref == "local":
                f = np.einsum("nij,nj->ni", rot, f)
            elif ref not in ("world", "local_world_aligned"):
                raise ViewerError(f"estimate reference {track.reference!r}; use world, local or "
                                  "local_world_aligned")
            self._est_force = f
            shapes.set_arrow(self.vis["forces/estimate"], colors.ESTIMATE, radius=0.005)
        self._est_residual = None
        if residual_arrows and track.residual is not None:
            r = resample(track.residual, track.t, log_t)
            if r.shape[1] != self.robot.nv:
                raise ViewerError(f"residual has {r.shape[1]} columns, robot {self.robot.name!r} "
                                  f"has nv={self.robot.nv}")
            self._est_residual = r
            for j in range(self.robot.nv):
                shapes.set_arrow(self.vis[f"residual/j{j}"], colors.RESIDUAL, radius=0.005)
        self.show_sample(self._default_sample())

    # ------------------------------------------------------------------ scales, legend
    def _force_scale(self) -> tuple[float, float]:
        """(m per N, N per legend bar of 0.1 m) so the largest arrow is about ARROW_TARGET."""
        peaks = [1e-9]
        if self.log is not None and self.log.wrench is not None:
            peaks.append(float(np.linalg.norm(self.log.wrench[:, :3], axis=1).max()))
        if self._est_force is not None:
            peaks.append(float(np.percentile(np.linalg.norm(self._est_force, axis=1), 99.5)))
        peaks += [ov.force_peak() for ov in self.overlays]
        newton_per_dm = nice_step(max(peaks) * 0.1 / ARROW_TARGET)
        return 0.1 / newton_per_dm, newton_per_dm

    def _residual_scale(self) -> tuple[float, float]:
        assert self._est_residual is not None
        peak = float(np.abs(self._est_residual).max()) or 1e-9
        nm_per_dm = nice_step(peak * 0.1 / RESIDUAL_TARGET)
        return 0.1 / nm_per_dm, nm_per_dm

    def _legend(self, speed: float | None = None) -> None:
        rows: list[tuple[int | None, str]] = []
        if self._chunks:
            rows += [(colors.FREE, "tool trail, free air"),
                     (colors.CONTACT, "tool trail, in contact")]
        _, n_per = self._force_scale()
        if self.log is not None and self.log.wrench is not None:
            rows.append((colors.TRUE_FORCE, "true contact force (log)"))
        if self._est_force is not None:
            rows.append((colors.ESTIMATE, "estimated contact force"))
            err = self.force_error()
            if err is not None:
                rows.append((None, f"RMS force error in contact: {err:.3g} N"))
        if len(rows) > 2 or self._est_force is not None:
            rows.append((None, f"force arrows: 0.1 m = {n_per:g} N"))
        if self._est_residual is not None:
            _, nm = self._residual_scale()
            rows.append((colors.RESIDUAL, f"residual per joint axis: 0.1 m = {nm:g} N m"))
        rows += self._extra_rows
        if speed is not None:
            rows.append((None, "playback: real speed" if speed == 1 else f"playback: {speed:g}x"))
        title = self.title
        if self.frame:
            title += f" (frame {self.frame})"
        self.vis[LEGEND_PATH].set_property("html", legend_html(rows, title))

    def force_error(self) -> float | None:
        """RMS of ``|F_est - F_true|`` in N over the samples in contact (``None`` without both)."""
        if self._est_force is None or self.log is None or self.log.wrench is None:
            return None
        sel = self._contact if self._contact.any() else np.ones(len(self._contact), bool)
        diff = self._est_force[sel] - self.log.wrench[sel, :3]
        return float(np.sqrt(np.mean(np.sum(diff**2, axis=1))))

    def add_legend_row(self, text: str, color: int | None = None) -> None:
        """Add a line to the legend box (rig scenes use it for their states)."""
        self._extra_rows.append((color, text))
        self._legend()

    # ------------------------------------------------------------------ poses
    def _arrow_keys(self, k: int) -> dict[str, shapes.ArrowPose]:
        """Arrow poses at log sample ``k`` by scene path (relative to ROOT)."""
        assert self.log is not None and self._tool is not None
        m_per_n, _ = self._force_scale()
        origin = self._tool[k]
        out: dict[str, shapes.ArrowPose] = {}
        if self.log.wrench is not None:
            out["forces/true"] = shapes.arrow_pose(origin, self.log.wrench[k, :3] * m_per_n)
        if self._est_force is not None:
            out["forces/estimate"] = shapes.arrow_pose(self._est_origin[k],
                                                       self._est_force[k] * m_per_n)
        if self._est_residual is not None:
            out.update(self._residual_keys(k))
        for ov in self.overlays:
            out.update(ov.arrows(k, m_per_n))
        return out

    def _marker_keys(self, k: int) -> dict[str, np.ndarray | None]:
        """Overlay markers at log sample ``k``: scene path -> position (None: hidden)."""
        out: dict[str, np.ndarray | None] = {}
        for ov in self.overlays:
            out.update(ov.markers(k))
        return out

    def _residual_keys(self, k: int) -> dict[str, shapes.ArrowPose]:
        assert self.robot is not None and self.log is not None and self._est_residual is not None
        model = self.robot.model
        data = self._viz.data
        pin.computeJointJacobians(model, data, self.log.q[k])
        m_per, _ = self._residual_scale()
        out = {}
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nv != 1:
                continue
            col = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)[:, joint.idx_v]
            axis = col[3:] if np.linalg.norm(col[3:]) > 1e-9 else col[:3]
            r = self._est_residual[k, joint.idx_v]
            # start just outside the link (arrows along the axis would hide inside it)
            start = data.oMi[jid].translation + axis * np.sign(r) * RESIDUAL_OFFSET
            out[f"residual/j{joint.idx_v}"] = shapes.arrow_pose(start, axis * r * m_per)
        return out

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

    # ------------------------------------------------------------------ animation
    def animate(self, speed: float = 1.0, fps: float = 30.0, *, play: bool = True,
                repetitions: int = 1, max_frames: int = 1500) -> SceneAnimation:
        """Load the whole run as a Meshcat animation (play, pause, scrub, time scale in the page).

        Args:
            speed: Playback speed; 1 is real time, 0.25 four times slower.
            fps: Animation frames per second (fewer frames when ``max_frames`` would be exceeded).
            play: Start playing when the page loads.
            repetitions: How many times to play.
            max_frames: Cap on frames (keeps the HTML small).

        Returns:
            The keyframes that were sent.
        """
        if self.log is None or self._tool is None or self.robot is None:
            raise ViewerError("show_log(log) must come before animate")
        if not speed > 0 or not math.isfinite(speed):
            from ..errors import InvalidParameter

            raise InvalidParameter("speed", speed, "must be > 0 (1 = real time, 0.5 = half speed)")
        if not fps > 0 or not math.isfinite(fps):
            from ..errors import InvalidParameter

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

    # ------------------------------------------------------------------ output
    def static_html(self) -> str:
        """The scene (and its animation) as one self-contained HTML page."""
        return static_page(self.recorder.commands_base64(), self.title)

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` atomically; opens in a browser without any server."""
        path = Path(path)
        write_text_atomic(path, self.static_html())
        return path

    def _repr_html_(self) -> str:  # notebooks: live iframe, else the static page inline
        import html as _html

        if self.url:
            return f'<iframe src="{self.url}" style="width:100%;height:480px;border:0"></iframe>'
        doc = _html.escape(self.static_html(), quote=True)
        return f'<iframe srcdoc="{doc}" style="width:100%;height:480px;border:0"></iframe>'

    def close(self) -> None:
        """Disconnect, and stop the server this view started (if any)."""
        if self.recorder.link is not None:
            self.recorder.link.close()
            self.recorder.link = None
        if self.server is not None:
            self.server.close()
            self.server = None

    def __enter__(self) -> View:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def save_run_html(robot: Robot | str | None, log: JointLog, estimate: Any = None, *,
                  path: str | Path, speed: float = 1.0, residual_arrows: bool = False) -> Path:
    """Write the animated scene of one run as a self-contained HTML page (for reports).

    Args:
        robot: The robot (default: ``log.settings["robot"]``).
        log: The run.
        estimate: Optional estimate (see :meth:`View.show_estimate`).
        path: Output ``.html`` file (written atomically).
        speed: Playback speed (1 = real time).
        residual_arrows: Also draw the residual per joint axis.

    Returns:
        The path written.
    """
    view = View(robot)
    view.show_log(log)
    if estimate is not None:
        view.show_estimate(estimate, residual_arrows=residual_arrows)
    view.animate(speed=speed)
    return view.save_html(path)
