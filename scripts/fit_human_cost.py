"""Measure the people's unassisted reaches in the human cost's units (the jerk weight's fit).

    python scripts/fit_human_cost.py [--users 4] [--episodes 3] [--env-id pvf_gym/Cupboard-v0]

Runs the shipped population (``agents.population_member``) in "none" on every task and
prints the mean duration, ∫‖F‖² dt and ∫‖x⃛‖² dt of the successful episodes, measured as
:class:`agents.human_cost.HumanReward` measures them (unit weights). The jerk weight of
:mod:`agents.human_cost` is ``JERK_SHARE`` × duration / ∫‖x⃛‖² dt of these means.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import pvf_gym  # noqa: F401
from agents.human_cost import HumanCost, HumanReward
from agents.person import population_member
from agents.scene_map import SceneMap
from pvf_gym.benchmark.operator import bind_operator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--env-id", default=pvf_gym.ENV_ID)
    args = parser.parse_args()
    env = gym.make(args.env_id)
    unit = HumanCost(1.0, 1.0, 1.0, 1.0, 0.0, 0.0)
    reward = HumanReward(unit, SceneMap.from_scene(env.unwrapped.scene), float(env.unwrapped.dt))
    rows = []
    for user in range(args.users):
        person = population_member(user, args.users)
        bind_operator(person, env)
        for task in env.unwrapped.tasks:
            for ep in range(args.episodes):
                seed = 1000 * user + ep
                obs, info = env.reset(seed=seed, options={"task": task, "assistance": "none"})
                person.reset(seed)
                reward.start(obs, info)
                effort = jerk = 0.0
                steps = 0
                while True:
                    obs, _, terminated, truncated, info = env.step(person(obs, info))
                    terms = reward.step(obs, info, info["operator_force"])
                    effort -= terms["effort"]
                    jerk -= terms["jerk"]
                    steps += 1
                    if terminated or truncated:
                        break
                if info["success"]:
                    rows.append((steps * reward.dt, effort, jerk))
    duration, effort, jerk = np.mean(rows, axis=0)
    print(f"{len(rows)} successful unassisted episodes on {args.env_id}")
    print(f"mean duration {duration:.3f} s, effort {effort:.2f} N^2 s, jerk {jerk:.2f} m^2/s^5")


if __name__ == "__main__":
    main()
