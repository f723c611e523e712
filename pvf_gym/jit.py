"""numba helpers: calling a compiled function without type dispatch, calling a C function
by its address, and keeping caches honest.

A numba dispatcher works out the numba type of every argument on each call before it
picks the compiled version. For plain arrays that is fast, but for the named tuples of
:mod:`pvf_gym.control.interface` it walks every field in Python: measured here, about 6 µs
per call, three times the controller tick itself. The env calls the same function with the
same argument types for its whole life, so it looks the compiled version up once and calls
its entry point directly, which only unboxes the arguments.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def bound_entry_point(dispatcher: Any, example_args: Sequence[Any]) -> Callable[..., Any]:
    """The compiled entry point of ``dispatcher`` for the types of ``example_args``.

    Compiles (or loads from the cache) the version for those types without running it.
    Later calls must pass arguments of exactly those types; anything else is undefined, so
    this is only for a caller that binds its arguments once, as the env does.
    """
    signature = tuple(dispatcher.typeof_pyval(a) for a in example_args)
    dispatcher.compile(signature)
    return dispatcher.overloads[signature].entry_point


def void_caller(kinds: str) -> Any:
    """A numba intrinsic ``call(fn_address, args_tuple)`` for the C function ``void f(...)``.

    ``kinds`` has one letter per C argument: ``p`` a pointer, ``i`` a C ``int``, ``d`` a
    ``double``. Pointers and ints arrive as integers (an address, ``array.ctypes.data``) and
    are converted to those types before the call; doubles arrive as floats. An address is a
    plain integer, so a compiled loop that calls through it stays cacheable on disk: MuJoCo's
    functions (:mod:`pvf_gym.scene.native`) and compiled assistance plug-ins
    (:mod:`pvf_gym.assist.plugins`) are called this way.
    """
    i8p = ir.IntType(8).as_pointer()
    i32 = ir.IntType(32)
    c_types = {"p": i8p, "i": i32, "d": ir.DoubleType()}
    fnty = ir.FunctionType(ir.VoidType(), [c_types[k] for k in kinds])

    @intrinsic
    def call(typingctx: Any, fn: Any, args: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
            fn_addr, tup = llargs
            values = []
            for j, kind in enumerate(kinds):
                v = builder.extract_value(tup, j)
                if kind == "p":
                    v = builder.inttoptr(v, i8p)
                elif kind == "i":
                    v = builder.trunc(v, i32)
                values.append(v)
            builder.call(builder.inttoptr(fn_addr, fnty.as_pointer()), values)
            return context.get_dummy_value()

        return types.void(fn, args), codegen

    return call


SOURCE_STAMP = "pvf_gym_sources.sha256"
"""File in ``pvf_gym/__pycache__`` holding the hash of the sources the caches were built from."""


COMPILED_PARTS = ("assist", "control", "envs", "guides", "scene")
"""The subpackages whose numba functions call each other; a change anywhere in them counts."""


def drop_stale_caches(
    package_dir: Path | None = None, parts: Sequence[str] = COMPILED_PARTS
) -> bool:
    """Delete numba's on-disk caches of this package if any of its sources changed.

    numba keys a cached function on its own file's time stamp only: a change to a function
    it calls in another file (the controller tick, inlined into the env's physics loop) is
    not seen, and the old machine code keeps running. (Found here: the physics loop kept an
    old tick after ``kernel.py`` changed, and the env quietly disagreed with the reference.)
    So the package hashes the sources of ``parts`` at import and clears every
    ``*.nbi``/``*.nbc`` when the hash differs from the one stored beside them (a change
    elsewhere, in the CLI say, costs no recompilation). Returns whether it cleared.
    Read-only installs are left alone.
    """
    root = Path(__file__).parent if package_dir is None else Path(package_dir)
    digest = hashlib.sha256()
    sources = sorted(p for part in parts for p in (root / part).rglob("*.py"))
    for path in sources:
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    stamp = root / "__pycache__" / SOURCE_STAMP
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return False
        for cached in (*root.rglob("__pycache__/*.nbi"), *root.rglob("__pycache__/*.nbc")):
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return False
    return True
