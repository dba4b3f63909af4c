"""The view's overlays: arrow and legend scales, the legend box, arrow poses per sample.

A mixin of :class:`forceobs.viz.view.View` (the scene state lives there).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from forceobs.viz import colors, shapes
from forceobs.viz.page import LEGEND_PATH, legend_html
from forceobs.viz.state import ViewState

ARROW_TARGET = 0.25  # m: length of the largest force arrow
RESIDUAL_TARGET = 0.15  # m: length of the largest residual arrow
RESIDUAL_OFFSET = 0.08  # m: residual arrows start this far along the joint axis


def nice_step(x: float) -> float:
    """The 1-2-5 number closest above ``x`` (legend units)."""
    if x <= 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**e >= x * 0.999:
            return m * 10**e
    return 10.0 ** (e + 1)



class Overlays(ViewState):
    """Scales, legend and arrow poses of a :class:`~forceobs.viz.view.View`."""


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

    def _arrow_keys(self, k: int) -> dict[str, shapes.ArrowPose]:
        """Arrow poses at log sample ``k`` by scene path (relative to ROOT)."""
        assert self.log is not None and self._tool is not None
        m_per_n, _ = self._force_scale()
        origin = self._tool[k]
        out: dict[str, shapes.ArrowPose] = {}
        if self.log.wrench is not None:
            out["forces/true"] = shapes.arrow_pose(origin, self.log.wrench[k, :3] * m_per_n)
        if self._est_force is not None and self._est_origin is not None:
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

