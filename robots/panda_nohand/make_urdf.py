"""Generate panda_nohand.urdf: example-robot-data's Franka Emika Panda without its hand.

Gaz et al. (RA-L 2019) identified the Panda's dynamics without the hand, so their parameters
(``panda-nohand.toml``) go with this arm: links 0-7 and the flange ``panda_link8``, the URDF's
kinematics, limits and meshes (``package://example-robot-data/...``) unchanged, the hand, its
fingers and ``panda_hand_tcp`` removed. Run ``python robots/panda_nohand/make_urdf.py`` to
regenerate it (needs example-robot-data and yourdfpy).
"""

from __future__ import annotations

import sys
from pathlib import Path

import yourdfpy

#: Links (and the joints leading to them) that make up the hand.
HAND = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_hand_tcp")


def main() -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    from forceobs.robot import erd_share_dir

    share = erd_share_dir()
    if share is None:
        print("example-robot-data is not installed", file=sys.stderr)
        return 1
    src = share / "robots" / "panda_description" / "urdf" / "panda.urdf"
    urdf = yourdfpy.URDF.load(str(src), build_scene_graph=False, load_meshes=False)
    robot = urdf.robot
    robot.links = [link for link in robot.links if link.name not in HAND]
    robot.joints = [j for j in robot.joints if j.child not in HAND]
    robot.name = "panda_nohand"
    out = Path(__file__).with_name("panda_nohand.urdf")
    yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml_file(
        str(out))
    print(f"wrote {out} from {src}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
