"""Episode videos: frames of the task's render camera every k-th control step, written as mp4.

Rendering every control step would make a push ~40x slower (a frame costs ~0.1 s on the CPU), so the
recorder hooks the motion planner's ``on_step`` and renders every ``every``-th step only. Beside the
render it can show a *decision panel*: the top view (colour heightmap) with the ROI, the target's outline
and the chosen push drawn (:func:`push_panel`), kept until the next decision.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from aer import geometry
from aer.geometry import CELL_M, GRID, ROI

if TYPE_CHECKING:
    from aer.episode.perception import Perception

_ROI_COLOUR, _TARGET_COLOUR, _PUSH_COLOUR = (255, 230, 0), (0, 255, 0), (255, 40, 40)


class FrameRecorder:
    """Collects (H, W, 3) uint8 frames from ``task.render()`` (the env needs ``render_mode='rgb_array'``),
    with the current decision panel (if any) to their right."""

    def __init__(self, task, every: int = 5):
        if every < 1:
            raise ValueError(f"every must be at least 1, got {every}")
        self.task, self.every = task, every
        self.frames: list[np.ndarray] = []
        self.panel: np.ndarray | None = None
        """(h, w, 3) uint8 image shown beside the render, or None."""
        self.strip: list[np.ndarray] = []
        """The panels shown so far (each push drawn on the view before it), then the view after the last
        push: the episode's push strip (:func:`write_strip`)."""
        self._provisional: np.ndarray | None = None
        self._steps = 0

    def show(self, panel: np.ndarray, provisional: bool = False) -> None:
        """Show ``panel`` beside the render from now on, add it to the strip and capture a frame. A
        ``provisional`` panel (a view with no push drawn: the start, the view after a push) leaves the strip
        again when another panel follows, which shows the same view with the next push drawn."""
        if self._provisional is not None:
            self.strip = [p for p in self.strip if p is not self._provisional]
        self.panel = panel
        self.strip.append(panel)
        self._provisional = panel if provisional else None
        self.capture()

    def __call__(self) -> None:
        """Count one control step; render on every ``every``-th."""
        self._steps += 1
        if self._steps % self.every == 0:
            self.capture()

    def capture(self) -> None:
        """Render one frame now."""
        frame = np.asarray(self.task.render()[0].cpu().numpy(), dtype=np.uint8)
        if self.panel is not None:
            height = frame.shape[0]
            width = round(self.panel.shape[1] * height / self.panel.shape[0])
            frame = np.concatenate([frame, cv2.resize(self.panel, (width, height), interpolation=cv2.INTER_NEAREST)], 1)
        self.frames.append(frame)

    def write(self, path: str | Path, fps: int = 10) -> Path:
        """Write the frames as an H.264 mp4 (``fps`` frames per second of video)."""
        import imageio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        width = max(frame.shape[1] for frame in self.frames)  # frames from before the first panel are narrower
        frames = [np.pad(f, ((0, 0), (0, width - f.shape[1]), (0, 0))) for f in self.frames]
        imageio.mimwrite(path, frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)
        return path


def frame_strip(video: str | Path, path: str | Path, count: int = 6, columns: int = 3, width: int = 480) -> Path:
    """Write ``count`` evenly spaced frames of ``video`` as one PNG grid (``columns`` per row, each frame
    scaled to ``width`` pixels wide): the still that READMEs show."""
    import imageio

    frames = imageio.mimread(video, memtest=False)
    picks = [frames[round(i)] for i in np.linspace(0, len(frames) - 1, count)]
    scaled = [cv2.resize(f, (width, round(f.shape[0] * width / f.shape[1])), interpolation=cv2.INTER_AREA) for f in picks]
    blank = np.zeros_like(scaled[0])
    rows = [np.concatenate((scaled[i : i + columns] + [blank] * columns)[:columns], 1) for i in range(0, count, columns)]
    path = Path(path)
    cv2.imwrite(str(path), np.concatenate(rows, 0)[..., ::-1])
    return path


def write_strip(panels: list[np.ndarray], path: str | Path, columns: int = 4, width: int = 336) -> Path:
    """Write ``panels`` ((h, w, 3) uint8 RGB each) side by side as one PNG, ``columns`` per row, each scaled
    to ``width`` pixels wide: an episode's pushes at a glance (the paper's Fig. 8)."""
    scaled = [cv2.resize(p, (width, round(p.shape[0] * width / p.shape[1])), interpolation=cv2.INTER_AREA) for p in panels]
    blank, columns = np.zeros_like(scaled[0]), min(columns, len(scaled))
    rows = [np.concatenate((scaled[i : i + columns] + [blank] * columns)[:columns], 1) for i in range(0, len(scaled), columns)]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate(rows, 0)[..., ::-1])
    return path


def push_panel(perception: Perception, action: int | None, push_length_m: float, caption: str = "") -> np.ndarray:
    """(448, 448, 3) uint8 RGB top view of the workspace (+x up, +y right: the robot sits below the bottom
    edge) from the colour heightmap, with the ROI (yellow), the target's outline (green) and, when
    ``action`` is given, the push as an arrow from its start cell, ``push_length_m`` long (red)."""
    image = np.ascontiguousarray(perception.maps.color[::-1])

    def to_pixel(grid_cell) -> tuple[int, int]:
        row, col = grid_cell
        return int(round(col)), int(round(GRID - 1 - row))

    contours, _ = cv2.findContours(perception.target_mask[::-1].astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, _TARGET_COLOUR, 2)
    window = perception.window
    if window is not None:
        corners = [to_pixel((window.row0, window.col0)), to_pixel((window.row0 + ROI - 1, window.col0 + ROI - 1))]
        cv2.rectangle(image, corners[0], corners[1], _ROI_COLOUR, 2)
        if action is not None:
            direction, row, col = geometry.decode_action(action)
            start = window.to_grid(np.array([row, col], np.float64))
            end = start + geometry.direction_vector(int(direction)) * push_length_m / CELL_M
            cv2.arrowedLine(image, to_pixel(start), to_pixel(end), _PUSH_COLOUR, 3, tipLength=0.2)
            cv2.circle(image, to_pixel(start), 5, _PUSH_COLOUR, -1)
    if caption:
        cv2.putText(image, caption, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
    return image
