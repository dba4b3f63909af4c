"""The live loop: one process, samples taken from a source without blocking on it, the estimate
of each sent to the sinks, a status once a second, a clean stop on Ctrl-C and SIGTERM."""

from __future__ import annotations

import gc
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from forceobs.live.stream import Event, LiveEstimator, Output


class Sink(Protocol):
    def write(self, out: Output) -> None: ...
    def event(self, ev: Event) -> None: ...
    def status(self, status: Status) -> None: ...


@dataclass
class Status:
    """The diagnostic status: level 0 OK / 1 WARN, a one-line message and key-value pairs."""

    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


def status_of(est: LiveEstimator, rate: float, delays: Sequence[float], model: str,
              gain: Any) -> Status:
    """The status of ``est``'s stream: rate in Hz over the last second, the counters, the
    processing delay (median, max, ms), the gain and the model."""
    c = est.counters
    lost = c.dropped + c.late + c.repeated + c.rejected + c.missing
    level = 1 if lost or c.gaps else 0
    msg = "ok" if not level else (f"{c.dropped} dropped, {c.missing} missing, {c.late} late, "
                                  f"{c.repeated} repeated, {c.rejected} rejected samples, "
                                  f"{c.gaps} gaps")
    d = np.asarray(delays) * 1e3
    values = {"rate_hz": f"{rate:.6g}", **{k: str(v) for k, v in c.as_dict().items()},
              "delay_median_ms": f"{np.median(d):.4g}" if d.size else "nan",
              "delay_max_ms": f"{d.max():.4g}" if d.size else "nan",
              "gain": str(gain), "model": model, "frame": est.frame}
    return Status(level, msg, values)


def realtime(priority: int) -> None:
    """Run this process under ``SCHED_FIFO`` at ``priority`` (1..99), Linux's real-time policy
    as ros2_control's loops use it: a runnable sample is served before any ordinary process,
    whatever the machine's load. Threads started afterwards (Cyclone DDS' receive threads, the
    view's) inherit it, so call it before the DDS participant is made.

    Raises:
        InvalidParameter: ``priority`` outside 1..99, or not permitted (needs root,
            ``CAP_SYS_NICE`` or an ``rtprio`` limit, ``ulimit -r``).
    """
    import os

    from forceobs.errors import InvalidParameter

    if not hasattr(os, "sched_setscheduler"):
        raise InvalidParameter("--priority", priority, "needs Linux (SCHED_FIFO)")
    if not 1 <= int(priority) <= 99:
        raise InvalidParameter("--priority", priority, "give a real-time priority 1..99")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except PermissionError:
        raise InvalidParameter("--priority", priority, "not permitted: run as root, grant "
                               "CAP_SYS_NICE or raise the rtprio limit (ulimit -r, "
                               "/etc/security/limits.conf)") from None


def ordinary(pid: int = 0) -> None:
    """Put process ``pid`` (0: the calling thread) back under the ordinary policy: the helpers
    of the loop (the view's thread and its server) must not compete with it at its real-time
    priority. Does nothing where it cannot."""
    import os

    if not hasattr(os, "sched_setscheduler"):
        return
    tids = [pid]
    if pid:                            # every thread of it (Linux: the policy is per thread)
        try:
            tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
        except OSError:
            pass
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


class Stop:
    """Set by SIGINT/SIGTERM (installed by :meth:`install`, restored by :meth:`restore`)."""

    def __init__(self) -> None:
        self.flag = False
        self._old: dict[int, Any] = {}

    def __call__(self, signum, frame) -> None:
        self.flag = True

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def run_live(est: LiveEstimator, source, sinks: Sequence[Sink], *, model: str, gain: Any,
             duration: float | None = None, idle: float | None = None,
             stop: Stop | None = None, localizer=None) -> Status:
    """Feed ``source`` through ``est`` into ``sinks`` until the source ends, ``duration`` s
    pass, no sample comes for ``idle`` s (after the first), or ``stop`` is set. With a
    ``localizer`` (:class:`~forceobs.live.localize.LocalizerWorker`) the detected samples are
    offered to it and its answers sent as ``localized`` events, the latest in each output's
    ``point``. Returns the final status."""
    stop = stop if stop is not None else Stop()
    gc.collect()
    gc.freeze()                      # no collection pass over the start-up objects mid-stream
    start = time.monotonic()
    last_status, last_sample = start, None
    n_at_status = 0
    delays: list[float] = []
    rate = 0.0
    point, point_t = np.full(3, np.nan), float("nan")
    loc_lag: list[float] = []
    n_loc, contact_t, in_contact = 0, float("inf"), False
    try:
        while not stop.flag and not source.done:
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if idle is not None and last_sample is not None and now - last_sample > idle:
                break
            batch = source.take(0.05)
            if localizer is not None:
                got = localizer.poll()
                if got is not None and in_contact and got.t >= contact_t:
                    point, point_t = got.point, got.t
                    n_loc += 1
                    loc_lag.append(got.lag)
                    lev = Event("localized", got.t, got.link, got.force, got.point,
                                1.0, got.ambiguous)
                    for k in sinks:
                        k.event(lev)
            for s in batch:
                out, ev = est.process(s)
                if out is None:
                    continue
                if localizer is not None:
                    if out.detected:
                        if not in_contact:
                            contact_t, in_contact = out.t, True
                            point, point_t = np.full(3, np.nan), float("nan")
                        localizer.offer(out.t, out.q, out.residual, out.link,
                                        contact_t == out.t, est.period, s.received)
                        out.point, out.point_t = point, point_t
                    elif in_contact:
                        localizer.release()
                        in_contact = False
                        point, point_t = np.full(3, np.nan), float("nan")
                for k in sinks:
                    k.write(out)
                if ev is not None:
                    for k in sinks:
                        k.event(ev)
                delays.append(time.monotonic() - s.received)
            if batch:
                last_sample = time.monotonic()
            now = time.monotonic()
            if now - last_status >= 1.0:
                rate = (est.counters.accepted - n_at_status) / (now - last_status)
                st = status_of(est, rate, delays[-10000:], model, gain)
                if localizer is not None:
                    _localizer_status(st, localizer, n_loc, loc_lag, now - last_status)
                    n_loc, loc_lag = 0, []
                for k in sinks:
                    k.status(st)
                last_status, n_at_status = now, est.counters.accepted
                delays = delays[-10000:]
    finally:
        gc.unfreeze()
    elapsed = time.monotonic() - start
    rate = est.counters.accepted / elapsed if elapsed > 0 else 0.0
    st = status_of(est, rate, delays, model, gain)
    if localizer is not None:
        _localizer_status(st, localizer, localizer.done, [], elapsed)
    for k in sinks:
        k.status(st)
    return st


def _localizer_status(st: Status, localizer, n: int, lag: Sequence[float], over: float) -> None:
    """The localizer's rate (answers a second over ``over`` s), its answers' lag behind the
    sample (the answer's arrival minus the sample's, median ms), its mean computing
    time, the detected samples offered to it and those it answered."""
    st.values["localizer_hz"] = f"{n / over:.4g}" if over > 0 else "nan"
    st.values["localizer_lag_ms"] = f"{1e3 * float(np.median(lag)):.4g}" if len(lag) else "nan"
    st.values["localizer_compute_ms"] = f"{1e3 * localizer.mean_compute:.4g}"
    st.values["localizer_offered"] = str(localizer.offered)
    st.values["localizer_done"] = str(localizer.done)
