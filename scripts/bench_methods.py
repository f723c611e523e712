"""Cost of each assistance method: the compiled controller tick, and the env with a Python method.

    .venv/bin/python scripts/bench_methods.py [--repeats 3000] [--env-steps 400]

Prints, for N = 2 and N = 64 guides, the compiled controller tick (``kernel.tick``, the
weighting included, the guide evaluation not) of every built-in method and its ratio to
"paper"'s (target <= 2), measured in one run with the methods interleaved round by round
and the best round kept, so that the machine's load moves them alike. Then env steps/s
(multi, 10 physics steps each) of the built-in "paper" against the same equations written as
a Python method (``pvf_gym.assist.register``), which makes the env run its Python loop.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from pvf_gym import assist
from pvf_gym.assist import MethodInputs
from pvf_gym.control import ParallelGuideController, TankConfig, kernel
from pvf_gym.control.interface import GuideEval, RobotState
from pvf_gym.envs import CupboardEnv
from pvf_gym.jit import bound_entry_point
from pvf_gym.scene import CupboardScene

METHODS = assist.available()
"""Every compiled method installed: the built-ins and any plug-in."""
BASE = assist.DEFAULT_METHOD
PYTHON_BASE = f"python_{BASE}"


def tick_rounds(n_guides: int, repeats: int, rounds: int) -> dict[str, float]:
    """Best-of-rounds µs per compiled tick of each method at a real arm state, tank on."""
    scene = CupboardScene()
    scene.reset()
    nv = scene.model.nv
    rng = np.random.default_rng(n_guides)
    jacp, jacr, M = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((nv, nv))
    minv_jt = np.zeros((6, nv))
    scene.wrist_jacobian(jacp, jacr)
    scene.mass_matrix(M)
    scene.solve_mass(minv_jt[:3], jacp)
    scene.solve_mass(minv_jt[3:], jacr)
    qd = rng.normal(size=nv) * 0.2
    x_r = scene.wrist_position.copy()
    # Carts a few cm from the wrist, so every method's weights and escape's removal act.
    means = x_r + rng.normal(size=(n_guides, 3)) * 0.03
    jac = rng.normal(size=(n_guides, 3))
    cov = np.stack([np.eye(3) * 4e-4] * n_guides)
    calls = {}
    for name in METHODS:
        ctrl = ParallelGuideController(n_guides, scene.torque_limits, scene.dt, method=name,
                                       tank=TankConfig(True, 0.05, 2.0, 1.0))  # fmt: skip
        ctrl.reset(scene.home_qpos, scene.wrist_rotation, np.linspace(0.1, 0.9, n_guides))
        robot = RobotState(
            x_r, scene.wrist_rotation, jacp, jacr, M, scene.gravity, scene.bias,
            scene.data.qpos, qd, ctrl.torque_limits, minv_jt, M @ qd,
        )  # fmt: skip
        args = (ctrl.params, robot, GuideEval(means, jac, cov), ctrl.state, ctrl.outputs,
                ctrl.workspace)  # fmt: skip
        calls[name] = (bound_entry_point(kernel.tick, args), args, ctrl)
    best = dict.fromkeys(METHODS, np.inf)
    for _ in range(rounds):
        for name, (tick, args, ctrl) in calls.items():
            for _ in range(50):
                tick(*args)
            start = time.perf_counter()
            for _ in range(repeats):
                ctrl.phases[:] = 0.5
                tick(*args)
            best[name] = min(best[name], (time.perf_counter() - start) / repeats * 1e6)
    return best


class PythonPaper:
    """Eq. (21)-(22) as a user's Python method: what the Python loop costs."""

    def reset(self, n_guides: int) -> None:
        """No state."""

    def __call__(self, inputs: MethodInputs) -> tuple[np.ndarray, np.ndarray]:
        g = np.exp(-0.5 * (inputs.maha_sq - inputs.maha_sq.min()))
        p = g / g.sum()
        return p, p


def env_rates(steps: int, rounds: int) -> dict[str, float]:
    """Best-of-rounds env steps/s in multi, under the same seeded push, per method."""
    assist.register(PYTHON_BASE, PythonPaper)
    names = (*METHODS, PYTHON_BASE)
    envs = {m: CupboardEnv(assistance_method=m) for m in names}
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.5, 0.5, size=(steps, 3)).astype(np.float32)
    best = dict.fromkeys(names, 0.0)
    for _ in range(rounds):
        for name, env in envs.items():
            env.reset(seed=0)
            start = time.perf_counter()
            for a in actions:
                if env.step(a)[2]:
                    env.reset(seed=0)
            best[name] = max(best[name], steps / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3000, help="ticks per round")
    parser.add_argument("--rounds", type=int, default=5, help="rounds (best kept)")
    parser.add_argument("--env-steps", type=int, default=400, help="env steps per round")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    for n in (2, 64):
        us = tick_rounds(n, args.repeats, args.rounds)
        for name in METHODS:
            print(f"compiled tick, N = {n:>2}, {name:<10}: {us[name]:7.2f} µs   "
                  f"{us[name] / us[BASE]:5.2f} x {BASE}   (target <= 2)")  # fmt: skip
    rates = env_rates(args.env_steps, args.rounds)
    for name, rate in rates.items():
        print(f"env steps/s, {name:<12}: {rate:8.0f}   {rate / rates[BASE]:6.3f} x {BASE}")
    print(f"a Python method makes the env {rates[BASE] / rates[PYTHON_BASE]:.1f} x slower "
          f"than the built-in {BASE}")  # fmt: skip
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
