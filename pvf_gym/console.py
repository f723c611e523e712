"""The ``pvf`` console script's entry point, which imports the CLI only when it runs.

``multiprocessing``'s spawn start method re-imports the parent's main script in every
worker (as ``__mp_main__``) before it unpickles the work. For the ``pvf`` script that
import is this module, so a benchmark worker no longer loads :mod:`pvf_gym.cli`, whose
subcommands import the report's plotting libraries (matplotlib, PIL): about 26 MB of
resident memory per worker that no worker uses.
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pvf`` with ``argv`` (default: the command line): :func:`pvf_gym.cli.main`."""
    from pvf_gym.cli import main as cli_main

    return cli_main(argv)
