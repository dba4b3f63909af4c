"""Where the built-in tasks put the table (origin in m, yaw in rad, world frame) and the start
posture, for any robot: hand-picked for ``ulna7`` and ``panda`` (:data:`SETUPS`), otherwise
placed by :func:`robot_setup` (reach sampled, a grid of table positions tried for the best
conditioned Jacobian and joint-limit margin), cached per robot fingerprint and frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.model.joints import limited_coordinates
from forceobs.sim.contact import Table

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

@dataclass(frozen=True)
class BuiltinSetup:
    """Table placement and start posture used by the built-in tasks for one robot."""

    table_origin: tuple[float, float, float]
    table_yaw: float
    posture: tuple[float, ...]
    table_size: tuple[float, float] = (0.6, 0.6)
    half_span: float = 0.10
    height: float = 0.10


#: Hand-picked set-ups: tables well inside the workspace, away from singularities (other robots
#: get one placed automatically by :func:`robot_setup`).
SETUPS: dict[str, BuiltinSetup] = {
    "ulna7": BuiltinSetup((0.36, 0.0, 0.25), 0.0, (0.0, 0.5, 0.0, 1.6, 0.0, 1.04, 0.0)),
    "panda": BuiltinSetup((0.50, 0.0, 0.20), 0.0, (0.0, -0.2, 0.0, -2.2, 0.0, 2.0, 0.785)),
}

_CACHE: dict[tuple, BuiltinSetup] = {}


def _bounded_coordinates(robot: Robot) -> np.ndarray:
    """Mask over ``q`` of the coordinates of 1-DoF joints with finite limits."""
    return limited_coordinates(robot.model)


def _tool_down_postures(robot: Robot, fid: int, rng: np.random.Generator, base: np.ndarray,
                        n: int = 400, keep: int = 6) -> list[tuple[np.ndarray, pin.SE3]]:
    """Sampled postures (within the middle of the joint ranges) whose tool z-axis points within
    25 deg of straight down with the tool 5 cm or more above ``base``, best-conditioned first."""
    model = robot.model
    lo, hi = robot.lower_limits, robot.upper_limits
    found: list[tuple[float, np.ndarray, pin.SE3]] = []
    for _ in range(n):
        vals = {}
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            if j.nv != 1:
                continue
            if j.nq == 1 and np.isfinite(lo[j.idx_q]) and np.isfinite(hi[j.idx_q]) and \
                    hi[j.idx_q] - lo[j.idx_q] < 20:
                a, b = lo[j.idx_q], hi[j.idx_q]
                vals[model.names[jid]] = rng.uniform(a + 0.25 * (b - a), b - 0.25 * (b - a))
            else:
                vals[model.names[jid]] = rng.uniform(-np.pi, np.pi)
        q = robot.configuration(vals)
        M = robot.dynamics.frame_placement(q, fid)
        if M.rotation[2, 2] > -np.cos(np.radians(25)) or M.translation[2] < base[2] + 0.05:
            continue
        J = robot.dynamics.frame_jacobian(q, fid)
        found.append((float(np.linalg.svd(J, compute_uv=False)[-1]), q, M))
    found.sort(key=lambda x: -x[0])
    return [(q, M) for _, q, M in found[:keep]]


def mid_posture(robot: Robot) -> np.ndarray:
    """Mid-range of the finite joint limits of 1-DoF joints (neutral elsewhere: continuous
    joints keep their unit ``(cos, sin)`` pair)."""
    lo, hi = robot.lower_limits, robot.upper_limits
    q = robot.neutral()
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 20)
    for jid in range(1, robot.model.njoints):
        j = robot.model.joints[jid]
        if j.nq != 1:
            ok[j.idx_q:j.idx_q + j.nq] = False
    q[ok] = 0.5 * (lo[ok] + hi[ok])
    return q


def start_guess(robot: Robot) -> np.ndarray:
    """IK start for a table the user placed: the built-in set-up's posture, else mid-range."""
    fixed = SETUPS.get(robot.name)
    if fixed is not None and len(fixed.posture) == robot.nq:
        return np.array(fixed.posture, float)
    return mid_posture(robot)


def robot_setup(robot: Robot, frame: str | int | None = None) -> BuiltinSetup:
    """The built-in set-up of ``robot``, or one placed automatically (cached).

    Raises:
        InvalidParameter: No table position of the search grid is reachable; pass your own
            ``Table`` and ``posture``.
    """
    fixed = SETUPS.get(robot.name)
    if fixed is not None and len(fixed.posture) == robot.nq:
        return fixed
    fid = robot.frame_id(frame)
    # the kinematics and limits, not the name or path: a URDF edited in place is placed anew
    key = (robot.fingerprint(), fid, robot.nq)
    if key not in _CACHE:
        _CACHE[key] = _auto_setup(robot, fid)
    return _CACHE[key]


def _auto_setup(robot: Robot, fid: int) -> BuiltinSetup:  # noqa: C901
    from forceobs.model.kinematics import solve_ik

    model, data = robot.model, robot.model.createData()
    lo, hi = robot.lower_limits, robot.upper_limits
    lo_s = np.where(np.isfinite(lo), lo, -np.pi)
    hi_s = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(0)
    q_mid = mid_posture(robot)
    pin.framesForwardKinematics(model, data, q_mid)
    base = data.oMi[1].translation.copy()
    shoulder = data.oMi[min(2, model.njoints - 1)].translation.copy()
    tool_mid = data.oMf[fid].translation.copy()
    reach = 0.0
    if robot.nq == robot.nv:
        tips, _ = robot.dynamics.frame_placement_batch(rng.uniform(lo_s, hi_s, (300, robot.nq)),
                                                       fid)
        reach = float(np.linalg.norm(tips - base, axis=1).max())
    reach = max(reach, float(np.linalg.norm(tool_mid - base)), 1e-3)
    heading = tool_mid[:2] - base[:2]
    yaw = float(np.arctan2(heading[1], heading[0])) if np.linalg.norm(heading) > 1e-6 else 0.0
    R_yaw = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    s = min(0.10, 0.12 * reach)
    height = min(0.10, 0.15 * reach)
    down = np.diag([1.0, -1.0, -1.0]) if robot.nv >= 6 else None
    m = 6 if down is not None else 3
    corners = np.array([[-s, -s], [s, s], [s, -s], [-s, s]])
    bounded = _bounded_coordinates(robot)
    best: tuple[float, BuiltinSetup] | None = None

    def attempt(origin: np.ndarray, yaw_t: float, rot: np.ndarray | None,
                q0: np.ndarray) -> None:
        nonlocal best
        R_t = pin.rpy.rpyToMatrix(0.0, 0.0, yaw_t)
        table = Table(origin=origin, rotation=R_t, size=(max(4 * s, 0.1),) * 2)
        pts = [table.to_world(np.array([0.0, 0.0, height]))]
        for c in corners:
            pts += [table.to_world(np.array([c[0], c[1], height])),
                    table.to_world(np.array([c[0], c[1], 0.0]))]
        try:
            Q = solve_ik(robot, fid, np.array(pts), rot, q0, q0, max_iter=300)
        except ForceobsError:
            return
        # margin to the limits of 1-DoF joints (a continuous joint's cos/sin have none)
        margin = float(np.min(np.minimum(Q - lo, hi - Q)[:, bounded])) if bounded.any() \
            else 1.0
        if margin < 0.05:
            return
        J = robot.dynamics.frame_jacobian_batch(Q, fid)[:, :m]
        sigma = np.linalg.svd(J, compute_uv=False)[:, -1].min()
        score = float(sigma) * min(1.0, margin / 0.3)
        if best is None or score > best[0]:
            ox, oy, oz = (float(x) for x in origin)
            best = (score, BuiltinSetup((ox, oy, oz), yaw_t,
                                        tuple(float(x) for x in Q[0]), (4 * s, 4 * s), s,
                                        height))

    for psi in (0.0, 0.5 * np.pi, np.pi, -0.5 * np.pi):     # tool headings about the normal
        for d, dz in [(d, dz) for d in (0.45, 0.55, 0.35, 0.65) for dz in (-0.3, -0.1, -0.5)]:
            origin = shoulder + R_yaw @ np.array([d * reach, 0.0, 0.0])
            origin[2] = shoulder[2] + dz * reach
            rot = None if down is None else R_yaw @ pin.rpy.rpyToMatrix(0.0, 0.0, psi) @ down
            attempt(origin, yaw, rot, q_mid)
        if best is not None or down is None:
            break
    if best is None and down is not None:
        # arms that stand up straight at mid-range (kinova): start from sampled postures whose
        # tool already points down, the table just below the tool
        for q0, M in _tool_down_postures(robot, fid, rng, base):
            z = np.array([0.0, 0.0, -1.0])
            x = M.rotation[:, 0] - z * (M.rotation[:, 0] @ z)
            x /= np.linalg.norm(x)
            origin = M.translation - np.array([0.0, 0.0, height])
            yaw_t = float(np.arctan2(*(M.translation[1::-1] - base[1::-1])))
            attempt(origin, yaw_t, np.column_stack([x, np.cross(z, x), z]), q0)
            if best is not None:
                break
    if best is None:
        tip = data.oMf[fid].translation
        raise InvalidParameter(
            "table", f"automatic for {robot.name!r}",
            "no table position in front of the arm is reachable with the tool pointing down. "
            "Place the table yourself: --table FILE with {\"origin\": [x, y, z], \"size\": "
            "[lx, ly]} (m, world frame) a little below a pose the tool reaches, and --posture "
            "q1,...,qn (rad) of that pose as the IK start; at the mid-range posture the tool is "
            f"at [{tip[0]:.2f}, {tip[1]:.2f}, {tip[2]:.2f}] m. An arm that cannot hold the tool "
            "down along the path: add --trajectory FILE with {\"waypoints\": [[-0.05, -0.05], "
            "[0.05, 0.05]], \"height\": 0.05, \"orientation\": null} (position only). Python: "
            "simulate(robot, table=Table(origin=...), posture=q)")
    return best[1]


def start_posture(robot: Robot) -> np.ndarray:
    """IK start guess and null-space posture: the robot's set-up (built-in or automatic)."""
    return np.array(robot_setup(robot).posture, float)
