"""Run by ``tests/test_gui.py`` under ``xvfb-run``: drag the hand in a real viewer window.

Opens ``pvf_gym/Cupboard-v0`` with ``render_mode="human"``, lets a thread drive the window
with X events (double-click on the hand, then Ctrl+right-drag up and to the right) while
the main thread steps the env with the hand operator, closes the env and writes what
happened to the JSON file named by the first argument. Exits 0 only if it got there.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import gymnasium as gym
import numpy as np

import pvf_gym  # noqa: F401 - registers the env
from pvf_gym.envs.hand import HandOperator
from pvf_gym.envs.scripted_mouse import XDoTool, drag_pixels
from pvf_gym.envs.viewer import project, screen_axes

DRAG = np.array([0.12, 0.0, 0.10])
"""The drag in world terms: 12 cm to the screen's right (horizontal) and 10 cm up."""


def main(out: str) -> int:
    """Drag, step, close; the result file says what moved and with what force."""
    env = gym.make("pvf_gym/Cupboard-v0", render_mode="human", assistance="none")
    obs, info = env.reset(seed=0, options={"task": "upper"})
    u = env.unwrapped
    viewer = u.viewer
    viewer.shadows = False
    operator = HandOperator(env)
    model, data = u.scene.model, u.scene.data
    width, height = viewer.viewport
    hand0 = u.scene.hand_position.copy()
    start = project(model, data, viewer.camera, hand0, width, height)

    right, _ = screen_axes(data, viewer.camera)
    world = DRAG[0] * right + DRAG[2] * np.array([0.0, 0.0, 1.0])
    motion, _ = drag_pixels(model, data, viewer.camera, hand0, world, height)
    errors: list[str] = []

    def drive() -> None:
        try:
            mouse = XDoTool()
            mouse.double_click(*start)
            time.sleep(0.3)
            mouse.drag(start, motion, started=lambda: viewer._handle.perturb.active != 0, hold=1.0)
        except Exception as exc:  # noqa: BLE001 - reported in the result file
            errors.append(f"{type(exc).__name__}: {exc}")

    driver = threading.Thread(target=drive, daemon=True)
    wrist0 = info["ee_position"].copy()
    forces, xfrc = [], 0.0
    driver.start()
    deadline = time.monotonic() + 90.0
    settle = None
    while time.monotonic() < deadline:
        obs, _, terminated, truncated, info = env.step(operator(obs, info))
        forces.append(info["operator_force"].tolist())
        xfrc = max(xfrc, float(np.abs(data.xfrc_applied).max()))
        if not driver.is_alive():
            settle = settle or time.monotonic() + 1.5
            if time.monotonic() > settle:
                break
        if terminated or truncated:
            obs, info = env.reset(seed=1, options={"task": "upper"})
            errors.append("the episode ended during the drag")
    result = {
        "errors": errors,
        "drag_world": world.tolist(),
        "hand_moved": (u.scene.hand_position - hand0).tolist(),
        "wrist_moved": (info["ee_position"] - wrist0).tolist(),
        "operator_forces": forces,
        "max_xfrc_applied": xfrc,
        "realtime_factor": viewer.clock.realtime_factor,
        "selected_body": int(viewer._handle.perturb.select),
        "hand_body": int(u.scene.hand_body_id),
    }
    result["keyboard_hand_moved"] = press_page_up(env, obs, info, errors)
    env.close()
    # close() returns only once MuJoCo's render thread is gone: exiting with it still
    # running let atexit terminate GLFW under it (status 139).
    result["viewer_threads_alive"] = [t.name for t in viewer._threads if t.is_alive()]
    with open(out, "w", encoding="utf-8") as fh:
        json.dump(result, fh)
    return 0


def press_page_up(env: gym.Env, obs: np.ndarray, info: dict, errors: list[str]) -> list[float]:
    """Three Page Up presses in the window, stepped with the keyboard operator: how the
    hand moved (the presses travel X server → MuJoCo's key callback → the operator)."""
    from pvf_gym.envs.hand import KeyboardOperator

    u = env.unwrapped
    operator = KeyboardOperator(env, step=0.02)
    operator.reset(seed=0)
    hand = u.scene.hand_position.copy()
    try:
        mouse = XDoTool()
        for _ in range(3):
            mouse.key("Page_Up")
    except Exception as exc:  # noqa: BLE001 - reported in the result file
        errors.append(f"{type(exc).__name__}: {exc}")
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        obs, _, _, _, info = env.step(operator(obs, info))
        if u.scene.hand_position[2] - hand[2] >= 0.06 - 1e-9:
            break
    return (u.scene.hand_position - hand).tolist()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
