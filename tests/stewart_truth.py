"""An independent Stewart platform for the estimator's tests and benchmark: its own geometry,
leg impedance and potentiometers, written here with numpy (no forceobs.sensors.stewart code).

Geometry: a 6-6 platform unlike ``stewart6`` (other radii, pair spacing and plate twist; the
joint centres lie off the base and plate planes, alternately above and below). Legs: each
position-controlled leg yields like the paper's impedance ``f = K (1 + T1 s) / s e`` (003,
eq. (17), K = 6.0e4 N/m, T1 = 0.13 s), i.e. ``e = (f - lowpass_T1(f)) / (K T1)``, advanced exactly
for a force linear between samples. Sensors: the paper's potentiometers, white noise (6.1 um rms)
then quantisation (12.2 um steps).
"""

from __future__ import annotations

import numpy as np

K, T1 = 6.0e4, 0.13          # N/m, s: the paper's leg impedance (eq. (17))
STEP, NOISE = 12.2e-6, 6.1e-6  # m: potentiometer quantisation and rms noise
STROKE = 0.035               # m
HEIGHT = 0.125               # m, plate origin above the base origin at home
SHELL_Z = -0.02              # m, shell centre in plate coordinates
RADIUS = 0.15                # m, shell radius


def _ring(radius: float, centre_deg: float, half_deg: float, dz: float) -> np.ndarray:
    pts = []
    for k in range(3):
        for s in (-1, 1):
            a = np.radians(centre_deg + 120 * k + s * half_deg)
            pts.append([radius * np.cos(a), radius * np.sin(a), s * dz])
    return np.array(pts)


BASE = _ring(0.185, 10.0, 11.0, 0.004)                   # base frame
PLATE = _ring(0.095, 17.0, 48.0, -0.005)                  # plate frame, twisted 7 deg


def rotation(h: np.ndarray) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rx(psi)`` of ``h = [x, y, z, phi, theta, psi]``."""
    cz, sz, cy, sy, cx, sx = (np.cos(h[3]), np.sin(h[3]), np.cos(h[4]), np.sin(h[4]),
                              np.cos(h[5]), np.sin(h[5]))
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
            @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
            @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))


def plate_points(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World plate attachment points (6, 3) and the plate origin (3,) at pose ``h``."""
    origin = np.array([0.0, 0.0, HEIGHT]) + h[:3]
    return origin + PLATE @ rotation(h).T, origin


def lengths(h: np.ndarray) -> np.ndarray:
    """Joint-to-joint leg lengths (6,), m."""
    p, _ = plate_points(h)
    return np.linalg.norm(p - BASE, axis=1)


def displacements(h: np.ndarray) -> np.ndarray:
    """Piston displacements (6,): home at mid-stroke."""
    return lengths(h) - lengths(np.zeros(6)) + STROKE / 2


def pose(l: np.ndarray, h0: np.ndarray) -> np.ndarray:
    """Pose from displacements by Newton on finite-difference Jacobians."""
    h = np.array(h0, float)
    for _ in range(20):
        r = displacements(h) - l
        if np.max(np.abs(r)) < 1e-13:
            break
        J = np.column_stack([(displacements(h + 1e-7 * e) - displacements(h - 1e-7 * e)) / 2e-7
                             for e in np.eye(6)])
        h = h - np.linalg.solve(J, r)
    return h


def leg_forces(h: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """Leg loads (6,) (N, positive pulling out) holding ``wrench`` (world axes, moment about the
    shell centre) on the plate: ``w = G f`` with columns ``[u_i; (p_i - c) x u_i]``."""
    p, origin = plate_points(h)
    c = origin + rotation(h) @ np.array([0.0, 0.0, SHELL_Z])
    u = (p - BASE) / np.linalg.norm(p - BASE, axis=1)[:, None]
    G = np.vstack([u.T, np.cross(p - c, u).T])
    return np.linalg.solve(G, wrench)


def urdf() -> str:
    """The platform as a URDF: the chain x, y, z, rot z, rot y, rot x and the 13 frames."""
    def fixed(name: str, parent: str, xyz) -> str:
        x = " ".join(f"{v:.9f}" for v in xyz)
        return (f'<link name="{name}"/><joint name="{name}_joint" type="fixed">'
                f'<parent link="{parent}"/><child link="{name}"/><origin xyz="{x}"/></joint>')

    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" '
                'ixz="0" iyz="0"/></inertial>')
    out = ['<?xml version="1.0"?>', '<robot name="truth_stewart">', '<link name="base"/>']
    chain = [("x", "prismatic", "1 0 0"), ("y", "prismatic", "0 1 0"), ("z", "prismatic", "0 0 1"),
             ("phi", "revolute", "0 0 1"), ("theta", "revolute", "0 1 0"),
             ("psi", "revolute", "1 0 0")]
    parent = "base"
    for i, (name, kind, axis) in enumerate(chain):
        child = "platform" if i == 5 else f"l_{name}"
        z = HEIGHT if i == 0 else 0.0
        out.append(f'<link name="{child}">{inertial}</link>')
        out.append(f'<joint name="j_{name}" type="{kind}"><parent link="{parent}"/>'
                   f'<child link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/>'
                   f'<limit lower="-0.5" upper="0.5" effort="1000" velocity="1"/></joint>')
        parent = child
    for n, b, p in zip("abcdef", BASE, PLATE, strict=True):
        out.append(fixed(f"base_{n}", "base", b))
        out.append(fixed(f"plate_{n}", "platform", p))
    out.append(fixed("shell", "platform", (0.0, 0.0, SHELL_Z)))
    out.append("</robot>")
    return "\n".join(out)


def push_run(t: np.ndarray, force: np.ndarray, alpha: float, beta: float,
             rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
    """Measured displacements (N, 6) and the constant reference (6,) under ``force`` (N, 3), world
    axes, applied at the shell point (alpha, beta) (rad; x = r cos b cos a, ...). ``rng`` None:
    noise-free and unquantised sensors."""
    dt = t[1] - t[0]
    a = np.exp(-dt / T1)
    l0 = displacements(np.zeros(6))
    point = RADIUS * np.array([np.cos(beta) * np.cos(alpha), np.cos(beta) * np.sin(alpha),
                               np.sin(beta)])
    low = np.zeros(6)
    f_prev = np.zeros(6)
    h = np.zeros(6)
    out = np.empty((len(t), 6))
    for k in range(len(t)):
        R = rotation(h)
        w = np.concatenate([force[k], np.cross(R @ point, force[k])])
        f = leg_forces(h, w)                       # at the pose of the last sample
        if k:                                      # first-order lag, force linear in between
            low = a * low + (1 - a) * f_prev + (f - f_prev) * (1 - T1 * (1 - a) / dt)
        f_prev = f
        e = (f - low) / (K * T1)                   # leg yields: position error, m
        h = pose(l0 + e, h)
        out[k] = l0 + e
    if rng is not None:
        out = np.round((out + rng.normal(0.0, NOISE, out.shape)) / STEP) * STEP
    return out, l0


def shell_angle_deg(a1: np.ndarray, b1: np.ndarray, a2: float, b2: float) -> np.ndarray:
    """Great-circle angle in deg between shell points (a1, b1) and (a2, b2), rad."""
    c = (np.sin(b1) * np.sin(b2) + np.cos(b1) * np.cos(b2) * np.cos(a1 - a2))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
