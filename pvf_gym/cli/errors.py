"""The one way a ``pvf`` command reports a user error: one line on stderr, exit status 2."""

from __future__ import annotations

import sys
from typing import NoReturn


def usage_error(prog: str, message: str) -> NoReturn:
    """Print ``prog: message`` on one line to stderr and exit 2, argparse's status for bad input.

    A user error (a bad flag, file or folder) is not a bug, so it gets no traceback; the
    message is folded to one line whatever line breaks it carries.
    """
    print(f"{prog}: {' '.join(str(message).split())}", file=sys.stderr)
    raise SystemExit(2)
