"""mp4 files from rendered frames, written atomically like every file the project writes.

Frames go straight to the ffmpeg binary that imageio-ffmpeg ships (the ``video`` extra, also
part of ``rl``, which also holds moviepy, what ``gymnasium.wrappers.RecordVideo`` needs).
Not through moviepy: its ``ImageSequenceClip`` (2.1-2.2) drops the last frame. ffmpeg picks
the container from the file name, so the temp file keeps the ``.mp4`` suffix; it is renamed
over the destination only once ffmpeg has finished.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

MISSING_VIDEO = (
    "writing video needs imageio-ffmpeg, in the 'video' extra (also part of 'rl'): "
    "pip install -c constraints.txt -e '.[video]'"
)


def have_video() -> bool:
    """Whether the mp4 writer can be imported (checked before any episode is run)."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def write_mp4(
    path: str | os.PathLike[str], frames: Sequence[NDArray[np.uint8]], fps: float
) -> Path:
    """Encode ``frames`` (each (h, w, 3) uint8, h and w even) as H.264 in ``path`` at ``fps``."""
    import imageio_ffmpeg

    path = Path(path)
    if not frames:
        raise ValueError(f"{path}: no frames to write")
    height, width = np.asarray(frames[0]).shape[:2]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    writer = imageio_ffmpeg.write_frames(
        str(tmp), (width, height), fps=fps, codec="libx264", macro_block_size=2,
        ffmpeg_log_level="error",
    )  # fmt: skip
    try:
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        writer.close()
        os.replace(tmp, path)
    finally:
        writer.close()
        tmp.unlink(missing_ok=True)
    return path
