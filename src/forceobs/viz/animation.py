"""Meshcat animation clips built directly (one keyframe track per property and scene path).

Meshcat's viewer parses each clip with three.js: key times are in frames of the clip's ``fps``;
``position`` (vector3) and ``quaternion`` interpolate, ``visible`` (boolean) switches. Tracks
are sent as flat ``times``/``values`` arrays, which three.js reads without per-key objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin


@dataclass
class _Track:
    jstype: str
    times: list[float] = field(default_factory=list)
    values: list[float | bool] = field(default_factory=list)


class SceneAnimation:
    """Keyframes for many scene paths; ``lower()`` gives Meshcat's ``set_animation`` payload.

    Args:
        fps: Frames per second of the clip (playback at ``timeScale`` 1).
    """

    def __init__(self, fps: float) -> None:
        self.fps = float(fps)
        self.clips: dict[str, dict[str, _Track]] = {}

    def _track(self, path: str, prop: str, jstype: str) -> _Track:
        tracks = self.clips.setdefault(path, {})
        tr = tracks.get(prop)
        if tr is None:
            tr = tracks[prop] = _Track(jstype)
        return tr

    def set_value(self, path: str, frame: float, prop: str, jstype: str,
                  value: np.ndarray | list[float] | bool) -> None:
        """Key ``prop`` of the node at ``path`` at ``frame``."""
        tr = self._track(path, prop, jstype)
        tr.times.append(float(frame))
        if isinstance(value, (bool, np.bool_)):
            tr.values.append(bool(value))
        else:
            tr.values.extend(float(x) for x in np.asarray(value, float).ravel())

    def set_pose(self, path: str, frame: float, T: np.ndarray) -> None:
        """Key position and orientation of ``path`` from a 4x4 transform (scale is ignored)."""
        T = np.asarray(T, float)
        R = T[:3, :3]
        R = R / np.linalg.norm(R, axis=0)  # drop a per-axis scale
        quat = pin.Quaternion(R).normalized().coeffs()  # x, y, z, w: the three.js order
        self.set_value(path, frame, "position", "vector3", T[:3, 3])
        self.set_value(path, frame, "quaternion", "quaternion", quat)

    def set_scale(self, path: str, frame: float, scale: np.ndarray) -> None:
        """Key the per-axis scale of ``path``."""
        self.set_value(path, frame, "scale", "vector3", scale)

    def set_visible(self, path: str, frame: float, visible: bool) -> None:
        """Key visibility of ``path`` (switches, no blending)."""
        self.set_value(path, frame, "visible", "boolean", bool(visible))

    @property
    def n_tracks(self) -> int:
        """Number of keyframe tracks."""
        return sum(len(t) for t in self.clips.values())

    def lower(self) -> list[dict]:
        """The ``animations`` list of Meshcat's ``set_animation`` command."""
        out = []
        for path, tracks in self.clips.items():
            out.append({
                "path": path,
                "clip": {
                    "fps": self.fps,
                    "name": "default",
                    "tracks": [{"name": "." + prop, "type": tr.jstype, "times": tr.times,
                                "values": tr.values} for prop, tr in tracks.items()],
                },
            })
        return out


class SetSceneAnimation:
    """Meshcat command that loads a :class:`SceneAnimation` (play, pause and scrub in the page).

    Args:
        animation: The keyframes.
        play: Start playing when loaded.
        repetitions: How many times to play (loops).
    """

    def __init__(self, animation: SceneAnimation, play: bool = True, repetitions: int = 1) -> None:
        self.animation = animation
        self.play = play
        self.repetitions = repetitions

    def lower(self) -> dict:
        return {"type": "set_animation", "path": "", "animations": self.animation.lower(),
                "options": {"play": bool(self.play), "repetitions": int(self.repetitions)}}


def sample_times(t: np.ndarray, fps: float, speed: float,
                 max_frames: int) -> tuple[np.ndarray, float]:
    """Log sample index of every animation frame, and the fps actually used.

    Frame ``k`` plays at ``k / fps`` seconds and shows the sample nearest to
    ``t[0] + k * speed / fps`` (``speed < 1`` is slow motion). When the run would need more than
    ``max_frames`` frames, fps is lowered so it fits.
    """
    t = np.asarray(t, float)
    duration = (t[-1] - t[0]) / speed
    n = int(np.floor(duration * fps + 1e-9)) + 1
    if n > max_frames:
        fps = (max_frames - 1) / duration
        n = max_frames
    ts = t[0] + np.arange(n) * speed / fps
    idx = np.clip(np.searchsorted(t, ts), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - ts) < np.abs(t[idx] - ts), prev, idx)
    return idx, fps
