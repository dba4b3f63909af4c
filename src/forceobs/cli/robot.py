"""``forceobs robot``: what a robot is made of, and where each part of it comes from."""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING, Any

from forceobs.cli.robot_options import ROBOT_HELP, parse_armature, parse_joint_values

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

EXAMPLES = """examples:
  forceobs robot                      the robots known by name
  forceobs robot ur10e                joints, limits, friction, links, frames of the UR10e
  forceobs robot ur10e --package-dir ../shared/data/ur10e    with its collision meshes
  forceobs robot my_arm.toml --json   the same as JSON, for a script
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robot", help="show a robot: joints, limits, friction, links, collision geometry, frames",
        description="Prints what forceobs loads for ROBOT: the files it came from, each joint's "
                    "limits, rotor inertia and friction, each link's mass and collision "
                    "geometry (and the links without any), the tool frame and the other frames. "
                    "Without ROBOT, lists the robots known by name.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", nargs="?", default=None, help=ROBOT_HELP)
    p.add_argument("--package-dir", action="append", default=None, metavar="DIR",
                   help="folder holding the URDF's package:// meshes (repeatable)")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT=VALUE",
                   help="hold a joint at a value (rad or m) and remove it from the model")
    p.add_argument("--armature", default=None, metavar="VALUES",
                   help="rotor inertias in kg m^2 added to the model (as for the other commands)")
    p.add_argument("--frames", action="store_true",
                   help="list every frame (by default only the operational ones)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


def robot_summary(robot: Robot) -> dict[str, Any]:
    """Everything ``forceobs robot`` prints, as JSON-ready data (SI units, None = unbounded)."""
    import numpy as np
    import pinocchio as pin

    m = robot.model
    desc = robot.description
    fric = robot.friction.to_dict() if robot.friction is not None else None
    per_joint = (fric or {}).get("joints", {})
    joints = []
    for j in range(1, m.njoints):
        name = m.names[j]
        iv, nv, iq = m.joints[j].idx_v, m.joints[j].nv, m.joints[j].idx_q
        joints.append({
            "name": name, "type": m.joints[j].shortname(),
            "lower": [_num(x) for x in m.lowerPositionLimit[iq:iq + m.joints[j].nq]],
            "upper": [_num(x) for x in m.upperPositionLimit[iq:iq + m.joints[j].nq]],
            "velocity_limit": [_num(x) for x in m.velocityLimit[iv:iv + nv]],
            "effort_limit": [_num(x) for x in m.effortLimit[iv:iv + nv]],
            "armature": [float(x) for x in np.asarray(m.armature)[iv:iv + nv]],
            "friction": per_joint.get(name),
        })
    geom = robot.collision_model()
    shapes: dict[str, list[str]] = {}
    for g in geom.geometryObjects:
        body = m.frames[g.parentFrame].name
        kind = type(g.geometry).__name__
        shapes.setdefault(body, []).append("mesh" if kind.startswith("BVH") else kind.lower())
    # the URDF's own links: a link with neither mass nor visual is a pure frame (tool0)
    from forceobs.model.sources import parse_urdf

    urdf_links = ({} if robot.urdf_path is None else
                  {el.get("name"): el for el in parse_urdf(robot.urdf_path).iter("link")})
    links = []
    for f in m.frames:
        if f.type != pin.FrameType.BODY or f.parentJoint == 0:
            continue
        el = urdf_links.get(f.name)
        mass_el = None if el is None else el.find("inertial/mass")
        mass = float(mass_el.get("value", 0.0)) if mass_el is not None else 0.0
        has_visual = el is not None and el.find("visual") is not None
        links.append({"name": f.name, "joint": m.names[f.parentJoint], "mass": mass,
                      "collision": shapes.get(f.name, []),
                      "frame_only": mass == 0.0 and not has_visual and f.name not in shapes})
    frames = [f.name for f in m.frames
              if f.type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
    return {
        "name": robot.name,
        "description": None if desc is None or desc.path is None else str(desc.path),
        "urdf": str(robot.urdf_path),
        "package_dirs": list(dict.fromkeys(str(p) for p in robot.package_dirs)),
        "source": "" if desc is None else desc.source,
        "tool_frame": robot.tool_frame,
        "friction_source": "none" if desc is None or desc.friction is None else desc.friction,
        "friction_kind": None if fric is None else fric.get("kind"),
        "locked": dict(robot.locked_values),
        "payload": None if desc is None or desc.payload is None else {
            "frame": desc.payload.frame, "mass": desc.payload.mass,
            "com": [float(x) for x in desc.payload.com]},
        "identified_links": [] if desc is None else sorted(desc.links),
        "joints": joints,
        "links": links,
        "links_without_collision": [lk["name"] for lk in links
                                    if not lk["collision"] and not lk["frame_only"]],
        "total_mass": float(sum(m.inertias[j].mass for j in range(1, m.njoints))),
        "frames": frames,
        "all_frames": [f.name for f in m.frames],
    }


def _fmt(x: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "-" if x is None else f"{x * scale:.{digits}f}"


def _text(s: dict[str, Any], all_frames: bool) -> str:
    out = [f"{s['name']}: {s['total_mass']:.2f} kg on {len(s['joints'])} joints"]
    out.append(f"  description  {s['description'] or '(none: the bare URDF)'}")
    out.append(f"  URDF         {s['urdf']}")
    if s["package_dirs"]:
        out.append(f"  package dirs {', '.join(s['package_dirs'])}")
    if s["source"]:
        out.append(f"  source       {s['source']}")
    out.append(f"  tool frame   {s['tool_frame']}")
    kind = f" ({s['friction_kind']})" if s["friction_kind"] else ""
    out.append(f"  friction     {s['friction_source']}{kind}")
    if s["locked"]:
        out.append("  locked       " + ", ".join(f"{k}={v}" for k, v in s["locked"].items()))
    if s["payload"]:
        p = s["payload"]
        out.append(f"  payload      {p['mass']:g} kg at {p['frame']}, centre of mass "
                   f"{p['com']} m in that frame")
    if s["identified_links"]:
        out.append("  identified   inertias of " + ", ".join(s["identified_links"]))
    out.append("")
    out.append(f"  {'joint':<24}{'type':<7}{'lower':>8}{'upper':>8}{'vmax':>7}{'effort':>8}"
               f"{'rotor':>9}{'Fc':>8}{'Fv':>8}{'F0':>8}")
    out.append(f"  {'':<24}{'':<7}{'deg':>8}{'deg':>8}{'deg/s':>7}{'N m':>8}"
               f"{'kg m^2':>9}{'N m':>8}{'N m s':>8}{'N m':>8}")
    deg = 180.0 / math.pi
    for j in s["joints"]:
        revolute = j["type"].startswith("JointModelR")
        sc = deg if revolute else 1.0
        fr = j["friction"] or {}
        out.append(
            f"  {j['name']:<24}{j['type'].removeprefix('JointModel'):<7}"
            f"{_fmt(j['lower'][0], sc):>8}{_fmt(j['upper'][0], sc):>8}"
            f"{_fmt(j['velocity_limit'][0], sc, 0):>7}{_fmt(j['effort_limit'][0], 1, 0):>8}"
            f"{j['armature'][0]:>9.4g}{_fmt(fr.get('Fc'), 1, 3):>8}"
            f"{_fmt(fr.get('Fv'), 1, 3):>8}{_fmt(fr.get('F0'), 1, 3):>8}")
    out.append("")
    out.append(f"  {'moving link':<28}{'on joint':<24}{'kg':>7}  collision geometry")
    for lk in s["links"]:
        if lk["frame_only"]:
            continue
        geo = ", ".join(sorted(set(lk["collision"]))) if lk["collision"] else "none"
        if lk["collision"]:
            geo = f"{len(lk['collision'])}: {geo}"
        out.append(f"  {lk['name']:<28}{lk['joint']:<24}{lk['mass']:>7.3f}  {geo}")
    missing = s["links_without_collision"]
    if missing:
        out.append(f"  no collision geometry on {len(missing)} moving link(s): "
                   + ", ".join(missing) + " (contact there cannot be localized)")
    names = s["all_frames"] if all_frames else s["frames"]
    out.append("")
    out.append(f"  frames ({len(names)}{'' if all_frames else ', --frames for all'}): "
               + ", ".join(names))
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    from forceobs.model.robot import available_robots, load_robot

    if args.robot is None:
        names = available_robots()
        if args.json:
            print(json.dumps(names))
        else:
            print("robots known by name (forceobs robot NAME for one):")
            print("  " + ", ".join(names))
        return 0
    robot = load_robot(str(args.robot), package_dirs=args.package_dir,
                       armature=parse_armature(args.armature),
                       extra_locked=parse_joint_values(args.lock, "--lock"))
    summary = robot_summary(robot)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_text(summary, args.frames))
    return 0
