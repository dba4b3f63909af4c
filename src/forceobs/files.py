"""Atomic output: a file or folder appears whole or not at all (no half-written results)."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import ForceobsError, InvalidParameter


@contextlib.contextmanager
def atomic_path(path: str | Path, *, directory: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds.

    The temporary name keeps the suffix of ``path`` (``numpy.savez`` and matplotlib look at it).

    Args:
        path: Final file (or folder, with ``directory=True``).
        directory: Yield an empty temporary folder instead of a file name.
    """
    path = Path(path)
    if path.is_dir() and not directory:
        raise InvalidParameter("output", str(path), "is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if directory:
            tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
        else:
            fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.",
                                        suffix=path.suffix)
            os.close(fd)
            tmp = Path(name)
    except OSError as exc:
        why = exc.strerror or str(exc)
        raise InvalidParameter("output", str(path),
                               f"cannot be written here ({why}); choose a writable location"
                               ) from None
    try:
        yield tmp
        _public_mode(tmp)
        if directory and path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise


def _public_mode(tmp: Path) -> None:
    """Give a temporary file/folder the mode a plain ``open`` would (mkstemp makes it 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    if tmp.is_dir():
        tmp.chmod(0o777 & ~mask)
        for p in tmp.rglob("*"):
            p.chmod((0o777 if p.is_dir() else 0o666) & ~mask)
    else:
        tmp.chmod(0o666 & ~mask)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write a text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def read_json_object(path: str | Path, what: str) -> dict:
    """A JSON file holding an object (dictionary), with one-line errors.

    Args:
        path: The file.
        what: What the file is for, in the messages (``"friction file"``, ``"--table"``).

    Raises:
        InvalidParameter: No such file.
        ForceobsError: Not valid JSON, or not an object.
    """
    import json

    file = Path(path).expanduser()
    if not file.is_file():
        raise InvalidParameter(what, str(path), "no such file; give a JSON file")
    try:
        data = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ForceobsError(f"{file}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ForceobsError(f"{file}: a {what} is a JSON object, got {type(data).__name__}")
    return data
