"""Every `acceldrive` subcommand (and sub-subcommand) answers --help with exit 0."""

from __future__ import annotations

import argparse

import pytest

from acceldrive.cli import build_parser, main


def _paths(parser: argparse.ArgumentParser, prefix: list[str]) -> list[list[str]]:
    out = [prefix]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _paths(sub, prefix + [name])
    return out


PATHS = _paths(build_parser(), [])


@pytest.mark.parametrize("path", PATHS, ids=[" ".join(p) or "acceldrive" for p in PATHS])
def test_help(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(path + ["--help"])
    assert exc.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_every_tool_listed():
    top = {p[0] for p in PATHS if p}
    assert {"protocol", "demo"} <= top


def test_unknown_command_is_an_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
