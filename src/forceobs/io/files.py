"""Atomic output: a file appears whole or not at all; an output folder never loses a user's file."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.errors import ForceobsError, InvalidParameter

#: The file forceobs writes into every output folder: which files in it are ours.
MARKER = ".forceobs-output.json"


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary file name beside ``path``, renamed to ``path`` if the block succeeds.

    The temporary name keeps the suffix of ``path`` (``numpy.savez`` and matplotlib look at it).
    Output folders go through :func:`output_folder`, which never removes a file we did not write.

    Args:
        path: Final file.
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidParameter("output", str(path), "is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
        os.close(fd)
        tmp = Path(name)
    except OSError as exc:
        raise _unwritable("output", path, exc) from None
    try:
        yield tmp
        _public_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _unwritable(what: str, path: Path, exc: OSError) -> InvalidParameter:
    why = exc.strerror or str(exc)
    return InvalidParameter(what, str(path),
                            f"cannot be written here ({why}); choose a writable location")


def _our_files(folder: Path) -> set[str] | None:
    """The files (relative POSIX paths) the marker of ``folder`` lists, or None if unmarked."""
    import json

    marker = folder / MARKER
    if not marker.is_file():
        return None
    try:
        data = json.loads(marker.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("written_by") != "forceobs":
        return None
    files = data.get("files", [])
    if not isinstance(files, list):
        return set()
    # only plain relative paths inside the folder count: an edited marker must never make us
    # remove a file elsewhere ("../x", "/abs")
    return {f for f in files if isinstance(f, str) and _inside(folder, f)}


def _inside(folder: Path, rel: str) -> bool:
    """``rel`` is a relative path without ``..`` that stays inside ``folder``."""
    p = Path(rel)
    if p.is_absolute() or not rel or ".." in p.parts:
        return False
    root = folder.resolve()
    return root in (root / p).resolve().parents


def check_output_folder(path: str | Path, what: str = "--out") -> Path:
    """Check before any work that ``path`` can receive an output folder.

    A folder that does not exist yet, or an existing folder: the files forceobs writes go into it
    one by one and everything else in it stays. Only a file (not a folder) there is refused.

    Raises:
        InvalidParameter: ``path`` is a file, or its location cannot be written.
    """
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise InvalidParameter(what, str(path), "is a file; give a folder")
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise InvalidParameter(what, str(path), "is not writable; choose a writable folder")
    return path


@contextlib.contextmanager
def output_folder(path: str | Path, what: str = "--out") -> Iterator[Path]:
    """Yield an empty temporary folder; on success move its files into ``path``.

    The one rule for every command that writes a folder: **no file we did not write is ever
    removed or overwritten**. ``path`` may be new (it then appears whole, in one rename) or an
    existing folder holding anything of the user's: our files are moved in one by one, each
    atomically, beside the user's. A marker file (:data:`MARKER`) lists what we wrote, so a later
    run into the same folder may replace those files and remove the ones it no longer writes
    (stale figures), and nothing else. A file of ours whose name a user file already takes is an
    error before anything is moved (the folder is left as it was). On failure nothing is moved.

    Args:
        path: The output folder.
        what: The option named in messages.

    Raises:
        InvalidParameter: ``path`` is a file, cannot be written, or holds a file of the user's
            with the name of one of ours.
    """
    path = check_output_folder(path, what)
    fresh = not path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent if fresh else path,
                                    prefix=f".{path.name}.", suffix=".tmp"))
    except OSError as exc:
        raise _unwritable(what, path, exc) from None
    try:
        yield tmp
        _commit_folder(tmp, path, what, fresh)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _blocked(path: Path, rel: str, ours: set[str]) -> bool:
    """True if writing ``rel`` into ``path`` would replace something that is not ours."""
    target = path / rel
    if target.is_dir() or (target.exists() and rel not in ours):
        return True
    return any(p.exists() and not p.is_dir() for p in target.parents if p != path
               and path in p.parents)


def _commit_folder(tmp: Path, path: Path, what: str, fresh: bool) -> None:
    import json

    new = sorted(p.relative_to(tmp).as_posix() for p in tmp.rglob("*")
                 if p.is_file() and p.name != MARKER)
    marker = {"written_by": "forceobs", "files": new}
    (tmp / MARKER).write_text(json.dumps(marker, indent=1) + "\n")
    _public_mode(tmp)
    if fresh and not path.exists():
        try:
            os.replace(tmp, path)
            return
        except OSError:                     # appeared meanwhile: merge into it as below
            pass
    ours = _our_files(path) or set()
    clash = [f for f in new if _blocked(path, f, ours)]
    if clash:
        raise InvalidParameter(what, str(path),
                               f"already holds '{clash[0]}', which forceobs did not write; move "
                               "it away or choose another folder (nothing was written)")
    for f in new:
        (path / f).parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / f, path / f)
    for f in sorted(ours - set(new)):       # what an earlier run of ours wrote and this one not
        stale = path / f
        if stale.is_file() and not stale.is_symlink():
            stale.unlink()
            with contextlib.suppress(OSError):  # only empty folders go
                if stale.parent != path:
                    stale.parent.rmdir()
    os.replace(tmp / MARKER, path / MARKER)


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


def jsonable(obj: Any) -> Any:
    """``obj`` as plain JSON types: numpy arrays and scalars to lists and numbers, paths to
    strings, tuples to lists, dictionary keys to strings, and non-finite floats to ``None``
    (strict JSON has no NaN; every file forceobs writes is readable by any JSON parser)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def to_json(obj: Any, *, indent: int | None = None) -> str:
    """``json.dumps`` of :func:`jsonable` ``(obj)`` (strict: ``allow_nan=False``)."""
    import json

    return json.dumps(jsonable(obj), allow_nan=False, indent=indent)
