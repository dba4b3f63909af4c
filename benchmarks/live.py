"""``forceobs live`` end to end: a JointState on the wire to the WrenchStamped on the wire.

Three processes over loopback DDS (tests/live_loopback.xml: ``lo``, no multicast, unicast
discovery to 127.0.0.1): a publisher sending the Panda's joint states at RATE Hz stamped with
the wall clock, ``forceobs live ros2:/joint_states --robot panda`` (without and with
``--detect``, the noise measured on the same contact-free run), and a receiver waking on each
WrenchStamped and taking ``wall clock - stamp``.
Prints the median and 99th percentile of that latency and the share of samples that did not come
back (lost on the wire, in live's queue, or skipped), with live's own counters.

    python benchmarks/live.py [--seconds 60] [--rate 1000] [--no-detect] [--detect-only]
                              [--priority N] [--queue N]

Goals (issue 28): p99 <= 1 ms without the localizer, no sample dropped at 1 kHz over 60 s on a
2-core machine. The latency includes the receiver's wake-up; both clocks are this machine's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PEER = HERE.parent / "tests" / "live_peer.py"
CONFIG = HERE.parent / "tests" / "live_loopback.xml"


def panda_log(path: Path) -> None:
    """5 s of the Panda moving (sinusoids about its set-up posture), 1 kHz, encoder noise."""
    import forceobs
    from forceobs.sim.pushes import simulate_pushes

    robot = forceobs.load_robot("panda")
    q0 = np.array([0.2, -0.4, 0.1, -2.0, 0.2, 1.6, 0.5])
    log = simulate_pushes(robot, [], q0=q0, duration=5.0, amplitude=0.3, frequency=0.4,
                          noise="encoder", seed=1)
    np.savez(path, t=log.t, q=log.q, v=log.v, tau=log.tau,
             joint_names=np.array(list(robot.dof_names)))


def run(tmp: Path, rate: float, seconds: float, detect: bool, priority: int | None = None,
        queue: int | None = None) -> None:
    # a domain of this run's own (the tests take 10..209 from their pid)
    env = dict(os.environ, CYCLONEDDS_URI="file://" + str(CONFIG),
               ROS_DOMAIN_ID=str(210 + os.getpid() % 20), OPENBLAS_NUM_THREADS="1")
    if priority is not None:                  # the sender and receiver too, as a robot's are
        env["FORCEOBS_PEER_PRIORITY"] = str(priority)
    py = sys.executable
    rx = tmp / f"rx_{int(detect)}.npz"
    recv = subprocess.Popen([py, str(PEER), "receive", str(rx), "/forceobs", "3", "fast"],
                            env=env, stdout=subprocess.PIPE, text=True)
    live = None
    try:
        recv.stdout.readline()
        cmd = [py, "-m", "forceobs", "live", "ros2:/joint_states", "--robot", "panda",
               "--idle", "2", "--quiet", "--rate", str(rate), "--out",
               str(tmp / f"live_{int(detect)}.npz")]
        if priority is not None:
            cmd += ["--priority", str(priority)]
        if queue is not None:
            cmd += ["--queue", str(queue)]
        if detect:
            cmd += ["--detect", "--free", str(tmp / "panda.npz")]   # contact-free: no alarms
        live = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
        pub = subprocess.run([py, str(PEER), "stream", str(tmp / "panda.npz"), str(rate),
                              str(seconds)], env=env, capture_output=True, text=True, check=True)
        sent, behind = int(pub.stdout.split()[0]), float(pub.stdout.split()[1])
        err = live.stderr.read()
        _, status, usage = os.wait4(live.pid, 0)
        live.returncode = os.waitstatus_to_exitcode(status)
        recv.wait(timeout=60)
    finally:
        for p in (recv, live):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    d = np.load(rx)
    lat = (d["arrival"] - d["t"]) * 1e3
    got = len(lat)
    print(f"{'with' if detect else 'without'} detection: {sent} sent at {rate:g} Hz, {got} "
          f"back, {100 * (1 - got / sent):.3f} % missing; latency median {np.median(lat):.3f} "
          f"ms, p99 {np.percentile(lat, 99):.3f} ms, p99.9 {np.percentile(lat, 99.9):.3f} ms, "
          f"max {lat.max():.3f} ms")
    print("  " + err.strip().splitlines()[-1])
    print(f"  the sender's worst lateness behind its 1/rate clock: {1e3 * behind:.3g} ms; "
          f"load average at the end {os.getloadavg()[0]:.2f}")
    mine = np.load(tmp / f"live_{int(detect)}.npz")
    t, delay = mine["t"], 1e3 * mine["delay"]
    print(f"  in live, arrival to the end of processing: median {np.median(delay):.3f} ms, "
          f"p99 {np.percentile(delay, 99):.3f} ms, max {delay.max():.3f} ms")
    print(f"  live's samples span {t[-1] - t[0]:.3f} s of stamps (the sender's run: "
          f"{sent / rate:.3f} s), longest step {1e3 * np.diff(t).max():.3g} ms")
    n = int(err.strip().splitlines()[-1].split()[1])
    print(f"  live's CPU time (start-up included): {usage.ru_utime + usage.ru_stime:.2f} s, "
          f"{1e6 * (usage.ru_utime + usage.ru_stime) / max(n, 1):.0f} us a sample at most")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--no-detect", action="store_true", help="only the run without detection")
    ap.add_argument("--detect-only", action="store_true", help="only the run with detection")
    ap.add_argument("--priority", type=int, default=None, metavar="1..99",
                    help="run the three processes under SCHED_FIFO at this priority")
    ap.add_argument("--queue", type=int, default=None, help="live's --queue")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        panda_log(tmp / "panda.npz")
        for detect in (False, True):
            if (detect and a.no_detect) or (not detect and a.detect_only):
                continue
            run(tmp, a.rate, a.seconds, detect, a.priority, a.queue)


if __name__ == "__main__":
    main()
