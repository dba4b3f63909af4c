"""``forceobs live --view``: the view thread draws the latest sample, at most ``rate`` times a
second, with the arrow at the frame's origin along the force (offline View: no server)."""

from __future__ import annotations

import time

import numpy as np

import forceobs
from forceobs.live.stream import Output
from forceobs.live.view import ViewSink
from forceobs.viz import View


def test_view_draws_the_latest_sample_at_its_rate():
    robot = forceobs.load_robot("panda")
    view = View(robot)
    sink = ViewSink(view, robot.tool_frame, "local_world_aligned", rate=20.0, m_per_n=0.01)
    q0 = np.array([0.2, -0.4, 0.1, -2.0, 0.2, 1.6, 0.5])
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < 0.5:                 # ~1 kHz of samples for 0.5 s
        q = q0 + 1e-4 * k
        sink.write(Output(k * 1e-3, np.zeros(7), np.array([10.0, -20.0, 5.0, 0, 0, 0]),
                          np.zeros(6), q=q))
        k += 1
        time.sleep(1e-3)
    sink.wait_drawn()
    drawn = sink.drawn
    last_q, origin, vector = sink.last
    sink.close()
    assert k > 100 and 2 <= drawn <= 0.5 * 20 + 3          # decimated to the view's rate
    np.testing.assert_array_equal(last_q, q)
    # independent: the tool frame's origin by Pinocchio's forward kinematics on a new Data
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    ref = data.oMf[robot.model.getFrameId(robot.tool_frame)].translation
    np.testing.assert_allclose(origin, ref, atol=1e-12)
    np.testing.assert_allclose(vector, [0.1, -0.2, 0.05], atol=1e-15)
