"""``pvf --version`` and the help of every subcommand: defaults shown, no internal references."""

from __future__ import annotations

import argparse
import importlib.metadata
import re

import pytest

import pvf_gym
from pvf_gym.cli import build_parser, main
from pvf_gym.cli.help_text import parsers


def test_version_prints_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"pvf {pvf_gym.__version__}"
    assert importlib.metadata.version("pvf_gym") == pvf_gym.__version__


def _options() -> list[tuple[str, argparse.Action, str]]:
    """(parser prog, option, its help as printed) for every option of every subcommand."""
    found = []
    for parser in parsers(build_parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if action.option_strings and not isinstance(action, argparse._HelpAction):
                found.append((parser.prog, action, formatter._expand_help(action)))
    return found


def test_every_help_shows_each_option_default() -> None:
    options = _options()
    progs = {prog for prog, _, _ in options}
    # Every subcommand is covered, nested ones too.
    assert {"pvf benchmark", "pvf demo", "pvf stability", "pvf operators eval"} <= progs
    assert "pvf guides learn" in progs and "pvf demos record" in progs
    missing = [
        f"{prog} {action.option_strings[0]} (default {action.default!r})"
        for prog, action, text in options
        if action.default not in (None, False, [], ())
        and not isinstance(action, argparse._VersionAction)
        and "default" not in text.lower()
    ]
    assert not missing, missing


def test_defaults_are_shown_as_typed() -> None:
    helps = {(prog, a.option_strings[0]): text for prog, a, text in _options()}
    assert helps[("pvf demo", "--seed")].endswith("(default: 0)")
    assert helps[("pvf demo", "--out")].endswith("(default: runs/demo)")
    assert helps[("pvf stability", "--trials")].endswith("(default: 200)")


def test_no_help_text_refers_to_issues() -> None:
    texts = [text for _, _, text in _options()]
    texts += [p.description or "" for p in parsers(build_parser())]
    sub = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    texts += [c.help or "" for c in sub[0]._choices_actions]
    offending = [t for t in texts if re.search(r"\bissue\b", t, re.IGNORECASE)]
    assert not offending, offending
