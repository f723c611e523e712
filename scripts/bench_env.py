"""Speed of the env against raw MuJoCo, and of one controller tick, measured in one run.

    .venv/bin/python scripts/bench_env.py [--steps 20000] [--repeats 3]

Prints the env's physics steps/s in "multi" mode with the controller ticking at every
physics step, raw ``mj_step``/s of the scene replaying the same states, their ratio
(target >= 0.65, goal 0.85), and
the controller tick time (guide evaluation + fused tick) for N = 1, 2, 8 and 64 guides
(targets <= 20 µs at N = 2, <= 100 µs at N = 64). Ratios are what to compare across
machines; the absolute numbers move with the machine's load. The ratio is measured
``--repeats`` times (default 3) and the median shown with the range.

It also splits one physics step of the env's compiled loop into its parts, each timed
alone in one compiled loop on the env's own state and as a fraction of ``mj_step2`` +
``mj_step1``: the wrist Jacobian, M⁻¹Jᵀ and M q̇ from MuJoCo, the guides' evaluation and
the controller tick; and one env step's work around the kernel (``env.step`` against the
bound kernel call, and building ``info``; ``info`` is lazy, so reading it whole, as
``dict(info)``, is shown apart), per physics step.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco
import numpy as np
from numba import njit

from pvf_gym.control import ParallelGuideController, kernel
from pvf_gym.control.interface import GuideEval, RobotState
from pvf_gym.envs import CupboardEnv
from pvf_gym.envs.physics import PhysicsLoop
from pvf_gym.guides import GuideLibrary, GuideSet, SplineGuides, load_guides
from pvf_gym.guides.compiled import evaluate_compiled
from pvf_gym.jit import bound_entry_point
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene, native

PARTS = ("mj_step2 + mj_step1", "mj_jacSite", "mj_solveM (6 rows)", "mj_mulM", "guides", "tick")


@njit
def _time_part(loop: PhysicsLoop, n: int, part: int) -> int:
    """Run one part of the physics loop ``n`` times on the loop's state (the tick's state
    restored each time, so every call sees the same inputs)."""
    mj, robot, st = loop.mj, loop.robot, loop.state
    m, d = mj.model, mj.data
    phases = st.phases.copy()
    weights = st.weights.copy()
    tank = st.tank[0]
    for _ in range(n):
        if part == 0:
            native.call_pp(mj.step2, (m, d))
            native.call_pp(mj.step1, (m, d))
        elif part == 1:
            native.call_ppppi(
                mj.jac_site, (m, d, robot.jacp.ctypes.data, robot.jacr.ctypes.data, mj.site)
            )
        elif part == 2:
            native.call_ppppi(mj.solve_m, (m, d, robot.minv_jt.ctypes.data, robot.jacp.ctypes.data, 6))
        elif part == 3:
            native.call_pppp(mj.mul_m, (m, d, robot.m_qd.ctypes.data, robot.qd.ctypes.data))
        elif part == 4:
            g = loop.guides
            evaluate_compiled(loop.packed, st.phases, g.means, g.jac_vm, g.cov)
        else:
            kernel.tick(loop.params, robot, loop.guides, st, loop.out, loop.work)
            st.phases[:] = phases
            st.weights[:] = weights
            st.tank[0] = tank
    return n


def part_microseconds(repeats: int) -> dict[str, float]:
    """The median over ``repeats`` of each part's µs per call, on a pushed env's state."""
    env = CupboardEnv(assistance="multi")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.3, 0.0, 0.2], dtype=np.float32))
    loop = env._loop_args
    for k in range(len(PARTS)):
        _time_part(loop, 10, k)
    times: dict[str, list[float]] = {name: [] for name in PARTS}
    for _ in range(repeats):
        for k, name in enumerate(PARTS):
            n = 500 if k == 0 else 5000
            start = time.perf_counter()
            _time_part(loop, n, k)
            times[name].append((time.perf_counter() - start) / n * 1e6)
    return {name: float(np.median(t)) for name, t in times.items()}


def around_kernel_microseconds(repeats: int, steps: int = 2000) -> tuple[float, float, float]:
    """µs per env step of ``env.step`` beyond its bound kernel call, of building ``info``
    (a lazy dict over one snapshot of the rows), and of reading it whole (``dict(info)``).

    The bound kernel call and ``env.step`` (zero action) alternate on the same env, each
    timed alone, so both see the same states and the same machine load.
    """
    env = CupboardEnv(assistance="multi")
    core = env.core
    action = np.zeros(3, dtype=np.float32)
    outside, info, whole = [], [], []
    for r in range(repeats):
        env.reset(seed=r)
        kernel_s = step_s = 0.0
        for _ in range(steps):
            start = time.perf_counter()
            core._kernel(core._batch, 0, 1, env.frame_skip, core.rows, core.observations)
            kernel_s += time.perf_counter() - start
            start = time.perf_counter()
            env.step(action)
            step_s += time.perf_counter() - start
        outside.append((step_s - kernel_s) / steps * 1e6)
        start = time.perf_counter()
        for _ in range(steps):
            core.info(0)
        info.append((time.perf_counter() - start) / steps * 1e6)
        start = time.perf_counter()
        for _ in range(steps):
            dict(core.info(0))
        whole.append((time.perf_counter() - start) / steps * 1e6)
    return float(np.median(outside)), float(np.median(info)), float(np.median(whole))


def env_and_raw_rates(n_env_steps: int, seed: int = 0) -> tuple[float, float]:
    """Physics steps/s through ``env.step`` (multi mode) and of raw ``mj_step`` on the same states.

    The env is driven by a seeded random operator force. Before each env step its state
    and torque are copied into a second ``MjData``, which then takes the same number of
    plain ``mj_step`` calls right after it. Interleaving keeps both sides under the same
    machine load, and both simulate the same motions and contacts. Only ``env.step`` is
    timed on the env side (not resets, not the operator).
    """
    env = CupboardEnv(assistance="multi")
    data, model = env.scene.data, env.scene.model
    raw = mujoco.MjData(model)
    actions = (
        np.random.default_rng(seed).uniform(-0.6, 0.6, size=(n_env_steps, 3)).astype(np.float32)
    )
    env.reset(seed=seed)
    env_time = raw_time = 0.0
    for a in actions:
        raw.qpos[:], raw.qvel[:], raw.ctrl[:] = data.qpos, data.qvel, env.controller.torque
        mujoco.mj_forward(model, raw)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(a)
        env_time += time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(env.frame_skip):
            mujoco.mj_step(model, raw)
        raw_time += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    n_physics = n_env_steps * env.frame_skip
    return n_physics / env_time, n_physics / raw_time


def tick_microseconds(n_guides: int, repeats: int) -> float:
    """Guide evaluation + compiled controller tick for ``n_guides`` guides at a real arm state.

    The tick is called with the named tuples of :mod:`pvf_gym.control.interface` built once,
    through its bound entry point as the env calls its loop (``pvf_gym.jit``); the guide
    evaluation is the Python call ``evaluate_into`` (inside the env's loop it is compiled).
    """
    scene = CupboardScene()
    scene.reset()
    guides = replicated_guides(n_guides)
    ctrl = ParallelGuideController(n_guides, scene.torque_limits, scene.dt)
    ctrl.reset(scene.home_qpos, scene.wrist_rotation, np.linspace(0.1, 0.9, n_guides))
    nv = scene.model.nv
    jacp, jacr, M = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((nv, nv))
    means, jac, cov = np.zeros((n_guides, 3)), np.zeros((n_guides, 3)), np.zeros((n_guides, 3, 3))
    minv_jt = np.zeros((6, nv))
    scene.wrist_jacobian(jacp, jacr)
    scene.mass_matrix(M)
    scene.solve_mass(minv_jt[:3], jacp)
    scene.solve_mass(minv_jt[3:], jacr)
    robot = RobotState(
        scene.wrist_position, scene.wrist_rotation, jacp, jacr, M, scene.gravity, scene.bias,
        scene.data.qpos, scene.data.qvel, ctrl.torque_limits, minv_jt, M @ scene.data.qvel,
    )  # fmt: skip
    evaluation = GuideEval(means, jac, cov)
    args = (ctrl.params, robot, evaluation, ctrl.state, ctrl.outputs, ctrl.workspace)
    tick = bound_entry_point(kernel.tick, args)

    def once() -> None:
        ctrl.phases[:] = 0.5
        guides.evaluate_into(ctrl.phases, means, jac, cov)
        tick(*args)

    for _ in range(200):
        once()
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            once()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best * 1e6


def replicated_guides(n_guides: int) -> GuideSet:
    """The default guides, repeated to make ``n_guides`` guides of the same kind."""
    base = load_guides(
        asset_path("cupboard_guides.npz" if _has_learned() else "spline_guides.json")
    )
    names = [f"g{i}" for i in range(n_guides)]
    if isinstance(base, GuideLibrary):
        return GuideLibrary([base.gmms[i % len(base)] for i in range(n_guides)], names)
    assert isinstance(base, SplineGuides)
    idx = [i % len(base) for i in range(n_guides)]
    return SplineGuides(
        [base.via_points[i] for i in idx], [float(base.tube_stds[i]) for i in idx], names
    )


def _has_learned() -> bool:
    try:
        asset_path("cupboard_guides.npz")
    except FileNotFoundError:
        return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps", type=int, default=3000, help="env steps to time (x10 physics steps)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="runs of the ratio (median shown)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats} must be >= 1")
    print(f"{os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}")
    env_and_raw_rates(50)  # compile and warm up first
    runs = [env_and_raw_rates(args.steps, seed=r) for r in range(args.repeats)]
    ratios = [e / r for e, r in runs]
    env_rate = float(np.median([e for e, _ in runs]))
    raw_rate = float(np.median([r for _, r in runs]))
    print(f"raw mj_step/s of the scene        : {raw_rate:10.0f}   (median of {args.repeats})")
    print(f"env physics steps/s (multi)       : {env_rate:10.0f}")
    print(
        f"ratio env / raw                   : {float(np.median(ratios)):10.2f}   "
        f"({min(ratios):.2f}-{max(ratios):.2f}; target >= 0.65, goal 0.85)"
    )
    overhead = 1e6 * (1.0 / env_rate - 1.0 / raw_rate)
    print(f"env cost beyond mj_step           : {overhead:10.1f} µs per physics step")
    parts = part_microseconds(max(args.repeats, 3))
    step = parts[PARTS[0]]
    print("one physics step of the compiled loop, each part alone (median µs, / step2+step1):")
    for name, us in parts.items():
        print(f"  {name:<22}: {us:8.2f} µs  {us / step:6.3f}")
    outside, info, whole = around_kernel_microseconds(max(args.repeats, 3))
    print(f"env.step beyond its kernel call   : {outside:8.1f} µs per env step "
          f"({outside / 10:.1f} per physics step), of which info {info:.1f} "
          f"(read whole: {whole:.1f})")  # fmt: skip
    kind = "GMR library" if _has_learned() else "spline guides"
    for n in (1, 2, 8, 64):
        us = tick_microseconds(n, repeats=2000)
        print(
            f"controller tick, N = {n:>2} ({kind}) : {us:8.1f} µs  (compiled tick called from Python)"
        )


if __name__ == "__main__":
    main()
