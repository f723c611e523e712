"""A person's hand as the operator: the hand-wrist coupling, the mouse and the keyboard.

The scene has a mocap body, the hand (:data:`pvf_gym.scene.cupboard.HAND_BODY`), that a
person moves: by dragging it in the viewer, or with the arrow keys. Their force on the
robot is a human-arm coupling between hand and wrist,

    F = K_h (x_hand − x_wrist) − D_h ẋ_wrist,   clipped to ‖F‖ ≤ max_force,

a spring-damper with the impedance of a relaxed human arm holding a handle (K_h =
400 N/m, D_h = 25 N·s/m: the middle of the 250-600 N/m and 15-35 N·s/m Burdet et al.
(2001) measured, the ranges the scripted population uses). The clip keeps the norm and
the direction. This force *is* the action, in units of the env's ``max_force``: it goes
through ``env.step`` like any operator's, so ``info["operator_force"]``, the effort
reward and every benchmark measure count it, and nothing else pushes the arm (the
viewer's own mouse spring is cancelled, see :mod:`pvf_gym.envs.viewer`). The force is
held for the env step (50 Hz), as a person's force is for any operator.

Both devices are operators like any other (``reset(seed)``, ``__call__(obs, info)``,
:class:`pvf_gym.benchmark.Operator`), bound to one env because they read its hand.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pvf_gym.envs import viewer as viewer_module

FloatArray = NDArray[np.float64]

HAND_STIFFNESS = 400.0
HAND_DAMPING = 25.0
KEY_STEP = 0.02
"""Metres the hand moves per key press (MuJoCo's viewer reports presses, not repeats)."""


@dataclass(frozen=True)
class HandCoupling:
    """F = K_h (x_hand − x_wrist) − D_h ẋ_wrist, its norm clipped at ``max_force`` (N)."""

    stiffness: float = HAND_STIFFNESS
    damping: float = HAND_DAMPING
    max_force: float = 40.0

    def __post_init__(self) -> None:
        for name, low in (("stiffness", ">= 0"), ("damping", ">= 0"), ("max_force", "> 0")):
            value = getattr(self, name)
            if not (np.isfinite(value) and (value > 0.0 or (value == 0.0 and low == ">= 0"))):
                raise ValueError(f"hand coupling {name}={value!r} must be a finite number {low}")

    def force(self, hand: FloatArray, wrist: FloatArray, wrist_velocity: FloatArray) -> FloatArray:
        """The operator's force on the wrist, N (world frame)."""
        f = self.stiffness * (np.asarray(hand, float) - wrist) - self.damping * np.asarray(
            wrist_velocity, float
        )
        norm = float(np.linalg.norm(f))
        return f * (self.max_force / norm) if norm > self.max_force else f


class HandOperator:
    """The person dragging the hand in the viewer, as an operator of ``env``.

    Each call reads the hand where the viewer's last sync left it, the wrist's position
    from ``info["ee_position"]`` and its velocity from the observation (3-5), and returns
    the coupling's force / the env's ``max_force``. The env puts the hand on the wrist at
    every reset, so a person who has not touched it yet pushes with exactly 0 N.

    Args:
        env: a ``pvf_gym/Cupboard-v0`` env (wrapped or not), normally with
            ``render_mode="human"``.
        stiffness, damping: K_h (N/m) and D_h (N·s/m) of the coupling.
    """

    def __init__(
        self, env: Any, stiffness: float = HAND_STIFFNESS, damping: float = HAND_DAMPING
    ) -> None:
        self.env = env.unwrapped
        self.coupling = HandCoupling(stiffness, damping, float(self.env.max_force))

    def reset(self, seed: int | None = None) -> None:
        """Nothing to draw at random: a person is their own randomness."""

    @property
    def hand(self) -> FloatArray:
        """The hand's world position (a view of the scene's ``mocap_pos``)."""
        return self.env.scene.hand_position

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The coupling's force for the current hand and wrist, in units of ``max_force``."""
        # info's float64 wrist, not the float32 observation: the hand is put exactly on
        # the wrist at reset, and 1e-8 m of rounding would already be a force.
        x = np.asarray(info["ee_position"], dtype=np.float64)
        v = np.asarray(obs[3:6], dtype=np.float64)
        force = self.coupling.force(self.hand, x, v)
        return (force / self.coupling.max_force).astype(np.float32)


class KeyboardOperator(HandOperator):
    """The hand pushed by keys: ←/→ along the screen, ↑/↓ away from / towards the viewer,
    PgUp/PgDn up and down, :data:`KEY_STEP` per press; the coupling gives the force.

    Directions are the env's camera's horizontal right and forward
    (:func:`pvf_gym.envs.viewer.screen_axes`), so "right" is right on the screen. The
    operator listens to the env's viewer once it is open (``env.unwrapped.viewer``);
    :meth:`press` takes a key code directly, for scripts and tests.
    """

    def __init__(
        self,
        env: Any,
        step: float = KEY_STEP,
        stiffness: float = HAND_STIFFNESS,
        damping: float = HAND_DAMPING,
    ) -> None:
        super().__init__(env, stiffness, damping)
        if not (np.isfinite(step) and step > 0.0):
            raise ValueError(f"keyboard step={step!r} must be a finite number of metres > 0")
        self.step = float(step)
        self._keys: deque[int] = deque()
        self._lock = threading.Lock()
        self._listening: Any = None
        camera = viewer_module.camera_id(self.env.scene.model, self.env.config.render.camera)
        right, forward = viewer_module.screen_axes(self.env.scene.data, camera)
        up = np.array([0.0, 0.0, 1.0])
        v = viewer_module
        self.directions: dict[int, FloatArray] = {
            v.KEY_RIGHT: right, v.KEY_LEFT: -right, v.KEY_UP: forward, v.KEY_DOWN: -forward,
            v.KEY_PAGE_UP: up, v.KEY_PAGE_DOWN: -up,
        }  # fmt: skip

    def press(self, key: int) -> None:
        """Queue a key press (thread-safe: the viewer calls this from its render thread)."""
        if key in self.directions:
            with self._lock:
                self._keys.append(int(key))

    def reset(self, seed: int | None = None) -> None:
        """Forget presses queued before the episode; listen to the env's viewer if open."""
        with self._lock:
            self._keys.clear()
        self._listen()

    def _listen(self) -> None:
        viewer = getattr(self.env, "viewer", None)
        if viewer is not None and viewer is not self._listening:
            viewer.add_key_listener(self.press)
            self._listening = viewer

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """Move the hand by the queued presses, then the coupling's force."""
        self._listen()
        with self._lock:
            keys = list(self._keys)
            self._keys.clear()
        if keys:
            # Only mocap_pos: the next physics step computes the hand's frame, as it would
            # after a drag, and the arm's state is not touched between steps.
            self.hand[:] += self.step * sum(self.directions[k] for k in keys)
        return super().__call__(obs, info)


__all__ = ["HAND_DAMPING", "HAND_STIFFNESS", "HandCoupling", "HandOperator", "KeyboardOperator"]
