"""Exceptions of forceobs.

Every error a user can cause derives from :class:`ForceobsError`. Each subclass carries the
offending value and its message says what to pass instead. The CLI turns any of them into one line
on stderr and exit status 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

import numpy as np


class ForceobsError(Exception):
    """Base class of every error forceobs raises for a user mistake.

    Subclasses take their own constructor arguments; pickling (worker processes, Dask) restores
    them with their message and attributes without calling ``__init__`` again.
    """

    def __reduce__(self) -> tuple:
        return (_restore, (type(self), self.args, self.__dict__))


def _restore(cls: type[ForceobsError], args: tuple, state: dict) -> ForceobsError:
    obj = cls.__new__(cls, *args)
    Exception.__init__(obj, *args)
    obj.__dict__.update(state)
    return obj


class InvalidParameter(ForceobsError, ValueError):
    """A parameter has a value that cannot be used.

    Attributes:
        name: Name of the parameter.
        value: The value that was given.
    """

    def __init__(self, name: str, value: object, hint: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name}={value!r}: {hint}")


class UnknownRobot(ForceobsError):
    """A robot name that is neither shipped, in example-robot-data, nor a URDF path.

    Attributes:
        name: The name that was asked for.
        available: The names that exist.
    """

    def __init__(self, name: str, available: Iterable[str]) -> None:
        self.name = name
        self.available = sorted(available)
        close = difflib.get_close_matches(str(name), self.available, n=3, cutoff=0.6)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        super().__init__(
            f"unknown robot {name!r}{hint}: give a robot description (.toml) or URDF path, or "
            f"one of {', '.join(self.available)}"
        )


class RobotModelError(ForceobsError):
    """A URDF that cannot be loaded (missing file, broken XML, missing mesh).

    Attributes:
        path: The file at fault.
    """

    def __init__(self, path: object, reason: str) -> None:
        self.path = path
        super().__init__(f"{path}: {reason}")


class DescriptionError(RobotModelError):
    """A robot description file (TOML) with a missing, unknown or bad key.

    Attributes:
        path: The description file.
        key: The key at fault (dotted, e.g. ``armature.joint2``), or ``None``.
        value: The value that was given.
    """

    def __init__(self, path: object, key: str | None, value: object, hint: str) -> None:
        self.key = key
        self.value = value
        what = "" if key is None else (f"{key} = {value!r}: " if value is not None
                                       else f"{key}: ")
        super().__init__(path, what + hint)


class ForceobsWarning(UserWarning):
    """Something forceobs works around but the user should know (the CLI prints one line)."""


class FrameNotFound(ForceobsError):
    """A frame name that the model does not have.

    Attributes:
        frame: The name that was asked for.
        close: The model's frame names closest to it.
    """

    def __init__(self, frame: str, names: Iterable[str], robot: str = "") -> None:
        names = list(names)
        self.frame = frame
        self.close = difflib.get_close_matches(frame, names, n=5, cutoff=0.3)
        where = f" in robot {robot!r}" if robot else ""
        hint = (
            f"closest frames: {', '.join(self.close)}"
            if self.close
            else f"frames are: {', '.join(names[:20])}"
        )
        super().__init__(f"no frame {frame!r}{where}; {hint}")


class LogError(ForceobsError):
    """A log file or array that does not match the model or the format.

    The message counts rows from 1 (row 1 is the first sample, in a CSV the first data line
    below the header); :attr:`row` is the 0-based index of that sample in the arrays.

    Attributes:
        column: The column (array) at fault, or ``None``.
        row: 0-based index of the first offending sample, or ``None``.
    """

    def __init__(self, message: str, *, column: str | None = None, row: int | None = None,
                 path: object = None) -> None:
        self.column = column
        self.row = row
        self.path = path
        self.message = message
        where = []
        if path is not None:
            where.append(str(path))
        if column is not None:
            where.append(f"column {column!r}")
        if row is not None:
            where.append(f"row {row + 1}")
        prefix = ", ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class ConvergenceError(ForceobsError):
    """An iterative solver (IK, forward kinematics, fit) did not converge.

    Attributes:
        residual: The last residual norm.
        iterations: The iterations spent.
    """

    def __init__(self, what: str, residual: float, iterations: int, hint: str) -> None:
        self.residual = residual
        self.iterations = iterations
        super().__init__(
            f"{what} did not converge (residual {residual:.3g} after {iterations} "
            f"iterations): {hint}"
        )


def finite_array(name: str, a: object) -> np.ndarray:
    """``a`` as a float array; raise :class:`InvalidParameter` naming it if it has NaN or inf."""
    import numpy as np

    arr = np.asarray(a, float)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        shown = arr.tolist() if arr.size <= 6 else f"array with NaN at {bad.tolist()}"
        raise InvalidParameter(name, shown, "contains NaN or infinite values; pass finite numbers")
    return arr


def first_nonfinite_row(array: object) -> int | None:
    """Index of the first row (first axis) of ``array`` holding a NaN or an infinity, or None.

    A sum first: it is finite unless a value is NaN or infinite (or the sum overflows), so the
    row-wise test (10x the sum's time on a long log) runs only then.
    """
    import math

    a = np.asarray(array, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.sum(a))
    if math.isfinite(total):
        return None
    bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    return int(np.argmax(bad)) if bad.any() else None


def require_finite(name: str, array: object) -> None:
    """Raise :class:`LogError` naming the first non-finite row of ``array``.

    Args:
        name: Name of the array in the message.
        array: Array-like of any shape; rows are along the first axis.
    """
    import numpy as np

    a = np.asarray(array, dtype=float)
    if a.ndim == 0:
        if not np.isfinite(a):
            raise InvalidParameter(name, float(a), "must be a finite number")
        return
    row = first_nonfinite_row(a)
    if row is not None:
        raise LogError("contains NaN or infinite values; clean or drop those samples",
                       column=name, row=row)
