"""A Meshcat "window" that records every command (for static HTML) and forwards it to a server.

Meshcat's ``Visualizer(window=...)`` and Pinocchio's ``MeshcatVisualizer`` only call
``window.send(command)``. :class:`SceneRecorder` keeps the last state of every scene path (object,
transform, properties) plus the animation, so a self-contained HTML page can be written at any
time without a server; with a :class:`ZmqLink` it also forwards each command to a live server.
"""

from __future__ import annotations

import base64
from typing import Any

import umsgpack
import zmq

from forceobs.viz.errors import ViewerError


class ZmqLink:
    """Request socket to a Meshcat server's ZMQ endpoint, with a timeout instead of a hang.

    Args:
        zmq_url: ``tcp://127.0.0.1:6000`` style address of the server.
        timeout: Seconds to wait for each answer.
    """

    def __init__(self, zmq_url: str, timeout: float = 5.0) -> None:
        self.zmq_url = zmq_url
        self.timeout_ms = int(timeout * 1000)
        self._ctx: zmq.Context[zmq.Socket] = zmq.Context.instance()
        self._sock: zmq.Socket | None = None
        self._connect()
        self.web_url = self.request(b"url").decode("utf-8")

    def _connect(self) -> None:
        if self._sock is not None:
            self._sock.close(linger=0)
        sock = self._ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        try:
            sock.connect(self.zmq_url)
        except zmq.ZMQError as exc:
            sock.close(linger=0)
            raise ViewerError(f"zmq_url={self.zmq_url!r}: {exc}; give an address like "
                              "tcp://127.0.0.1:6000") from None
        self._sock = sock

    def request(self, *frames: bytes) -> bytes:
        """Send a multipart request and return the answer's bytes."""
        assert self._sock is not None
        try:
            self._sock.send_multipart(list(frames))
            return self._sock.recv()
        except zmq.Again:
            self._connect()  # a REQ socket that missed its answer cannot be reused
            raise ViewerError(
                f"no Meshcat server answers at {self.zmq_url} "
                f"(waited {self.timeout_ms / 1000:g} s); "
                "start one with `forceobs view RUN.npz` or drop --zmq-url") from None

    def send_packed(self, kind: str, path: str, packed: bytes) -> None:
        """Forward one packed command (``set_object``, ``set_transform``, ...)."""
        answer = self.request(kind.encode(), path.encode(), packed)
        if answer != b"ok":
            raise ViewerError(f"Meshcat server at {self.zmq_url} refused {kind} {path}: {answer!r}")

    def close(self) -> None:
        """Close the socket (the server keeps running)."""
        if self._sock is not None:
            self._sock.close(linger=0)
            self._sock = None


class _Node:
    __slots__ = ("object", "transform", "properties")

    def __init__(self) -> None:
        self.object: bytes | None = None
        self.transform: bytes | None = None
        self.properties: dict[str, bytes] = {}


class SceneRecorder:
    """Window for :class:`meshcat.Visualizer` that records the scene and optionally forwards it.

    Args:
        link: A live server to forward every command to, or ``None`` (offline; HTML export only).
    """

    def __init__(self, link: ZmqLink | None = None) -> None:
        self.link = link
        self.nodes: dict[str, _Node] = {}
        self.animation: bytes | None = None

    @property
    def web_url(self) -> str | None:
        """URL of the live server's page, or ``None`` offline."""
        return self.link.web_url if self.link is not None else None

    def send(self, command: Any) -> None:
        """Record one Meshcat command (an object with ``lower()``) and forward it."""
        data = command.lower()
        kind = data["type"]
        path = data.get("path", "")
        packed = umsgpack.packb(data)
        if kind == "set_object":
            node = self.nodes.setdefault(path, _Node())
            node.object = packed
        elif kind == "set_transform":
            self.nodes.setdefault(path, _Node()).transform = packed
        elif kind == "set_property":
            self.nodes.setdefault(path, _Node()).properties[data["property"]] = packed
        elif kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            if path in ("", "/"):
                self.nodes.clear()
                self.animation = None
            else:
                prefix = path.rstrip("/") + "/"
                for key in [k for k in self.nodes if k == path or k.startswith(prefix)]:
                    del self.nodes[key]
        if self.link is not None:
            self.link.send_packed(kind, path, packed)

    def packed_commands(self) -> list[bytes]:
        """Every recorded command in replay order (objects, properties, transforms, animation)."""
        out: list[bytes] = []
        for node in self.nodes.values():
            if node.object is not None:
                out.append(node.object)
        for node in self.nodes.values():
            out += list(node.properties.values())
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def commands_base64(self) -> list[str]:
        """:meth:`packed_commands` as base64 strings (for embedding in a page)."""
        return [base64.b64encode(c).decode("ascii") for c in self.packed_commands()]
