"""Robot description files: one TOML file with what a URDF lacks (the tool frame, locked joints,
armature in kg m^2, friction, identified inertial parameters in SI units, a payload, mesh folders).
Every robot known by name is such a file in ``robots/``, so a robot is the same by name and by
path; ``load_robot(urdf, description=False)`` gives the bare URDF. The format: docs/robots.md.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import DescriptionError
from forceobs.model.spatial import skew

#: Top-level keys of a description file.
KEYS = ("name", "urdf", "extends", "tool_frame", "friction", "package_dirs", "locked",
        "armature", "inertia", "payload", "missing_meshes", "source")
#: Keys of one ``[inertia.links.NAME]`` table.
LINK_KEYS = ("mass", "first_moment", "com", "inertia", "reference")
PAYLOAD_KEYS = ("frame", "link", "mass", "com", "inertia")
REFERENCES = ("origin", "com")


def close_names(word: str, names: Sequence[str], n: int = 3) -> list[str]:
    """Up to ``n`` entries of ``names`` close to ``word`` (difflib), best first."""
    return difflib.get_close_matches(str(word), [str(x) for x in names], n=n, cutoff=0.5)


def _hint_close(word: str, names: Sequence[str], what: str) -> str:
    close = close_names(word, names)
    if close:
        return f"not a {what}; did you mean {', '.join(repr(c) for c in close)}?"
    shown = ", ".join(sorted(names)[:12]) + (", ..." if len(names) > 12 else "")
    return f"not a {what}; use one of {shown}"


@dataclass
class LinkInertia:
    """Inertial parameters of one URDF link, expressed in the link frame.

    Attributes:
        mass: kg.
        first_moment: ``m c`` in kg m (c: centre of mass in the link frame).
        inertia: ``[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`` in kg m^2 about the link frame's origin
            (link-frame axes), the reference of the linear regressor and of most published
            identified sets (e.g. the UR10e's ``pi_rgd``).
    """

    mass: float
    first_moment: np.ndarray
    inertia: np.ndarray

    @classmethod
    def about_com(cls, mass: float, com: ArrayLike, inertia_com: ArrayLike) -> LinkInertia:
        """From the COM (m) and the inertia about the COM (six values, link-frame axes)."""
        c = np.asarray(com, float)
        Ic = sym(inertia_com)
        Io = Ic + mass * (c @ c * np.eye(3) - np.outer(c, c))       # parallel axis theorem
        return cls(float(mass), mass * c, unsym(Io))

    def dynamic_parameters(self) -> np.ndarray:
        """Pinocchio's order ``[m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (origin)."""
        i = self.inertia
        return np.array([self.mass, *self.first_moment, i[0], i[1], i[3], i[2], i[4], i[5]])

    @classmethod
    def from_dynamic_parameters(cls, p: ArrayLike) -> LinkInertia:
        p = np.asarray(p, float)
        return cls(float(p[0]), p[1:4].copy(), np.array([p[4], p[5], p[7], p[6], p[8], p[9]]))

    def com(self) -> np.ndarray:
        """Centre of mass in m (NaN for a massless link)."""
        return self.first_moment / self.mass if self.mass != 0 else np.full(3, np.nan)

    def is_physical(self) -> bool:
        """Positive mass and an inertia about the COM that a real body can have."""
        if not self.mass > 0:
            return False
        c = self.com()
        return rigid_body_inertia(sym(self.inertia)
                                  - self.mass * (c @ c * np.eye(3) - np.outer(c, c)))


def rigid_body_inertia(Ic: np.ndarray) -> bool:
    """Whether a 3x3 inertia about the centre of mass is one a rigid body can have: principal
    moments >= 0, each at most the sum of the other two (to 1e-9 of the largest)."""
    lam = np.linalg.eigvalsh(Ic)
    tol = 1e-9 * max(1.0, float(np.abs(lam).max()))
    return bool(lam[0] >= -tol and 2 * lam.max() <= lam.sum() + tol)


def transform_parameters(p: ArrayLike, rotation: ArrayLike, translation: ArrayLike
                         ) -> np.ndarray:
    """Dynamic parameters (Pinocchio order, about the origin) of a body moved by ``(R, t)``.

    The body's points ``r`` become ``R r + t``: ``m`` stays, ``h = m c`` becomes ``R h + m t``,
    the inertia about the origin ``R I R^T - [R h][t] - [t][R h] - m [t]^2`` (``[.]``: cross
    product matrix). Linear in ``p``, so it holds for differences and massless entries too
    (where ``pinocchio.Inertia`` would divide by the mass).
    """
    p = np.asarray(p, float)
    R, t = np.asarray(rotation, float), np.asarray(translation, float)
    m, h = p[0], p[1:4]
    Io = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    Rh, T = R @ h, skew(t)
    I2 = R @ Io @ R.T - skew(Rh) @ T - T @ skew(Rh) - m * T @ T
    return np.array([m, *(Rh + m * t), I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2],
                     I2[2, 2]])


def sym(six: ArrayLike) -> np.ndarray:
    """3x3 symmetric matrix from ``[xx, xy, xz, yy, yz, zz]``."""
    xx, xy, xz, yy, yz, zz = (float(x) for x in np.asarray(six, float).ravel())
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def unsym(m: np.ndarray) -> np.ndarray:
    """``[xx, xy, xz, yy, yz, zz]`` of a 3x3 matrix."""
    return np.array([m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]])


@dataclass
class Payload:
    """A rigid load fixed to a frame (or link) of the robot.

    Attributes:
        frame: Name of the frame or link it is fixed to.
        mass: kg.
        com: Centre of mass in that frame, m.
        inertia: Six values about the COM, frame axes, kg m^2.
    """

    frame: str
    mass: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class RobotDescription:
    """The contents of a robot description file (see the module docstring).

    Attributes:
        urdf: URDF path (absolute) or a ``package://`` URI; ``path``: the file, or ``None``.
        tool_frame: Default contact frame (``None``: the last frame of the chain).
        friction: Preset name, absolute JSON path, or ``None`` for none.
        package_dirs: Extra folders for ``package://`` URIs (absolute).
        locked: Joint name -> value it is held at (rad or m).
        armature: Joint name -> reflected rotor inertia in kg m^2.
        links: Link name -> identified :class:`LinkInertia` (replaces the URDF's).
        missing_meshes: ``"warn"`` (once, when URDF meshes are missing) or ``"ignore"``.
        source: Free text: where the numbers come from.
    """

    name: str
    urdf: str
    path: Path | None = None
    tool_frame: str | None = None
    friction: str | None = None
    package_dirs: list[Path] = field(default_factory=list)
    locked: dict[str, float] = field(default_factory=dict)
    armature: dict[str, float] = field(default_factory=dict)
    links: dict[str, LinkInertia] = field(default_factory=dict)
    payload: Payload | None = None
    missing_meshes: str = "warn"
    source: str = ""

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, path: str | Path) -> RobotDescription:
        """Read and check a description file.

        Raises:
            DescriptionError: Not a file, not TOML, an unknown key (with close names) or a bad
                value; the message names the file, the key and the value.
        """
        path = Path(path).expanduser()
        if not path.is_file():
            raise DescriptionError(path, None, None, "no such file; give an existing .toml file")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise DescriptionError(path, None, None, f"not valid TOML ({exc})") from None
        return cls.from_dict(data, path)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: Path | None = None) -> RobotDescription:
        """Check a parsed description; relative paths are taken from ``path``'s folder."""
        where = path if path is not None else Path("<description>")
        base = path.resolve().parent if path is not None else Path.cwd()
        err = lambda key, value, hint: DescriptionError(where, key, value, hint)  # noqa: E731
        for key in data:
            if key not in KEYS:
                raise err(key, data[key], _hint_close(key, KEYS, "description key"))
        parent = _extended(err, data["extends"], base, where) if "extends" in data else None
        if parent is not None:
            data = _merged(parent, data)
        urdf = data.get("urdf")
        if not isinstance(urdf, str) or not urdf:
            raise err("urdf", urdf, "needed: the URDF file (relative to this file) or "
                                    "package://pkg/path")
        if not urdf.startswith("package://"):
            urdf = str((base / Path(urdf).expanduser()).resolve())
        name = data.get("name", where.stem)
        if not isinstance(name, str) or not name:
            raise err("name", name, "must be a non-empty string")
        tool = data.get("tool_frame")
        if tool is not None and not isinstance(tool, str):
            raise err("tool_frame", tool, "must be a frame name (string)")
        friction = data.get("friction")
        if friction is not None:
            if not isinstance(friction, str):
                raise err("friction", friction, "a preset name or a JSON file (string)")
            from forceobs.friction.presets import PRESETS

            if friction.lower() == "none":
                friction = None
            elif friction not in PRESETS:
                fp = (base / Path(friction).expanduser())
                if not fp.is_file():
                    raise err("friction", friction, "neither a preset nor an existing file "
                              f"next to the description; presets: {', '.join(sorted(PRESETS))}"
                              + _did_you_mean(friction, list(PRESETS)))
                friction = str(fp.resolve())
        dirs = data.get("package_dirs", [])
        if isinstance(dirs, str):
            dirs = [dirs]
        if not isinstance(dirs, list) or not all(isinstance(d, (str, Path)) for d in dirs):
            raise err("package_dirs", dirs, "a list of folders (strings)")
        package_dirs = [(base / Path(d).expanduser()).resolve() for d in dirs]
        for d, raw in zip(package_dirs, dirs, strict=True):
            if isinstance(raw, Path):           # the extended description's, checked there
                continue
            if not d.is_dir():
                raise err("package_dirs", raw, f"{d} is not a folder")
        locked = data.get("locked", {})
        if isinstance(locked, list):            # names only: held at their neutral value
            if not all(isinstance(n, str) for n in locked):
                raise err("locked", locked, "joint names, or a table joint = value")
            locked = {n: 0.0 for n in locked}
        locked = _number_table(err, "locked", locked, "joint = value (rad or m)")
        armature = _number_table(err, "armature", data.get("armature", {}),
                                 "joint = rotor inertia in kg m^2 (>= 0)")
        for j, a in armature.items():
            if a < 0:
                raise err(f"armature.{j}", a, "a rotor inertia is >= 0 kg m^2")
        links = {**(parent.links if parent is not None else {}),
                 **_inertia_table(err, data.get("inertia"))}
        payload = _payload(err, data.get("payload"))
        if payload is None and parent is not None:
            payload = parent.payload
        meshes = data.get("missing_meshes", "warn")
        if meshes not in ("warn", "ignore"):
            raise err("missing_meshes", meshes, "use 'warn' or 'ignore'")
        source = data.get("source", "")
        if not isinstance(source, str):
            raise err("source", source, "free text (string)")
        return cls(name=name, urdf=urdf, path=path.resolve() if path else None, tool_frame=tool,
                   friction=friction, package_dirs=package_dirs, locked=locked,
                   armature=armature, links=links, payload=payload,
                   missing_meshes=meshes, source=source)

    # ------------------------------------------------------------------ writing
    def to_toml(self, relative_to: Path | None = None) -> str:
        """The description as TOML; paths relative to ``relative_to`` (a folder) when given."""
        def rel(p: str | Path) -> str:
            s = str(p)
            if relative_to is None or s.startswith("package://"):
                return s
            try:
                import os

                target, here = Path(s).resolve(), Path(relative_to).resolve()
                if os.path.commonpath([target, here]) == target.anchor:
                    return str(target)              # nothing in common: keep it absolute
                return Path(os.path.relpath(target, here)).as_posix()
            except ValueError:                  # another drive
                return s

        out = []
        if self.source:
            out += [f"# {line}" for line in self.source.splitlines()]
            out.append(f"source = {_toml_str(self.source)}")
        out.append(f"urdf = {_toml_str(rel(self.urdf))}")
        if self.tool_frame is not None:
            out.append(f"tool_frame = {_toml_str(self.tool_frame)}")
        if self.friction is not None:
            from forceobs.friction.presets import PRESETS

            fr = self.friction if self.friction in PRESETS else rel(self.friction)
            out.append(f"friction = {_toml_str(fr)}")
        if self.missing_meshes != "warn":
            out.append(f"missing_meshes = {_toml_str(self.missing_meshes)}")
        if self.package_dirs:
            out.append("package_dirs = [" + ", ".join(_toml_str(rel(d))
                                                      for d in self.package_dirs) + "]")
        for title, table in (("locked", self.locked), ("armature", self.armature)):
            if table:
                out += ["", f"[{title}]"] + [f"{_toml_key(k)} = {_toml_float(v)}"
                                             for k, v in table.items()]
        if self.links:
            out += ["", "[inertia]", 'reference = "origin"   # first moment and inertia about '
                    "the link frame's origin"]
            for name, li in self.links.items():
                out += ["", f"[inertia.links.{_toml_key(name)}]",
                        f"mass = {_toml_float(li.mass)}",
                        f"first_moment = {_toml_list(li.first_moment)}",
                        f"inertia = {_toml_list(li.inertia)}   # Ixx Ixy Ixz Iyy Iyz Izz"]
        if self.payload is not None:
            p = self.payload
            out += ["", "[payload]", f"frame = {_toml_str(p.frame)}",
                    f"mass = {_toml_float(p.mass)}", f"com = {_toml_list(p.com)}",
                    f"inertia = {_toml_list(p.inertia)}"]
        return "\n".join(out) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the description atomically (paths relative to the file's folder)."""
        from forceobs.io.files import write_text_atomic

        path = Path(path)
        write_text_atomic(path, self.to_toml(path.resolve().parent))


def shipped_robots_dir() -> Path:
    """The folder of the URDFs this project ships (in the wheel, or the checkout's ``robots/``)."""
    package = Path(__file__).resolve().parents[1]          # src/forceobs (or site-packages)
    inside = package / "robots"
    if inside.is_dir():
        return inside
    return package.parents[1] / "robots"


#: Description files being read through ``extends`` (a file may not extend itself).
_EXTENDING: list[Path] = []


def shipped_description(name: str) -> Path | None:
    """The shipped description file of the robot called ``name`` (``robots/**/*.toml``)."""
    for path in sorted(shipped_robots_dir().rglob("*.toml")):
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError):
            continue
        if "urdf" in data or "extends" in data:
            if data.get("name", path.stem) == name:
                return path
    return None


def _extended(err: Any, value: Any, base: Path, where: Path) -> RobotDescription:
    """The description named by ``extends``: a shipped robot's name or a .toml file (relative to
    the extending file)."""
    if not isinstance(value, str) or not value:
        raise err("extends", value, "a robot name (ur10e, panda, ...) or a description file")
    path = shipped_description(value)
    if path is None:
        path = (base / Path(value).expanduser()).resolve()
        if not path.is_file():
            names = sorted(p.stem for p in shipped_robots_dir().rglob("*.toml"))
            raise err("extends", value, "neither a shipped robot nor a description file next "
                      "to this one" + _did_you_mean(value, names))
    if path.resolve() in _EXTENDING or path.resolve() == Path(where).resolve():
        raise err("extends", value, "extends itself (directly or through another file)")
    _EXTENDING.append(Path(where).resolve())
    try:
        return RobotDescription.load(path)
    finally:
        _EXTENDING.pop()


def _merged(parent: RobotDescription, data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` on top of the extended description: its keys replace the parent's, its tables
    (locked, armature) add to the parent's, its package dirs come first. The inertia links and
    the payload are merged by :meth:`RobotDescription.from_dict`."""
    out: dict[str, Any] = {k: v for k, v in data.items() if k != "extends"}
    out.setdefault("urdf", parent.urdf)
    out.setdefault("source", parent.source)
    if "tool_frame" not in out and parent.tool_frame is not None:
        out["tool_frame"] = parent.tool_frame
    if "friction" not in out:
        out["friction"] = parent.friction if parent.friction is not None else "none"
    if "missing_meshes" not in out:
        out["missing_meshes"] = parent.missing_meshes
    own_dirs = out.get("package_dirs", [])
    out["package_dirs"] = [*([own_dirs] if isinstance(own_dirs, str) else own_dirs),
                           *parent.package_dirs]
    for key in ("locked", "armature"):
        own = out.get(key, {})
        if isinstance(own, dict):
            out[key] = {**getattr(parent, key), **own}
    return out


def _did_you_mean(word: str, names: Sequence[str]) -> str:
    close = close_names(word, list(names))
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _number(err: Any, key: str, value: Any, hint: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise err(key, value, f"must be a finite number: {hint}")
    return float(value)


def _vector(err: Any, key: str, value: Any, n: int, hint: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise err(key, value, f"needs {n} numbers: {hint}")
    return np.array([_number(err, key, v, hint) for v in value])


def _number_table(err: Any, key: str, table: Any, hint: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise err(key, table, f"a table {hint}")
    return {str(k): _number(err, f"{key}.{k}", v, hint) for k, v in table.items()}


def _inertia_table(err: Any, table: Any) -> dict[str, LinkInertia]:
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise err("inertia", table, "a table with reference and links.<link name>")
    for k in table:
        if k not in ("reference", "links"):
            raise err(f"inertia.{k}", table[k], _hint_close(k, ("reference", "links"),
                                                            "key of [inertia]"))
    ref = table.get("reference", "origin")
    if ref not in REFERENCES:
        raise err("inertia.reference", ref, "use 'origin' (about the link frame's origin) or "
                                            "'com' (about the centre of mass)")
    links = table.get("links", {})
    if not isinstance(links, dict):
        raise err("inertia.links", links, "a table per link: [inertia.links.<link name>]")
    out: dict[str, LinkInertia] = {}
    for name, entry in links.items():
        key = f"inertia.links.{name}"
        if not isinstance(entry, dict):
            raise err(key, entry, "a table with mass, first_moment or com, inertia")
        for k in entry:
            if k not in LINK_KEYS:
                raise err(f"{key}.{k}", entry[k], _hint_close(k, LINK_KEYS, "link inertia key"))
        r = entry.get("reference", ref)
        if r not in REFERENCES:
            raise err(f"{key}.reference", r, "use 'origin' or 'com'")
        if "mass" not in entry:
            raise err(f"{key}.mass", None, "needed, in kg")
        m = _number(err, f"{key}.mass", entry["mass"], "kg")
        inertia = _vector(err, f"{key}.inertia", entry.get("inertia"), 6,
                          "Ixx Ixy Ixz Iyy Iyz Izz in kg m^2")
        if r == "com":
            if "first_moment" in entry:
                raise err(f"{key}.first_moment", entry["first_moment"],
                          "with reference 'com' give com = [x, y, z] in m")
            com = _vector(err, f"{key}.com", entry.get("com", [0.0, 0.0, 0.0]), 3, "m")
            out[name] = LinkInertia.about_com(m, com, inertia)
        else:
            if "com" in entry and "first_moment" in entry:
                raise err(f"{key}.com", entry["com"], "give com or first_moment, not both")
            if "com" in entry:
                fm = m * _vector(err, f"{key}.com", entry["com"], 3, "m")
            else:
                fm = _vector(err, f"{key}.first_moment",
                             entry.get("first_moment", [0.0, 0.0, 0.0]), 3, "m c in kg m")
            out[name] = LinkInertia(m, fm, inertia)
    return out


def _payload(err: Any, table: Any) -> Payload | None:
    if table is None:
        return None
    if not isinstance(table, dict):
        raise err("payload", table, "a table with frame, mass, com, inertia")
    for k in table:
        if k not in PAYLOAD_KEYS:
            raise err(f"payload.{k}", table[k], _hint_close(k, PAYLOAD_KEYS, "payload key"))
    frame = table.get("frame", table.get("link"))
    if not isinstance(frame, str):
        raise err("payload.frame", frame, "the frame or link the payload is fixed to")
    m = _number(err, "payload.mass", table.get("mass"), "kg")
    if m < 0:
        raise err("payload.mass", m, "a mass is >= 0 kg")
    com = _vector(err, "payload.com", table.get("com", [0.0, 0.0, 0.0]), 3, "m in the frame")
    inertia = _vector(err, "payload.inertia", table.get("inertia", [0.0] * 6), 6,
                      "Ixx Ixy Ixz Iyy Iyz Izz about the COM, kg m^2")
    if not rigid_body_inertia(sym(inertia)):
        raise err("payload.inertia", list(inertia), "no rigid body has this inertia (its "
                  "principal moments must be >= 0 and each at most the sum of the other two)")
    return Payload(frame, m, com, inertia)


def _toml_str(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _toml_key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "-_" for c in k) else _toml_str(k)


def _toml_float(x: float) -> str:
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _toml_list(a: ArrayLike) -> str:
    return "[" + ", ".join(_toml_float(x) for x in np.asarray(a, float).ravel()) + "]"
