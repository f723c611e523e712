"""A scripted mouse for MuJoCo's viewer: X events by ``xdotool``, in place of a person.

No person sits at this machine, so the GUI test and the pilot study drive the real viewer
window with the X server's test extension, through the ``xdotool`` program, exactly as a
person's mouse would: a double-click on the hand, then Ctrl+right-drag (the viewer moves
the hand in the vertical plane facing the camera) or Shift+Ctrl+right-drag (the horizontal
plane).

Where the mouse must go follows from MuJoCo's drag arithmetic (``mjv_initPerturb`` and
``mjv_movePerturb`` in ``engine_vis_interact.c``): a drag moves the hand by
``scale / viewport height`` metres per pixel, ``scale`` being the camera's frustum height
at unit distance (2 tan(fovy/2)) times the hand's depth before the camera, along the
camera's horizontal right for x and world up (Ctrl) or the camera's horizontal forward
(Shift+Ctrl) for y, mouse-up positive. :func:`drag_pixels` inverts that.

This module is the public place for driving the viewer by script (a pilot, a GUI test, a
demo video). Pixel guesses do not work: the metres per pixel change with the hand's depth
and the window's size, so guessed drags miss the shelf. Use, from the top:

* :func:`drag_hand` moves the hand of an env's open window to a world point with an
  :class:`XDoTool` mouse (it plans with :func:`plan_hand_drag`, then drags);
* :func:`plan_hand_drag` gives the :class:`HandDrag` steps (start pixel, motion, plane)
  for any other way of sending mouse events;
* :func:`drag_pixels` and :func:`project` (re-exported from :mod:`pvf_gym.envs.viewer`)
  are the arithmetic underneath: world motion → mouse motion, world point → pixel.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from pvf_gym.envs.viewer import camera_id, project, screen_axes

FloatArray = NDArray[np.float64]
WINDOW_NAME = "MuJoCo"
"""The title of MuJoCo's viewer window."""


def metres_per_pixel(
    model: mujoco.MjModel, data: mujoco.MjData, camera: int, point: Sequence[float], height: int
) -> float:
    """How far a drag of one pixel moves a body at ``point``, m (see the module docstring)."""
    axes = data.cam_xmat[camera].reshape(3, 3)
    depth = float((np.asarray(point, float) - data.cam_xpos[camera]) @ -axes[:, 2])
    if depth <= 0.0:
        raise ValueError(f"point {list(point)} is behind camera {camera}")
    frustum = 2.0 * np.tan(np.radians(model.cam_fovy[camera]) / 2.0)
    return frustum * depth / height


def drag_pixels(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: int,
    point: Sequence[float],
    delta: Sequence[float],
    height: int,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Mouse motions (dx, dy in pixels, y down) that move a body at ``point`` by ``delta``.

    Returns the Ctrl+right-drag (vertical plane) motion and the Shift+Ctrl+right-drag
    (horizontal plane) motion; done one after the other they move it by ``delta`` (m):
    the first carries the right and up parts, the second the forward part.
    """
    right, forward = screen_axes(data, camera)
    d = np.asarray(delta, float)
    mpp = metres_per_pixel(model, data, camera, point, height)
    vertical = (float(d @ right) / mpp, -float(d[2]) / mpp)
    horizontal = (0.0, -float(d @ forward) / mpp)
    return vertical, horizontal


@dataclass(frozen=True)
class HandDrag:
    """One mouse drag of the hand: press at ``start``, move by ``motion``, release.

    Pixels of the 3-D view (x right, y down); ``horizontal`` means Shift+Ctrl+right-drag
    (the horizontal plane), otherwise Ctrl+right-drag (the vertical plane facing the camera).
    """

    start: tuple[float, float]
    motion: tuple[float, float]
    horizontal: bool


def plan_hand_drag(
    env: Any, target: Sequence[float], width: int, height: int, min_pixels: float = 2.0
) -> list[HandDrag]:
    """The drags that move the hand of ``env``'s viewer from where it is to ``target`` (m).

    ``env`` is a pvf_gym env (wrapped or not) on its fixed camera; ``width`` × ``height``
    is the viewer's 3-D view in pixels (``env.unwrapped.viewer.viewport``, or the window's
    size from :meth:`XDoTool.geometry`). First a vertical-plane drag (sideways and up),
    then a horizontal one (forward), each starting where the hand then is; a drag of less
    than ``min_pixels`` is left out.
    """
    u = env.unwrapped
    model, data = u.scene.model, u.scene.data
    camera = camera_id(model, u.camera)
    if camera < 0:
        raise ValueError("plan_hand_drag needs the env on a fixed camera, not camera=None")
    hand = np.array(u.scene.hand_position, dtype=float)
    delta = np.asarray(target, dtype=float) - hand
    vertical, horizontal = drag_pixels(model, data, camera, hand, delta, height)
    right, _ = screen_axes(data, camera)
    middle = hand + float(delta @ right) * right + np.array([0.0, 0.0, delta[2]])
    drags = []
    for at, motion, shifted in ((hand, vertical, False), (middle, horizontal, True)):
        if abs(motion[0]) + abs(motion[1]) >= min_pixels:
            drags.append(HandDrag(project(model, data, camera, at, width, height), motion, shifted))
    return drags


def drag_hand(mouse: XDoTool, env: Any, target: Sequence[float], **drag: Any) -> list[HandDrag]:
    """Move the hand of ``env``'s open viewer window to ``target`` with ``mouse``.

    Plans with :func:`plan_hand_drag` on the window's current size and runs each drag
    with :meth:`XDoTool.drag` (``drag`` passes its keywords: ``steps``, ``hold``, ...).
    The viewer keeps the hand selected, so no click is needed first. Returns the drags.
    """
    _, _, width, height = mouse.geometry()
    drags = plan_hand_drag(env, target, width, height)
    for d in drags:
        mouse.drag(d.start, d.motion, horizontal=d.horizontal, **drag)
    return drags


class XDoTool:
    """The viewer's window, driven by ``xdotool`` (coordinates relative to the window).

    Raises FileNotFoundError if ``xdotool`` is not installed and TimeoutError if no window
    titled :data:`WINDOW_NAME` appears within ``timeout`` seconds.
    """

    def __init__(self, window_name: str = WINDOW_NAME, timeout: float = 30.0) -> None:
        if shutil.which("xdotool") is None:
            raise FileNotFoundError("xdotool is not installed (apt-get install xdotool)")
        try:
            found = self._run("search", "--sync", "--onlyvisible", "--name", window_name,
                              timeout=timeout)  # fmt: skip
        except subprocess.TimeoutExpired as exc:
            raise TimeoutError(f"no window named {window_name!r} within {timeout} s") from exc
        self.window = found.split()[-1]

    @staticmethod
    def _run(*args: str, timeout: float = 10.0) -> str:
        done = subprocess.run(
            ["xdotool", *args], capture_output=True, text=True, timeout=timeout, check=True
        )
        return done.stdout

    def geometry(self) -> tuple[int, int, int, int]:
        """(x, y, width, height) of the window on the screen, pixels."""
        values = dict(
            line.split("=", 1)
            for line in self._run("getwindowgeometry", "--shell", self.window).split()
        )
        return int(values["X"]), int(values["Y"]), int(values["WIDTH"]), int(values["HEIGHT"])

    def move(self, x: float, y: float) -> None:
        """Put the pointer at window pixel (x, y)."""
        self._run("mousemove", "--window", self.window, str(round(x)), str(round(y)))

    def double_click(self, x: float, y: float) -> None:
        """Double-click the left button at (x, y): MuJoCo's viewer selects the body there."""
        self.move(x, y)
        self._run("click", "--repeat", "2", "--delay", "80", "1")

    def key(self, name: str) -> None:
        """Press and release a key by its X name (``space``, ``Return``, ``Right``, ...)."""
        self._run("key", "--window", self.window, name)

    def drag(
        self,
        start: tuple[float, float],
        motion: tuple[float, float],
        horizontal: bool = False,
        steps: int = 20,
        step_delay: float = 0.03,
        started: Callable[[], bool] | None = None,
        hold: float = 0.5,
        timeout: float = 20.0,
    ) -> None:
        """Ctrl(+Shift)+right-drag from ``start`` by ``motion`` pixels, in ``steps`` moves.

        After pressing, waits until ``started()`` is true (the viewer has begun the drag:
        its events are handled once per frame, which takes over a second under a loaded
        software renderer) or, without it, ``hold`` seconds; then holds ``hold`` seconds at
        the end before releasing, so the last moves are handled while the button is down.
        """
        mods = ["ctrl", "shift"] if horizontal else ["ctrl"]
        self.move(*start)
        for mod in mods:
            self._run("keydown", mod)
        try:
            self._run("mousedown", "3")
            try:
                if started is None:
                    time.sleep(hold)
                else:
                    wait_until(started, timeout, "the viewer to start the drag")
                for k in range(1, steps + 1):
                    self.move(start[0] + motion[0] * k / steps, start[1] + motion[1] * k / steps)
                    time.sleep(step_delay)
                time.sleep(hold)
            finally:
                self._run("mouseup", "3")
        finally:
            for mod in reversed(mods):
                self._run("keyup", mod)


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``condition`` every 10 ms; TimeoutError naming ``what`` after ``timeout`` s."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise TimeoutError(f"waited {timeout} s for {what}")
        time.sleep(0.01)


__all__ = [
    "WINDOW_NAME",
    "HandDrag",
    "XDoTool",
    "drag_hand",
    "drag_pixels",
    "metres_per_pixel",
    "plan_hand_drag",
    "project",
    "wait_until",
]
