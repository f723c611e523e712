"""Video from a ``make test`` install: Gymnasium's RecordVideo and ``pvf demo --video``."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

import pvf_gym
from pvf_gym.cli import main


def _read(path: Path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    with imageio.get_reader(path) as reader:
        return [np.asarray(f) for f in reader]


def test_record_video_writes_a_non_empty_mp4(tmp_path: Path) -> None:
    env = gym.make(
        pvf_gym.ENV_ID, render_mode="rgb_array", width=64, height=48, max_episode_steps=10
    )
    folder = tmp_path / "videos"
    env = RecordVideo(env, str(folder), episode_trigger=lambda _: True, disable_logger=True)
    env.reset(seed=0)
    truncated = terminated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
    env.close()
    videos = sorted(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0
    frames = _read(videos[0])
    # The reset frame and one per step, less the last one that moviepy's ImageSequenceClip
    # (2.1-2.2) drops; H.264 keeps the size.
    assert len(frames) in (10, 11) and frames[0].shape == (48, 64, 3)


def test_write_mp4_round_trips_every_frame(tmp_path: Path) -> None:
    from pvf_gym.video import write_mp4

    grey = [np.full((48, 64, 3), 20 * i, dtype=np.uint8) for i in range(11)]
    path = write_mp4(tmp_path / "grey.mp4", grey, fps=50)
    back = _read(path)
    assert len(back) == 11
    np.testing.assert_allclose([f.mean() for f in back], [20 * i for i in range(11)], atol=3)
    assert [p.name for p in tmp_path.iterdir()] == ["grey.mp4"]


def test_pvf_demo_video_records_one_episode_per_mode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # Episodes of at most 5 steps keep the test short (rendering is CPU-only here).
    make = gym.make
    monkeypatch.setattr(gym, "make", lambda *a, **k: make(*a, max_episode_steps=5, **k))
    video = tmp_path / "clips" / "demo.mp4"
    argv = ["demo", "--task", "lower", "--out", str(tmp_path), "--video", str(video),
            "--video-size", "64x48"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("video: "))
    # Three truncated episodes of 5 steps, each with its reset frame: 18 frames at 50 fps,
    # the modes starting at frames 0, 6 and 12 (0, 0.12 and 0.24 s).
    assert line == (
        f"video: {video} (none 0.0-0.1 s, single 0.1-0.2 s, multi 0.2-0.4 s; 18 frames at 50 fps)"
    )
    frames = _read(video)
    assert len(frames) == 18 and frames[0].shape == (48, 64, 3)
    assert sorted(p.name for p in video.parent.iterdir()) == ["demo.mp4"], "no temp file left"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--video", "demo.avi"], "--video demo.avi: the file name must end in .mp4"),
        (["--video-size", "64"], "expected WIDTHxHEIGHT"),
    ],
)
def test_pvf_demo_video_errors_are_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        code = main(["demo", "--out", str(tmp_path), *argv])
        raise SystemExit(code)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1], err  # the one error line (argparse puts its usage above)
