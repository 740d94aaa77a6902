"""MP4 output (H.264, yuv420p) through imageio-ffmpeg, optionally also PNG frames.

The ffmpeg process is started on the first ``append`` (the frame size is known
then); every appended frame is encoded (no frame-rate conversion, so no frame
is dropped or duplicated).  ``close`` is idempotent and leaves a playable file
even after a single frame; closing with no frames writes no video.
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np


class VideoWriter:
    """``with VideoWriter("out.mp4", fps=25, png_dir=None) as v: v.append(frame)``.

    Frames are (H, W, 3) uint8 RGB with even H and W, all of the same size.
    ``crf`` is the x264 constant-rate factor (lower = better, 18 ~ visually lossless).
    """

    def __init__(self, path, fps=25, png_dir=None, crf=18, preset="medium"):
        self.path = Path(path)
        self.fps = float(fps)
        self.png_dir = Path(png_dir) if png_dir is not None else None
        self.crf = int(crf)
        self.preset = preset
        self.n_frames = 0
        self._writer = None
        self._shape = None
        self._closed = False

    def _open(self, shape):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio.get_writer(
            str(self.path), format="FFMPEG", mode="I", fps=self.fps,
            codec="libx264", pixelformat="yuv420p", macro_block_size=2,
            quality=None, ffmpeg_log_level="error",
            ffmpeg_params=["-crf", str(self.crf), "-preset", self.preset],
        )
        self._shape = shape

    def append(self, frame):
        """Encode one frame (and write it as PNG when ``png_dir`` is set)."""
        if self._closed:
            raise RuntimeError("VideoWriter is closed")
        frame = np.ascontiguousarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"frame must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
        if frame.shape[0] % 2 or frame.shape[1] % 2:
            raise ValueError(f"frame size must be even for yuv420p, got {frame.shape[:2]}")
        if self._writer is None:
            self._open(frame.shape)
        elif frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from first {self._shape}")
        self._writer.append_data(frame)
        if self.png_dir is not None:
            self.png_dir.mkdir(parents=True, exist_ok=True)
            name = os.fspath(self.png_dir / f"frame_{self.n_frames:05d}.png")
            if not cv2.imwrite(name, frame[:, :, ::-1]):
                raise OSError(f"could not write {name}")
        self.n_frames += 1

    def close(self):
        """Finish the file; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
