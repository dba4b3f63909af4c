"""Column maps: header-less vendor CSVs read through a small TOML or JSON file saying which
columns are t, q, v, tau (or current and a torque gain in N m/A) and in which units (converted to
SI). The format is in docs/logs.md. Errors name the map file, the key and the value; a last row cut
short is dropped and counted (``source['truncated_rows']``).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import ForceobsError, LogError
from forceobs.limits import MAX_COLUMNS

if TYPE_CHECKING:
    from forceobs.io.series import JointLog

SIGNALS = ("t", "q", "v", "tau", "current")
UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "q": {"rad": 1.0, "deg": math.pi / 180, "m": 1.0, "mm": 1e-3},
    "v": {"rad/s": 1.0, "deg/s": math.pi / 180, "rpm": 2 * math.pi / 60, "m/s": 1.0,
          "mm/s": 1e-3},
    "tau": {"N m": 1.0, "Nm": 1.0, "N.m": 1.0, "mN m": 1e-3, "N": 1.0},
    "current": {"A": 1.0, "mA": 1e-3},
}
_TOP_KEYS = ("delimiter", "skip_rows", "joint_names", "columns", "units", "torque_gain",
             "description", "row_width")


class ColumnMapError(ForceobsError):
    """A column map with a key or value that cannot be used.

    Attributes:
        path: The map file (or ``<dict>``).
        key: The key at fault (``columns.q``).
        value: Its value.
    """

    def __init__(self, path: object, key: str, value: object, hint: str) -> None:
        self.path = path
        self.key = key
        self.value = value
        super().__init__(f"{path}: key {key!r} = {value!r}: {hint}")


@dataclass(frozen=True)
class ColumnMap:
    """Where the joint signals are in a header-less CSV and how to turn them into SI units.

    Attributes:
        columns: 0-based column indices per signal (``t`` one; ``q, v`` and ``tau`` or
            ``current`` one per joint).
        scale: Factor to SI per signal, per joint for ``q, v, tau, current`` (``t`` a scalar).
        torque_gain: N m per A per joint when torque is current x gain, else ``None``.
        joint_names: Names of the joints in column order, or empty (robot's order).
        delimiter: Field separator (``None`` for any whitespace).
        skip_rows: Lines to skip at the top of the file.
        row_width: Values per row the file must have, or ``None`` (at least :attr:`width`).
        units: The unit names as given (for the log's ``source``).
        origin: The map file, for messages.
    """

    columns: dict[str, tuple[int, ...]]
    scale: dict[str, np.ndarray]
    torque_gain: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()
    delimiter: str | None = ","
    skip_rows: int = 0
    units: dict[str, Any] = field(default_factory=dict)
    row_width: int | None = None
    origin: str = "<dict>"

    @classmethod
    def from_dict(cls, data: dict[str, Any], origin: object = "<dict>") -> ColumnMap:
        """Check and build a map from its parsed TOML/JSON content.

        Raises:
            ColumnMapError: An unknown key, a bad index, range, unit or gain (named with its
                value), or joint counts that disagree between q, v, tau/current, gains, names.
        """
        if not isinstance(data, dict):
            raise ColumnMapError(origin, "<top>", type(data).__name__, "a column map is a table "
                                 "(TOML) or object (JSON) with a [columns] section")
        for key in data:
            if key not in _TOP_KEYS:
                raise ColumnMapError(origin, key, data[key],
                                     f"unknown key; use {', '.join(_TOP_KEYS)}")
        cols_in = data.get("columns")
        if not isinstance(cols_in, dict):
            raise ColumnMapError(origin, "columns", cols_in, "needs a [columns] table with t, q, "
                                 "v and tau or current")
        for key in cols_in:
            if key not in SIGNALS:
                raise ColumnMapError(origin, f"columns.{key}", cols_in[key],
                                     f"unknown signal; use {', '.join(SIGNALS)}")
        for key in ("t", "q", "v"):
            if key not in cols_in:
                raise ColumnMapError(origin, f"columns.{key}", None,
                                     "missing; a log needs t, q, v and tau or current")
        if ("tau" in cols_in) == ("current" in cols_in):
            raise ColumnMapError(origin, "columns.tau", cols_in.get("tau"),
                                 "give exactly one of tau (torque columns) or current (with "
                                 "torque_gain)")
        columns = {k: _indices(origin, f"columns.{k}", v) for k, v in cols_in.items()}
        if len(columns["t"]) != 1:
            raise ColumnMapError(origin, "columns.t", cols_in["t"], "time is one column")
        nv = len(columns["v"])
        effort = "tau" if "tau" in columns else "current"
        if len(columns[effort]) != nv:
            raise ColumnMapError(origin, f"columns.{effort}", cols_in[effort],
                                 f"{len(columns[effort])} columns but v has {nv}; one per joint")
        seen: dict[int, str] = {}
        for key, idx in columns.items():
            for i in idx:
                if i in seen:
                    raise ColumnMapError(origin, f"columns.{key}", cols_in[key],
                                         f"column {i} is also columns.{seen[i]}")
                seen[i] = key
        units_in = data.get("units", {})
        if not isinstance(units_in, dict):
            raise ColumnMapError(origin, "units", units_in, "must be a table of unit names")
        scale: dict[str, np.ndarray] = {}
        for key in units_in:
            if key not in columns:
                raise ColumnMapError(origin, f"units.{key}", units_in[key],
                                     f"no columns.{key} to apply it to")
        for key, idx in columns.items():
            scale[key] = _scale(origin, key, units_in.get(key), 1 if key == "t" else len(idx))
        gain = None
        if effort == "current":
            g = data.get("torque_gain")
            if g is None:
                raise ColumnMapError(origin, "torque_gain", None, "columns.current needs one "
                                     "torque gain per joint in N m/A (tau = gain x current)")
            try:
                gain = np.asarray(g, float).reshape(-1)
            except (TypeError, ValueError):
                raise ColumnMapError(origin, "torque_gain", g, "must be a list of numbers "
                                     "(N m/A)") from None
            if gain.size != nv or not np.isfinite(gain).all():
                raise ColumnMapError(origin, "torque_gain", g,
                                     f"needs {nv} finite numbers (N m/A), one per joint")
            if not (gain > 0).all():
                j = int(np.flatnonzero(~(gain > 0))[0])
                raise ColumnMapError(origin, "torque_gain", g,
                                     f"joint {j + 1}'s gain {gain[j]:g} is not > 0: a torque "
                                     "constant is positive N m/A (zero would make every torque "
                                     "zero, a negative one flips its sign)")
        elif "torque_gain" in data:
            raise ColumnMapError(origin, "torque_gain", data["torque_gain"],
                                 "applies to columns.current only; drop it with columns.tau")
        names = data.get("joint_names", [])
        if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
            raise ColumnMapError(origin, "joint_names", names, "must be a list of joint names")
        if names and len(names) != nv:
            raise ColumnMapError(origin, "joint_names", names,
                                 f"{len(names)} names for the {nv} columns of v")
        delim = data.get("delimiter", ",")
        if not isinstance(delim, str) or not delim or (len(delim) != 1 and delim != "whitespace"):
            raise ColumnMapError(origin, "delimiter", delim,
                                 "one character (',', ';', '\\t') or 'whitespace'")
        skip = data.get("skip_rows", 0)
        if not isinstance(skip, int) or isinstance(skip, bool) or skip < 0:
            raise ColumnMapError(origin, "skip_rows", skip, "a whole number of lines >= 0")
        row_width = data.get("row_width")
        if row_width is not None:
            need = 1 + max(i for idx in columns.values() for i in idx)
            if not isinstance(row_width, int) or isinstance(row_width, bool) or \
                    row_width < need:
                raise ColumnMapError(origin, "row_width", row_width,
                                     f"the number of values per row, a whole number >= {need} "
                                     "(the columns the map uses)")
        return cls(columns=columns, scale=scale, torque_gain=gain, joint_names=tuple(names),
                   row_width=row_width,
                   delimiter=None if delim == "whitespace" else delim, skip_rows=skip,
                   units={k: units_in.get(k, _default_unit(k)) for k in columns},
                   origin=str(origin))

    @property
    def width(self) -> int:
        """Columns a data row needs at least."""
        return 1 + max(i for idx in self.columns.values() for i in idx)


def _default_unit(key: str) -> str:
    return next(iter(UNITS[key]))


def _indices(origin: object, key: str, value: Any) -> tuple[int, ...]:
    hint = ("0-based column indices: an integer, a list of integers, or 'start:stop' (stop "
            "excluded, as a Python slice)")
    if isinstance(value, bool):
        raise ColumnMapError(origin, key, value, hint)
    if isinstance(value, int):
        idx: list[int] = [value]
    elif isinstance(value, list) and value and all(
            isinstance(i, int) and not isinstance(i, bool) for i in value):
        idx = list(value)
    elif isinstance(value, str):
        parts = value.split(":")
        try:
            a, b = (int(p) for p in parts)
        except ValueError:
            raise ColumnMapError(origin, key, value, hint) from None
        if b <= a:
            raise ColumnMapError(origin, key, value, f"empty range; {hint}")
        if b - a > MAX_COLUMNS:
            raise ColumnMapError(origin, key, value, f"spans {b - a} columns, more than the "
                                 f"limit of {MAX_COLUMNS}; give the joints' columns")
        idx = list(range(a, b))
    else:
        raise ColumnMapError(origin, key, value, hint)
    if min(idx) < 0:
        raise ColumnMapError(origin, key, value, f"negative index; {hint}")
    if len(set(idx)) != len(idx):
        raise ColumnMapError(origin, key, value, "a column appears twice")
    return tuple(idx)


def _scale(origin: object, key: str, unit: Any, n: int) -> np.ndarray:
    table = UNITS[key]
    units = [_default_unit(key)] * n if unit is None else unit
    if isinstance(units, str):
        units = [units] * n
    if not isinstance(units, list) or len(units) != n:
        raise ColumnMapError(origin, f"units.{key}", unit,
                             f"one unit name, or a list of {n} (one per column)")
    out = []
    for u in units:
        if u not in table:
            raise ColumnMapError(origin, f"units.{key}", unit,
                                 f"unknown unit {u!r}; use {', '.join(table)}")
        out.append(table[u])
    return np.asarray(out, float)


def load_column_map(path: str | Path) -> ColumnMap:
    """Read a column map from a ``.toml`` or ``.json`` file.

    Raises:
        ColumnMapError: No such file, unreadable TOML/JSON, or a bad key (named with its value).
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise ColumnMapError(path, "<file>", str(path), "no such column map; give a .toml or "
                             ".json file (docs/logs.md)")
    suffix = path.suffix.lower()
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ColumnMapError(path, "<file>", str(path), f"cannot be read ({exc})") from None
    if suffix == ".toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            raise ColumnMapError(path, "<file>", str(path), "TOML needs Python 3.11 (tomllib); "
                                 "write the map as JSON") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ColumnMapError(path, "<file>", str(path), f"not valid TOML ({exc})") from None
        except RecursionError:
            raise ColumnMapError(path, "<file>", str(path), "nested too deeply to read; a "
                                 "column map is a few flat tables") from None
    elif suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ColumnMapError(path, "<file>", str(path), f"not valid JSON ({exc})") from None
        except RecursionError:
            raise ColumnMapError(path, "<file>", str(path), "nested too deeply to read; a "
                                 "column map is a few flat tables") from None
    else:
        raise ColumnMapError(path, "<file>", str(path), "use a .toml or .json column map")
    return ColumnMap.from_dict(data, origin=path)


def read_mapped_csv(path: str | Path, columns: ColumnMap | str | Path | dict[str, Any]
                    ) -> JointLog:
    """Read a header-less CSV with a column map into a :class:`~forceobs.JointLog`.

    Repeated time stamps and a last row cut short are dropped (counted in ``source``), units
    converted to SI, torque taken as current x gain when the map says so.

    Raises:
        ColumnMapError: A bad map.
        LogError: The file has fewer columns than the map needs (or not its ``row_width``),
            a non-numeric value or a short row other than the last, NaN, time going back
            (1-based data rows).
    """
    from forceobs.io.series import from_raw

    path = Path(path)
    if isinstance(columns, ColumnMap):
        cmap = columns
    elif isinstance(columns, dict):
        cmap = ColumnMap.from_dict(columns)
    else:
        cmap = load_column_map(columns)
    from forceobs.io.series import check_text_table

    check_text_table(path)
    data, truncated = read_rows(path, cmap)
    if data.size == 0:
        raise LogError(f"no data rows (column map {cmap.origin}, skip_rows={cmap.skip_rows})",
                       path=path)
    if cmap.row_width is not None and data.shape[1] != cmap.row_width:
        raise LogError(f"{data.shape[1]} values per row, but column map {cmap.origin} says "
                       f"row_width = {cmap.row_width}: this file is not in the map's format; "
                       "give the map written for it", path=path)
    if data.shape[1] < cmap.width:
        key, idx = max(cmap.columns.items(), key=lambda kv: max(kv[1]))
        raise LogError(f"{data.shape[1]} columns per row, but column map {cmap.origin} key "
                       f"'columns.{key}' needs column {max(idx)} (0-based); check the map "
                       "against the file", path=path)
    get = {k: data[:, list(idx)] * cmap.scale[k] for k, idx in cmap.columns.items()}
    if cmap.torque_gain is not None:
        tau = get["current"] * cmap.torque_gain
    else:
        tau = get["tau"]
    source: dict[str, Any] = {"format": "csv+columns", "columns": cmap.origin,
                              "units": cmap.units,
                              "file_columns": {k: list(idx) for k, idx in cmap.columns.items()}}
    if cmap.joint_names:
        source["map_joint_names"] = list(cmap.joint_names)
    if truncated:
        source["truncated_rows"] = truncated
    if cmap.torque_gain is not None:
        source["torque"] = "current x torque_gain"
    return from_raw({"t": get["t"][:, 0], "q": get["q"], "v": get["v"], "tau": tau},
                    joint_names=list(cmap.joint_names), source=source)


def read_rows(path: Path, cmap: ColumnMap) -> tuple[np.ndarray, int]:
    """The numeric rows of a header-less CSV, (N, values per row), and how many were dropped.

    A last data row with fewer values than the first, or whose last value is not a number (a
    log stopped mid-write), is dropped (1 is returned). A short, long or non-numeric row anywhere
    else raises :class:`LogError` with its 1-based data row and file line.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body is reported by the caller
            return np.loadtxt(path, delimiter=cmap.delimiter, skiprows=cmap.skip_rows, ndmin=2,
                              comments="#"), 0
    except ValueError:
        pass                                 # find the row below, in the same terms as numpy
    except UnicodeDecodeError as exc:
        raise LogError(f"not a text file ({exc.reason} at byte {exc.start})", path=path) from None
    lines: list[tuple[int, str]] = []
    with open(path, newline="", errors="replace") as fh:
        for number, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].strip()
            if number > cmap.skip_rows and text:
                lines.append((number, text))
    if not lines:
        return np.zeros((0, 0)), 0
    rows = [text.split(cmap.delimiter) for _, text in lines]
    width = len(rows[0])
    bad = None
    for k, fields in enumerate(rows):
        problem = _row_problem(fields, width)
        if problem is not None:
            bad = (k, problem)
            break
    if bad is None:                          # numpy refused something we accept: say so
        raise LogError(f"not a numeric table (column map {cmap.origin})", path=path)
    k, problem = bad
    last = k == len(rows) - 1
    head = rows[k][:-1]
    cut = last and len(rows[k]) <= width and _row_problem(head, len(head)) is None
    if not cut:
        where = "; a header needs skip_rows, another separator needs delimiter" \
            if k == 0 else ""
        raise LogError(f"{problem} (file line {lines[k][0]}, column map {cmap.origin}){where}",
                       path=path, row=k)
    data = np.array([[float(x) for x in fields] for fields in rows[:-1]], float)
    return data.reshape(len(rows) - 1, width), 1


def _row_problem(fields: list[str], width: int) -> str | None:
    """What is wrong with one row's values, or ``None``."""
    if len(fields) != width:
        return f"{len(fields)} values where the rows above have {width}"
    for j, x in enumerate(fields):
        try:
            float(x)
        except ValueError:
            return f"value {x.strip()!r} in column {j} (0-based) is not a number"
    return None
