"""Cell-list neighbour search by counting sort, with a blocked prefix scan that runs on every backend.

The grid serves the neighbour lists (neighbours.py): cells are half the list radius (the largest
kernel support plus the lists' skin), so the 5 x 5 block around a particle's cell holds every particle
within that radius (81 candidate places per particle against 117 for 3 x 3 cells of a whole radius).
The stencil is clamped at the grid edges and wrapped along x when the domain is periodic. Taichi's
PrefixSumExecutor is CUDA/Vulkan-only, hence the scan here: per-block sums in parallel, a short serial
scan of the block sums, then per-block exclusive scans in parallel, all in one launch with the count
and the placing (`_build`).

Deterministic mode (solver.deterministic): the slot of a particle within its cell comes from an atomic
counter, so the in-cell order, and with it the order of every neighbour sum, depends on thread
timing. With ``CellGrid(deterministic=True)`` each cell's slice is then sorted by particle index, which
makes the order, and so every floating-point sum over neighbours, the same in every run.
"""
import math

import numpy as np
import taichi as ti

from .params import real_type, serial_light

SCAN_BLOCK = 256
REACH = 2                       # cells of half the support: a 5 x 5 block holds every neighbour
SPANS = 2 * (2 * REACH + 1)     # neighbour_span ranges per particle

GridInfo = ti.types.struct(origin=ti.math.vec2, inv_h=ti.math.vec2, ncx=ti.i32, ncy=ti.i32,
                           period=float, periodic=ti.i32)

VecArr = ti.types.ndarray(dtype=ti.math.vec2, ndim=1)
Vec3Arr = ti.types.ndarray(dtype=ti.math.vec3, ndim=1)
Arr = ti.types.ndarray(ndim=1)
Ref = ti.template()        # an array argument of a ti.func (passed by reference)


@ti.func
def grid_info(a: ti.template()) -> GridInfo:
    """The GridInfo packed by `CellGrid` into its ``info`` array (a struct argument costs a launch ten
    times more; see params.py)."""
    return GridInfo(origin=ti.math.vec2(a[0], a[1]), inv_h=ti.math.vec2(a[2], a[3]),
                    ncx=ti.cast(ti.round(a[4]), ti.i32), ncy=ti.cast(ti.round(a[5]), ti.i32), period=a[6],
                    periodic=ti.cast(ti.round(a[7]), ti.i32))


@ti.func
def cell_of(g: GridInfo, x):
    c = ti.cast(ti.floor((x - g.origin) * g.inv_h), ti.i32)
    if g.periodic:
        c.x = (c.x % g.ncx + g.ncx) % g.ncx
    return ti.math.clamp(c, ti.math.ivec2(0, 0), ti.math.ivec2(g.ncx - 1, g.ncy - 1))


@ti.func
def neighbour_span(g: GridInfo, c, s, start: ti.template()):
    """The s-th (0 <= s < SPANS) contiguous range [x, y) of sorted particle slots around cell c.

    Cells of one grid row are consecutive in the sorted order, so the REACH x REACH block around c is
    one range per row (two where a periodic row wraps); empty ranges come back as (0, 0)."""
    dy = s // 2 - REACH
    part = s % 2
    cy = c.y + dy
    lo = c.x - REACH
    hi = c.x + REACH
    span = ti.math.ivec2(0, 0)
    if 0 <= cy < g.ncy:
        a = -1
        b = -1
        if not g.periodic:
            if part == 0:
                a = ti.max(lo, 0)
                b = ti.min(hi, g.ncx - 1)
        elif lo < 0:
            if part == 0:
                a = 0
                b = hi
            else:
                a = lo + g.ncx
                b = g.ncx - 1
        elif hi >= g.ncx:
            if part == 0:
                a = lo
                b = g.ncx - 1
            else:
                a = 0
                b = hi - g.ncx
        elif part == 0:
            a = lo
            b = hi
        if a >= 0:
            row = g.ncx * cy
            span = ti.math.ivec2(start[row + a], start[row + b + 1])
    return span


@ti.func
def min_image(g: GridInfo, d):
    """Separation vector, wrapped to the nearest periodic image along x."""
    if g.periodic:
        d.x -= g.period * ti.round(d.x / g.period)
    return d


@ti.func
def _listed_cell(g: GridInfo, pos: ti.template(), mat: ti.template(), first, i):
    """The cell of particle i, -1 for one left out (below ``first``, or removed)."""
    k = -1
    if i >= first and mat[i] >= 0:
        cc = cell_of(g, pos[i])
        k = cc.x + g.ncx * cc.y
    return k


@ti.func
def _count(g: GridInfo, pos: ti.template(), mat: ti.template(), first, n, count: ti.template()):
    """The cells' counts of live particles."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for c in range(count.shape[0]):
        count[c] = 0
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(n):
        k = _listed_cell(g, pos, mat, first, i)
        if k >= 0:
            ti.atomic_add(count[k], 1)


@ti.func
def scan(count: ti.template(), start: ti.template(), block: ti.template(), ncell):
    """start[k] = sum of count[0..k-1]; start[ncell] = total. ``count`` and ``start`` may be one array
    (the counts are then scanned in place)."""
    nb = (ncell + SCAN_BLOCK - 1) // SCAN_BLOCK
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(nb):
        s = 0
        for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, ncell)):
            s += count[k]
        block[b] = s
    ti.loop_config(serialize=True)
    for b in range(1):
        acc = 0
        for k in range(nb):
            s = block[k]
            block[k] = acc
            acc += s
        start[ncell] = acc
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(nb):
        s = block[b]
        for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, ncell)):
            c = count[k]
            start[k] = s
            s += c


@ti.kernel
def exclusive_scan(count: Arr, start: Arr, block: Arr, ncell: ti.i32):
    """The scan alone (tests)."""
    scan(count, start, block, ncell)


@ti.func
def _place(g: GridInfo, pos: ti.template(), mat: ti.template(), first, n, start: ti.template(),
           order: ti.template()):
    """Each live particle into the next free place of its cell: start[k] is advanced as the cell
    fills, so afterwards it holds the cell's end, the next cell's start (_unshift puts it back). No
    per-particle rank is stored between the two passes (4 bytes a slot)."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(n):
        k = _listed_cell(g, pos, mat, first, i)      # recomputed: cheaper than storing it
        if k >= 0:
            order[ti.atomic_add(start[k], 1)] = i


@ti.func
def _unshift(start: ti.template(), block: ti.template(), ncell):
    """start[k] = start[k - 1] for k = ncell - 1 .. 1 and start[0] = 0, by scan blocks: each block's
    incoming value is read first, then the blocks shift in parallel."""
    nb = (ncell + SCAN_BLOCK - 1) // SCAN_BLOCK
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(nb):
        v = 0
        if b > 0:
            v = start[b * SCAN_BLOCK - 1]
        block[b] = v
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(nb):
        lo = b * SCAN_BLOCK
        k = ti.min(lo + SCAN_BLOCK, ncell) - 1
        while k > lo:
            start[k] = start[k - 1]
            k -= 1
        start[lo] = block[b]


@ti.func
def _sort_cells(ncell, start: ti.template(), order: ti.template()):
    """Insertion sort of each cell's slice of ``order`` by particle index (a cell holds a handful)."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for c in range(ncell):
        a = start[c]
        for k in range(a + 1, start[c + 1]):
            v = order[k]
            m = k
            while m > a:
                if order[m - 1] <= v:
                    break
                order[m] = order[m - 1]
                m -= 1
            order[m] = v


@ti.kernel
def _build(ga: Arr, pos: VecArr, mat: Arr, first: ti.i32, n: ti.i32, ncell: ti.i32,
           deterministic: ti.i32, start: Arr, block: Arr, order: Arr):
    """The whole counting sort in one launch (its passes run one after another); the cells' counts
    are taken in ``start`` and scanned in place, and the placing pass's cursors are ``start`` too."""
    g = grid_info(ga)
    _count(g, pos, mat, first, n, start)
    scan(start, start, block, ncell)
    _place(g, pos, mat, first, n, start, order)
    _unshift(start, block, ncell)
    _sort_cells(ncell * deterministic, start, order)     # a top-level (parallel) loop, empty if 0


class CellGrid:
    """Cell list over a fixed box; `build` sorts particle indices by cell (`order`, `start`), in a
    canonical in-cell order (by index) when ``deterministic``."""

    def __init__(self, lo, hi, cell_size, capacity, periodic_x=False, period_range=None,
                 deterministic=False):
        self.deterministic = bool(deterministic)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if periodic_x:
            x0, x1 = period_range
            ncx = max(2 * REACH + 1, int(math.floor((x1 - x0) / cell_size)))
            hx = (x1 - x0) / ncx
            lo[0] = x0
        else:
            lo[0] -= cell_size
            ncx = int(math.ceil((hi[0] + cell_size - lo[0]) / cell_size))
            hx = cell_size
        lo[1] -= cell_size
        ncy = int(math.ceil((hi[1] + cell_size - lo[1]) / cell_size))
        if ncx * ncy > 50_000_000:
            raise MemoryError(f"cell grid of {ncx} x {ncy} cells is too large")
        self.ncell = ncx * ncy
        period = float(period_range[1] - period_range[0]) if periodic_x else 1.0
        # GridInfo, packed for grid_info()
        self.info = ti.ndarray(real_type(), 8)
        self.info.from_numpy(np.array([lo[0], lo[1], 1.0 / hx, 1.0 / cell_size, ncx, ncy, period,
                                       int(periodic_x)], dtype=np.float64 if real_type() == ti.f64
                                      else np.float32))
        self.shape = (ncx, ncy)
        self.capacity = int(capacity)
        self.order = ti.ndarray(ti.i32, capacity)
        self.start = ti.ndarray(ti.i32, self.ncell + 1)
        self.block = ti.ndarray(ti.i32, (self.ncell + SCAN_BLOCK - 1) // SCAN_BLOCK)

    def build(self, pos, mat, n, first=0):
        """Sort the live particles of [first, n) by cell: ``order[start[c]:start[c + 1]]``."""
        _build(self.info, pos, mat, first, n, self.ncell, int(self.deterministic), self.start, self.block,
               self.order)

    def live_count(self):
        return int(self.start[self.ncell])

    def bytes_per_particle(self):
        """order per particle slot, and the cells' starts and scan blocks shared out over the slots (a
        tank mostly empty of particles pays for its empty cells)."""
        per_cell = 4 * (self.ncell + 1) + 4 * ((self.ncell + SCAN_BLOCK - 1) // SCAN_BLOCK)
        return 4 + per_cell / max(1, self.capacity)
