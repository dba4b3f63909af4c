"""Scenes of the other rigs on generic primitives (SI units, world axes) in a :class:`~.View`.

The cylindrical pair (paper 000, points coloured by state), the Stewart platform (paper 003:
legs between ``base_*`` and ``plate_*`` frames, shell, contact and force) and the flange tool
(paper 002); each loads its URDF from ``robots/`` when there.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from forceobs.model.robot import Robot, load_robot
from forceobs.model.sources import shipped_robots_dir
from forceobs.viz import colors, shapes
from forceobs.viz.view import ROOT, View, load_visuals


def rig_urdf(rel: str) -> Path | None:
    """A shipped rig URDF (``"stewart6/stewart6.urdf"``) if it exists."""
    p = shipped_robots_dir() / rel
    return p if p.is_file() else None


def add_urdf(view: View, robot: Robot | str | Path, q: np.ndarray | None = None, *,
             node: str = "rig", placement: np.ndarray | None = None) -> Robot:
    """Add a second model's visuals under ``/meshcat/<node>`` at ``q`` (default neutral).

    Args:
        placement: 4x4 world placement of the model's base (default identity).
    """
    if not isinstance(robot, Robot):
        robot = load_robot(str(robot))
    viz = load_visuals(view.vis, robot, node)
    viz.display(robot.neutral() if q is None else np.asarray(q, float))
    if placement is not None:
        view.vis[node].set_transform(np.asarray(placement, float))
    return robot


def add_points(view: View, name: str, points: np.ndarray, color: int,
               radius: float = 0.006) -> None:
    """Spheres at ``points (M, 3)`` m."""
    for i, p in enumerate(np.asarray(points, float).reshape(-1, 3)):
        shapes.set_sphere(view.vis[f"{name}/p{i}"], p, radius, color)


def add_arrow(view: View, name: str, origin: np.ndarray, vector: np.ndarray, color: int,
              radius: float = 0.004) -> None:
    """A static arrow from ``origin`` along ``vector`` (both m, world)."""
    shapes.set_arrow(view.vis[name], color, radius=radius)
    shapes.set_arrow_pose(view.vis[name], np.asarray(origin, float), np.asarray(vector, float))


def _frame_positions(robot: Robot, q: np.ndarray, names: Sequence[str | int | None]) -> np.ndarray:
    """World positions (k, 3) m of frames by name (``None``: the tool frame)."""
    return np.array([robot.dynamics.frame_placement(q, n).translation for n in names])


def _scale(force: np.ndarray, length: float) -> tuple[float, float]:
    from forceobs.viz.overlays import nice_step

    per_dm = nice_step(max(float(np.linalg.norm(force)), 1e-9) * 0.1 / length)
    return 0.1 / per_dm, per_dm


def show_stewart(view: View, q: np.ndarray | None = None, *,
                 contact_point: np.ndarray | None = None,
                 force: np.ndarray | None = None, shell_radius: float | None = None,
                 arrow_length: float = 0.12) -> Robot:
    """Stewart platform: plates, six legs, shell, estimated contact point and force.

    Args:
        q: Hand coordinates ``[x, y, z, phi, theta, psi]`` (m, rad) of ``stewart6``.
        contact_point: Estimated contact point on the shell (m, world).
        force: Estimated contact force in N (world axes), drawn at the contact point.
        shell_radius: Radius in m of the spherical shell centred on the ``shell`` frame (the
            compliance centre, eq. (15) of 003); default: the contact point's distance to it.
        arrow_length: Length in m of the force arrow (the legend gives the scale).
    """
    urdf = rig_urdf("stewart6/stewart6.urdf")
    robot = view.set_robot(urdf if urdf is not None else "stewart6")
    q = robot.neutral() if q is None else np.asarray(q, float)
    view.display(q)
    legs = "abcdef"
    base = _frame_positions(robot, q, [f"base_{c}" for c in legs])
    top = _frame_positions(robot, q, [f"plate_{c}" for c in legs])
    for i, (a, b) in enumerate(zip(base, top, strict=True)):
        shapes.set_cylinder_between(view.vis[f"rig/legs/l{i}"], a, b, 0.008, colors.PART)
    add_points(view, "rig/joints", np.vstack([base, top]), 0x333333, 0.01)
    view.title = "forceobs view: Stewart platform"
    pts = [base, top]
    centre = _frame_positions(robot, q, ["shell"])[0] if "shell" in robot.frame_names else None
    if shell_radius is None and contact_point is not None and centre is not None:
        shell_radius = float(np.linalg.norm(np.asarray(contact_point, float) - centre))
    if shell_radius and centre is not None:
        shapes.set_sphere(view.vis["rig/shell"], centre, shell_radius, 0x7FB2F0, opacity=0.25)
        view.add_legend_row(f"shell around the compliance centre, r = {shell_radius * 1e3:.0f} mm",
                            0x7FB2F0)
        pts.append(centre + shell_radius * np.vstack([np.eye(3), -np.eye(3)]))
    if contact_point is not None:
        add_points(view, "rig/contact", contact_point, colors.CONTACT, 0.008)
        view.add_legend_row("estimated contact point", colors.CONTACT)
        pts.append(np.asarray(contact_point, float).reshape(1, 3))
    if force is not None and contact_point is not None:
        m_per, per_dm = _scale(force, arrow_length)
        add_arrow(view, "rig/force", contact_point, np.asarray(force, float) * m_per,
                  colors.ESTIMATE)
        view.add_legend_row(f"estimated force: 0.1 m = {per_dm:g} N", colors.ESTIMATE)
        pts.append((np.asarray(contact_point, float) + np.asarray(force, float) * m_per)[None])
    view.frame_points(np.vstack(pts + [np.zeros((1, 3)), top + [0, 0, 0.15]]), margin=1.0)
    return robot


def show_pair(view: View, q: np.ndarray | None = None, *, tool_placement: np.ndarray | None = None,
              contact_points: np.ndarray | None = None, state: str = "unknown",
              force: np.ndarray | None = None, arrow_length: float = 0.1) -> Robot:
    """Cylindrical pair: stage with the inner link, the outer-link tool, contacts by state.

    Args:
        q: Stage joints ``[x, y, z]`` (m) of ``pair_stage``.
        tool_placement: 4x4 world placement of the outer-link tool (default: above the inner
            link's top).
        contact_points: Contact points (M, 3) m, coloured by ``state``.
        state: Contact state of the hybrid classifier (a key of :data:`colors.STATES`).
        force: Measured or estimated force in N at the first contact point.
    """
    stage = rig_urdf("cylindrical_pair/pair_stage.urdf")
    tool = rig_urdf("cylindrical_pair/pair_tool.urdf")
    robot = view.set_robot(stage if stage is not None else "pair_stage")
    q = robot.neutral() if q is None else np.asarray(q, float)
    view.display(q)
    top = _frame_positions(robot, q, [robot.tool_frame])[0]
    if tool is not None:
        T = tool_placement if tool_placement is not None else shapes.homogeneous(None, top)
        add_urdf(view, tool, node="rig/tool", placement=T)
    color = colors.STATES.get(state, colors.STATES["unknown"])
    pts = [top[None], np.zeros((1, 3))]
    if contact_points is not None:
        cp = np.asarray(contact_points, float).reshape(-1, 3)
        add_points(view, "rig/contacts", cp, color, 0.004)
        pts.append(cp)
    view.title = "forceobs view: cylindrical pair"
    view.add_legend_row(f"contact state: {state}", color)
    if force is not None and contact_points is not None:
        m_per, per_dm = _scale(force, arrow_length)
        origin = np.asarray(contact_points, float).reshape(-1, 3)[0]
        add_arrow(view, "rig/force", origin, np.asarray(force, float) * m_per, colors.TRUE_FORCE)
        view.add_legend_row(f"force: 0.1 m = {per_dm:g} N", colors.TRUE_FORCE)
    view.frame_points(np.vstack(pts), margin=1.2)
    return robot


def show_flange_tool(view: View, q: np.ndarray | None = None, *, urdf: str | Path | None = None,
                     contact_point: np.ndarray | None = None, force: np.ndarray | None = None,
                     arrow_length: float = 0.1) -> Robot:
    """Compliant flange tool (on ulna7 when ``ulna7_flange.urdf`` is used), contact and force.

    Args:
        q: Joint vector of the model (default neutral).
        urdf: The model (default ``robots/flange_tool/flange_tool.urdf``).
        contact_point: Detected contact point (m, world; default the ``tcp`` frame).
        force: Contact force in N (world axes) at the contact point.
    """
    path = urdf or rig_urdf("flange_tool/flange_tool.urdf") or "flange_tool"
    robot = view.set_robot(str(path))
    q = robot.neutral() if q is None else np.asarray(q, float)
    view.display(q)
    tcp = _frame_positions(robot, q, [robot.tool_frame])[0]
    cp = tcp if contact_point is None else np.asarray(contact_point, float)
    add_points(view, "rig/contact", cp, colors.CONTACT, 0.006)
    view.title = "forceobs view: flange tool"
    view.add_legend_row("contact point", colors.CONTACT)
    pts = [cp[None], np.zeros((1, 3))]
    if force is not None:
        m_per, per_dm = _scale(force, arrow_length)
        add_arrow(view, "rig/force", cp, np.asarray(force, float) * m_per, colors.ESTIMATE)
        view.add_legend_row(f"force: 0.1 m = {per_dm:g} N", colors.ESTIMATE)
        pts.append((cp + np.asarray(force, float) * m_per)[None])
    view.frame_points(np.vstack(pts), margin=1.3)
    return robot


__all__ = ["ROOT", "add_arrow", "add_points", "add_urdf", "rig_urdf", "show_flange_tool",
           "show_pair", "show_stewart"]
