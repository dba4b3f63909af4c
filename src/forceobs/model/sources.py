"""Where robots and their files come from: the shipped robots folder, example-robot-data,
``package://`` lookups, meshes that are missing, the inertials a URDF writes."""

from __future__ import annotations

import functools
import importlib.metadata
import xml.etree.ElementTree as ET
from collections.abc import Collection
from pathlib import Path

import numpy as np
import pinocchio as pin

from forceobs.errors import RobotModelError
from forceobs.model.description import LinkInertia, rigid_body_inertia, shipped_robots_dir, sym


@functools.cache
def erd_share_dir() -> Path | None:
    """The ``share/example-robot-data`` folder of the installed example-robot-data, if any."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    share = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    return share if share.is_dir() else None


def erd_package_dirs() -> list[Path]:
    """The folders that resolve example-robot-data's ``package://`` URIs (none without it)."""
    share = erd_share_dir()
    return [] if share is None else [share.parent, share / "robots"]


def resolve_mesh_path(uri: str, urdf: Path, package_dirs: list[Path]) -> Path | None:
    """File a URDF mesh URI points at, or ``None`` when it cannot be found.

    Args:
        uri: ``package://pkg/rel``, ``file://abs`` or a path relative to the URDF.
        urdf: The URDF file the URI appears in.
        package_dirs: Folders that contain packages (``pkg/...``).
    """
    if uri.startswith("package://"):
        rel = uri[len("package://"):]
        for base in package_dirs:
            for cand in (base / rel, base / rel.split("/", 1)[-1]):
                if cand.is_file():
                    return cand
        return None
    if uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = Path(uri)
        if not path.is_absolute():
            path = urdf.parent / path
    return path if path.is_file() else None


def urdf_package_dirs(urdf: Path, extra: list[Path]) -> list[Path]:
    """Where ``package://`` URIs of ``urdf`` are looked up: ``extra``, example-robot-data, the
    folders around the URDF, the shipped robots."""
    dirs = list(extra) + erd_package_dirs()
    # a URDF inside <pkg>/urdf/x.urdf: the parent of <pkg> resolves package://<pkg>/...
    dirs += [urdf.parent.parent.parent, urdf.parent.parent, shipped_robots_dir()]
    return dirs


def parse_urdf(urdf: Path) -> ET.Element:
    """The URDF's XML root, with one-line errors for a broken file."""
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(urdf, f"not valid XML ({exc}); fix the file") from None
    if root.tag != "robot":
        raise RobotModelError(urdf, f"root element is <{root.tag}>, a URDF needs <robot>")
    return root


def missing_meshes(urdf: Path, package_dirs: list[Path]) -> list[str]:
    """Mesh URIs of ``urdf`` that resolve to no file (in document order, unique)."""
    root = parse_urdf(urdf)
    out: list[str] = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if resolve_mesh_path(name, urdf, package_dirs) is None and name not in out:
            out.append(name)
    return out


def urdf_without_missing_meshes(urdf: Path, package_dirs: list[Path]) -> str:
    """The URDF's XML with every visual/collision whose mesh cannot be found removed."""
    root = parse_urdf(urdf)
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for el in list(link.findall(kind)):
                mesh = el.find("geometry/mesh")
                if mesh is not None and resolve_mesh_path(mesh.get("filename", ""), urdf,
                                                          package_dirs) is None:
                    link.remove(el)
    return ET.tostring(root, encoding="unicode")


def link_inertias(urdf: Path) -> dict[str, LinkInertia]:
    """The ``<inertial>`` of every URDF link, in the link frame (missing: zero)."""
    out: dict[str, LinkInertia] = {}
    for link in parse_urdf(urdf).iter("link"):
        el = link.find("inertial")
        name = link.get("name", "")
        if el is None:
            out[name] = LinkInertia(0.0, np.zeros(3), np.zeros(6))
            continue
        mass_el, org, ine = el.find("mass"), el.find("origin"), el.find("inertia")
        m = float(mass_el.get("value", 0.0)) if mass_el is not None else 0.0
        xyz = np.fromstring(org.get("xyz", "0 0 0"), sep=" ") if org is not None else np.zeros(3)
        rpy = np.fromstring(org.get("rpy", "0 0 0"), sep=" ") if org is not None else np.zeros(3)
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        six = [float(ine.get(k, 0.0)) for k in keys] if ine is not None else [0.0] * 6
        R = pin.rpy.rpyToMatrix(*rpy)
        Ic = R @ sym(six) @ R.T
        out[name] = LinkInertia.about_com(m, xyz, [Ic[0, 0], Ic[0, 1], Ic[0, 2], Ic[1, 1],
                                                   Ic[1, 2], Ic[2, 2]])
    return out


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _finite(text: str | None) -> float | None:
    try:
        val = float(text) if text is not None else None
    except ValueError:
        return None
    return val if val is not None and np.isfinite(val) else None


def _fixed_to_the_base(root: ET.Element) -> set[str]:
    """Links that no joint moves: the root link and what hangs on it by fixed joints."""
    children: dict[str, list[tuple[str, str]]] = {}
    child_links = set()
    for j in root.iter("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            continue
        children.setdefault(parent.get("link", ""), []).append((child.get("link", ""),
                                                                j.get("type", "")))
        child_links.add(child.get("link", ""))
    todo = [lk.get("name", "") for lk in root.iter("link") if lk.get("name") not in child_links]
    out: set[str] = set()
    while todo:
        name = todo.pop()
        out.add(name)
        todo += [c for c, kind in children.get(name, []) if kind == "fixed" and c not in out]
    return out


def check_inertials(urdf: Path, overridden: Collection[str] = ()) -> None:
    """Refuse a URDF ``<inertial>`` that urdfdom would drop or that no body can have.

    urdfdom drops an unparsable one (the link weighs nothing) and takes ``nan`` or a negative mass;
    so the XML is read first: finite mass, inertia and origin; for moved links not ``overridden``,
    mass >= 0, COM inertia PSD, each principal moment at most the sum of the other two.

    Raises:
        RobotModelError: Names the link, the element and its value.
    """
    root = parse_urdf(urdf)
    static = _fixed_to_the_base(root)
    for link in root.iter("link"):
        el = link.find("inertial")
        if el is not None:
            name = link.get("name", "")
            _check_inertial(urdf, name, el, name not in static and name not in overridden)


def _check_inertial(urdf: Path, name: str, el: ET.Element, physical: bool) -> None:
    """One link's ``<inertial>`` (see :func:`check_inertials`)."""

    def bad(what: str, value: object, hint: str) -> RobotModelError:
        return RobotModelError(urdf, f"link {name!r}: {what} {value!r} {hint}; fix the "
                                     "<inertial> of this link" + (
                                         ", or give its identified inertia in a robot "
                                         f"description's [inertia.links.{name}]"
                                         if physical else ""))

    mass_el = el.find("mass")
    if mass_el is None:
        raise bad("<mass>", None, "is missing (urdfdom would drop the inertial)")
    text = mass_el.get("value")
    m = _finite(text)
    if m is None:
        raise bad("<mass value>", text, "is not a finite number in kg")
    if m < 0 and physical:
        raise bad("<mass value>", text, "is negative; a mass is >= 0 kg")
    org = el.find("origin")
    for attr in ("xyz", "rpy"):
        text = None if org is None else org.get(attr)
        if text is None:
            continue
        parts = text.split()
        if len(parts) != 3 or any(_finite(x) is None for x in parts):
            raise bad(f"<origin {attr}>", text, "is not three finite numbers")
    ine = el.find("inertia")
    if ine is None:
        raise bad("<inertia>", None, "is missing (urdfdom would drop the inertial)")
    six = []
    for k in _INERTIA_KEYS:
        text = ine.get(k)
        val = _finite(text)
        if val is None:
            raise bad(f"<inertia {k}>", text, "is not a finite number in kg m^2")
        six.append(val)
    if physical and not rigid_body_inertia(sym(six)):
        lam = np.linalg.eigvalsh(sym(six))
        raise bad("<inertia>", " ".join(f"{k}={v:g}" for k, v in zip(_INERTIA_KEYS, six,
                                                                      strict=True)),
                  f"is no rigid body's (principal moments {', '.join(f'{x:.4g}' for x in lam)}"
                  " kg m^2: each must be >= 0 and at most the sum of the other two)")
