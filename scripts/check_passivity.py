"""Does the arm come to rest by itself? Zero operator force from perturbed starts.

    .venv/bin/python scripts/check_passivity.py [--starts 100] [--assistance none] [--energy-tank]

For each start (joint noise of 0.01 or 0.05 rad at reset, or a joint-speed kick of up to
0.5 rad/s through ``reset(options={"qvel": ...})``) it runs the env with zero action, finds
when ‖q̇‖ first falls below 1e-3 rad/s, then measures how far the wrist moves over the next
10 s, and the largest rise of the storage H + T (``info["energy"] + info["tank_energy"]``,
T = 0 without the tank) between two env steps. It prints the worst of each over all starts,
next to the targets for "none" (at rest within 5 s, < 1 mm afterwards);
``tests/test_passivity.py`` asserts those on the same 100 starts. In "multi" the carts keep
gliding along their rails and, without the tank, the weights' D of eq. (14) can raise H.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from tqdm import tqdm

from pvf_gym.envs import CupboardEnv

REST_SPEED = 1e-3
"""‖q̇‖ below which the arm counts as at rest, rad/s."""


def perturbed_starts(n: int, seed: int = 2026) -> list[tuple[float, np.ndarray | None]]:
    """``n`` starts: a quarter with noise 0.01 rad, a quarter 0.05 rad, half kicked."""
    rng = np.random.default_rng(seed)
    quarter = n // 4
    starts: list[tuple[float, np.ndarray | None]] = [(0.01, None)] * quarter
    starts += [(0.05, None)] * quarter
    starts += [(0.01, rng.uniform(-s, s, 7)) for s in np.linspace(0.1, 0.5, n - 2 * quarter)]
    return starts


def settle(
    envs: dict[float, CupboardEnv], index: int, noise: float, qvel: np.ndarray | None
) -> tuple[float, float, float]:
    """(time to rest s, wrist travel after rest m, largest rise of H + T J) for one start.

    ``envs`` holds one env per joint-noise scale (the env's ``reset_noise_scale``).
    """
    env = envs[noise]
    _, info = env.reset(seed=index, options=None if qvel is None else {"qvel": qvel})
    zero = np.zeros(3, dtype=np.float32)
    H = [info["energy"] + info["tank_energy"]]
    rest_at = np.inf
    for n in range(1, 251):
        _, _, _, _, info = env.step(zero)
        H.append(info["energy"] + info["tank_energy"])
        if np.linalg.norm(env.scene.data.qvel) < REST_SPEED:
            rest_at = n * env.dt
            break
    rest = info["ee_position"].copy()
    travel = 0.0
    for _ in range(500):
        _, _, _, _, info = env.step(zero)
        H.append(info["energy"] + info["tank_energy"])
        travel = max(travel, float(np.linalg.norm(info["ee_position"] - rest)))
    return rest_at, travel, float(np.max(np.diff(H)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=100)
    parser.add_argument("--assistance", default="none", choices=("none", "single", "multi"))
    parser.add_argument("--energy-tank", action="store_true", help="env energy_tank=True")
    args = parser.parse_args()
    starts = perturbed_starts(args.starts)
    envs = {
        noise: CupboardEnv(assistance=args.assistance, task="upper",
                           energy_tank=args.energy_tank, reset_noise_scale=noise)
        for noise in {noise for noise, _ in starts}
    }  # fmt: skip
    results = [
        settle(envs, i, noise, qvel) for i, (noise, qvel) in enumerate(tqdm(starts, unit="start"))
    ]
    rest, travel, rise = (np.array(col) for col in zip(*results, strict=True))
    tank = ", energy tank" if args.energy_tank else ""
    print(f"{len(results)} starts, '{args.assistance}' mode{tank}, zero operator force")
    print(f"time to rest (‖q̇‖ < {REST_SPEED:g} rad/s): median {np.median(rest):.2f} s, "
          f"worst {rest.max():.2f} s   (target < 5 s)")  # fmt: skip
    print(
        f"wrist travel in the 10 s after rest: worst {1e3 * travel.max():.3f} mm   (target < 1 mm)"
    )
    print(f"largest rise of H + T between env steps: {rise.max():.2e} J "
          f"(starts with a rise > 1 µJ: {int(np.sum(rise > 1e-6))})")  # fmt: skip


if __name__ == "__main__":
    main()
