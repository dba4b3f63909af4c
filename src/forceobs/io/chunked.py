"""Result files written a chunk of rows at a time (memory O(chunk) whatever the log's length).

:class:`ChunkedNpz` writes a ``numpy.savez``-compatible ``.npz`` (one uncompressed ``.npy`` member
per array, read back by ``numpy.load``); :class:`ChunkedCsv` a ``.csv`` with the settings line and
header of the result CSVs. Both take the column blocks of consecutive rows through ``write`` and
finish with ``close``; the caller writes into a temporary path
(:func:`forceobs.io.files.atomic_path`) so that nothing half-written is left when a chunk fails.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import IO, Any

import numpy as np


class ChunkedNpz:
    """An ``.npz`` whose row arrays arrive in chunks.

    Args:
        path: File to write (a temporary path; the caller renames it).
        n: Rows of every row array.
        widths: Name -> columns of each row array (``None`` for a 1-D array), in file order.
        constants: Arrays known up front (``t``, ``settings``), written as they are.
    """

    def __init__(self, path: str | Path, n: int, widths: dict[str, int | None],
                 constants: dict[str, np.ndarray]) -> None:
        self.path = Path(path)
        self.n = int(n)
        self.widths = dict(widths)
        self.constants = constants
        self._rows = 0
        # every row array but the first is spooled to a scratch file beside the output: a zip
        # member must be written in one go, and the arrays arrive interleaved
        self._zip = zipfile.ZipFile(self.path, "w", zipfile.ZIP_STORED, allowZip64=True)
        names = list(self.widths)
        self._first = names[0]
        self._direct = self._open_member(self._first)
        self._spools: dict[str, IO[bytes]] = {
            name: tempfile.TemporaryFile(dir=self.path.parent, prefix=".spool-")
            for name in names[1:]}

    def _shape(self, name: str) -> tuple[int, ...]:
        w = self.widths[name]
        return (self.n,) if w is None else (self.n, w)

    def _open_member(self, name: str) -> IO[bytes]:
        fh = self._zip.open(name + ".npy", "w", force_zip64=True)
        header = {"descr": np.lib.format.dtype_to_descr(np.dtype(float)),
                  "fortran_order": False, "shape": self._shape(name)}
        np.lib.format.write_array_header_2_0(fh, header)
        return fh

    def write(self, **blocks: np.ndarray) -> None:
        """Append the next rows: one block per row array, all with the same number of rows."""
        rows = {len(b) for b in blocks.values()}
        if set(blocks) != set(self.widths) or len(rows) != 1:
            raise ValueError(f"write() needs equal-length blocks for {sorted(self.widths)}")
        k = rows.pop()
        if self._rows + k > self.n:
            raise ValueError(f"more than the {self.n} rows announced")
        for name, b in blocks.items():
            data = np.ascontiguousarray(b, dtype=float).reshape((k,) + self._shape(name)[1:])
            (self._direct if name == self._first else self._spools[name]).write(data.tobytes())
        self._rows += k

    def close(self) -> None:
        """Write the spooled arrays and the constants; the file is then complete."""
        if self._rows != self.n:
            raise ValueError(f"{self._rows} rows written, {self.n} announced")
        self._direct.close()
        for name, spool in self._spools.items():
            spool.seek(0)
            with self._open_member(name) as fh:
                shutil.copyfileobj(spool, fh, 1 << 22)
            spool.close()
        for name, arr in self.constants.items():
            with self._zip.open(name + ".npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(arr), allow_pickle=False)
        self._zip.close()

    def abort(self) -> None:
        """Release the scratch files (the caller discards the output)."""
        for spool in self._spools.values():
            spool.close()
        try:
            self._direct.close()
            self._zip.close()
        except (OSError, ValueError):
            pass


class ChunkedCsv:
    """A ``.csv`` with a ``# settings:`` line, a header and rows appended in chunks.

    Args:
        path: File to write.
        columns: Header names, one per column.
        settings: Written as JSON on the first line.
    """

    def __init__(self, path: str | Path, columns: list[str], settings: dict[str, Any]) -> None:
        from forceobs.io.series import write_csv_settings

        self._fh = open(path, "w")  # noqa: SIM115 -- closed by close()/abort()
        write_csv_settings(self._fh, settings)
        self._fh.write(",".join(columns) + "\n")
        self._ncol = len(columns)
        self._row = ",".join(["%.17g"] * self._ncol) + "\n"

    def write(self, *blocks: np.ndarray) -> None:
        """Append rows: the column blocks side by side (1-D blocks are one column)."""
        data = np.column_stack(blocks)
        if data.shape[1] != self._ncol:
            raise ValueError(f"{data.shape[1]} columns, the header has {self._ncol}")
        self._fh.write((self._row * len(data)) % tuple(data.ravel().tolist()))

    def close(self) -> None:
        self._fh.close()

    def abort(self) -> None:
        self._fh.close()
