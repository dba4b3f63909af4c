"""Generate panda_nohand.urdf: example-robot-data's Franka Emika Panda without its hand.

Gaz et al. (RA-L 2019) identified the Panda's dynamics without the hand, so their parameters
(``panda-nohand.toml``) go with this arm: links 0-7 and the flange ``panda_link8``, the URDF's
kinematics, limits and meshes (``package://example-robot-data/...``) unchanged, the hand, its
fingers and ``panda_hand_tcp`` removed. Run ``python robots/panda_nohand/make_urdf.py`` to
regenerate it (needs example-robot-data).
"""

from __future__ import annotations

import sys
from pathlib import Path

#: Links (and the joints leading to them) that make up the hand.
HAND = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_hand_tcp")


def main() -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    from forceobs.model.sources import erd_share_dir
    from forceobs.model.urdf import without_links

    share = erd_share_dir()
    if share is None:
        print("example-robot-data is not installed", file=sys.stderr)
        return 1
    src = share / "robots" / "panda_description" / "urdf" / "panda.urdf"
    out = Path(__file__).with_name("panda_nohand.urdf")
    out.write_text(without_links(src.read_text(), HAND, name="panda_nohand"))
    print(f"wrote {out} from {src}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
