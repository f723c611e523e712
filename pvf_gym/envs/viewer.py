"""The MuJoCo viewer of ``render_mode="human"``: camera, real-time pacing, overlay, keys, exit.

MuJoCo's passive viewer (``mujoco.viewer.launch_passive``) draws the user's ``mjData`` in a
thread of its own and touches that data only inside ``Handle.sync()``, called from the
env's thread. Read in MuJoCo's source (``simulate.cc``, ``Simulate::Sync``): each ``sync``
zeroes ``xfrc_applied``, moves a mocap body that the mouse drags (``mjv_applyPerturbPose``)
and writes the mouse spring of a dragged *dynamic* body into its ``xfrc_applied``
(``mjv_applyPerturbForce``); ``qfrc_applied``, where the env puts the operator's force, is
untouched. So:

* the operator's hand is a mocap body (:data:`pvf_gym.scene.cupboard.HAND_BODY`), which a
  drag moves without any force on the arm; the force the arm feels is the action, computed
  from the hand by :class:`pvf_gym.envs.hand.HandOperator`;
* after every ``sync``, :meth:`HumanViewer.show` zeroes ``xfrc_applied`` again, so the
  viewer's own spring on a dragged link never acts on the arm: a person can only move the
  arm through the hand, and every newton they apply is counted as the action;
* the hand is the viewer's selection whatever was double-clicked (the arm's links lie
  around it and often catch the click): a drag that starts on another body is turned into a
  drag of the hand from where the hand is, so Ctrl+right-drag anywhere moves the hand and
  nothing else.

What this module gets right that a bare ``launch_passive`` did not: the ``camera`` kwarg was ignored
(now the env's named camera is the viewer's fixed camera), nothing paced the simulation
(:class:`PacedClock` holds simulated time to wall time), the interpreter crashed at exit
because the viewer's thread was still rendering while ``atexit`` terminated GLFW (now
:meth:`HumanViewer.close` waits for that thread, and runs at exit if the user did not
call it), and a missing display ended the process inside MuJoCo's C code (now
:func:`check_display` raises :class:`NoDisplayError` first).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
import time
import warnings
import weakref
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from pvf_gym.scene.cupboard import HAND_GEOM_GROUP

FloatArray = NDArray[np.float64]

KEY_SPACE, KEY_ENTER, KEY_KP_ENTER = 32, 257, 335
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP, KEY_PAGE_UP, KEY_PAGE_DOWN = 262, 263, 264, 265, 266, 267
"""GLFW key codes, as MuJoCo's viewer passes them to a key callback (key presses only)."""

TEXT_INTERVAL = 0.1
"""Seconds between overlay text updates: ten a second read as live."""

HELP = (
    "Ctrl+right-drag: the yellow hand up, down, sideways\n"
    "Shift+Ctrl+right-drag: forward, back, sideways\n"
    "keyboard operator: arrows, PgUp, PgDn"
)


class NoDisplayError(RuntimeError):
    """``render_mode="human"`` was asked for where no window can be opened."""


def check_display() -> None:
    """Raise :class:`NoDisplayError` unless GLFW can open windows in this process.

    Without a display MuJoCo's viewer calls ``mju_error("could not initialize GLFW")`` in
    its own thread, whose default handler ends the whole process with status 1: no Python
    exception, so neither the caller nor Gymnasium's ``check_env`` can react. Initialising
    GLFW here first (the viewer's own ``glfwInit`` is then a no-op) turns that into an
    exception naming the way out.
    """
    hint = (
        "run it under a desktop session or a virtual display (xvfb-run -a python ...), "
        "or use render_mode='rgb_array' (headless with MUJOCO_GL=egl)"
    )
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise NoDisplayError(
            f"render_mode='human' needs a display and neither DISPLAY nor WAYLAND_DISPLAY is set; {hint}"
        )
    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = glfw.init()
    if not ok:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or "the display"
        raise NoDisplayError(f"render_mode='human': GLFW cannot open {where!r}; {hint}")


class PacedClock:
    """Real-time pacing: waits so that simulated time advances as fast as wall time.

    ``wait(t)`` sleeps until the wall clock reaches the anchor plus the simulated time
    elapsed since it, to an absolute target, so sleep overshoots do not accumulate. The
    anchor restarts when simulated time goes back (a reset) and when the simulation lags
    more than ``max_lag`` seconds behind (a pause for a countdown, or a machine too slow
    for real time), so a delay is never made up by running fast. The achieved factor,
    simulated over wall time, is kept over the last ``window`` seconds (for the overlay)
    and since the last restart (for measurements).
    """

    def __init__(
        self,
        max_lag: float = 0.25,
        window: float = 1.0,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.max_lag = float(max_lag)
        self.window = float(window)
        self._clock, self._sleep = clock, sleep
        self._anchor: tuple[float, float] | None = None
        self._last_sim = -np.inf
        self._samples: deque[tuple[float, float]] = deque()
        self.restarts = 0
        """How often the anchor restarted because of a lag (resets not counted)."""

    def restart(self, sim_time: float) -> None:
        """Anchor ``sim_time`` to now: what follows is paced from here."""
        now = self._clock()
        self._anchor = (now, float(sim_time))
        self._last_sim = float(sim_time)
        self._samples.clear()
        self._samples.append((now, float(sim_time)))

    def wait(self, sim_time: float) -> None:
        """Sleep until wall time catches up with ``sim_time``; re-anchor on a reset or lag."""
        sim_time = float(sim_time)
        if self._anchor is None or sim_time < self._last_sim:
            self.restart(sim_time)
            return
        wall0, sim0 = self._anchor
        target = wall0 + (sim_time - sim0)
        ahead = target - self._clock()
        if ahead > 0.0:
            self._sleep(ahead)
        elif -ahead > self.max_lag:
            self.restarts += 1
            self.restart(sim_time)
            return
        now = self._clock()
        self._last_sim = sim_time
        self._samples.append((now, sim_time))
        while len(self._samples) > 2 and now - self._samples[1][0] >= self.window:
            self._samples.popleft()

    @property
    def realtime_factor(self) -> float | None:
        """Simulated over wall time over the last ``window`` s; None before two samples."""
        return _factor(self._samples[0], self._samples[-1]) if len(self._samples) > 1 else None

    @property
    def elapsed(self) -> tuple[float, float]:
        """(wall, simulated) seconds since the last restart."""
        if self._anchor is None or not self._samples:
            return (0.0, 0.0)
        now, sim = self._samples[-1]
        return (now - self._anchor[0], sim - self._anchor[1])


def _factor(first: tuple[float, float], last: tuple[float, float]) -> float | None:
    wall = last[0] - first[0]
    return (last[1] - first[1]) / wall if wall > 0.0 else None


def camera_id(model: mujoco.MjModel, camera: str | int | None) -> int:
    """The id of a named (or numbered) camera of ``model``; -1 for None (the free camera)."""
    if camera is None:
        return -1
    names = [model.camera(i).name for i in range(model.ncam)]
    if isinstance(camera, (int, np.integer)) and not isinstance(camera, bool):
        if 0 <= int(camera) < model.ncam:
            return int(camera)
    elif camera in names:
        return names.index(str(camera))
    raise ValueError(
        f"camera {camera!r} is not a camera of the scene; valid: {names} (or their index), or None"
    )


def project(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: int,
    point: Sequence[float],
    width: int,
    height: int,
) -> tuple[float, float]:
    """Pixel (x right, y down) at which fixed camera ``camera`` shows world ``point``.

    The pinhole model MuJoCo renders with: vertical field of view ``cam_fovy``, square
    pixels, the image filling a ``width`` × ``height`` viewport. Used to aim a scripted
    mouse at the hand, and by anyone placing their own marks on a screenshot.
    """
    pos = data.cam_xpos[camera]
    axes = data.cam_xmat[camera].reshape(3, 3)
    local = axes.T @ (np.asarray(point, float) - pos)
    if local[2] >= 0.0:
        raise ValueError(f"point {list(point)} is behind camera {camera}")
    focal = 0.5 * height / np.tan(np.radians(model.cam_fovy[camera]) / 2.0)
    return (
        0.5 * width + focal * local[0] / -local[2],
        0.5 * height - focal * local[1] / -local[2],
    )


def screen_axes(data: mujoco.MjData, camera: int) -> tuple[FloatArray, FloatArray]:
    """The camera's right and forward directions, both horizontal and of unit length.

    What a person in front of the screen means by "right" and "away from me": the keyboard
    operator's arrow keys push the hand along them (and the viewer's Ctrl+right-drag moves
    it along "right" and world up, Shift+Ctrl+right-drag along "right" and "forward").
    """
    if camera < 0:
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    axes = data.cam_xmat[camera].reshape(3, 3)
    right = np.array([axes[0, 0], axes[1, 0], 0.0])
    forward = np.array([-axes[0, 2], -axes[1, 2], 0.0])
    return right / np.linalg.norm(right), forward / np.linalg.norm(forward)


class _TextPusher:
    """Hands overlay texts to the viewer from a thread of its own.

    The viewer's ``set_texts`` waits until the render thread has drawn the previous text,
    a whole frame: under a software renderer (Xvfb, llvmpipe) 0.2-1.5 s here. Called from
    the env's step it would tie the simulation to the frame rate. This thread takes only
    the latest texts and waits in their place; the step just leaves them here.
    """

    def __init__(self, handle: Any) -> None:
        self._handle = handle
        self._latest: list[tuple[int, int, str, str]] | None = None
        self._wake = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="pvf-viewer-texts", daemon=True)
        self._thread.start()

    def push(self, texts: list[tuple[int, int, str, str]]) -> None:
        """Replace the texts waiting to be shown (never blocks)."""
        with self._wake:
            self._latest = texts
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while self._latest is None and not self._stop:
                    self._wake.wait()
                if self._latest is None:
                    return
                texts, self._latest = self._latest, None
            # Returns early once the viewer is closing (MuJoCo checks exitrequest).
            self._handle.set_texts(texts)

    def stop(self) -> None:
        """End the thread once the texts left are handed over (after the viewer was asked
        to exit, so MuJoCo takes them without waiting for a frame)."""
        with self._wake:
            self._stop = True
            self._wake.notify()
        self._thread.join(timeout=10.0)


class HumanViewer:
    """A passive MuJoCo viewer for the env: fixed camera, hand handle, overlay, pacing.

    Args:
        model, data: the env's scene; the viewer draws ``data`` and, on :meth:`show`,
            applies the mouse's drag of the hand to it.
        camera: the env's ``camera`` (a camera name or index of the scene, or None for
            MuJoCo's free camera).
        hand_body: id of the mocap body the person drags.
        realtime: pace :meth:`show` to wall time (:class:`PacedClock`).
        launch: opens the window and returns its handle; default MuJoCo's
            ``launch_passive`` after :func:`check_display`. Tests pass a stand-in with the
            same methods (``lock``, ``sync``, ``perturb``, ...), so this class is checked
            without a display.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        camera: str | int | None,
        hand_body: int,
        realtime: bool = True,
        launch: Callable[..., Any] | None = None,
    ) -> None:
        self._camera = camera_id(model, camera)
        if launch is None:
            check_display()
            from mujoco import viewer

            launch = viewer.launch_passive
        self.model, self.data = model, data
        self.hand_body = int(hand_body)
        self.realtime = bool(realtime)
        self.clock = PacedClock()
        self.message = ""
        """Large text at the top of the window: the task, a countdown, what to press. Keep
        lines short (about 25 characters fit beside the status panel at 853 px)."""
        self.extra_status: list[tuple[str, str]] = []
        """Lines an application adds to the top of the status panel (``pvf play``: block, trial)."""
        self._listeners: list[Callable[[int], None]] = []
        self._last_text = -np.inf
        self._last: tuple[Callable[[mujoco.MjvScene], None] | None, list[tuple[str, str]]] = (
            None,
            [],
        )
        before = set(threading.enumerate())
        self._handle = launch(
            model, data, key_callback=self._on_key, show_left_ui=False, show_right_ui=False
        )
        self._threads = [t for t in threading.enumerate() if t not in before]
        self._texts = _TextPusher(self._handle)
        with self._handle.lock():
            self._handle.opt.geomgroup[HAND_GEOM_GROUP] = 1
            self.reset_camera()
        self._closed = False
        atexit.register(_close_at_exit, weakref.ref(self))

    # ------------------------------------------------------------------ input
    def add_key_listener(self, listener: Callable[[int], None]) -> None:
        """Call ``listener(key)`` on each key press (GLFW codes), from the viewer's thread.

        Listeners must be quick and thread-safe (append to a queue): they run in the
        render thread, with the GIL, while a frame waits.
        """
        if listener not in self._listeners:
            self._listeners.append(listener)

    def remove_key_listener(self, listener: Callable[[int], None]) -> None:
        """Stop calling ``listener``."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    def _on_key(self, key: int) -> None:
        for listener in list(self._listeners):
            listener(key)

    # ------------------------------------------------------------------ state
    @property
    def is_running(self) -> bool:
        """False once the window is closed (by :meth:`close`, Ctrl+Q or the window's ×)."""
        return not self._closed and self._handle.is_running()

    @property
    def camera(self) -> int:
        """The fixed camera's id, -1 for the free camera."""
        return self._camera

    def reset_camera(self) -> None:
        """Back to the env's camera (Esc switches MuJoCo's viewer to its free camera)."""
        cam = self._handle.cam
        if self._camera >= 0:
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = self._camera
        else:
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE

    @property
    def viewport(self) -> tuple[int, int]:
        """(width, height) of the 3-D view in pixels: the whole window, panels hidden."""
        rect = self._handle.viewport
        return (int(rect.width), int(rect.height)) if rect is not None else (0, 0)

    # ------------------------------------------------------------------ drawing
    def show(
        self,
        draw: Callable[[mujoco.MjvScene], None] | None,
        status: Iterable[tuple[str, str]],
        sim_time: float,
        pace: bool | None = None,
    ) -> None:
        """Draw the current state: markers by ``draw``, the ``status`` lines, then pace.

        ``status`` is (label, value) pairs for the overlay's left column; the achieved
        real-time factor is appended to it. ``pace`` (default: the ``realtime`` setting)
        sleeps until wall time reaches ``sim_time``.
        """
        if not self.is_running:
            return
        self._last = (draw, list(status))
        handle = self._handle
        with handle.lock():
            handle.user_scn.ngeom = 0
            if draw is not None:
                draw(handle.user_scn)
            self._select_hand(handle.perturb)
        handle.sync()
        # The viewer has just written its mouse spring into xfrc_applied of any dragged
        # link; the person's force must reach the arm only as the action (via the hand).
        self.data.xfrc_applied[:] = 0.0
        now = time.perf_counter()
        if now - self._last_text >= TEXT_INTERVAL:
            self._last_text = now
            self._set_texts(list(self._last[1]))
        if self.realtime if pace is None else pace:
            self.clock.wait(sim_time)

    def _select_hand(self, pert: mujoco.MjvPerturb) -> None:
        """Make the hand the selection; a drag of another body becomes a drag of the hand.

        MuJoCo starts a drag at the selected body's centre of mass (``refpos``) and moves
        ``refpos`` with the mouse; restarting it at the hand keeps the mouse's motion from
        there on, without a jump of the hand to the other body.
        """
        if pert.select == self.hand_body:
            return
        pert.select = self.hand_body
        pert.flexselect = -1
        pert.skinselect = -1
        pert.localpos[:] = 0.0
        hand = self.data.xpos[self.hand_body]
        pert.refpos[:] = hand
        pert.refselpos[:] = hand
        pert.refquat[:] = (1.0, 0.0, 0.0, 0.0)

    @property
    def shadows(self) -> bool:
        """Shadows and reflections on (MuJoCo's default)?

        Off, a software renderer (Xvfb's llvmpipe) draws a frame of the scene and its guide
        markers in less than half the time: 0.16 s instead of 0.38 s here (2 shared cores,
        1280x1024 screen). A GPU needs neither.
        """
        return bool(self._handle.user_scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW])

    @shadows.setter
    def shadows(self, on: bool) -> None:
        with self._handle.lock():
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
                self._handle.user_scn.flags[flag] = bool(on)

    def _set_texts(self, status: list[tuple[str, str]]) -> None:
        factor = self.clock.realtime_factor
        # ASCII only: MuJoCo's overlay font has no glyphs beyond it.
        status = [*self.extra_status, *status]
        status.append(("real time", "-" if factor is None else f"{factor:.3f}"))
        labels = "\n".join(label for label, _ in status)
        values = "\n".join(value for _, value in status)
        font, grid = mujoco.mjtFont, mujoco.mjtGridPos
        texts: list[tuple[int, int, str, str]] = [
            (int(font.mjFONT_NORMAL), int(grid.mjGRID_TOPLEFT), labels, values),
            (int(font.mjFONT_NORMAL), int(grid.mjGRID_BOTTOMLEFT), HELP, ""),
        ]
        if self.message:
            texts.append((int(font.mjFONT_BIG), int(grid.mjGRID_TOP), self.message, ""))
        self._texts.push(texts)

    def idle(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Keep the window live for ``seconds`` without stepping (a countdown, a pause).

        Draws what the last :meth:`show` drew, with its status, and :attr:`message` as it
        is now. Returns early, True, when ``until()`` becomes true; False when the time is
        up or the window closed. The pacing restarts afterwards, since the simulated clock
        stood still meanwhile.
        """
        draw, lines = self._last
        end = time.perf_counter() + seconds
        while self.is_running and time.perf_counter() < end:
            if until is not None and until():
                self._last_text = -np.inf
                self.clock.restart(float(self.data.time))
                return True
            self.show(draw, lines, float(self.data.time), pace=False)
            time.sleep(0.02)
        self._last_text = -np.inf
        self.clock.restart(float(self.data.time))
        return False

    def refresh_text(self) -> None:
        """Send the overlay on the next :meth:`show`, however recent the last one."""
        self._last_text = -np.inf

    # ------------------------------------------------------------------ exit
    def close(self) -> None:
        """Close the window and wait for the viewer's thread, so the process exits cleanly.

        The thread ends its render loop and frees its GL context; exiting before that
        let ``atexit`` terminate GLFW under it (segmentation fault, status 139).
        """
        if self._closed:
            return
        self._closed = True
        self._listeners.clear()
        self._handle.close()
        self._texts.stop()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=10.0)


def _close_at_exit(ref: weakref.ReferenceType[HumanViewer]) -> None:
    """``atexit`` hook: close a viewer the program left open (registered after MuJoCo's)."""
    viewer = ref()
    if viewer is not None:
        viewer.close()


def keys_pressed(viewer: HumanViewer | None, keys: Iterable[int]) -> Callable[[], bool]:
    """A flag that turns true at the first press of one of ``keys``; for :meth:`HumanViewer.idle`.

    The listener it installs stays until the flag is read true once.
    """
    wanted = set(keys)
    hit = threading.Event()

    def listener(key: int) -> None:
        if key in wanted:
            hit.set()

    if viewer is not None:
        viewer.add_key_listener(listener)

    def pressed() -> bool:
        if hit.is_set():
            if viewer is not None:
                viewer.remove_key_listener(listener)
            return True
        return False

    return pressed


__all__ = [
    "HELP",
    "HumanViewer",
    "NoDisplayError",
    "PacedClock",
    "camera_id",
    "check_display",
    "keys_pressed",
    "project",
    "screen_axes",
]
