"""A pilot of ``pvf play`` with a scripted mouse in place of a person, and its report.

No person is available here, so this runs the real study session (``pvf play`` in a real
viewer window under Xvfb) and drives it as a person would: it reads the session log on
``pvf play``'s stdout, presses Space at each ``ready``, and at each ``go`` drags the hand
with X events (``xdotool``: Ctrl+right-drag and Shift+Ctrl+right-drag, see
:mod:`pvf_gym.envs.scripted_mouse`) towards the shelf. Two scripted participants:

* ``route``: around the cupboard's side wall first (sideways and to the shelf's height in
  front of the cupboard), then into the shelf, as the guides would go;
* ``straight``: straight at the goal, the careless reach that hits the side wall unguided.

Then it runs ``pvf benchmark`` on the synthetic population with the same tasks and modes
and puts both side by side with ``pvf compare``, and saves screenshots of the window to
``--shots``: the ready prompt (``viewer_ready.png``) and a trial in progress in each mode
block (``play_none.png``, ``play_single.png``, ``play_multi.png``; ``viewer.png`` = multi).

    .venv/bin/python scripts/pilot_play.py --out runs/pilot [--trials 2] [--shots docs/img]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

STYLES = {"PILOT01": "route", "PILOT02": "straight"}


def parse(line: str) -> tuple[str, dict[str, str]]:
    """``event k=v k=v`` → (event, fields); other lines → ("", {})."""
    match = re.fullmatch(r"(\w+)((?: \w+=\S*)*)", line.strip())
    if not match:
        return "", {}
    fields = dict(token.split("=", 1) for token in match.group(2).split())
    return match.group(1), fields


class ScriptedPerson:
    """Plans a trial's hand path from the start pose and drags the window's hand along it."""

    def __init__(self, style: str, shots: Path | None) -> None:
        import gymnasium as gym

        import pvf_gym

        self.style, self.shots = style, shots
        self._gym, self._env_id = gym, pvf_gym.ENV_ID
        self._envs: dict[str, Any] = {}
        self.mouse: Any = None
        self.block = ""

    def env(self, mode: str) -> Any:
        """A headless env of ``mode``, to know the start pose, the goal and the camera."""
        if mode not in self._envs:
            self._envs[mode] = self._gym.make(self._env_id, assistance=mode)
        return self._envs[mode]

    def waypoints(self, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
        """Where the hand goes, in order."""
        if self.style == "route":
            return [np.array([start[0], goal[1], goal[2]]), goal]
        return [goal]

    def ready(self, fields: dict[str, str]) -> None:
        """A new block opens a new window: find it; then press Space."""
        from pvf_gym.envs.scripted_mouse import XDoTool

        if fields["block"] != self.block or self.mouse is None:
            self.mouse = XDoTool(timeout=60.0)
            self.block = fields["block"]
        time.sleep(0.5)
        if self.shots is not None and not (self.shots / "viewer_ready.png").exists():
            self.screenshot(self.shots / "viewer_ready.png")
        self.mouse.key("space")

    def go(self, fields: dict[str, str]) -> None:
        """Drag the hand along the waypoints, one segment after the other."""
        from pvf_gym.envs.scripted_mouse import drag_hand

        env = self.env(fields["mode"])
        _, info = env.reset(seed=int(fields["seed"]), options={"task": fields["task"]})
        u = env.unwrapped
        goal = u.task_goal(fields["task"])
        # One shot of a trial in progress per mode block (play_none.png, ...), taken by the
        # first participant, plus viewer.png of the multi block for the README.
        shots = [] if self.shots is None or fields["practice"] != "0" else [
            self.shots / name for name in (f"play_{fields['mode']}.png",
                                           *(["viewer.png"] if fields["mode"] == "multi" else []))
            if not (self.shots / name).exists()
        ]  # fmt: skip
        for point in self.waypoints(info["ee_position"].copy(), goal):
            # The headless copy's hand stands where the window's will be after this drag.
            drag_hand(self.mouse, env, point, steps=10, step_delay=0.02, hold=0.3)
            u.scene.place_hand(point)
            time.sleep(0.5)
            for path in shots:
                self.screenshot(path)
            shots = []

    def screenshot(self, path: Path) -> None:
        """The window's pixels, from the X server (Pillow's ImageGrab over XCB)."""
        from PIL import ImageGrab

        x, y, w, h = self.mouse.geometry()
        image = ImageGrab.grab(bbox=(x, y, x + w, y + h), xdisplay=os.environ["DISPLAY"])
        path.parent.mkdir(parents=True, exist_ok=True)
        image.save(path)
        print(f"screenshot {path}", flush=True)


def play(pvf: Path, participant: str, args: argparse.Namespace, shots: Path | None) -> int:
    """Run one participant's session, driving it from its log; the session's exit status."""
    cmd = [str(pvf), "play", "--participant", participant, "--tasks", args.tasks,
           "--modes", args.modes, "--trials", str(args.trials), "--familiarisation", "1",
           "--countdown", "1", "--out", str(args.out), "--no-shadows"]  # fmt: skip
    person = ScriptedPerson(STYLES[participant], shots)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1)
    assert proc.stdout is not None
    for line in proc.stdout:
        event, fields = parse(line)
        if event in ("ready", "done", "session", "finished"):
            print(f"[{participant}/{person.style}] {line.strip()}", flush=True)
        if event == "ready":
            person.ready(fields)
        elif event == "go":
            person.go(fields)
    return proc.wait()


def main() -> int:
    """Re-run under Xvfb if needed; the pilot sessions, the synthetic benchmark, the report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs/pilot"))
    parser.add_argument("--synthetic", type=Path, default=Path("runs/pilot_synthetic"))
    parser.add_argument("--tasks", default="upper,lower")
    parser.add_argument("--modes", default="none,single,multi")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--shots", type=Path, default=None, help="folder for the screenshots")
    args = parser.parse_args()
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        if shutil.which("xvfb-run") is None or shutil.which("xdotool") is None:
            print("needs a display, or xvfb-run and xdotool", file=sys.stderr)
            return 2
        env = {**os.environ, "MUJOCO_GL": "glfw"}
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", sys.executable, *sys.argv]
        return subprocess.run(cmd, env=env, check=False).returncode
    pvf = Path(sys.executable).with_name("pvf")
    started = time.perf_counter()
    for participant in STYLES:
        status = play(pvf, participant, args, args.shots)
        if status != 0:
            print(f"pvf play {participant} exited with {status}", file=sys.stderr)
            return status
    print(f"pilot sessions: {time.perf_counter() - started:.0f} s", flush=True)
    subprocess.run([str(pvf), "benchmark", "--operators", "population", "--tasks", args.tasks,
                    "--modes", args.modes, "--episodes", "10", "--out", str(args.synthetic),
                    "--no-progress"], check=True, stdout=subprocess.DEVNULL)  # fmt: skip
    compare = args.out.parent / f"{args.out.name}_vs_synthetic"
    subprocess.run([str(pvf), "compare", str(args.out), str(args.synthetic), "--labels",
                    "pilot,synthetic", "--out", str(compare)], check=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
