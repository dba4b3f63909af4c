"""``replay:LOG``: a log forceobs reads, played at its own clock (or faster) as a live source."""

from __future__ import annotations

import time

from forceobs.errors import InvalidParameter
from forceobs.io.log import JointLog
from forceobs.live.stream import Sample


class ReplaySource:
    """Samples of ``log`` released when their time comes: sample ``k`` at ``(t_k - t_0) /
    speed`` s after the first :meth:`take`; ``speed=0`` releases them as fast as they are taken.

    Args:
        log: The joint log, in the robot's joint order.
        speed: Clock factor (1 = the log's own clock; 0 = no pacing).
        batch: Most samples one :meth:`take` returns.
    """

    def __init__(self, log: JointLog, speed: float = 1.0, batch: int = 256) -> None:
        if not (speed >= 0 and speed < float("inf")):
            raise InvalidParameter("--speed", speed, "give a factor >= 0 (0 = no pacing)")
        self.log, self.speed, self.batch = log, float(speed), int(batch)
        self._k = 0
        self._start: float | None = None
        self.done = len(log) == 0

    def take(self, timeout: float) -> list[Sample]:
        """The samples due now (waits up to ``timeout`` s for the next one); [] at the end."""
        log = self.log
        now = time.monotonic()
        if self._start is None:
            self._start = now
        if self._k >= len(log):
            self.done = True
            return []
        if self.speed > 0:
            due = self._start + (log.t[self._k] - log.t[0]) / self.speed
            if due > now:
                time.sleep(min(timeout, due - now))
                now = time.monotonic()
        out: list[Sample] = []
        while self._k < len(log) and len(out) < self.batch:
            k = self._k
            if self.speed > 0 and self._start + (log.t[k] - log.t[0]) / self.speed > now:
                break
            out.append(Sample(float(log.t[k]), log.q[k], log.v[k], log.tau[k], now))
            self._k += 1
        self.done = self._k >= len(log)
        return out

    def close(self) -> None:
        """Nothing to release."""
