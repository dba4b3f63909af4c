"""identify --with-inertia (log-Cholesky) on a plant whose link inertias differ from the model's
by 20-30 % (issue 27): the identified model's ghost force on a held-out run within 1.2x of the
true model's, every written link physical.

Plant: the RK4 simulation of ulna7 (its URDF, armature and friction). The observer's model is a
description written here: every moving link's mass, first moment and inertia scaled by a factor
of 0.7-0.8 or 1.2-1.3 (seeded). Ground truth: ``forceobs observe`` on the held-out run with the
true ulna7 and with the written description, through ``ghost_figure``.
"""

from __future__ import annotations

import numpy as np
import pytest
from groundtruth import ULNA7_HZ, ULNA7_POSTURE, sum_of_sines

import forceobs
from forceobs.cli import main
from forceobs.model.description import LinkInertia, RobotDescription
from forceobs.model.sources import link_inertias, shipped_robots_dir
from forceobs.observers.uncertainty import ghost_figure
from forceobs.observers.wrench import WrenchEstimate

K = 50.0


def wrong_description(seed: int = 3) -> str:
    urdf = shipped_robots_dir() / "ulna7" / "ulna7.urdf"
    true = forceobs.load_robot("ulna7")
    moved = {f.name for f in true.model.frames
             if f.type.name == "BODY" and f.parentJoint > 0}
    rng = np.random.default_rng(seed)
    lines = [f'urdf = "{urdf.as_posix()}"', 'tool_frame = "tool"', 'friction = "ulna7"', "",
             "[armature]"] + [f"joint{i} = {a}" for i, a in
                              enumerate([0.4, 0.4, 0.25, 0.25, 0.1, 0.05, 0.05], 1)]
    lines += ["", "[inertia]", 'reference = "origin"']
    for name, li in link_inertias(urdf).items():
        if name not in moved or li.mass == 0:
            continue
        f = rng.choice([-1, 1]) * rng.uniform(0.2, 0.3) + 1.0
        g = LinkInertia(li.mass * f, li.first_moment * f, li.inertia * f)
        lines += ["", f"[inertia.links.{name}]", f"mass = {float(g.mass)!r}",
                  "first_moment = [" + ", ".join(repr(float(x)) for x in g.first_moment) + "]",
                  "inertia = [" + ", ".join(repr(float(x)) for x in g.inertia) + "]"]
    return "\n".join(lines) + "\n"


def multisine(seconds: float, scale: float, phase: float):
    return sum_of_sines(seconds, scale * ULNA7_HZ, np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.7, 0.8]),
                        ULNA7_POSTURE, phase)


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    from forceobs.sim import simulate_reference

    d = tmp_path_factory.mktemp("plant")
    true = forceobs.load_robot("ulna7")
    for name, (seconds, scale, phase) in {"a": (6.0, 1.0, 0.0), "b": (4.0, 0.8, 1.0)}.items():
        simulate_reference(true, *multisine(seconds, scale, phase), dt=1e-3, integrator="rk4",
                           friction="ulna7").save(d / f"{name}.npz")
    (d / "wrong.toml").write_text(wrong_description())
    return d


def ghost(d, robot) -> float:
    est = d / f"est-{abs(hash(str(robot)))}.npz"
    assert main(["observe", str(d / "b.npz"), "--robot", str(robot), "--gain", str(K),
                 "--out", str(est)]) == 0
    e = np.load(est)
    t = e["t"] - e["t"][0]
    w = WrenchEstimate(e["force"], e["condition"], "tool", "local_world_aligned", "force")
    return ghost_figure(w, forceobs.load_log(d / "b.npz").v, "moving", t >= 3.0 / K).value


def test_log_cholesky_fit_matches_the_true_model_on_a_held_out_run(plant):
    d = plant
    assert main(["identify", str(d / "a.npz"), "--robot", str(d / "wrong.toml"),
                 "--with-inertia", "--out", str(d / "fi.json")]) == 0
    desc = RobotDescription.load(d / "fi.toml")
    assert all(li.is_physical() for li in desc.links.values())
    assert all(a >= 0 for a in desc.armature.values())
    true, wrong, ident = ghost(d, "ulna7"), ghost(d, d / "wrong.toml"), ghost(d, d / "fi.toml")
    assert wrong > 10 * true                       # 20-30 % off: the wrong model shows
    assert ident < 1.2 * true, (ident, true, wrong)   # measured 0.326 N against 0.324 N
