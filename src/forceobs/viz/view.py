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

from forceobs.errors import ForceobsWarning
from forceobs.io.files import write_text_atomic
from forceobs.io.log import JointLog
from forceobs.model.robot import Robot, load_robot
from forceobs.viz import colors, shapes
from forceobs.viz.errors import ViewerError
from forceobs.viz.estimate import EstimateInput, EstimateTrack, as_estimate, resample
from forceobs.viz.keyframes import ROOT, Keyframes
from forceobs.viz.overlays import Overlays
from forceobs.viz.page import static_page
from forceobs.viz.recorder import SceneRecorder, ZmqLink
from forceobs.viz.server import ViewerServer, start_server
from forceobs.viz.state import Overlay

ROBOT_NODE = "robot"
TRAIL_CHUNKS = 60
MAX_TRAIL_POINTS = 3000


def load_visuals(vis: meshcat.Visualizer, robot: Robot, node: str) -> Any:
    """Pinocchio's ``MeshcatVisualizer`` of ``robot`` with its URDF visuals under ``node``."""
    from pinocchio.visualize import MeshcatVisualizer

    from forceobs.model.sources import parse_urdf

    visual = robot.visual_model()
    # links whose declared visuals were not found (missing meshes), or every link when nothing
    # is drawn at all; a link the URDF gives no visual on purpose (a rig's virtual joints) stays
    declared = None if robot.urdf_path is None else {      # from_model: none declared
        str(el.get("name")) for el in parse_urdf(robot.urdf_path).iter("link")
        if el.find("visual") is not None}
    stand_ins, links = shapes.stand_in_visuals(robot.model, visual,
                                               None if visual.ngeoms == 0 else declared)
    for obj in stand_ins:
        visual.addGeometryObject(obj)
    if links:
        warnings.warn(f"{robot.name}: no visual geometry on {', '.join(links)} "
                      "(meshes missing or none in the URDF; --package-dir finds them): drawn as "
                      "grey capsules along the kinematic chain", ForceobsWarning, stacklevel=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        viz = MeshcatVisualizer(robot.model, None, visual)
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=node)
    return viz


class View(Overlays, Keyframes):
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
        try:
            self._start_scene(link, robot)
        except BaseException:               # Ctrl-C, kill, an error: no server left running
            if self.server is not None:
                self.server.close()
            raise

    def _start_scene(self, link: ZmqLink | None, robot: Robot | str | None) -> None:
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
        self.overlays: list[Overlay] = []   # e.g. viz.contact.ContactOverlay: arrows, markers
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

    def set_robot(self, robot: Robot | str | Path) -> Robot:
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
    def show_estimate(self, estimate: EstimateInput, *, t: np.ndarray | None = None,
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


def save_run_html(robot: Robot | str | None, log: JointLog, estimate: EstimateInput = None, *,
                  path: str | Path, speed: float = 1.0, residual_arrows: bool = False) -> Path:
    """Write one run's animated scene as a self-contained HTML page (atomically); the path.

    ``robot`` defaults to ``log.settings["robot"]``; ``estimate`` as :meth:`View.show_estimate`;
    ``speed`` 1 is real time.
    """
    view = View(robot)
    view.show_log(log)
    if estimate is not None:
        view.show_estimate(estimate, residual_arrows=residual_arrows)
    view.animate(speed=speed)
    return view.save_html(path)
