"""Taichi rasteriser: particles -> anti-aliased disks in an RGB image.

Each particle is splatted as a disk of diameter one particle spacing (at least
``MIN_DIAMETER_PX`` pixels).  Splatting is order independent: every pixel
accumulates coverage-weighted colour and coverage with atomic adds (fixed
point, packed in two int64 per pixel), and a second pass composites the mean colour over what lies below::

    a = min(cov, 1);  colour = below * (1 - a) + (sum_col / sum_cov) * a

Walls are splatted and composited first (in ``WALL_COLOR``; the wall layer is
cached while the wall positions do not change), the fluid on top.
The kernels take ``ti.types.ndarray`` arguments only, so they compile once per
process however many ``Rasterizer`` objects exist.  Taichi is initialised
lazily (``ensure_taichi``), never at import.
"""

import numpy as np
import taichi as ti
import taichi.lang.impl as _impl

from .palette import WALL_COLOR, parse_color

MIN_DIAMETER_PX = 1.5
# Coverage is accumulated in fixed point (1.0 == COVERAGE_ONE) so that colour
# and coverage fit two 64-bit integer atomics per pixel (two 32-bit fields
# each: r|g and b|coverage), half the atomics of four float adds.  The fields
# hold up to ~8000 fully overlapping disks per pixel.
COVERAGE_ONE = 1024.0


def ensure_taichi(arch="cpu", **kwargs) -> bool:
    """Call ``ti.init`` unless Taichi is already initialised; True if it did."""
    if _impl.get_runtime().prog is not None:
        return False
    if isinstance(arch, str):
        arch = getattr(ti, arch)
    ti.init(arch=arch, **kwargs)
    return True


@ti.kernel
def _splat(pos: ti.types.ndarray(dtype=ti.f32, ndim=2),
           col: ti.types.ndarray(dtype=ti.u8, ndim=2),
           acc: ti.types.ndarray(dtype=ti.i64, ndim=3),
           x0: ti.f32, y1: ti.f32, px_per_unit: ti.f32, r: ti.f32):
    h = acc.shape[0]
    w = acc.shape[1]
    for i in range(pos.shape[0]):
        cx = (pos[i, 0] - x0) * px_per_unit          # pixel units, x right
        cy = (y1 - pos[i, 1]) * px_per_unit          # pixel units, y down
        # the comparisons are False for NaN, so such particles are skipped
        if cx > -r - 1.0 and cx < w + r + 1.0 and cy > -r - 1.0 and cy < h + r + 1.0:
            # packed per-unit-coverage increments: (r | g << 32) and (b | 1 << 32)
            rg = ti.cast(col[i, 0], ti.i64) + (ti.cast(col[i, 1], ti.i64) << 32)
            b1 = ti.cast(col[i, 2], ti.i64) + (ti.i64(1) << 32)
            # pixels whose centre lies within r + 0.5 of the disk centre
            ix0 = ti.max(ti.cast(ti.floor(cx - r), ti.i32), 0)
            ix1 = ti.min(ti.cast(ti.ceil(cx + r), ti.i32) - 1, w - 1)
            iy0 = ti.max(ti.cast(ti.floor(cy - r), ti.i32), 0)
            iy1 = ti.min(ti.cast(ti.ceil(cy + r), ti.i32) - 1, h - 1)
            reach2 = (r + 0.5) * (r + 0.5)
            for py in range(iy0, iy1 + 1):
                dy = py + 0.5 - cy
                for px in range(ix0, ix1 + 1):
                    dx = px + 0.5 - cx
                    d2 = dx * dx + dy * dy
                    if d2 < reach2:
                        cov = ti.min(r + 0.5 - ti.sqrt(d2), 1.0)
                        q = ti.cast(cov * COVERAGE_ONE + 0.5, ti.i64)
                        ti.atomic_add(acc[py, px, 0], q * rg)
                        ti.atomic_add(acc[py, px, 1], q * b1)


@ti.kernel
def _composite(acc: ti.types.ndarray(dtype=ti.i64, ndim=3),
               base: ti.types.ndarray(dtype=ti.u8, ndim=3),
               out: ti.types.ndarray(dtype=ti.u8, ndim=3),
               use_base: ti.i32, b0: ti.f32, b1: ti.f32, b2: ti.f32):
    """out = accumulated layer over (base if use_base else background); clears acc."""
    low = (ti.i64(1) << 32) - 1
    for y in range(acc.shape[0]):                     # rows in parallel
        for x in range(acc.shape[1]):
            below = ti.Vector([b0, b1, b2])
            if use_base:
                below = ti.Vector([ti.cast(base[y, x, 0], ti.f32), ti.cast(base[y, x, 1], ti.f32),
                                   ti.cast(base[y, x, 2], ti.f32)])
            res = below
            v1 = acc[y, x, 1]
            q = v1 >> 32                                  # summed coverage * COVERAGE_ONE
            if q > 0:
                v0 = acc[y, x, 0]
                sums = ti.Vector([ti.cast(v0 & low, ti.f32), ti.cast(v0 >> 32, ti.f32),
                                  ti.cast(v1 & low, ti.f32)])
                a = ti.min(ti.cast(q, ti.f32) / COVERAGE_ONE, 1.0)
                res = below * (1.0 - a) + sums / ti.cast(q, ti.f32) * a
                acc[y, x, 0] = 0
                acc[y, x, 1] = 0
            for k in ti.static(range(3)):
                out[y, x, k] = ti.cast(ti.min(ti.max(res[k] + 0.5, 0.0), 255.0), ti.u8)


def _even(n: float) -> int:
    return max(2, 2 * int(round(n / 2.0)))


class Rasterizer:
    """Render particle positions (world units) into (H, W, 3) uint8 images.

    ``window`` = (xmin, ymin, xmax, ymax) is the world rectangle shown; ``height``
    defaults to the window aspect ratio; both sizes are rounded to even numbers
    (needed for H.264 yuv420p).  The scale is ``width / (xmax-xmin)`` pixels
    per unit in both directions; the image top is at ``ymax`` (an explicit
    ``height`` crops or extends the view at the bottom).  ``spacing`` is the
    particle spacing = disk diameter in world units.
    """

    def __init__(self, window, width=1280, height=None, spacing=0.01,
                 background=(255, 255, 255), arch="cpu"):
        xmin, ymin, xmax, ymax = (float(v) for v in window)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"empty window {window!r}")
        self.window = (xmin, ymin, xmax, ymax)
        self.width = _even(width)
        self.px_per_unit = self.width / (xmax - xmin)
        self.height = _even(height if height is not None else (ymax - ymin) * self.px_per_unit)
        self.spacing = float(spacing)
        self.radius_px = 0.5 * max(self.spacing * self.px_per_unit, MIN_DIAMETER_PX)
        self.background = parse_color(background)
        self._arch = arch
        self._acc = None
        self._prog = None
        self._wall_key = None
        self._wall_img = None

    def _buffer(self):
        """The (H, W, 2) int64 accumulation ndarray, (re)made if Taichi was (re)initialised."""
        ensure_taichi(self._arch)
        prog = _impl.get_runtime().prog
        if self._acc is None or self._prog is not prog:
            self._acc = ti.ndarray(ti.i64, shape=(self.height, self.width, 2))
            self._acc.fill(0)
            self._prog = prog
            self._wall_key = None
        return self._acc

    def world_to_pixel(self, xy):
        """(N, 2) world coordinates -> (N, 2) float pixel coordinates (col, row)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = (xy[:, 0] - self.window[0]) * self.px_per_unit
        row = (self.window[3] - xy[:, 1]) * self.px_per_unit
        return np.stack([col, row], axis=1)

    def _layer(self, acc, positions, colors, base):
        """Splat one layer and composite it over ``base`` (None: background)."""
        pos = np.ascontiguousarray(np.asarray(positions, dtype=np.float32).reshape(-1, 2))
        col = np.ascontiguousarray(np.broadcast_to(np.asarray(colors, dtype=np.uint8),
                                                   (len(pos), 3)))
        if len(pos):
            _splat(pos, col, acc, self.window[0], self.window[3],
                   self.px_per_unit, self.radius_px)
        out = np.empty((self.height, self.width, 3), dtype=np.uint8)
        _composite(acc, out if base is None else base, out, int(base is not None),
                   *map(float, self.background))
        return out

    def _walls(self, acc, wall_positions):
        """Wall layer over the background, cached while the wall positions stay the same."""
        key = np.asarray(wall_positions, dtype=np.float32).reshape(-1, 2)
        if self._wall_key is None or not np.array_equal(key, self._wall_key):
            self._wall_img = self._layer(acc, key, WALL_COLOR, None)
            self._wall_key = key.copy()
        return self._wall_img

    def render(self, positions, colors, wall_positions=None) -> np.ndarray:
        """Draw walls (grey) then particles (``colors`` (N, 3) uint8) over the background."""
        acc = self._buffer()
        try:
            base = None
            if wall_positions is not None and len(wall_positions):
                base = self._walls(acc, wall_positions)
            return self._layer(acc, positions, colors, base)
        except BaseException:
            acc.fill(0)  # never leave stale coverage behind
            raise
