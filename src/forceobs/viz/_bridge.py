"""The Meshcat server process: ZMQ in, websocket + page out, bound to 127.0.0.1 only.

Run as ``python -m forceobs.viz._bridge --port P --zmq-port Z [--strict]``. Prints
``zmq_url=...`` and ``web_url=...`` (or ``error=...``) on stdout, then serves until killed.
Meshcat's own server listens on every interface for HTTP; this one passes the address.
"""

from __future__ import annotations

import argparse
import sys

import tornado.ioloop
import tornado.web
import zmq
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import (
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)
from zmq.eventloop.zmqstream import ZMQStream

from forceobs.viz.page import VIEWER_DIST, live_page

HOST = "127.0.0.1"
SEARCH = 100


class _PageHandler(tornado.web.RequestHandler):
    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(live_page())


class LoopbackBridge(ZMQWebSocketBridge):
    """Meshcat's ZMQ/websocket bridge with both sockets bound to 127.0.0.1."""

    def __init__(self, port: int, zmq_port: int, strict_port: bool, strict_zmq: bool) -> None:
        self.host = HOST
        self.websocket_pool: set[WebSocketHandler] = set()
        self.app = self.make_app()
        self.ioloop = tornado.ioloop.IOLoop.current()
        self.zmq_socket, self.zmq_stream, self.zmq_url = self._bind_zmq(zmq_port, strict_zmq)
        self.fileserver_port = self._listen(port, strict_port)
        self.web_url = f"http://{HOST}:{self.fileserver_port}/static/"
        self.tree = SceneTree()

    def make_app(self) -> tornado.web.Application:
        return tornado.web.Application([
            (r"/static/?", _PageHandler),
            (r"/static/index\.html", _PageHandler),
            (r"/static/(.*)", StaticFileHandlerNoCache, {"path": str(VIEWER_DIST)}),
            (r"/", WebSocketHandler, {"bridge": self}),
        ])

    def _bind_zmq(self, port: int, strict: bool) -> tuple[zmq.Socket, ZMQStream, str]:
        for p in [port] if strict else range(port, port + SEARCH):
            try:
                return self.setup_zmq(f"tcp://{HOST}:{p}")
            except zmq.ZMQError:
                continue
        raise _Busy("zmq", port)

    def _listen(self, port: int, strict: bool) -> int:
        for p in [port] if strict else range(port, port + SEARCH):
            try:
                self.app.listen(p, address=HOST)
                return p
            except OSError:
                continue
        raise _Busy("web", port)


class _Busy(Exception):
    def __init__(self, what: str, port: int) -> None:
        self.what = what
        self.port = port


def _watch_parent(bridge: LoopbackBridge, parent: int, period_ms: int = 500) -> None:
    """Stop serving once the process that started the server is gone (its ports are freed)."""
    import os

    def check() -> None:
        if os.getppid() != parent:          # re-parented: the starter has exited or was killed
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(check, period_ms).start()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="forceobs-meshcat-server")
    ap.add_argument("--port", type=int, default=7000)
    ap.add_argument("--zmq-port", type=int, default=6000)
    ap.add_argument("--strict-port", action="store_true")
    ap.add_argument("--strict-zmq-port", action="store_true")
    ap.add_argument("--parent", type=int, default=None,
                    help="stop when this process is gone (even after a SIGKILL of it)")
    a = ap.parse_args(argv)
    try:
        bridge = LoopbackBridge(a.port, a.zmq_port, a.strict_port, a.strict_zmq_port)
    except _Busy as exc:
        print(f"error=busy {exc.what} {exc.port}", flush=True)
        return 3
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if a.parent is not None:
        _watch_parent(bridge, a.parent)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
