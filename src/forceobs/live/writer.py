"""The live stream to a file: ``.npz`` or ``.csv``, rows written in chunks while it runs."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import IO, Any

import numpy as np

from forceobs.live.stream import Output

AXES = ("fx", "fy", "fz", "mx", "my", "mz")


class StreamWriter:
    """Rows ``t, residual (nv), wrench (6), wrench_uncertainty (6), detected, onset, link,
    confidence, reset, delay, point (3), point_t`` appended ``chunk`` at a time to ``tmp``
    (``.csv``) or to a spool beside it (``.npz``, assembled by :meth:`close`). The caller
    renames ``tmp`` (:func:`forceobs.io.files.atomic_path`).
    """

    def __init__(self, tmp: Path, suffix: str, dof_names: list[str], settings: dict,
                 chunk: int = 1000) -> None:
        self.tmp, self.csv = Path(tmp), suffix.lower() == ".csv"
        self.nv = len(dof_names)
        self.settings = settings
        self.chunk = int(chunk)
        self._rows: list[np.ndarray] = []
        self.n = 0
        self.width = 1 + self.nv + 12 + 6 + 4
        self._fh: IO[Any]
        if self.csv:
            self._fh = open(self.tmp, "w")
            cols = (["t"] + [f"residual_{d}" for d in dof_names]
                    + [f"wrench_{a}" for a in AXES] + [f"wrench_uncertainty_{a}" for a in AXES]
                    + ["detected", "onset", "link", "confidence", "reset", "delay",
                       "point_x", "point_y", "point_z", "point_t"])
            self._fh.write("# settings: " + json.dumps(settings) + "\n" + ",".join(cols) + "\n")
        else:
            self._fh = tempfile.TemporaryFile(dir=self.tmp.parent, prefix=".spool-")

    def write(self, o: Output) -> None:
        """Append one sample's row."""
        row = np.empty(self.width)
        nv = self.nv
        row[0] = o.t
        row[1:1 + nv] = o.residual
        row[1 + nv:7 + nv] = o.wrench
        row[7 + nv:13 + nv] = o.uncertainty
        row[13 + nv:19 + nv] = (o.detected, o.onset, o.link, o.confidence, o.reset, o.delay)
        row[19 + nv:22 + nv] = o.point
        row[22 + nv] = o.point_t
        self._rows.append(row)
        if len(self._rows) >= self.chunk:
            self.flush()

    def flush(self) -> None:
        """Write the rows held so far."""
        if not self._rows:
            return
        block = np.array(self._rows)
        self._rows = []
        self.n += len(block)
        if self.csv:
            np.savetxt(self._fh, block, delimiter=",", fmt="%.17g")
        else:
            self._fh.write(block.tobytes())

    def close(self, extra: dict | None = None) -> None:
        """Finish the file (``extra``: more settings, the run's counters)."""
        self.flush()
        if self.csv:
            self._fh.close()
            return
        self._fh.seek(0)
        data = np.frombuffer(self._fh.read(), float).reshape(self.n, self.width)
        self._fh.close()
        nv = self.nv
        settings = {**self.settings, **(extra or {})}
        with open(self.tmp, "wb") as fh:
            np.savez(fh, t=data[:, 0], residual=data[:, 1:1 + nv],
                     wrench=data[:, 1 + nv:7 + nv], wrench_uncertainty=data[:, 7 + nv:13 + nv],
                     detected=data[:, 13 + nv] > 0, onset=data[:, 14 + nv] > 0,
                     link=data[:, 15 + nv].astype(int), confidence=data[:, 16 + nv],
                     reset=data[:, 17 + nv] > 0, delay=data[:, 18 + nv],
                     point=data[:, 19 + nv:22 + nv], point_t=data[:, 22 + nv],
                     settings=np.array(json.dumps(settings)))

    def abort(self) -> None:
        """Close without finishing."""
        self._fh.close()
