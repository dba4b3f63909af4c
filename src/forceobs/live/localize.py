"""The contact localizer beside the live loop, in a worker process fed the latest detected sample.

It runs at the rate it can sustain and never delays the observer and detector. Under
``--priority P`` it runs at ``SCHED_FIFO`` ``P - 1`` (``P = 1``: ordinary; as an ordinary process
it waited up to a second on a loaded machine). While a contact lasts it takes one core; the
loop pays a ``poll`` per batch and ~20 us per localized sample.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from dataclasses import dataclass

import numpy as np

from forceobs.errors import ForceobsError
from forceobs.model.robot import Robot


@dataclass
class Localized:
    """One answer of the localizer.

    Attributes:
        t: Stamp of the sample it localized, s.
        link: The link's name (``""``: none).
        point: Contact point, m, world (NaN: none).
        force: Force at the point, N, world axes.
        uncertainty: Spread of the particles about the point, m.
        ambiguous: The point cannot be told apart from others.
        compute: Its computing time, s.
        received: ``time.monotonic()`` at the sample's arrival.
        ready: ``time.monotonic()`` when the loop received the answer.
    """

    t: float
    link: str
    point: np.ndarray
    force: np.ndarray
    uncertainty: float
    ambiguous: bool
    compute: float
    received: float = 0.0
    ready: float = 0.0

    @property
    def lag(self) -> float:
        """From the sample's arrival to its answer's, s."""
        return self.ready - self.received


def _worker(conn, robot: Robot, noise: np.ndarray, gain, friction, nice: int,
            priority: int | None) -> None:
    """The worker's loop: (re)build nothing per sample; one ``step`` per message."""
    import os

    if hasattr(os, "sched_setscheduler"):
        try:                 # below the loop's real-time priority, or out of the real-time class
            if priority:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            else:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    if nice:
        try:
            os.nice(nice)
        except OSError:
            pass
    try:
        from forceobs.observers.contact.localize import ContactLocalizer

        loc = ContactLocalizer(robot, noise_std=noise, gain=gain, friction=friction)
        joints = np.asarray(loc.surface.joints)
        names = list(loc.surface.names)
    except Exception as e:                      # noqa: BLE001  (reported to the loop)
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        t, q, r, link, fresh, h, received = msg
        start = time.perf_counter()
        if fresh:                                # a new contact: forget the last one's particles
            loc.step(q, r, detected=False)
        cand = [i for i, j in enumerate(joints) if j >= link] if link > 0 else None
        est = loc.step(q, r, detected=True, candidates=cand or None, h=h)
        conn.send(("done", (t, names[est.link] if est.link >= 0 else "",
                            np.asarray(est.point_world, float), np.asarray(est.force, float),
                            float(est.uncertainty), bool(est.ambiguous),
                            time.perf_counter() - start, received)))


class LocalizerWorker:
    """The localizer (:class:`~forceobs.observers.contact.localize.ContactLocalizer`) in a process.

    :meth:`offer` a detected sample (sent when the worker is free, else kept, replacing an older
    one), :meth:`poll` its answers.

    Args:
        noise: The residual's noise standard deviation per joint, N m (the detector's).
        gain, friction: The observer's (the localizer's correlation time and model).
        nice: Niceness added in the worker.
        priority: ``SCHED_FIFO`` priority (below the loop's ``--priority``); None: ordinary.
        timeout: Seconds to wait for the worker's set-up (surface sampling, kernels).

    Raises:
        ForceobsError: The worker failed to start.
    """

    def __init__(self, robot: Robot, noise, gain=1000.0, friction="robot", nice: int = 0,
                 priority: int | None = None, timeout: float = 300.0) -> None:
        ctx = mp.get_context("spawn")            # no fork of a process holding DDS' threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_worker, name="forceobs-live-localizer", daemon=True,
                                 args=(child, robot, np.asarray(noise, float), gain, friction,
                                       int(nice), priority))
        self._proc.start()
        child.close()
        if not self._conn.poll(timeout):
            self.close()
            raise ForceobsError(f"the localizer's worker did not start within {timeout:g} s")
        kind, detail = self._conn.recv()
        if kind != "ready":
            self.close()
            raise ForceobsError(f"the localizer's worker failed: {detail}")
        self._busy = False
        self._pending: tuple | None = None
        self._fresh = True
        self._t_last: float | None = None
        self.offered = self.sent = self.done = 0
        self.compute = 0.0

    def offer(self, t: float, q: np.ndarray, r: np.ndarray, link: int, fresh: bool,
              period: float | None, received: float = 0.0) -> None:
        """A detected sample (``fresh``: the first of a contact); ``period``: the input's;
        ``received``: its arrival (``time.monotonic()``)."""
        self.offered += 1
        if fresh:
            self._fresh, self._t_last = True, None
        h = period if self._t_last is None else t - self._t_last
        msg = (t, q, r, int(link), self._fresh, h if h and h > 0 else period, received)
        if self._busy:
            self._pending = msg
            return
        self._send(msg)

    def _send(self, msg: tuple) -> None:
        self._conn.send(msg)
        self._busy, self._fresh, self._t_last = True, False, msg[0]
        self.sent += 1

    def poll(self) -> Localized | None:
        """The worker's answer when one came (the next pending sample then goes to it)."""
        if not self._busy or not self._conn.poll():
            return None
        kind, res = self._conn.recv()
        self._busy = False
        if self._pending is not None:
            msg, self._pending = self._pending, None
            self._send(msg)
        if kind != "done":
            raise ForceobsError(f"the localizer's worker failed: {res}")
        self.done += 1
        self.compute += res[-2]
        t, link, point, force, unc, amb, compute, received = res
        return Localized(t, link, point, force, unc, amb, compute, received, time.monotonic())

    def release(self) -> None:
        """The contact ended: a sample still pending is not localized."""
        self._pending = None
        self._fresh, self._t_last = True, None

    @property
    def mean_compute(self) -> float:
        """Mean computing time of an answer, s (NaN before the first)."""
        return self.compute / self.done if self.done else math.nan

    def close(self) -> None:
        """Stop the worker."""
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        self._conn.close()
