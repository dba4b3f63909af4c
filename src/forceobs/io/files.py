"""Atomic output: a file appears whole or not at all; an output folder never loses a user's file."""

from __future__ import annotations

import contextlib
import errno
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.signals import check_stopped

#: The file forceobs writes into every output folder: which files in it are ours.
MARKER = ".forceobs-output.json"
#: errno values of a full disk or quota: the write fails whole, its temporary file removed.
DISK_FULL = tuple(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG") if hasattr(errno, n))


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
        check_stopped()                     # a stop signal some library swallowed: no output
        _public_mode(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno in DISK_FULL:
            raise _unwritable("output", path, exc) from None
        raise


def _unwritable(what: str, path: Path, exc: OSError) -> InvalidParameter:
    why = exc.strerror or str(exc)
    return InvalidParameter(what, str(path),
                            f"cannot be written here ({why}); choose a writable location")


#: The file forceobs writes beside the single files it writes (``--out run.npz``): their digests.
FILES_MARKER = ".forceobs-files.json"

#: Version of both markers' format.
MARKER_FORMAT = 2

_HEX = frozenset("0123456789abcdef")


def resolve_output(path: str | Path) -> Path:
    """``path`` with ``~`` expanded, made absolute (a symlink at the end is not followed)."""
    return Path(os.path.abspath(os.path.expanduser(str(path))))


def file_digest(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_sum(payload: dict) -> str:
    import hashlib
    import json

    body = {k: v for k, v in payload.items() if k != "check"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _is_digest(x: object) -> bool:
    return isinstance(x, str) and len(x) == 64 and set(x) <= _HEX


def _read_marker(marker: Path) -> dict | None:
    """The marker's content if forceobs wrote it and nobody edited it, else None."""
    import json

    try:
        data = json.loads(marker.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if (not isinstance(data, dict) or data.get("written_by") != "forceobs"
            or data.get("format") != MARKER_FORMAT or not isinstance(data.get("files"), dict)
            or data.get("check") != _check_sum(data)):
        return None
    return data


def _write_marker(marker: Path, payload: dict) -> None:
    import json

    body = {"written_by": "forceobs", "format": MARKER_FORMAT, **payload}
    body["check"] = _check_sum(body)
    marker.write_text(json.dumps(body, indent=1, sort_keys=True) + "\n")


def _unchanged(path: Path, sha: str) -> bool:
    """``path`` is a plain file (no symlink) whose bytes have digest ``sha``."""
    try:
        return path.is_file() and not path.is_symlink() and file_digest(path) == sha
    except OSError:
        return False


def _our_folder(folder: Path, what: str) -> tuple[str | None, dict[str, str]] | None:
    """(command, {relative file: sha256}) of the folder marker of ``folder``; None if unmarked.

    Raises:
        InvalidParameter: a marker that forceobs did not write, an edited one, or one listing a
            path outside the folder: it is never trusted to replace or delete anything.
    """
    marker = folder / MARKER
    if not (marker.exists() or marker.is_symlink()):
        return None
    data = None if marker.is_symlink() else _read_marker(marker)
    files: dict[str, str] = {} if data is None else data["files"]
    if (data is None or not all(_inside(folder, f) and _is_digest(d) for f, d in files.items())
            or not (data.get("command") is None or isinstance(data.get("command"), str))):
        why = ("was written by an older forceobs (without the files' digests)"
               if _old_marker(marker) else "forceobs did not write or which was edited since")
        raise InvalidParameter(what, str(folder), f"holds {MARKER}, which {why}; forceobs "
                               "will not trust it to replace or remove anything: move the "
                               "folder's files away or choose another folder")
    return data.get("command"), dict(files)


def _old_marker(marker: Path) -> bool:
    """The marker of forceobs before digests: ``{"written_by": "forceobs", "files": [...]}``."""
    import json

    try:
        data = json.loads(marker.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return (isinstance(data, dict) and set(data) == {"written_by", "files"}
            and data["written_by"] == "forceobs" and isinstance(data["files"], list))


def _inside(folder: Path, rel: str) -> bool:
    """``rel`` is a relative path without ``..`` that stays inside ``folder``."""
    p = Path(rel)
    if p.is_absolute() or not rel or ".." in p.parts or p.name in (MARKER, FILES_MARKER):
        return False
    root = folder.resolve()
    return root in (root / p).resolve().parents


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return resolve_output(a).resolve() == resolve_output(b).resolve()


def _check_inputs(out: Path, inputs, what: str) -> None:
    """Refuse an output that is the same file as an input (also through links)."""
    for name, inp in inputs:
        if inp is None:
            continue
        inp = Path(os.path.expanduser(str(inp)))
        if (out.exists() or out.is_symlink()) and inp.exists() and _same_file(out, inp):
            raise InvalidParameter(what, str(out), f"is the same file as the input {name} "
                                   f"({inp}); writing it would destroy the input: give another "
                                   "output name")


def check_location(path: Path, what: str) -> None:
    """Check before any work that ``path`` (a file or folder to create) can be written.

    The nearest existing folder above it must be a folder we may write in; a dangling symlink or
    a file on the way is refused.

    Raises:
        InvalidParameter: naming ``path`` and why it cannot be written.
    """
    for p in path.parents:
        if p.is_symlink() and not p.exists():
            raise InvalidParameter(what, str(path), f"lies under {p}, a symlink to nothing; "
                                   "fix the link or choose another location")
        if p.exists():
            if not p.is_dir():
                raise InvalidParameter(what, str(path), f"lies under {p}, which is a file; "
                                       "choose a location in a folder")
            try:
                fd, probe = tempfile.mkstemp(dir=p, prefix=".forceobs-probe.")
            except OSError as exc:
                raise _unwritable(what, path, exc) from None
            os.close(fd)
            os.unlink(probe)
            return


def check_output_file(path: str | Path, *, what: str = "--out", inputs=(),
                      force: bool = False) -> Path:
    """Check before any work that forceobs may write the single file ``path``; return it resolved.

    A new name is written; an existing file is replaced only if forceobs wrote it (its digest in
    :data:`FILES_MARKER`) and it is unchanged, or with ``force``. An input is refused even with
    ``force``.

    Args:
        inputs: ``(option, path)`` pairs of the command's input files (``None`` paths skipped).

    Raises:
        InvalidParameter: a folder, an input, an unwritable location, or a file not ours.
    """
    out = resolve_output(path)
    if out.is_dir():
        raise InvalidParameter(what, str(path), "is a folder; give a file name")
    if out.name in (MARKER, FILES_MARKER):
        raise InvalidParameter(what, str(path), "is the name of forceobs' marker file; give "
                               "another file name")
    _check_inputs(out, inputs, what)
    check_location(out, what)
    if (out.exists() or out.is_symlink()) and not force and not _ours_unchanged(out):
        raise InvalidParameter(what, str(path), "exists and forceobs did not write it (or it "
                               "was changed since); move it away, give another name, or pass "
                               "--overwrite to replace it")
    return out


def _ours_unchanged(out: Path) -> bool:
    data = _read_marker(out.parent / FILES_MARKER)
    entry = None if data is None else data["files"].get(out.name)
    return isinstance(entry, dict) and _is_digest(entry.get("sha256")) and _unchanged(
        out, entry["sha256"])


def record_output_file(path: str | Path, command: str) -> None:
    """Note in the folder's :data:`FILES_MARKER` that ``command`` wrote ``path`` (its digest),
    so that a later run may replace it. A marker file that is not ours is left alone (a
    warning: the file then counts as the user's)."""
    import warnings

    from forceobs.errors import ForceobsWarning

    out = resolve_output(path)
    marker = out.parent / FILES_MARKER
    exists = marker.exists() or marker.is_symlink()
    data = None if marker.is_symlink() else _read_marker(marker)
    if exists and data is None:
        warnings.warn(f"{marker} was not written by forceobs (or was edited): left as it is, so "
                      f"{out.name} counts as a file of yours (a later run needs --overwrite)",
                      ForceobsWarning, stacklevel=2)
        return
    files = {} if data is None else {
        k: v for k, v in data["files"].items()
        if isinstance(v, dict) and (out.parent / k).is_file()}      # forget removed files
    files[out.name] = {"command": command, "sha256": file_digest(out)}
    try:
        with atomic_path(marker) as tmp:
            _write_marker(tmp, {"files": files})
    except ForceobsError:
        warnings.warn(f"could not record {out.name} in {marker}; a later run needs --overwrite to "
                      "replace it", ForceobsWarning, stacklevel=2)


def check_output_folder(path: str | Path, what: str = "--out", *, command: str | None = None,
                        expect=(), inputs=()) -> Path:
    """Check before any work that ``path`` can receive the output folder of ``command``; resolve it.

    Refused: a file there; an unwritable location; a marker forceobs did not write or that was
    edited; a folder another command wrote; a file of ours changed since; a user's file named like
    one in ``expect`` (relative names the command surely writes); an input in the way.

    Raises:
        InvalidParameter: naming the folder or the file at fault.
    """
    out = resolve_output(path)
    if out.exists() and not out.is_dir():
        raise InvalidParameter(what, str(path), "is a file; give a folder")
    if out.is_symlink() and not out.exists():
        raise InvalidParameter(what, str(path), "is a symlink to nothing; fix the link or "
                               "choose another folder")
    check_location(out / "x", what)
    if out.is_dir():
        _check_folder(out, what, command, set(expect), inputs)
    return out


def _check_folder(out: Path, what: str, command: str | None, names: set[str], inputs) -> dict:
    """The checks of :func:`check_output_folder` on an existing folder; returns our files."""
    marked = _our_folder(out, what)
    ours: dict[str, str] = {}
    if marked is not None:
        by, ours = marked
        if by != command:
            who = f"`forceobs {by}`" if by else "another forceobs run"
            raise InvalidParameter(what, str(out), f"holds the output of {who}, not of "
                                   f"`forceobs {command}`; choose another folder")
        for f, sha in sorted(ours.items()):
            p = out / f
            if (p.exists() or p.is_symlink()) and not _unchanged(p, sha):
                raise InvalidParameter(what, str(out), f"holds '{f}', which forceobs wrote and "
                                       "which was changed since; it is not replaced nor "
                                       "removed: move it away or choose another folder")
    for f in sorted(names):
        if _blocked(out, f, ours):
            raise InvalidParameter(what, str(out), f"already holds '{f}', which forceobs did "
                                   "not write; move it away or choose another folder (nothing "
                                   "was written)")
    for name, inp in inputs:
        if inp is None or not Path(inp).exists():
            continue
        for f in sorted(set(ours) | names):
            if (out / f).exists() and _same_file(out / f, Path(inp)):
                raise InvalidParameter(what, str(out), f"holds '{f}', the input {name}: this "
                                       "run would replace or remove it; choose another folder")
    return ours


@contextlib.contextmanager
def output_folder(path: str | Path, what: str = "--out", *, command: str | None = None,
                  inputs=()) -> Iterator[Path]:
    """Yield an empty temporary folder; on success move its files into ``path``.

    **No file we did not write is ever removed or overwritten**: a new ``path`` appears whole, in
    one rename; into an existing one our files move one by one, each atomically. The marker
    (:data:`MARKER`: command, digest per file) lets a later run of the same command replace and
    remove (stale) its own unchanged files, nothing else. Clashes are errors before anything moves;
    on failure nothing is moved.

    Raises:
        InvalidParameter: see :func:`check_output_folder`.
    """
    path = check_output_folder(path, what, command=command, inputs=inputs)
    fresh = not path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent if fresh else path,
                                    prefix=f".{path.name}.", suffix=".tmp"))
    except OSError as exc:
        raise _unwritable(what, path, exc) from None
    try:
        yield tmp
        check_stopped()
        _commit_folder(tmp, path, what, fresh, command, inputs)
    except OSError as exc:
        if exc.errno in DISK_FULL:
            raise _unwritable(what, path, exc) from None
        raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _blocked(path: Path, rel: str, ours) -> bool:
    """True if writing ``rel`` into ``path`` would replace something that is not ours."""
    target = path / rel
    if target.is_dir() or ((target.exists() or target.is_symlink()) and rel not in ours):
        return True
    return any(p.exists() and not p.is_dir() for p in target.parents if p != path
               and path in p.parents)


def _commit_folder(tmp: Path, path: Path, what: str, fresh: bool, command: str | None,
                   inputs) -> None:
    new = sorted(p.relative_to(tmp).as_posix() for p in tmp.rglob("*")
                 if p.is_file() and p.name != MARKER)
    if MARKER in (p.name for p in tmp.rglob("*")) or FILES_MARKER in (p.name for p in
                                                                      tmp.rglob("*")):
        raise InvalidParameter(what, str(path), "a command wrote a file named like forceobs' "
                               "marker; this is a bug of forceobs, please report it")
    _write_marker(tmp / MARKER, {"command": command,
                                 "files": {f: file_digest(tmp / f) for f in new}})
    _public_mode(tmp)
    if fresh and not path.exists():
        try:
            os.replace(tmp, path)
            return
        except OSError:                     # appeared meanwhile: merge into it as below
            pass
    ours = _check_folder(path, what, command, set(new), inputs)   # again: all before any move
    for f in new:
        (path / f).parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / f, path / f)
    for f in sorted(set(ours) - set(new)):  # what an earlier run of ours wrote and this one not
        stale = path / f
        if stale.is_file() and not stale.is_symlink() and _unchanged(stale, ours[f]):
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
    except RecursionError:
        raise ForceobsError(f"{file}: nested too deeply to read; a {what} is a flat JSON "
                            "object") from None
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

