"""The rules of dependency in docs/design.md, checked on every import of src/forceobs.

The table is read from docs/design.md itself, so the page and this test cannot drift apart. Every
``import`` and ``from ... import`` is collected with :mod:`ast`: at module level, inside functions
and under ``if TYPE_CHECKING:`` (a type is a dependency too); relative imports are resolved. The
checker is first run on a small synthetic tree that breaks each rule once, so that it is known to
fail when a rule is broken.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "forceobs"
DESIGN = ROOT / "docs" / "design.md"

#: What a package ``__init__.py`` may define beyond re-exports: the lazy import of PEP 562.
INIT_ALLOWED_DEFS = {"__getattr__", "__dir__"}


@dataclass(frozen=True)
class Import:
    """One imported module (or name of a module) in one module of the tree."""

    module: str  # the importing module, dotted (``forceobs.io.log``)
    target: str  # the imported module, dotted; for ``from m import n``: ``m.n`` if a module
    name: str | None  # the name taken from ``target`` by ``from ... import``, if not a module
    line: int
    function: bool  # inside a function
    type_only: bool  # under ``if TYPE_CHECKING:``


# ---------------------------------------------------------------------------- the table


def read_rules(text: str) -> dict[str, set[str]]:
    """The table under "## Rules of dependency": folder key -> the keys it may import.

    Keys are written as in the table without the backticks: ``model/`` (a folder and everything in
    it), ``io/files`` (one module), ``errors`` (a top-level module). A cell's backticked names are
    the keys; text in parentheses is the reason and is skipped; ``all of the above`` stands for
    every key of the earlier rows and ``everything`` for every key; a folder brings the parts of it
that have rows of their own (``io/`` brings ``io/files``). A sentence
    "`a`, `b` ... sit below every folder" after the table adds those keys to every row.
    """
    section = text.split("## Rules of dependency", 1)[1].split("\n## ", 1)[0]
    rows: list[tuple[list[str], str]] = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("|") or len(cells) != 2 or cells[0] in ("folder", "---"):
            continue
        rows.append((re.findall(r"`([^`]+)`", cells[0]), cells[1]))
    rules: dict[str, set[str]] = {}
    for keys, cell in rows:
        bare = re.sub(r"\([^)]*\)", "", cell)
        allowed = set(re.findall(r"`([^`]+)`", bare))
        if "all of the above" in bare:
            allowed |= set(rules)
        if "everything" in bare:
            allowed.add("*")
        for key in keys:
            rules[key] = set(allowed)
    every = set(rules)
    for key, allowed in rules.items():  # a folder brings its parts that have rows of their own
        allowed |= {k for k in every - {key} for a in list(allowed)
                    if a.endswith("/") and k.startswith(a)}
    below = re.search(r"\n((?:`[^`]+`(?:, | and )?)+) sit below every folder", section)
    base = set(re.findall(r"`([^`]+)`", below.group(1))) if below else set()
    for key, allowed in rules.items():
        if "*" in allowed:
            allowed.discard("*")
            allowed |= every
        allowed |= base
        unknown = allowed - every
        assert not unknown, f"design.md: row {key!r} names {sorted(unknown)}, not rows of the table"
    return rules


def key_of(module: str, keys: Iterable[str], package: str = "forceobs") -> str | None:
    """The table key a dotted module falls under: the longest matching folder or module."""
    rel = module.removeprefix(package).lstrip(".").replace(".", "/") or "__init__"
    best = None
    for key in keys:
        folder = key.endswith("/")
        hit = rel.startswith(key) or rel + "/" == key if folder else rel == key
        if hit and (best is None or len(key) > len(best)):
            best = key
    return best


# ---------------------------------------------------------------------------- the imports


def modules_of(src: Path) -> dict[str, Path]:
    """Dotted name -> file of every module and package under ``src`` (``src`` is the package)."""
    out = {}
    for path in sorted(src.rglob("*.py")):
        parts = list(path.relative_to(src.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(modules: dict[str, Path], package: str = "forceobs") -> list[Import]:
    """Every import of a module of ``package`` by a module of ``modules``."""
    found: list[Import] = []
    for module, path in modules.items():
        here = module if path.name == "__init__.py" else module.rpartition(".")[0]

        def visit(node: ast.AST, function: bool, type_only: bool,
                  module: str = module, here: str = here) -> None:
            for child in ast.iter_child_nodes(node):
                in_function = function or isinstance(child, (ast.FunctionDef,
                                                             ast.AsyncFunctionDef, ast.Lambda))
                if isinstance(child, ast.Import):
                    for alias in child.names:
                        found.append(Import(module, alias.name, None, child.lineno,
                                            function, type_only))
                elif isinstance(child, ast.ImportFrom):
                    if child.level:
                        base = here.split(".")[: len(here.split(".")) - child.level + 1]
                        source = ".".join(base + ([child.module] if child.module else []))
                    else:
                        source = child.module or ""
                    for alias in child.names:
                        sub = f"{source}.{alias.name}"
                        if sub in modules:
                            found.append(Import(module, sub, None, child.lineno, function,
                                                type_only))
                        else:
                            found.append(Import(module, source, alias.name, child.lineno,
                                                function, type_only))
                if isinstance(child, ast.If) and _is_type_checking(child.test):
                    for part in child.body:
                        visit(ast.Module(body=[part], type_ignores=[]), in_function, True)
                    for part in child.orelse:
                        visit(ast.Module(body=[part], type_ignores=[]), in_function, type_only)
                else:
                    visit(child, in_function, type_only)

        visit(ast.parse(path.read_text(), str(path)), False, False)
    return [i for i in found if i.target == package or i.target.startswith(package + ".")]


# ---------------------------------------------------------------------------- the checks


def layer_violations(imports: Iterable[Import], rules: dict[str, set[str]],
                     package: str = "forceobs") -> list[str]:
    """Imports that the table does not allow, as ``module:line -> target`` lines."""
    out = []
    for imp in imports:
        src, dst = key_of(imp.module, rules, package), key_of(imp.target, rules, package)
        if src is None or dst is None:
            out.append(f"{imp.module}:{imp.line} -> {imp.target}: not under any row of the table")
        elif src != dst and dst not in rules[src]:
            out.append(f"{imp.module}:{imp.line} -> {imp.target} ({src} may not import {dst})")
    return out


def private_imports(imports: Iterable[Import]) -> list[str]:
    """Imports of a name starting with an underscore (not a dunder) from another module."""
    def private(part: str) -> bool:
        return part.startswith("_") and not part.endswith("__")

    out = []
    for imp in imports:
        if imp.target == imp.module:
            continue
        if imp.name is not None and private(imp.name):
            out.append(f"{imp.module}:{imp.line} imports {imp.target}.{imp.name}")
        elif imp.name is None:
            # a private module may be imported by the modules of its own package only
            parts = imp.target.split(".")
            for i, part in enumerate(parts):
                owner = ".".join(parts[:i])
                if private(part) and not (imp.module + ".").startswith(owner + "."):
                    out.append(f"{imp.module}:{imp.line} imports private module {imp.target}")
                    break
    return out


def private_attributes(modules: dict[str, Path], package: str = "forceobs") -> list[str]:
    """``m._name`` where ``m`` is a module of the package bound by ``import`` in that file."""
    out = []
    for module, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        bound: dict[str, str] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith(package):
                        bound[alias.asname or alias.name.split(".")[0]] = alias.name
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(package):
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in modules:
                        bound[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and node.attr.startswith("_")
                    and not node.attr.endswith("__") and bound[node.value.id] != module):
                out.append(f"{module}:{node.lineno} uses {bound[node.value.id]}.{node.attr}")
    return out


def init_definitions(modules: dict[str, Path]) -> list[str]:
    """What a package's ``__init__.py`` does beyond re-exporting: a class, a function other than
    the lazy import's, or any statement but imports, name assignments and the docstring."""
    out = []
    for module, path in modules.items():
        if path.name != "__init__.py":
            continue
        for i, node in enumerate(ast.parse(path.read_text(), str(path)).body):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                if node.name not in INIT_ALLOWED_DEFS or isinstance(node, ast.ClassDef):
                    out.append(f"{module}:{node.lineno} defines {node.name}")
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                if not all(isinstance(t, ast.Name) for t in targets):
                    out.append(f"{module}:{node.lineno} assigns to more than a name")
            elif isinstance(node, ast.If) and _is_type_checking(node.test):
                continue
            elif not (isinstance(node, (ast.Import, ast.ImportFrom)) or (i == 0 and isinstance(
                    node, ast.Expr) and isinstance(node.value, ast.Constant))):
                out.append(f"{module}:{node.lineno} runs a {type(node).__name__} statement")
    return out


def graph_of(imports: Iterable[Import]) -> dict[str, set[str]]:
    """Module -> the modules it imports when run (``TYPE_CHECKING`` imports left out)."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        graph.setdefault(imp.module, set())
        if not imp.type_only and imp.target != imp.module:
            graph[imp.module].add(imp.target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    nodes = sorted(set(graph) | {t for ts in graph.values() for t in ts})
    for start in nodes:
        if start in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.append(top)
                        if top == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return sorted(found)


# ---------------------------------------------------------------------------- the checker


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


SYNTHETIC_DESIGN = """# design

## Rules of dependency

| folder | may import |
| --- | --- |
| `errors` | the standard library |
| `low/` | `errors` |
| `low/sub/` | `low/` (the parent, `top/` is not a key here) |
| `mid/` | `low/` |
| `top/` | all of the above |
| `cli/` | everything |

`errors` sit below every folder: any module may import them.

## Conventions
"""


def test_the_table_is_read_as_written() -> None:
    rules = read_rules(SYNTHETIC_DESIGN)
    assert rules == {
        "errors": {"errors"},
        "low/": {"errors"},
        "low/sub/": {"low/", "errors"},
        "mid/": {"errors", "low/", "low/sub/"},
        "top/": {"errors", "low/", "low/sub/", "mid/"},
        "cli/": {"errors", "low/", "low/sub/", "mid/", "top/", "cli/"},
    }
    assert key_of("pkg.low.sub.m", rules, "pkg") == "low/sub/"
    assert key_of("pkg.low.m", rules, "pkg") == "low/"
    assert key_of("pkg.low", rules, "pkg") == "low/"
    assert key_of("pkg.errors", rules, "pkg") == "errors"
    assert key_of("pkg.errorsx", rules, "pkg") is None
    with pytest.raises(AssertionError, match="nowhere"):
        read_rules(SYNTHETIC_DESIGN.replace("| `low/` | `errors` |", "| `low/` | `nowhere/` |"))


def test_the_checker_finds_each_broken_rule(tmp_path: Path) -> None:
    src = tmp_path / "pkg"
    _write(src, {
        "__init__.py": "from pkg.top.a import run\n",
        "errors.py": "",
        "low/__init__.py": "def helper():\n    pass\nimport os\nos.getcwd()\n",
        "low/a.py": ("from pkg import errors\n"
                     "def f():\n    from pkg.top import a\n"  # upward, inside a function
                     "    from .b import _hidden\n"),  # private name, relative import
        "low/b.py": ("from typing import TYPE_CHECKING\n"
                     "if TYPE_CHECKING:\n    from pkg.top.a import T\n"
                     "def g():\n    from . import c\n"),
        "low/c.py": "import pkg.low.b\n",  # b -> c -> b: a cycle through a function
        "low/sub/x.py": "from ..a import f\nfrom pkg.low.sub import _y\n",
        "low/sub/_y.py": "",
        "top/__init__.py": "",
        "top/a.py": "from pkg.low import a\nfrom pkg.low.sub import _y\nfrom pkg.low import b\n"
                    "b._secret\n",
        "cli/m.py": "from pkg.top import a\n",
    })
    rules = read_rules(SYNTHETIC_DESIGN)
    modules = modules_of(src)
    imports = imports_of(modules, "pkg")
    bad = layer_violations(imports, rules, "pkg")
    assert bad == [
        "pkg:1 -> pkg.top.a: not under any row of the table",
        "pkg.low.a:3 -> pkg.top.a (low/ may not import top/)",
        "pkg.low.b:3 -> pkg.top.a (low/ may not import top/)",
    ]
    assert private_imports(imports) == [
        "pkg.low.a:4 imports pkg.low.b._hidden",
        "pkg.top.a:2 imports private module pkg.low.sub._y",
    ]
    assert private_attributes(modules, "pkg") == ["pkg.top.a:4 uses pkg.low.b._secret"]
    assert init_definitions(modules) == ["pkg.low:1 defines helper",
                                         "pkg.low:4 runs a Expr statement"]
    graph = graph_of(imports)
    # a <-> top.a through a function-level import; b <-> c; b -> top.a is TYPE_CHECKING only
    assert cycles(graph) == [["pkg.low.a", "pkg.top.a"], ["pkg.low.b", "pkg.low.c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


# ---------------------------------------------------------------------------- the tree


@pytest.fixture(scope="module")
def tree() -> tuple[dict[str, Path], list[Import]]:
    modules = modules_of(SRC)
    return modules, imports_of(modules)


def test_every_import_follows_the_table(tree: tuple[dict[str, Path], list[Import]]) -> None:
    modules, imports = tree
    rules = read_rules(DESIGN.read_text())
    assert len(imports) > 500  # the walk saw the tree
    assert any(i.function for i in imports) and any(i.type_only for i in imports)
    assert layer_violations(imports, rules) == []


def test_no_module_takes_a_private_name(tree: tuple[dict[str, Path], list[Import]]) -> None:
    modules, imports = tree
    assert private_imports(imports) + private_attributes(modules) == []


def test_package_inits_only_re_export(tree: tuple[dict[str, Path], list[Import]]) -> None:
    modules, _ = tree
    assert init_definitions(modules) == []


def test_no_import_cycle(tree: tuple[dict[str, Path], list[Import]]) -> None:
    _, imports = tree
    assert cycles(graph_of(imports)) == []


def test_cyclonedds_only_in_the_dds_modules(tree: tuple[dict[str, Path], list[Import]]) -> None:
    modules, _ = tree
    users = set()
    for module, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] == "cyclonedds" for n in names):
                users.add(module)
    assert users <= {"forceobs.live.messages", "forceobs.live.dds"}
