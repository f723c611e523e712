"""Warnings that point at the user's own line, not at this package's or Gymnasium's.

A warning about a user's input (a library whose guides match none of the scene's tasks)
is raised deep inside ``gym.make``: with a fixed ``stacklevel`` Python attributed it to
Gymnasium's ``registration.py``, a line the user never wrote, and the filter's "once per
location" then keyed on that line, not on the user's call. :func:`warn_user` counts the
frames of this package, of :mod:`agents` and of Gymnasium instead, so the warning names
the first line outside them: the user's ``gym.make(...)``, their script, or the ``pvf``
command. (Python 3.12's ``skip_file_prefixes`` does this; 3.10 and 3.11 lack it.)
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import gymnasium

_HERE = Path(__file__).parent
_INTERNAL = tuple(
    f"{folder}/" for folder in (_HERE, _HERE.parent / "agents", Path(gymnasium.__file__).parent)
)
"""Folders whose frames are not the user's: pvf_gym, agents and gymnasium."""


def user_stacklevel(skip: int = 1) -> int:
    """The ``stacklevel`` at which ``warnings.warn``, called ``skip`` frames below the
    caller of this function, names the first frame outside ``_INTERNAL``."""
    frame = sys._getframe(skip + 1)
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(_INTERNAL):
        frame = frame.f_back
        level += 1
    return level


def warn_user(message: str, category: type[Warning] = UserWarning) -> None:
    """``warnings.warn(message, category)`` attributed to the user's line (module docstring)."""
    warnings.warn(message, category, stacklevel=user_stacklevel(1) + 1)
