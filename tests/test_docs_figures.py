"""The figures the docs quote come from the scripts that measure them (docs/design.md,
Conventions: quoted figures): (a) every marker names a key of a JSON under docs/figures/ and
the quoted number is its value at the printed digits; (b) the fast commands, rerun, give the
values their JSON holds."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from decimal import Decimal
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
PAGES = (sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
         + sorted((ROOT / "robots").glob("*/README.md")))
MARKER = re.compile(r"<!--\s*figure:\s*(\S+)\s+(.+?)\s*-->")
#: a number not inside a word (``tool0``, ``wrist_1``); a sign only after a space or bracket
NUMBER = re.compile(r"(?<![\w.])(?:(?<=[\s(|*`])-)?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def lookup(doc: dict[str, Any], key: str) -> Any:
    """The value at a dotted key under ``values`` (list items by index); KeyError if none."""
    v: Any = doc["values"]
    for part in key.split("."):
        v = v[int(part)] if isinstance(v, list) else v[part]
    return v


def matches(quoted: str, value: Any) -> bool:
    """Whether the printed number ``quoted`` is ``value`` at the digits it is printed with."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    half = Decimal(1).scaleb(Decimal(quoted).as_tuple().exponent) / 2
    return abs(Decimal(repr(float(value))) - Decimal(quoted)) <= half * Decimal("1.000001")


def problems(text: str, page: str, figures: Path = FIGURES) -> list[str]:
    """Every marker of ``text`` whose file or key is missing or whose quote is not the value
    (the quote: the numbers before it, after the previous marker, in its paragraph)."""
    out, cache = [], {}
    start = 0
    for m in MARKER.finditer(text):
        # the quote: the text since the previous marker, within the paragraph
        where = f"{page}:{text.count(chr(10), 0, m.start()) + 1} {m[1]} {m[2]}"
        para = text.rfind("\n\n", 0, m.start())
        before = text[max(start, para + 2 if para >= 0 else 0):m.start()]
        start = m.end()
        path = figures / m[1]
        if not path.is_file():
            out.append(f"{where}: no such file")
            continue
        doc = cache.setdefault(path, json.loads(path.read_text()))
        try:
            values = [lookup(doc, key) for key in m[2].split()]
        except (KeyError, IndexError, ValueError, TypeError):
            out.append(f"{where}: no such key")
            continue
        if len(values) == 1 and isinstance(values[0], str):
            if not before.rstrip(" `*").endswith(values[0]):
                out.append(f"{where}: the text before it is not {values[0]!r}")
            continue
        flat = [x for v in values for x in (v if isinstance(v, list) else [v])]
        numbers = NUMBER.findall(before)[-len(flat):] if flat else []
        if len(numbers) < len(flat) or not all(
                matches(q, v) for q, v in zip(numbers, flat, strict=True)):
            out.append(f"{where}: quotes {numbers}, the JSON holds {flat}")
    return out


def markers() -> list[tuple[Path, str]]:
    return [(p, m) for p in PAGES for m in MARKER.findall(p.read_text())]


def test_every_quoted_figure_is_its_json_value():
    assert len(markers()) > 40                 # the docs quote through markers
    found = [p for page in PAGES for p in problems(page.read_text(), page.name)]
    assert not found, "\n".join(found)


def test_a_changed_number_or_key_is_caught():
    text = (ROOT / "docs" / "real-robots.md").read_text()
    m = next(m for m in re.finditer(
        r"(?<![\d.])(\d+)\.(\d+)( N)?\s*<!--\s*figure:\s*(\S+)\s+([\w.]+)\s*-->", text)
        if isinstance(lookup(json.loads((FIGURES / m[4]).read_text()), m[5]), float))
    assert problems(m[0], "page") == []
    # the last printed digit one up, and a wrong key: both reported
    up = f"{m[1]}.{int(m[2]) + 1:0{len(m[2])}d}"
    assert len(problems(m[0].replace(f"{m[1]}.{m[2]}", up, 1), "page")) == 1
    assert "no such key" in problems(f"1.0 <!-- figure: {m[4]} nope -->", "page")[0]
    assert "no such file" in problems("1.0 <!-- figure: nope.json x -->", "page")[0]
    # one number of a row that quotes several
    row = next(line for line in text.splitlines() if "ghost-vs-gain.json moving_N" in line)
    assert problems(row, "page") == []
    assert len(problems(row.replace("| 9.03 |", "| 9.04 |"), "page")) == 1


def test_precision_is_the_printed_one():
    assert matches("9.17", 9.1749) and not matches("9.17", 9.1751)
    assert matches("92", 92.4) and not matches("92", 92.6)
    assert matches("1e-3", 0.00104) and not matches("1e-3", 0.0016)
    assert not matches("9.17", "9.17")


def test_every_figure_has_its_json():
    pngs = sorted(FIGURES.rglob("*.png"))
    assert pngs
    for png in pngs:
        assert png.with_suffix(".json").is_file(), f"{png} has no JSON beside it"
    for path in FIGURES.rglob("*.json"):
        doc = json.loads(path.read_text())
        assert {"command", "data", "samples", "values"} <= set(doc), path
        assert doc["values"], path


# (b) the fast commands rerun ------------------------------------------------------------------

def _load(name: str):
    """A module of benchmarks/ by its file: that folder never goes on ``sys.path`` (a script's
    name there could shadow a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _docs_numbers():
    _load("_figures")
    return _load("docs_numbers")


def _same(fresh: Any, stored: Any, where: str) -> list[str]:
    """Differences beyond the printed digits between fresh and stored values."""
    if isinstance(stored, dict):
        return [d for k in stored for d in _same(fresh.get(k), stored[k], f"{where}.{k}")]
    if isinstance(stored, list):
        if not isinstance(fresh, list) or len(fresh) != len(stored):
            return [f"{where}: {fresh} != {stored}"]
        return [d for i, (a, b) in enumerate(zip(fresh, stored, strict=True))
                for d in _same(a, b, f"{where}.{i}")]
    if isinstance(stored, float):
        # both come from the same printed output: equal within one unit of its last digit
        return [] if fresh is not None and abs(fresh - stored) <= 1e-9 + 10 ** (
            Decimal(repr(stored)).as_tuple().exponent) else [f"{where}: {fresh} != {stored}"]
    return [] if fresh == stored else [f"{where}: {fresh} != {stored}"]


def _stored(topic: str) -> dict[str, Any]:
    return json.loads((FIGURES / "numbers" / f"{topic}.json").read_text())


def test_excite_on_the_panda_gives_its_json():
    fresh = _docs_numbers().excite_panda(Path("."))
    stored = _stored("excite-panda")
    assert fresh["command"] == stored["command"]
    assert not _same(fresh["values"], stored["values"], "excite-panda")


def test_check_on_the_ur10e_ptp_run_gives_its_json(ur10e_data):
    dn = _docs_numbers()
    for topic, measure, run in (("ur10e-check", dn.ur10e_check, "ptp"),
                                ("ur10e-pairing", dn.ur10e_pairing, "ur10e")):
        fresh = measure(ur10e_data, only=[run])
        stored = _stored(topic)
        assert fresh["command"][run] == stored["command"][run]
        assert fresh["values"][run]["ghost_N"] > 0
        assert not _same(fresh["values"][run], stored["values"][run], f"{topic}.{run}")


@pytest.mark.parametrize("key", ["command", "data", "samples"])
def test_the_numbers_json_say_how_they_were_measured(key):
    for path in (FIGURES / "numbers").glob("*.json"):
        assert json.loads(path.read_text())[key], path
