"""Episode videos: frames of the task's render camera every k-th control step, written as mp4.

Rendering every control step would make a push ~40x slower (a frame costs ~0.1 s on the CPU), so the
recorder hooks the motion planner's ``on_step`` and renders every ``every``-th step only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class FrameRecorder:
    """Collects (H, W, 3) uint8 frames from ``task.render()`` (the env needs ``render_mode='rgb_array'``)."""

    def __init__(self, task, every: int = 5):
        if every < 1:
            raise ValueError(f"every must be at least 1, got {every}")
        self.task, self.every = task, every
        self.frames: list[np.ndarray] = []
        self._steps = 0

    def __call__(self) -> None:
        """Count one control step; render on every ``every``-th."""
        self._steps += 1
        if self._steps % self.every == 0:
            self.capture()

    def capture(self) -> None:
        """Render one frame now."""
        self.frames.append(np.asarray(self.task.render()[0].cpu().numpy(), dtype=np.uint8))

    def write(self, path: str | Path, fps: int = 10) -> Path:
        """Write the frames as an H.264 mp4 (``fps`` frames per second of video)."""
        import imageio

        path = Path(path)
        imageio.mimwrite(path, self.frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)
        return path
