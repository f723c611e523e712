"""Your own operator: a person who pulls the wrist toward the goal like a spring.

An operator is any object with ``reset(seed)`` and
``__call__(obs, info) -> action`` (the :class:`pvf_gym.benchmark.Operator`
protocol). The action is the force at the wrist in units of the env's
``max_force``, shape (3,). This one reads the observation only: ``obs[3:6]`` is
the wrist velocity and ``obs[9:12]`` the vector from the wrist to the goal. It
subclasses :class:`pvf_gym.benchmark.operator.BoundOperator`, whose ``bind`` hands
it the env's facts (an ``EnvFacts``) before the first episode: it takes the env's
``max_force`` from them, so its force in newtons is the same at any ``max_force``.

Run it here in the three assistance modes::

    python my_operator.py

or put it in the benchmark, from this folder (the module is imported with the current
folder on ``sys.path``)::

    pvf benchmark --operators 'spring=my_operator:make?stiffness=300' \
        --episodes 2 --out runs/spring

``make_batch`` builds the same person as a batch operator (:class:`SpringHands`), which
acts for all the copies a benchmark worker steps at once.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import pvf_gym  # noqa: F401  (registers pvf_gym/Cupboard-v0)
from pvf_gym.benchmark import Operator, run_episode
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts


class SpringHand(BoundOperator):
    """Pull toward the goal: ``stiffness`` N/m, ``damping`` N·s/m, at most ``limit`` N.

    A little force noise, seeded by ``reset``, makes each episode a different trial
    of the same person; the three modes of one episode share the seed, so they are
    paired.
    """

    def __init__(
        self,
        stiffness: float = 250.0,
        damping: float = 20.0,
        limit: float = 20.0,
        noise: float = 1.0,
    ):
        self.stiffness, self.damping, self.limit, self.noise = (
            stiffness,
            damping,
            limit,
            noise,
        )
        self.rng = np.random.default_rng()
        self.max_force = 40.0  # N at action 1, until bind tells the env's

    def on_bind(self, facts: EnvFacts) -> None:
        self.max_force = facts.max_force

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(
        self, obs: NDArray[np.float32], info: dict[str, Any]
    ) -> NDArray[np.float32]:
        to_goal, velocity = obs[9:12], obs[3:6]
        force = self.stiffness * to_goal - self.damping * velocity
        force = force + self.rng.normal(0.0, self.noise, 3)
        norm = float(np.linalg.norm(force))
        if norm > self.limit:
            force *= self.limit / norm
        return (force / self.max_force).astype(np.float32)


def make(
    stiffness: float = 250.0,
    damping: float = 20.0,
    limit: float = 20.0,
    noise: float = 1.0,
) -> SpringHand:
    """What ``pvf benchmark --operators 'NAME=my_operator:make?KEY=VALUE'`` calls."""
    return SpringHand(stiffness, damping, limit, noise)


class SpringHands(SpringHand):
    """:class:`SpringHand` for many copies at once: ``act_batch`` over the rows.

    ``pvf benchmark --batch`` steps several episodes of an operator together; this one
    then acts for all of them in one call (one object per copy is what an operator
    without ``act_batch`` gets). What ``SpringHand`` keeps per episode, its noise
    generator, this keeps per row, and ``reset_batch`` starts new episodes in the rows of
    ``mask``. The norm is written out per row, so a row's force never depends on the
    other rows and ``episodes.csv`` is the same at any ``--batch``.
    """

    def reset_batch(self, seeds: list[int | None], mask: NDArray[np.bool_]) -> None:
        if mask.all():  # a new batch, maybe of another size
            self.rngs = [np.random.default_rng() for _ in seeds]
        for k in np.flatnonzero(mask):
            self.rngs[k] = np.random.default_rng(seeds[k])

    def reset(self, seed: int | None = None) -> None:
        self.reset_batch([seed], np.ones(1, dtype=bool))

    def act_batch(
        self, obs: NDArray[np.float32], infos: dict[str, Any]
    ) -> NDArray[np.float32]:
        to_goal, velocity = obs[:, 9:12], obs[:, 3:6]
        force = self.stiffness * to_goal - self.damping * velocity
        force = force + np.stack([rng.normal(0.0, self.noise, 3) for rng in self.rngs])
        norm = np.sqrt(force[:, 0] ** 2 + force[:, 1] ** 2 + force[:, 2] ** 2)
        scale = np.minimum(1.0, self.limit / np.maximum(norm, 1e-12))
        return (force * scale[:, None] / self.max_force).astype(np.float32)

    def __call__(
        self, obs: NDArray[np.float32], info: dict[str, Any]
    ) -> NDArray[np.float32]:
        return self.act_batch(obs[None], {})[0]


def make_batch(**kwargs: float) -> SpringHands:
    """``pvf benchmark --operators 'NAME=my_operator:make_batch?KEY=VALUE'`` (``make``'s keys)."""
    return SpringHands(**kwargs)


def main() -> None:
    operator = make()
    assert isinstance(operator, Operator)  # the protocol is runtime-checkable
    print(f"{'mode':<8}{'task':<8}{'success':>9}{'time [s]':>10}"
          f"{'error [cm]':>12}{'collisions':>12}")
    for mode in ("none", "single", "multi"):
        env = gym.make("pvf_gym/Cupboard-v0", assistance=mode)
        operator.bind(env)
        for task in env.unwrapped.tasks:
            log = run_episode(env, operator, seed=0, task=task)
            error_cm = 100 * float(np.mean(log.tracking_errors))
            print(
                f"{mode:<8}{task:<8}{log.success!s:>9}{log.duration:>10.2f}"
                f"{error_cm:>12.2f}{log.n_collisions:>12d}"
            )
        env.close()


if __name__ == "__main__":
    main()
