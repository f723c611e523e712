"""MuJoCo's C functions called straight from numba-compiled loops.

The env's physics loop runs ten physics steps per operator step, each with a controller
tick between ``mj_step1`` and ``mj_step2``. Calling MuJoCo through its Python bindings
costs a few µs per call, more than the whole controller. Here the addresses of the C
functions in the very ``libmujoco`` the bindings loaded are handed to compiled code as
plain integers, and small numba intrinsics call them. Integers (rather than ctypes
function objects) keep the compiled loop cacheable on disk and cheap to dispatch.

Every ``*_ptr`` argument is an address: ``model._address``, ``data._address`` or
``array.ctypes.data`` of a C-contiguous float64 array.
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path
from typing import NamedTuple

import mujoco

from pvf_gym.jit import void_caller


class MujocoFunctions(NamedTuple):
    """Addresses of the C functions the compiled loop calls (see the signatures below)."""

    step1: int
    """``void mj_step1(const mjModel* m, mjData* d)``"""
    step2: int
    """``void mj_step2(const mjModel* m, mjData* d)``"""
    mul_m: int
    """``void mj_mulM(const mjModel* m, const mjData* d, mjtNum* res, const mjtNum* vec)``:
    res = M vec with MuJoCo's sparse M, so the dense matrix is never formed"""
    jac_site: int
    """``void mj_jacSite(m, d, mjtNum* jacp, mjtNum* jacr, int site)``"""
    solve_m: int
    """``void mj_solveM(const mjModel* m, mjData* d, mjtNum* x, const mjtNum* y, int n)``:
    x = M⁻¹ y for ``n`` row vectors, with the factorisation ``mj_step1`` already made"""


def _library_path() -> Path:
    """The libmujoco shared library shipped inside the mujoco wheel."""
    folder = Path(mujoco.__file__).parent
    candidates = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not candidates:
        raise FileNotFoundError(f"no libmujoco shared library found in {folder}")
    return candidates[0]


@cache
def mujoco_functions() -> MujocoFunctions:
    """Look the functions up once per process."""
    lib = ctypes.CDLL(str(_library_path()))

    def address(name: str) -> int:
        value = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        if not value:
            raise OSError(f"{_library_path()} exports no {name}")
        return int(value)

    return MujocoFunctions(
        *(address(n) for n in ("mj_step1", "mj_step2", "mj_mulM", "mj_jacSite", "mj_solveM"))
    )


call_pp = void_caller("pp")
"""mj_step1 / mj_step2."""
call_pppp = void_caller("pppp")
"""mj_mulM."""
call_ppppi = void_caller("ppppi")
"""mj_jacSite, mj_solveM."""
