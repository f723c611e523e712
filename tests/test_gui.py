"""The human viewer in a real window under Xvfb: a scripted mouse drags the hand.

The GUI part runs in a subprocess (``tests/gui_drag.py``) under ``xvfb-run`` with
``MUJOCO_GL=glfw``, so this session keeps its headless EGL backend. Skipped, with the
reason, where Xvfb or xdotool are missing (``.ci/run`` installs both).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

MISSING = [tool for tool in ("xvfb-run", "xdotool") if shutil.which(tool) is None]
pytestmark = pytest.mark.skipif(
    bool(MISSING), reason=f"needs {' and '.join(MISSING)} (apt-get install xvfb xdotool)"
)


@pytest.fixture(scope="module")
def drag(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run the scripted drag once for the module; its exit status and result file."""
    out = tmp_path_factory.mktemp("gui") / "drag.json"
    env = {**os.environ, "MUJOCO_GL": "glfw"}
    done = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable,
         str(Path(__file__).with_name("gui_drag.py")), str(out)],
        env=env, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    result = json.loads(out.read_text()) if out.is_file() else {}
    return {"returncode": done.returncode, "stderr": done.stderr[-3000:], **result}


def test_viewer_process_exits_cleanly(drag: dict[str, Any]) -> None:
    """env.close() then interpreter exit: status 0 (it was 139, a segfault in GLFW)."""
    assert drag["returncode"] == 0, drag["stderr"]
    assert drag["errors"] == []
    assert drag["viewer_threads_alive"] == []


def test_drag_moves_the_hand_and_the_wrist_follows(drag: dict[str, Any]) -> None:
    """The hand goes where the mouse dragged it; the wrist follows it there."""
    world = np.array(drag["drag_world"])
    hand, wrist = np.array(drag["hand_moved"]), np.array(drag["wrist_moved"])
    unit = world / np.linalg.norm(world)
    assert hand @ unit > 0.8 * np.linalg.norm(world), (hand, world)
    assert np.linalg.norm(hand - (hand @ unit) * unit) < 0.2 * np.linalg.norm(world)
    assert wrist @ unit > 0.7 * np.linalg.norm(world), (wrist, world)
    assert drag["selected_body"] == drag["hand_body"]


def test_page_up_in_the_window_lifts_the_hand(drag: dict[str, Any]) -> None:
    """Three key presses reach the keyboard operator through MuJoCo's key callback."""
    np.testing.assert_allclose(drag["keyboard_hand_moved"], [0.0, 0.0, 0.06], atol=1e-9)


def test_the_drag_is_the_operator_force(drag: dict[str, Any]) -> None:
    """The person's force reaches the arm as the action (non-zero operator_force), and the
    viewer's own mouse spring never does (xfrc_applied stays zero after every step)."""
    forces = np.linalg.norm(np.array(drag["operator_forces"]), axis=1)
    assert forces[0] == 0.0
    assert forces.max() > 5.0
    assert drag["max_xfrc_applied"] == 0.0
