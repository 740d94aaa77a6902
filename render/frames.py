"""FrameRenderer: one annotated picture per output step.

Combines the palette, the rasteriser and the overlays: particles are coloured
by material id (or by a scalar through a colour map, with a colour bar), walls
are grey, and the time stamp, scale bar and optional title are drawn on top.
"""
from __future__ import annotations

import numpy as np

from . import overlay
from .palette import colormap, material_colors, parse_color
from .raster import Rasterizer


class FrameRenderer:
    """Render annotated frames of a fixed window (see ``Rasterizer`` for sizes)."""

    def __init__(self, window, spacing, material_names, colors=None, width=1280,
                 background=(255, 255, 255), title=None, cmap="viridis",
                 show_time=True, show_scale_bar=True, arch="cpu"):
        self.material_names = list(material_names)
        self.palette = material_colors(self.material_names, colors)
        self.background = parse_color(background)
        self.raster = Rasterizer(window, width=width, spacing=spacing,
                                 background=self.background, arch=arch)
        self.title = title
        self.cmap = cmap
        self.show_time = show_time
        self.show_scale_bar = show_scale_bar
        self.text_color = overlay.text_color(self.background)

    @property
    def size(self):
        """(width, height) in pixels."""
        return self.raster.width, self.raster.height

    def frame(self, positions, material, wall_positions=None, time=None,
              scalar=None, scalar_name=None, vmin=None, vmax=None) -> np.ndarray:
        """(H, W, 3) uint8 image of the particles at ``time`` (seconds).

        ``material`` holds one material id per particle (index into
        ``material_names``).  With ``scalar`` (one value per particle) the
        particles are coloured by it (range vmin..vmax, default data range).
        """
        n = len(positions)
        if scalar is not None:
            s = np.asarray(scalar, dtype=np.float64).ravel()
            if len(s) != n:
                raise ValueError(f"scalar has {len(s)} values for {n} particles")
            finite = s[np.isfinite(s)]
            lo = vmin if vmin is not None else (float(finite.min()) if finite.size else 0.0)
            hi = vmax if vmax is not None else (float(finite.max()) if finite.size else 1.0)
            colors = colormap(s, lo, hi, self.cmap)
        else:
            mat = np.asarray(material, dtype=np.int64).ravel()
            if len(mat) != n:
                raise ValueError(f"material has {len(mat)} ids for {n} particles")
            if n and (mat.min() < 0 or mat.max() >= len(self.palette)):
                raise ValueError(f"material ids must lie in 0..{len(self.palette) - 1}")
            colors = np.take(self.palette, mat, axis=0)
        img = self.raster.render(positions, colors, wall_positions)
        tc = self.text_color
        if self.show_scale_bar:
            xmin, _, xmax, _ = self.raster.window
            overlay.draw_scale_bar(img, self.raster.px_per_unit, xmax - xmin, tc)
        if time is not None and self.show_time:
            overlay.draw_time(img, time, tc)
        if self.title:
            overlay.draw_title(img, self.title, tc)
        if scalar is not None:
            overlay.draw_colorbar(img, lo, hi, self.cmap, scalar_name, tc)
        return img
