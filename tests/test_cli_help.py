"""Every option has a help line, and every sub-command's help ends with examples that parse."""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from forceobs.cli import build_parser
from forceobs.cli.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]


def _commands(parser: argparse.ArgumentParser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name), sub
                yield from _commands(sub, (*prefix, name))


def test_every_option_has_a_help_line():
    missing = [(" ".join(path), a.option_strings or a.dest)
               for path, sub in _commands(build_parser()) for a in sub._actions
               if a.help is None and not isinstance(a, argparse._SubParsersAction)]
    assert missing == []


def test_every_top_level_command_shows_examples(capsys):
    parser = build_parser()
    top = [path[0] for path, _ in _commands(parser) if len(path) == 1]
    for name in top:
        with pytest.raises(SystemExit):
            parser.parse_args([name, "--help"])
        out = capsys.readouterr().out
        assert "\nexamples:\n  forceobs " + name in out, name


def _example_lines(text: str) -> list[list[str]]:
    joined = re.sub(r"\\\n\s*", " ", text)
    out = []
    for line in joined.splitlines():
        words = shlex.split(line.strip().split("   ")[0])  # the text after 3 spaces is a note
        assert words[0] == "forceobs", line
        out.append(words[1:])
    return out


@pytest.mark.parametrize("command", sorted(EXAMPLES))
def test_examples_parse_and_name_shipped_files(command):
    parser = build_parser()
    for argv in _example_lines(EXAMPLES[command]):
        parser.parse_args(argv)  # a usage error raises (exit 2 at the command line)
        for word in argv:
            if word.startswith("examples/"):
                assert (ROOT / word).exists(), word
