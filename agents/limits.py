"""A person's limits on a trained operator: force limit, reaction delay, force rate, modes.

A policy trained on the raw env acts like no person can: it sees the present state and
steps its force from 0 to 40 N in one 20 ms step. Two pieces impose a person's limits,
one for training and one for acting, built on the same :class:`LimitState` so that the
benchmarked operator is exactly the person the policy was trained as:

* :class:`HumanLimits`, a Gymnasium wrapper for training: at each reset it draws the
  assistance mode (from ``modes``) and the task, so one policy learns every mode; it
  delays observations and limits the force command;
* :class:`LimitState`, the per-episode state (observation FIFO, last force), used by the
  wrapper and by :class:`agents.trained.LimitedOperator`, which wraps a policy so that
  ``pvf benchmark`` (raw env observations) measures the limited person.

The limits, with defaults inside the scripted population's ranges (:mod:`agents.human`):

* ``force_limit_n`` (30 N; population 20-35 N, forceful people 45-70 N): the norm of
  the applied force is at most this;
* ``delay_s`` (0.15 s; population 100-200 ms): the policy sees the observation of
  ``round(delay_s / dt)`` steps ago (the first observation until then);
* ``max_force_rate_n_per_s`` (200 N/s): the force changes by at most ``rate * dt`` per
  step (4 N per 20 ms step), so 0 → 30 N takes 0.15 s, not one step;
* ``arm_damping_ns_per_m`` (30 N·s/m): the arm's intrinsic viscosity, −b ẋ on the
  *current* wrist velocity, added to the delayed, rate-limited command. Muscle
  viscoelasticity acts without a reaction delay, which is why a person holds a mass
  steady although every voluntary correction comes 150 ms late; human arm endpoint
  viscosity is a few to some tens of N·s/m (Tsuji, Morasso, Goto & Ito, Biol. Cybern.
  1995; Perreault, Kirsch & Crago, Exp. Brain Res. 2004). Damping on the velocity seen
  150 ms late destabilises the reach; damping on the present velocity steadies it:
  ``scripts/teacher_gains.py`` runs the route teacher (:mod:`agents.route`) unguided at
  four gain settings, and with the damping three of them place every object, without
  it one. The scripted population's impedance acts on the current state for the same
  reason (:mod:`agents.human`);
* the effort cost is the env's own reward term (``effort_weight``), not repeated here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from pvf_gym.control import ASSISTANCE_MODES
from pvf_gym.conventions import OBS_VELOCITY

DEFAULT_FORCE_LIMIT_N = 30.0
DEFAULT_DELAY_S = 0.15
DEFAULT_FORCE_RATE_N_PER_S = 200.0
DEFAULT_ARM_DAMPING_NS_PER_M = 30.0


@dataclass(frozen=True)
class Limits:
    """A person's limits; see the module docstring for the defaults' sources."""

    force_limit_n: float = DEFAULT_FORCE_LIMIT_N
    delay_s: float = DEFAULT_DELAY_S
    max_force_rate_n_per_s: float = DEFAULT_FORCE_RATE_N_PER_S
    arm_damping_ns_per_m: float = DEFAULT_ARM_DAMPING_NS_PER_M

    def __post_init__(self) -> None:
        if not self.force_limit_n > 0 or not self.max_force_rate_n_per_s > 0:
            raise ValueError(
                f"force_limit_n={self.force_limit_n!r} and max_force_rate_n_per_s="
                f"{self.max_force_rate_n_per_s!r} must be > 0"
            )
        if not self.delay_s >= 0:
            raise ValueError(f"delay_s={self.delay_s!r} must be >= 0")
        if not self.arm_damping_ns_per_m >= 0 or not np.isfinite(self.arm_damping_ns_per_m):
            raise ValueError(f"arm_damping_ns_per_m={self.arm_damping_ns_per_m!r} must be >= 0")

    def delay_steps(self, dt: float) -> int:
        """The delay in env steps of ``dt`` seconds (rounded half away from zero)."""
        return int(np.floor(self.delay_s / dt + 0.5 + 1e-9))

    def to_dict(self) -> dict[str, float]:
        """The limits as a JSON-ready dict (recorded in ``model.json``)."""
        return {k: float(v) for k, v in asdict(self).items()}


class LimitRows:
    """The delay FIFO and last force of n rows (episodes, one per env copy), vectorised.

    Actions are in the env's units (force / ``max_force``). The policy's command is the
    voluntary force: its change per step is bounded in Euclidean norm by
    ``rate * dt / max_force`` and its norm by ``force_limit / max_force``. The arm's
    damping −b ẋ uses the newest (undelayed) observation's wrist velocity; the applied
    force, command plus damping, is again bounded by the force limit (and each component
    by 1, the env's box).

    Every operation is elementwise over rows (norms written out), so a row's forces do not
    depend on n or on the other rows: a batch of trained operators acts bit for bit as each
    would alone. n is set by the first call and again by a :meth:`reset` of every row.
    :class:`LimitState` is one row.
    """

    def __init__(self, limits: Limits, dt: float, max_force: float) -> None:
        self.limits = limits
        self.delay = limits.delay_steps(dt)
        self.max_step = limits.max_force_rate_n_per_s * dt / max_force
        self.max_norm = limits.force_limit_n / max_force
        self.damping = limits.arm_damping_ns_per_m / max_force
        self._resize(0)

    def _resize(self, n: int, width: int = 0) -> None:
        self.n = n
        self.fifo = np.zeros((n, self.delay + 1, width), dtype=np.float32)
        self.head = np.zeros(n, dtype=np.int64)
        self.last = np.zeros((n, 3), dtype=np.float64)
        self.fresh = np.ones(n, dtype=np.bool_)

    def _check(self, n: int, what: str) -> None:
        if self.n == 0:
            self._resize(n)
        elif n != self.n:
            raise ValueError(
                f"{what} of {n} rows for limits of {self.n} rows; the number of rows is set "
                "by a reset of every row (or the first call)"
            )

    def reset(self, mask: NDArray[np.bool_]) -> None:
        """New episodes in the rows of ``mask``: each takes its next observation first."""
        mask = np.asarray(mask, dtype=np.bool_)
        if mask.all():
            self._resize(len(mask))
        self._check(len(mask), "a reset")
        self.fresh[mask] = True

    def observe(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Push each row's observation (n, d); the observations ``delay`` steps old.

        A fresh row fills its FIFO with this observation and starts from zero force.
        """
        self._check(len(obs), "observations")
        rows = np.asarray(obs, dtype=np.float32)
        if self.fifo.shape[2] != rows.shape[1]:
            self.fifo = np.zeros((self.n, self.delay + 1, rows.shape[1]), dtype=np.float32)
            self.fresh[:] = True
        size = self.delay + 1
        new = self.fresh
        if new.any():
            self.fifo[new] = rows[new][:, None, :]
            self.head[new] = 0
            self.last[new] = 0.0
        old = ~new
        if old.any():
            self.head[old] = (self.head[old] + 1) % size
            self.fifo[old, self.head[old]] = rows[old]
        self.fresh = np.zeros(self.n, dtype=np.bool_)
        every = np.arange(self.n)
        return self.fifo[every, (self.head + 1) % size].copy()

    def limit(self, actions: NDArray[Any]) -> NDArray[np.float32]:
        """The forces the rows' people apply when their policy asks for ``actions`` (n, 3).

        Call after :meth:`observe` of this step's observations, whose wrist velocities the
        arm's damping acts on.
        """
        wanted = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.n, 3), -1.0, 1.0)
        step = wanted - self.last
        size = _norms(step)
        step = step * (self.max_step / np.where(size > self.max_step, size, self.max_step))[:, None]
        self.last = _bounded(self.last + step, self.max_norm)
        newest = self.fifo[np.arange(self.n), self.head]
        velocity = newest[:, OBS_VELOCITY].astype(np.float64)
        return _bounded(self.last - self.damping * velocity, self.max_norm).astype(np.float32)


class LimitState:
    """One episode's delay FIFO and last force: a :class:`LimitRows` of one row.

    The same arithmetic in training (:class:`HumanLimits`) and acting
    (:class:`agents.trained.LimitedOperator`).
    """

    def __init__(self, limits: Limits, dt: float, max_force: float) -> None:
        self.limits = limits
        self.rows = LimitRows(limits, dt, max_force)
        self.delay = self.rows.delay

    @property
    def last(self) -> NDArray[np.float64]:
        """The last voluntary force (env units)."""
        return self.rows.last[0].copy() if self.rows.n else np.zeros(3)

    def reset(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Fill the FIFO with the first observation, zero the force; the delayed obs."""
        self.rows.reset(np.ones(1, dtype=np.bool_))
        return self.rows.observe(np.asarray(obs, dtype=np.float32)[None])[0]

    def observe(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Push the newest observation; the one ``delay`` steps old."""
        return self.rows.observe(np.asarray(obs, dtype=np.float32)[None])[0]

    def limit(self, action: NDArray[Any]) -> NDArray[np.float32]:
        """The force the person applies when the policy asks for ``action``."""
        return self.rows.limit(np.asarray(action, dtype=np.float64).reshape(1, 3))[0]


def _norms(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Euclidean norm of each row of (n, 3), written out (no BLAS reduction)."""
    return np.sqrt(rows[:, 0] * rows[:, 0] + rows[:, 1] * rows[:, 1] + rows[:, 2] * rows[:, 2])


def _bounded(force: NDArray[np.float64], max_norm: float) -> NDArray[np.float64]:
    """Each row of ``force`` scaled down to norm ``max_norm`` if longer, then clipped to the box."""
    norm = _norms(force)
    force = force * (max_norm / np.where(norm > max_norm, norm, max_norm))[:, None]
    return np.clip(force, -1.0, 1.0)


class ModeDraw:
    """The episode's assistance mode, drawn from ``modes`` (uniform or by ``mode_weights``).

    One owner of the draw for the training wrapper and the native vector env's adapter
    (:mod:`agents.vector`), so both draw the same modes from the same seeds: the generator
    is seeded by the first ``draw(seed)`` with a seed and then carried across episodes.
    """

    def __init__(
        self,
        modes: list[str] | tuple[str, ...] | None = None,
        mode_weights: list[float] | tuple[float, ...] | None = None,
    ) -> None:
        self.modes = tuple(modes) if modes else tuple(ASSISTANCE_MODES)
        bad = [m for m in self.modes if m not in ASSISTANCE_MODES]
        if bad:
            raise ValueError(f"unknown modes {bad}; valid: {ASSISTANCE_MODES}")
        weights = np.ones(len(self.modes)) if not mode_weights else np.asarray(mode_weights, float)
        if weights.shape != (len(self.modes),) or not (weights >= 0).all() or weights.sum() <= 0:
            raise ValueError(f"mode_weights {mode_weights} must be one weight >= 0 per mode")
        self.mode_p = weights / weights.sum()
        self._rng = np.random.default_rng()

    def draw(self, seed: int | None = None) -> str:
        """The next episode's mode (reseeding the generator first when ``seed`` is given)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        return self.modes[int(self._rng.choice(len(self.modes), p=self.mode_p))]

    def reset(
        self, env: gym.Env[Any, Any], seed: int | None, options: Mapping[str, Any] | None
    ) -> tuple[Any, dict[str, Any], str]:
        """Reset ``env`` in the drawn mode: (obs, info, mode).

        The env's own reset option sets the mode, and the env's ``info["assistance"]``
        reports it; an option the caller passes wins over the draw.
        """
        opts = {"assistance": self.draw(seed), **(options or {})}
        mode = str(opts["assistance"])
        obs, info = env.reset(seed=seed, options=opts)
        return obs, info, mode


class HumanLimits(gym.Wrapper[Any, Any, Any, Any]):
    """Training wrapper: mode and task drawn per episode, delayed obs, limited force.

    ``modes`` (default: all three) are drawn at each reset by a :class:`ModeDraw`,
    uniformly or with ``mode_weights`` (the unguided mode is the hardest and may need more
    episodes), seeded by the first ``reset(seed=...)``, so runs are reproducible, and
    handed to the env as its ``assistance`` reset option (an ``assistance`` in the
    caller's options wins over the draw); the env's ``info["assistance"]`` reports it.
    The task is drawn by the env (``task=None``) unless the reset options name one.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        limits: Limits | None = None,
        modes: list[str] | tuple[str, ...] | None = None,
        mode_weights: list[float] | tuple[float, ...] | None = None,
    ) -> None:
        super().__init__(env)
        self.limits = limits or Limits()
        self.draws = ModeDraw(modes, mode_weights)
        self.modes = self.draws.modes
        base = env.unwrapped
        self.state = LimitState(self.limits, float(base.dt), float(base.max_force))
        self.mode = str(base.assistance)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Draw the mode, reset the env, fill the delay FIFO with the first observation."""
        obs, info, self.mode = self.draws.reset(self.env, seed, options)
        return self.state.reset(obs), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], Any, bool, bool, dict[str, Any]]:
        """Apply the limited force; return the delayed observation."""
        obs, reward, terminated, truncated, info = self.env.step(self.state.limit(action))
        return self.state.observe(obs), reward, terminated, truncated, info
