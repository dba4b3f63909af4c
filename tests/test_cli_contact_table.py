"""The event table of ``forceobs localize``: events and their errors against hand-made truth."""

from __future__ import annotations

import numpy as np

from forceobs.cli.contact_table import event_spans, event_table
from forceobs.observers.contact.localize import Localization
from forceobs.sim.pushes import Push, PushTruth


def _result(n=100):
    t = np.arange(n) * 0.01
    det = np.zeros(n, bool)
    det[10:30] = det[60:80] = True
    link = np.where(det, 0, -1)
    link[60:80] = 1
    point_world = np.zeros((n, 3))
    point_world[10:30] = [0.1, 0.0, 0.5]
    point_world[60:80] = [0.0, 0.2, 0.3]
    force = np.zeros((n, 3))
    force[10:30] = [0.0, 0.0, 21.0]          # 5 % above the true 20 N
    force[60:80] = [10.0, 0.0, 0.0]
    unc = np.full(n, np.nan)
    unc[10:30], unc[60:80] = 0.004, 0.05
    amb = np.zeros(n, bool)
    amb[60:80] = True
    return Localization(t=t, detected=det, link=link, links=["link5", "link6"],
                        point_link=np.where(det[:, None], 0.01, np.nan), point_world=point_world,
                        force=force, uncertainty=unc, ambiguous=amb, cost=np.zeros(n),
                        residual=np.zeros((n, 7)), bodies=[("link5",), ("link6", "hand")])


def test_spans_are_the_runs_of_detected_samples():
    d = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    assert event_spans(d) == [(1, 3), (5, 6), (7, 10)]
    assert event_spans(np.zeros(4, bool)) == []


def test_table_lists_events_and_scores_them_against_the_pushes():
    res = _result()
    n = len(res.t)
    pushes = [Push(link="link5", point=[0, 0, 0], force=[0, 0, 20.0], start=0.1, duration=0.2),
              Push(link="hand", point=[0, 0, 0], force=[10.0, 0, 0], start=0.6, duration=0.2)]
    F, P, A = np.zeros((n, 2, 3)), np.zeros((n, 2, 3)), np.zeros((n, 2), bool)
    A[10:30, 0] = A[60:80, 1] = True
    F[10:30, 0] = [0, 0, 20.0]
    F[60:80, 1] = [10.0, 0, 0]
    P[:, 0] = [0.1, 0.0, 0.503]      # 3 mm from the estimate
    P[:, 1] = [0.0, 0.26, 0.3]       # 60 mm: outside the stated 50 mm
    truth = PushTruth(pushes, F, P, A)
    bodies = {name: b for b in res.bodies for name in b}
    lines = event_table(res, truth, bodies)
    assert lines[0] == "2 contact event(s):"
    assert "link5" in lines[2] and "21.0" in lines[2] and lines[2].endswith("no")
    assert "link6" in lines[3] and lines[3].endswith("yes")
    assert "push 1 on link5" in lines[5] and "right body" in lines[5]
    assert "3.0 mm off (within its +-)" in lines[5] and "force 5.0 % off" in lines[5]
    # the hand is fixed to link6: the same rigid body, so right; 60 mm off its 50 mm
    assert "push 2 on hand" in lines[6] and "right body" in lines[6]
    assert "60.0 mm off (outside its +-)" in lines[6] and "force 0.0 % off" in lines[6]
    assert lines[7].strip().startswith("2 of 2 on the right body; point error median 31.5 mm")
