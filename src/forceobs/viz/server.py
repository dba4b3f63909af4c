"""Start (or stop) a Meshcat server bound to 127.0.0.1 in a child process.

The server never listens on a public interface: both its web/websocket port and its ZMQ port are
bound to the loopback address. A port that is taken gives :class:`PortInUse` when it was asked
for explicitly, or the next free port when it was left to the default.
"""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO

from forceobs.signals import STOP_SIGNALS, Stopped, stop_on_signals
from forceobs.viz.errors import PortInUse, ViewerError

__all__ = ["STOP_SIGNALS", "Stopped", "ViewerServer", "start_server", "stop_on_signals"]

DEFAULT_PORT = 7000
DEFAULT_ZMQ_PORT = 6000


class ViewerServer:
    """A running Meshcat server process.

    Attributes:
        zmq_url: Where views send their commands (``tcp://127.0.0.1:6000``).
        web_url: The page to open in a browser (``http://127.0.0.1:7000/static/``).
        port: The web (HTTP and websocket) port.
    """

    def __init__(self, proc: subprocess.Popen, zmq_url: str, web_url: str, log: Path) -> None:
        self.proc = proc
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.port = int(web_url.rsplit(":", 1)[1].split("/", 1)[0])
        self._log = log

    def __repr__(self) -> str:
        return f"ViewerServer(web_url={self.web_url!r}, zmq_url={self.zmq_url!r})"

    @property
    def alive(self) -> bool:
        """Whether the server process still runs."""
        return self.proc.poll() is None

    def wait(self) -> int:
        """Block until the server process ends (Ctrl-C in the terminal ends it)."""
        return self.proc.wait()

    def close(self) -> None:
        """Stop the server process (only the one this object started)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._log.unlink(missing_ok=True)

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_server(port: int | None = None, zmq_port: int | None = None,
                 timeout: float = 20.0) -> ViewerServer:
    """Start a Meshcat server on 127.0.0.1; close the :class:`ViewerServer` with its ``close()``.

    Args:
        port: Web port; ``None``: the first free from 7000 on; a number: exactly that port.
        zmq_port: ZMQ port, same rule (default search from 6000).
        timeout: Seconds to wait for the server to come up.

    Raises:
        PortInUse: An explicitly requested port is taken.
        ViewerError: The server did not start.
    """
    for name, value in (("port", port), ("zmq_port", zmq_port)):
        if value is not None and not 1 <= int(value) <= 65535:
            from forceobs.errors import InvalidParameter

            raise InvalidParameter(name, value, "a TCP port is 1..65535")
    args = _bridge_command(port, zmq_port)
    log: Path | None = None
    proc = None
    try:
        fd, name = tempfile.mkstemp(prefix="forceobs-meshcat-", suffix=".log")
        log = Path(name)
        with os.fdopen(fd, "w") as err:
            proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=err,
                                    stdin=subprocess.DEVNULL, start_new_session=True, text=True)
        return _await_addresses(proc, log, timeout)
    except BaseException:                    # Ctrl-C, kill: no server and no log left behind
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
        if log is not None:
            log.unlink(missing_ok=True)
        raise


def _await_addresses(proc: subprocess.Popen, log: Path, timeout: float) -> ViewerServer:
    """Read the server's two addresses from its stdout (or its error) within ``timeout``."""
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    # read the start-up lines in a thread: a blocking readline would ignore the timeout
    lines: queue.Queue[str | None] = queue.Queue()
    threading.Thread(target=_read_startup, args=(proc.stdout, lines), daemon=True).start()
    while len(urls) < 2:
        hung = False
        try:
            line = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
        except queue.Empty:
            line, hung = None, True
        if line is None:  # end of output, or the time is up
            if not hung:
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    pass
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            proc.stdout.close()
            tail = log.read_text(errors="replace")[-400:].strip()
            log.unlink(missing_ok=True)
            what = f"gave no address within {timeout:g} s" if hung else "did not start"
            raise ViewerError(f"the Meshcat server {what} ({tail or 'no output'})")
        if line.startswith("error=busy"):
            _, what, p = line.split()
            proc.wait()
            proc.stdout.close()
            log.unlink(missing_ok=True)
            raise PortInUse(int(p), what)
        if line.startswith(("zmq_url=", "web_url=")):
            key, val = line.split("=", 1)
            urls[key] = val
    return ViewerServer(proc, urls["zmq_url"], urls["web_url"], log)


def _bridge_command(port: int | None, zmq_port: int | None) -> list[str]:
    """Command line of the server process (:mod:`forceobs.viz._bridge`)."""
    args = [sys.executable, "-u", "-m", "forceobs.viz._bridge",
            "--port", str(DEFAULT_PORT if port is None else int(port)),
            "--zmq-port", str(DEFAULT_ZMQ_PORT if zmq_port is None else int(zmq_port)),
            "--parent", str(os.getpid())]
    if port is not None:
        args.append("--strict-port")
    if zmq_port is not None:
        args.append("--strict-zmq-port")
    return args


def _read_startup(stream: IO[str], lines: queue.Queue[str | None]) -> None:
    """Queue the server's stdout lines until both addresses (or an error) came; ``None`` at EOF."""
    found = 0
    for raw in iter(stream.readline, ""):
        line = raw.strip()
        lines.put(line)
        found += line.startswith(("zmq_url=", "web_url="))
        if found == 2 or line.startswith("error="):
            return
    lines.put(None)
