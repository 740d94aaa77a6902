"""Rendering of particle snapshots to images and MP4 videos.

Independent of the solver: it takes plain NumPy arrays (positions, material
ids, optional scalars, wall positions) and produces uint8 RGB frames.

- ``palette``: material colours, colour maps (``material_colors``, ``colormap``)
- ``raster``:  Taichi disk splatting (``Rasterizer``, ``ensure_taichi``)
- ``overlay``: time stamp, title, scale bar, colour bar (OpenCV)
- ``frames``:  ``FrameRenderer`` = colours + raster + overlays
- ``video``:   ``VideoWriter`` (H.264 MP4, optional PNG frames)
"""
from .frames import FrameRenderer
from .palette import WALL_COLOR, colormap, material_colors
from .raster import Rasterizer, ensure_taichi
from .video import VideoWriter

__all__ = ["FrameRenderer", "Rasterizer", "VideoWriter", "material_colors", "colormap",
           "ensure_taichi", "WALL_COLOR"]
