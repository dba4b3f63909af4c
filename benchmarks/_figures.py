"""The JSON beside a docs figure: the numbers the docs quote, what they were measured on and the
command that measured them (docs/design.md, Conventions: quoted figures)."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"


def command_line() -> str:
    """This script's command line, relative to the repository (what to run to remake it)."""
    script = Path(sys.argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    args = []
    for a in sys.argv[1:]:
        p = Path(a)
        if p.exists():
            try:
                a = p.resolve().relative_to(ROOT).as_posix()
            except ValueError:
                # the shared data beside the checkout keeps its relative name
                a = ("../shared/data/ur10e" if p.resolve().name == "ur10e" else a)
        args.append(a)
    return "python " + " ".join(shlex.quote(x) for x in [script.as_posix(), *args])


def write(path: Path, values: dict[str, Any], *, data: dict[str, Any] | str,
          samples: dict[str, Any] | str, command: str | dict[str, str] | None = None) -> Path:
    """Write ``values`` (the quoted numbers, in the units the docs print them in) with the data
    and samples they were measured on and the command, to ``path`` (a ``.json`` beside the
    figure or under ``docs/figures/numbers/``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"command": command or command_line(), "data": data, "samples": samples,
           "values": values}
    path.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {path}")
    return path
