"""Speed of the env against raw MuJoCo, and of one controller tick, measured in one run.

    .venv/bin/python scripts/bench_env.py [--steps 20000]

Prints the env's physics steps/s in "multi" mode with the controller ticking at every
physics step, raw ``mj_step``/s of the scene replaying the same states, their ratio
(target >= 0.65, goal 0.85), and
the controller tick time (guide evaluation + fused tick) for N = 1, 2, 8 and 64 guides
(targets <= 20 µs at N = 2, <= 100 µs at N = 64). Ratios are what to compare across
machines; the absolute numbers move with the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco
import numpy as np

from pvf_gym.control import ParallelGuideController, kernel
from pvf_gym.control.interface import GuideEval, RobotState
from pvf_gym.envs import CupboardEnv
from pvf_gym.guides import GuideLibrary, GuideSet, SplineGuides, load_guides
from pvf_gym.jit import bound_entry_point
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene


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
    args = parser.parse_args()
    env_and_raw_rates(50)  # compile and warm up first
    env_rate, raw_rate = env_and_raw_rates(args.steps)
    print(f"raw mj_step/s of the scene        : {raw_rate:10.0f}")
    print(f"env physics steps/s (multi)       : {env_rate:10.0f}")
    print(
        f"ratio env / raw                   : {env_rate / raw_rate:10.2f}   (target >= 0.65, goal 0.85)"
    )
    overhead = 1e6 * (1.0 / env_rate - 1.0 / raw_rate)
    print(f"env cost beyond mj_step           : {overhead:10.1f} µs per physics step")
    kind = "GMR library" if _has_learned() else "spline guides"
    for n in (1, 2, 8, 64):
        us = tick_microseconds(n, repeats=2000)
        print(
            f"controller tick, N = {n:>2} ({kind}) : {us:8.1f} µs  (compiled tick called from Python)"
        )


if __name__ == "__main__":
    main()
