"""MuJoCo's warnings as text for the env's ``info``, instead of stdout and ``MUJOCO_LOG.TXT``.

MuJoCo's default warning handler prints the text to stdout and appends it to
``MUJOCO_LOG.TXT`` in the current folder, a file the user did not ask for. ``mj_warning``
counts every warning in ``mjData.warning`` but passes the text to the handler only the first
time a kind occurs after a reset. :class:`WarningCatcher` installs its own handler
(``mujoco.set_mju_user_warning``, MuJoCo's user warning hook) around the calls it guards and
keeps the texts; the previous handler is put back afterwards, so code outside the guarded
calls, another env or the user's own MuJoCo, sees MuJoCo's usual behaviour.

The hook is process-wide: two threads stepping envs at the same moment would exchange
texts. Gymnasium's and SB3's vector envs step in one thread or in separate processes.
MuJoCo errors (``mju_error``) cannot be hooked from Python in MuJoCo 4.0.1 (the bindings
expose the warning hook only) and stay exceptions.
"""

from __future__ import annotations

from types import TracebackType

import mujoco
import numpy as np
from numpy.typing import NDArray


class WarningCatcher:
    """A reusable context manager that collects MuJoCo warning texts while active."""

    def __init__(self) -> None:
        self.texts: list[str] = []
        self._previous: object = None

    def __enter__(self) -> WarningCatcher:
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self.texts.append)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        mujoco.set_mju_user_warning(self._previous)

    def take(self) -> str:
        """The texts caught since the last call, joined by ``"; "`` (``""`` if none)."""
        if not self.texts:
            return ""
        text = "; ".join(self.texts)
        self.texts.clear()
        return text


def counter_text(numbers: NDArray[np.int32], lastinfo: NDArray[np.int32]) -> str:
    """MuJoCo's text for every warning kind counted in ``mjData.warning`` (``""`` if none).

    For a warning that MuJoCo counted without passing its text to the handler (a kind that
    had already occurred since the last reset).
    """
    return "; ".join(
        f"{mujoco.mju_warningText(i, int(lastinfo[i]))} ({int(n)}x)"
        for i, n in enumerate(numbers)
        if n > 0
    )
