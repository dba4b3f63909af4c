"""Errors carry their values, say what to do, and survive pickling (worker processes)."""

from __future__ import annotations

import os
import pickle

import pytest

import forceobs
from forceobs.errors import ConvergenceError, InvalidParameter, LogError, UnknownRobot
from forceobs.io.files import atomic_path, output_folder, write_text_atomic


@pytest.mark.parametrize("exc", [
    InvalidParameter("gain", -1.0, "must be positive"),
    UnknownRobot("pandda", ["panda", "ulna7"]),
    LogError("NaN", column="q", row=3, path="run.npz"),
    ConvergenceError("IK", 1e-3, 200, "move the table"),
])
def test_errors_pickle_with_message_and_attributes(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc)
    assert back.__dict__ == exc.__dict__
    assert isinstance(back, forceobs.ForceobsError)


def test_atomic_files_get_the_usual_mode(tmp_path):
    mask = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
        with output_folder(tmp_path / "d") as d:
            (d / "f.txt").write_text("y")
        assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
        assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
        assert (tmp_path / "d" / "f.txt").read_text() == "y"
    finally:
        os.umask(mask)


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "out.npz") as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InvalidParameter, match="cannot be written"):
        with atomic_path(blocker / "sub" / "out.npz"):
            pass
    with pytest.raises(InvalidParameter, match="is a folder"):
        with atomic_path(tmp_path):
            pass


def test_first_nonfinite_row_by_hand():
    """The row of the first NaN or infinity; a sum that overflows on finite values is no error."""
    import numpy as np

    from forceobs.errors import first_nonfinite_row

    assert first_nonfinite_row(np.full((4, 3), 1e308)) is None         # the sum overflows
    assert first_nonfinite_row([[1.0, 2.0], [3.0, np.nan], [np.inf, 0.0]]) == 1
    assert first_nonfinite_row([[np.inf, -np.inf]]) == 0               # inf - inf in the sum
    assert first_nonfinite_row(np.zeros((5, 2, 3))) is None
