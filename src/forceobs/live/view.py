"""The live stream in the Meshcat view: the arm at the latest sample and the force at the frame
as an arrow, redrawn at most ``rate`` times a second by a thread of its own (the loop only
stores the latest sample: the view never delays the estimate)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pinocchio as pin

from forceobs.live.stream import Output


class ViewSink:
    """Draws the latest estimate in ``view`` (a :class:`forceobs.viz.View` holding the robot).

    Args:
        view: The view (its robot is the estimator's).
        frame: The wrench's frame.
        reference: The wrench's reference (``world``/``local_world_aligned``: world axes;
            ``local``: the frame's axes, turned to world for the arrow).
        rate: Redraws per second at most.
        m_per_n: Arrow length per newton, m/N.
    """

    def __init__(self, view, frame: str, reference: str, rate: float = 30.0,
                 m_per_n: float = 0.005) -> None:
        from forceobs.viz import shapes

        self.view, self.rate, self.m_per_n = view, float(rate), float(m_per_n)
        robot = view.robot
        self._model = robot.model
        self._data = robot.model.createData()        # this thread's own: no shared state
        self._fid = robot.frame_id(frame)
        self._local = reference == "local"
        self._arrow = view.vis["forceobs_live"]["force"]
        self._shapes = shapes
        shapes.set_arrow(self._arrow, 0xD62728)
        self._latest: tuple[np.ndarray | None, np.ndarray] | None = None
        self._stop = threading.Event()
        self.drawn = 0
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._thread = threading.Thread(target=self._loop, name="forceobs-live-view",
                                        daemon=True)
        self._thread.start()

    def write(self, out: Output) -> None:
        """Keep the latest sample (a reference swap; drawing happens in the thread)."""
        self._latest = (out.q, out.wrench)

    def event(self, ev) -> None:
        pass

    def status(self, st) -> None:
        pass

    def arrow(self, q: np.ndarray, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The arrow's origin (the frame's, m, world) and vector (m, world) at ``q``."""
        pin.framesForwardKinematics(self._model, self._data, q)
        M = self._data.oMf[self._fid]
        f = np.nan_to_num(np.asarray(wrench[:3], float))
        if self._local:
            f = M.rotation @ f
        return M.translation.copy(), self.m_per_n * f

    def _loop(self) -> None:
        from forceobs.live.run import ordinary

        ordinary()                     # this thread: below the loop's --priority
        period = 1.0 / self.rate
        while not self._stop.is_set():
            latest, self._latest = self._latest, None
            if latest is not None:
                q, w = latest
                if q is None:
                    continue
                origin, vector = self.arrow(q, w)
                self.view.display(q)
                self._shapes.set_arrow_pose(self._arrow, origin, vector)
                self.last = (q, origin, vector)
                self.drawn += 1
            self._stop.wait(period)

    def wait_drawn(self, timeout: float = 5.0) -> None:
        """Wait until the latest sample is drawn (for tests and scripts)."""
        end = time.monotonic() + timeout
        while self._latest is not None and time.monotonic() < end:
            time.sleep(0.01)

    def close(self) -> None:
        """Stop the thread (the last sample drawn) and close the view (its server, if any)."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.view.close()

