"""The one skew/cross helper and the one joint-limit predicate, against hand-derived values."""

import numpy as np
import pinocchio as pin

from forceobs.model.joints import limited_coordinates
from forceobs.model.spatial import cross, skew


def test_skew_is_the_cross_product_matrix():
    v, w = np.array([1.0, -2.0, 3.0]), np.array([0.5, 4.0, -1.0])
    # by hand: v x w = (-2*-1 - 3*4, 3*0.5 - 1*-1, 1*4 - -2*0.5) = (-10, 2.5, 5)
    assert np.array_equal(skew(v) @ w, [-10.0, 2.5, 5.0])
    assert np.array_equal(skew(v), pin.skew(v))
    series = skew(np.stack([v, w]))
    assert series.shape == (2, 3, 3) and np.array_equal(series[1], pin.skew(w))


def test_cross_along_any_axis():
    a, b = np.array([1.0, -2.0, 3.0]), np.array([0.5, 4.0, -1.0])
    assert np.array_equal(cross(a, b), [-10.0, 2.5, 5.0])
    A = np.stack([a, b], axis=1)[None].repeat(2, 0)            # (2, 3, 2): vectors on axis 1
    B = np.stack([b, a], axis=1)[None].repeat(2, 0)
    out = cross(A, B, axis=1)
    assert out.shape == (2, 3, 2)
    assert np.array_equal(out[0, :, 0], [-10.0, 2.5, 5.0]) and np.array_equal(out[1, :, 1],
                                                                              [10.0, -2.5, -5.0])
    # [d]x M for (P, 3) and (P, 3, k): d crossed with each column
    d, M = a[None], np.column_stack([b, a, [0.0, 0.0, 1.0]])[None]
    assert np.array_equal(cross(d[:, :, None], M, axis=1)[0], skew(a) @ M[0])


URDF = """<robot name="r"><link name="a"/>{links}{joints}</robot>"""
LINK = ("<link name='{n}'><inertial><mass value='1'/><inertia ixx='1' iyy='1' izz='1' ixy='0' "
        "ixz='0' iyz='0'/></inertial></link>")


def _chain(kinds):
    links = "".join(LINK.format(n=f"l{i}") for i in range(len(kinds)))
    joints = ""
    for i, (kind, lim) in enumerate(kinds):
        parent = "a" if i == 0 else f"l{i - 1}"
        limit = f"<limit lower='{lim[0]}' upper='{lim[1]}' effort='1' velocity='1'/>" if lim \
            else ""
        joints += (f"<joint name='j{i}' type='{kind}'><parent link='{parent}'/><child "
                   f"link='l{i}'/><axis xyz='0 0 1'/>{limit}</joint>")
    return pin.buildModelFromXML(URDF.format(links=links, joints=joints))


def test_limited_coordinates():
    model = _chain([("revolute", (-1, 2)), ("continuous", None), ("revolute", (0.5, 0.5)),
                    ("prismatic", (-1e300, 1e300))])
    # q: j0 (1), j1 cos/sin (2, limits +-1.01 from Pinocchio: not a range), j2 closed, j3 none
    assert model.nq == 5
    assert limited_coordinates(model).tolist() == [True, False, False, True, False]
