"""A stand-in for MuJoCo's passive viewer handle, for tests without a display.

It has what :class:`pvf_gym.envs.viewer.HumanViewer` uses of the real handle, and its
``sync`` acts on the data as MuJoCo's ``Simulate::Sync`` does: it zeroes ``xfrc_applied``,
moves a dragged mocap body to the drag's reference point and writes the mouse spring into
the ``xfrc_applied`` of a dragged dynamic body. ``on_sync`` lets a test play the person.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import mujoco


class StandInHandle:
    """The viewer handle's interface, on the env's own model and data."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, **kwargs: Any) -> None:
        self.model, self.data, self.kwargs = model, data, kwargs
        self.perturb = mujoco.MjvPerturb()
        self.cam = mujoco.MjvCamera()
        self.opt = mujoco.MjvOption()
        self.user_scn = mujoco.MjvScene(model, 1000)
        self.viewport = mujoco.MjrRect(0, 0, 640, 480)
        self.texts: list[Any] = []
        self.running = True
        self.synced = 0
        self.on_sync: Callable[[StandInHandle], None] | None = None

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        yield

    def press(self, key: int) -> None:
        """A key press, delivered as the viewer's render thread delivers it."""
        callback = self.kwargs.get("key_callback")
        if callback is not None:
            callback(key)

    def sync(self) -> None:
        self.synced += 1
        if self.on_sync is not None:
            self.on_sync(self)
        self.data.xfrc_applied[:] = 0.0
        pert = self.perturb
        if pert.active and pert.select > 0:
            mocap = self.model.body_mocapid[pert.select]
            if mocap >= 0:
                self.data.mocap_pos[mocap] = pert.refpos
            else:
                self.data.xfrc_applied[pert.select, :3] = (5.0, 0.0, 0.0)

    def set_texts(self, texts: Any) -> None:
        self.texts.append(texts)

    def is_running(self) -> bool:
        return self.running

    def close(self) -> None:
        self.running = False
