"""Verlet neighbour lists: each particle's neighbours within re + skin, kept for several steps.

The solver's neighbour passes (viscosity, number density and pressure, pressure gradient, the implicit
viscous operator) visit each particle's list instead of the cells around it. Built from the cell grid
(grid.py) with the radius r_list = max(re_n, re_l) + skin, a list holds every particle that can come
within re of the owner as long as no particle has moved more than skin / 2 since the build; the
simulation sums each step's largest displacement and rebuilds before that bound is passed (and after a
reorder or an emission, which change the particles). A pass still tests r < re for each listed
neighbour, so the lists change which candidates are visited, never which neighbours count.

On a 40k-particle lattice a pass over the lists took a third of the time of a pass over the cells
(2.3 against 6.3 ms, docs/performance.md): about 39 candidates of which 30 are neighbours, read in
order, against about 81 places in a 5 x 5 block of cells. Each list is sorted by particle index, so
every sum over neighbours runs in the same order whenever the list was built (a resumed run gives the
same bits as an uninterrupted one in deterministic mode, given the same lists: checkpoints keep them,
since a compiled loop may split a sum by list position) and reads memory forwards.

Each pass writes out its own loop head (the list entry, the skip of a particle removed since the
build, the separation): the same four lines in five places, kept so on purpose. Moving them into one
function that marks a removed particle by a large distance instead of skipping it made the viscous
pass 1.8-2 times slower (2.7 against 4.8-5.3 ms at 40k particles, kernel profiler, min of 200).

Wall particles list only moving neighbours (the wall pressure extrapolation needs no others). A
particle with more candidates than the list holds sets ``overflow``; the simulation then enlarges the
lists and rebuilds (never silently drops a neighbour).
"""
import numpy as np
import taichi as ti

from .grid import SPANS, Arr, VecArr, cell_of, grid_info, min_image, neighbour_span

SKIN = 0.5              # of l0: the motion a list allows (its radius is re + SKIN l0)
START_CAPACITY = 48     # slots per particle at first (a lattice has 36 within 3.6 l0)


@ti.kernel
def _build(ga: Arr, pos: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, start: Arr, order: Arr, radius: float,
           cap: ti.i32, nbr: Arr, cnt: Arr, overflow: Arr):
    g = grid_info(ga)
    r2max = radius * radius
    overflow[0] = 0
    for i in range(n):
        m = 0
        if mat[i] >= 0:
            xi = pos[i]
            c = cell_of(g, xi)
            base = i * cap
            for s in range(SPANS):
                span = neighbour_span(g, c, s, start)
                for k in range(span.x, span.y):
                    j = order[k]
                    if j != i and (i >= nw or j >= nw):
                        d = min_image(g, pos[j] - xi)
                        if d.dot(d) < r2max:
                            if m < cap:
                                # insertion by index: the cells come nearly sorted already
                                h = m
                                while h > 0:
                                    if nbr[base + h - 1] < j:
                                        break
                                    nbr[base + h] = nbr[base + h - 1]
                                    h -= 1
                                nbr[base + h] = j
                            m += 1
            if m > cap:
                ti.atomic_max(overflow[0], m)
                m = cap
        cnt[i] = m


class NeighbourLists:
    """Per-particle lists ``nbr[i * cap : i * cap + cnt[i]]`` over a capacity of particles."""

    def __init__(self, capacity, radius, cap=START_CAPACITY):
        self.capacity = int(capacity)
        self.radius = float(radius)
        self.overflow = np.zeros(1, np.int32)      # written by _build straight into host memory
        self._allocate(cap)
        self.builds = 0

    def _allocate(self, cap):
        self.cap = int(cap)
        self.nbr = ti.ndarray(ti.i32, self.capacity * self.cap)
        self.cnt = ti.ndarray(ti.i32, self.capacity)

    def build(self, grid, pos, mat, nw, n):
        """Fill the lists from a grid built at the current positions; returns True when they had to
        grow (the caller then re-sends the new capacity to the kernels)."""
        grown = False
        while True:
            _build(grid.info, pos, mat, nw, n, grid.start, grid.order, self.radius, self.cap, self.nbr,
                   self.cnt, self.overflow)
            need = int(self.overflow[0])
            if need == 0:
                break
            self._allocate(max(need + 8, self.cap + self.cap // 2))
            grown = True
        self.builds += 1
        return grown

    def capture(self, n):
        """Host copies of the lists of particles [0, n), for a checkpoint: a resumed run must sum over
        the very same lists (the compiled loops may split a sum by list position), not rebuilt ones."""
        return self.nbr.to_numpy()[: n * self.cap], self.cnt.to_numpy()[:n]

    def restore(self, cap, nbr, cnt):
        if cap != self.cap:
            self._allocate(cap)
        full = self.nbr.to_numpy()
        full[: len(nbr)] = nbr
        self.nbr.from_numpy(full)
        counts = np.zeros(self.capacity, np.int32)
        counts[: len(cnt)] = cnt
        self.cnt.from_numpy(counts)

    def bytes_per_particle(self):
        return 4 * self.cap + 4
