"""The env's inner loop: physics steps with the controller between mj_step1 and mj_step2.

One operator step holds the operator's force for ``frame_skip`` physics steps. Each
physics step

1. sends the motor torque computed at its start to the actuators (which add g(q), MuJoCo's
   gravcomp) and applies the operator's force at the wrist as J_pᵀ F into ``qfrc_applied``
   (what ``mj_applyFT`` computes; the Python loop calls it);
2. integrates (``mj_step2``), then recomputes kinematics, contacts, gravity and bias forces
   for the new state (``mj_step1``);
3. counts a collision event if the arm just came into contact with the cupboard;
4. takes the wrist Jacobian J = [J_p; J_r], M⁻¹ Jᵀ and M q̇ from MuJoCo (``mj_jacSite``,
   one ``mj_solveM`` on MuJoCo's factorisation, ``mj_mulM``: the dense M is never formed),
   evaluates each guide once at its cart's phase and ticks the controller on the new
   state, which also advances the phases by eq. (7).

After the loop the controller's outputs describe the state the agent observes.
:func:`simulate_compiled` runs all of it in one numba call, with MuJoCo's C functions
passed in as addresses (:mod:`pvf_gym.scene.native`) and everything else as the named
tuples below and those of :mod:`pvf_gym.control.interface`; :func:`simulate_python` is the
same loop through the Python bindings, used for guide sets that have no compiled form and
held equal to the compiled one by ``tests/test_env.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pvf_gym.control import kernel
from pvf_gym.control.interface import (
    ControllerState,
    GuideEval,
    RobotState,
    TickOutputs,
    TickParams,
)
from pvf_gym.guides.compiled import CompiledGuides, evaluate_compiled
from pvf_gym.scene import native


class MujocoHandles(NamedTuple):
    """Addresses and ids the loop needs: the model and data, the C functions, the wrist."""

    model: int
    data: int
    step1: int
    step2: int
    mul_m: int
    jac_site: int
    solve_m: int
    site: int
    contact_adr: int


class LoopArrays(NamedTuple):
    """mjData views the loop writes or reads besides the robot state, and small buffers.

    ``contact`` (1,) int64 is "in contact at the last physics step", carried across calls so
    an event is a transition into contact even when it spans two operator steps;
    ``warnings`` is the live view of ``mjData.warning[:].number``.
    """

    ctrl: NDArray[np.float64]
    qfrc_applied: NDArray[np.float64]
    sensordata: NDArray[np.float64]
    force: NDArray[np.float64]
    contact: NDArray[np.int64]
    warnings: NDArray[np.int32]


class PhysicsLoop(NamedTuple):
    """Everything :func:`simulate_compiled` reads and writes for one env, bound once.

    MuJoCo's handles and the loop's arrays, the guides' packed arrays, and the controller
    tick's named tuples (:mod:`pvf_gym.control.interface`) with its workspace.
    """

    mj: MujocoHandles
    io: LoopArrays
    packed: CompiledGuides
    params: TickParams
    robot: RobotState
    guides: GuideEval
    state: ControllerState
    out: TickOutputs
    work: np.ndarray


@njit(cache=True, error_model="numpy")
def simulate_compiled(n_steps: int, loop: PhysicsLoop) -> tuple[int, bool, int]:
    """Run ``n_steps`` physics steps; returns (new collision events, any contact, warnings).

    The warnings are the sum of MuJoCo's counters after the steps, so the caller can see
    whether MuJoCo flagged (and reset) a bad state during the loop.
    """
    mj, io, packed, params = loop.mj, loop.io, loop.packed, loop.params
    robot, guides, state, out, work = loop.robot, loop.guides, loop.state, loop.out, loop.work
    m, d = mj.model, mj.data
    new_events = 0
    collided = io.contact[0] > 0
    for _ in range(n_steps):
        for i in range(io.ctrl.shape[0]):
            io.ctrl[i] = out.tau[i]
        # J_pᵀ F with the wrist Jacobian of this state, what mj_applyFT computes at the
        # wrist point, without its second Jacobian evaluation.
        for i in range(io.qfrc_applied.shape[0]):
            io.qfrc_applied[i] = (
                robot.jacp[0, i] * io.force[0]
                + robot.jacp[1, i] * io.force[1]
                + robot.jacp[2, i] * io.force[2]
            )
        native.call_pp(mj.step2, (m, d))
        native.call_pp(mj.step1, (m, d))
        contact = io.sensordata[mj.contact_adr] > 0.0
        if contact and io.contact[0] == 0:
            new_events += 1
        io.contact[0] = 1 if contact else 0
        collided = collided or contact
        jac = robot.jacp.ctypes.data
        native.call_ppppi(mj.jac_site, (m, d, jac, robot.jacr.ctypes.data, mj.site))
        # M⁻¹ Jᵀ and M q̇ for the self-motion damper and the kinetic energy, from the sparse
        # M and the factorisation mj_step1 just made: one solve for the 6 rows of J (jacp
        # and jacr are the two halves of one (6, nv) array) and one product.
        native.call_ppppi(mj.solve_m, (m, d, robot.minv_jt.ctypes.data, jac, 6))
        native.call_pppp(mj.mul_m, (m, d, robot.m_qd.ctypes.data, robot.qd.ctypes.data))
        evaluate_compiled(packed, state.phases, guides.means, guides.jac_vm, guides.cov)
        kernel.tick(params, robot, guides, state, out, work)
    total_warnings = 0
    for w in io.warnings:
        total_warnings += w
    return new_events, collided, total_warnings


def simulate_python(
    n_steps: int,
    data: Any,
    apply_force: Callable[[], None],
    step1: Callable[[], None],
    step2: Callable[[], None],
    in_collision: Callable[[], bool],
    tick: Callable[[], None],
    torque: np.ndarray,
    contact_state: np.ndarray,
) -> tuple[int, bool]:
    """The same loop as :func:`simulate_compiled` through the Python bindings.

    ``tick`` evaluates the guides and runs the controller on the current state (it is the
    env's own ``_tick``). Returns (new collision events, any contact).
    """
    new_events = 0
    collided = bool(contact_state[0])
    for _ in range(n_steps):
        data.ctrl[:] = torque
        apply_force()
        step2()
        step1()
        contact = in_collision()
        if contact and not contact_state[0]:
            new_events += 1
        contact_state[0] = 1 if contact else 0
        collided = collided or contact
        tick()
    return new_events, collided
