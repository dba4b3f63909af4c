"""forceobs.checks: one number or one per joint, finite, within a bound."""

import numpy as np
import pytest

from forceobs.checks import per_joint, positive
from forceobs.errors import InvalidParameter


def test_per_joint_repeats_a_number_and_copies_an_array():
    assert per_joint("x", 2, 3).tolist() == [2.0, 2.0, 2.0]
    given = np.array([1.0, 2.0, 3.0])
    out = per_joint("x", given, 3)
    out[0] = 9.0
    assert given[0] == 1.0


@pytest.mark.parametrize(("value", "bound"), [
    ([1.0, 2.0], ""),              # wrong length
    ([1.0, np.nan, 2.0], ""),      # not finite
    (np.inf, ""),
    ("abc", ""),                   # not a number
    (-0.1, ">= 0"),
    ([0.0, 1.0, 2.0], "> 0"),
])
def test_per_joint_refuses(value, bound):
    with pytest.raises(InvalidParameter) as err:
        per_joint("band", value, 3, bound=bound, unit="N m")
    assert str(err.value).startswith("band=")
    assert f"give one number {bound}".rstrip() + " or 3 of them (N m)" in str(err.value)


def test_per_joint_bounds_are_inclusive_as_spelt():
    assert per_joint("b", 0.0, 2, bound=">= 0").tolist() == [0.0, 0.0]
    with pytest.raises(InvalidParameter, match="my advice"):
        per_joint("b", 0.0, 2, bound="> 0", hint="my advice")


def test_positive_scalar():
    assert positive("mu", 0.5, "") == 0.5
    assert positive("n", np.int64(3), "") == 3.0
    for bad in (0, -1.0, np.nan, np.inf, True, "1", None, [1.0]):
        with pytest.raises(InvalidParameter, match="e.g. 0.5"):
            positive("mu", bad, "e.g. 0.5")
