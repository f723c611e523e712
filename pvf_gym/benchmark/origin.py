"""Where an operator's or env's exception came from, in the project's words.

An exception raised deep inside a dependency (scipy, numpy, torch) carries that
dependency's message, which says nothing of the scene or the task: ``x must be strictly
increasing sequence`` from scipy's spline, for a person's route that repeats a point. The
benchmark then names the last function of the project (or the user's own code) on the
traceback, the thing that was being done, and the dependency it called, so the one line
points at the caller to look at.
"""

from __future__ import annotations

import sysconfig
from pathlib import Path
from types import TracebackType

PROJECT_PACKAGES = ("pvf_gym", "agents")
"""Top-level packages that are this project's code wherever they are installed."""


def _library_dirs() -> tuple[Path, ...]:
    """Folders of installed packages and of the standard library."""
    paths = sysconfig.get_paths()
    dirs = {paths[k] for k in ("purelib", "platlib", "stdlib", "platstdlib") if k in paths}
    return tuple(Path(d).resolve() for d in dirs)


def _is_dependency(module: str, filename: str, libraries: tuple[Path, ...]) -> bool:
    """A frame of a dependency: installed or standard-library code that is not the project's."""
    if module.split(".")[0] in PROJECT_PACKAGES or module == "__main__":
        return False
    try:
        path = Path(filename).resolve()
    except (OSError, RuntimeError):
        return False
    return any(path.is_relative_to(d) for d in libraries) or filename.startswith("<")


def dependency_origin(tb: TracebackType | None) -> tuple[str, str] | None:
    """``("<function> (<module>, line N)", "<dependency>")``: the project's caller, or None.

    None when the exception was raised in the project's or the user's own code (its message
    is then already in their words) or when no such caller is on the traceback.
    """
    frames = []
    while tb is not None:
        frame = tb.tb_frame
        frames.append((str(frame.f_globals.get("__name__", "")), frame.f_code, tb.tb_lineno))
        tb = tb.tb_next
    if not frames:
        return None
    libraries = _library_dirs()
    deps = [_is_dependency(m, c.co_filename, libraries) for m, c, _ in frames]
    if not deps[-1]:
        return None
    own = [i for i, dep in enumerate(deps) if not dep]
    if not own:
        return None
    module, code, line = frames[own[-1]]
    called = frames[own[-1] + 1][0]
    dependency = ".".join(called.split(".")[:2]) or "a dependency"
    name = getattr(code, "co_qualname", code.co_name)
    return f"{name} ({module}, line {line})", dependency
