"""Every ``--help`` of ``pvf`` shows each option's default.

argparse's ``ArgumentDefaultsHelpFormatter`` would need to be passed to every subparser
(each subcommand's module creates its own) and shows nothing for an option without help
text; it also prints ``(default: None)`` for options whose absence means something else.
:func:`show_defaults` walks the finished parser tree once instead and appends
``(default: X)`` to every option whose default is a value, adding the text to options that
had none. Help that already names its default (``default 500000``, ``default: uniform``)
is left as it is.
"""

from __future__ import annotations

import argparse
import os
from typing import Any


def _shown(default: Any) -> str | None:
    """The default as the user would type it, or None when there is nothing to show."""
    if default is None or default is False or default is argparse.SUPPRESS:
        return None
    if isinstance(default, (list, tuple)):
        if not default:
            return None
        if all(isinstance(v, (int, float)) for v in default) and len(default) == 2:
            return "x".join(str(v) for v in default)  # a WIDTHxHEIGHT size
        return ",".join(str(v) for v in default)
    if isinstance(default, os.PathLike):
        return os.fspath(default)
    return str(default)


def parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and every subcommand's parser below it, depth first."""
    found = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                found += parsers(sub)
    return found


def show_defaults(parser: argparse.ArgumentParser) -> None:
    """Append ``(default: X)`` to every option's help in ``parser``'s tree (see the module)."""
    for p in parsers(parser):
        for action in p._actions:
            if not action.option_strings or action.help is argparse.SUPPRESS:
                continue
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            shown = _shown(action.default)
            help_text = action.help or ""
            if shown is None or "default" in help_text.lower():
                continue
            suffix = f"(default: {shown})".replace("%", "%%")
            action.help = f"{help_text} {suffix}" if help_text else suffix
