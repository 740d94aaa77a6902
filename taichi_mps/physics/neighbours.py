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

Storage is compressed (CSR): the list of particle i is ``nbr[first[i]:first[i + 1]]``, one array for
all lists, so a wall particle (which lists only moving neighbours: the wall pressure extrapolation
needs no others, and a dummy deep in a wall has few or none) takes the room its list needs, not that of
the fullest list. ``first`` is an exclusive scan of each particle's room: its count at the last build
plus SLACK, so a list that gains a candidate or two still fits without a counting pass; the room a
list does not fill holds ``null``, a particle slot that is always free (material -1, parked FAR above
the domain, fields.py). A particle removed since the build is parked FAR away too (integrate.py), so
a pass needs no test of the neighbour's material: the distance test drops both (the number density
pass ran 10 % faster, the pressure gradient 4 %, 2026-12-13; the viscous pass keeps the test, without
which it ran twice as slowly). A particle with no count yet (emitted
since the last build) gets FRESH places. A list that still does not fit is counted by the same pass
(``cnt``, the true count), and the whole build is laid out again from those counts and refilled: never
a silently dropped neighbour. The first build of a simulation (every particle without a count) lays
out nothing, so its fill is a pure counting pass, and the storage is sized to the counts found
(GROWTH more, so that a denser flow later rarely reallocates).

Each pass writes out its own loop head (the list entry and the separation): the same lines in six
places, kept so on purpose. Moving them into one function made the viscous pass 1.8-2 times slower
(2.7 against 4.8-5.3 ms at 40k particles, kernel profiler, min of 200).
"""
import numpy as np
import taichi as ti

from .fields import gather_moving
from .grid import SCAN_BLOCK, SPANS, Arr, VecArr, cell_of, grid_info, min_image, neighbour_span, scan
from .params import serial_light

SKIN = 0.5              # of l0: the motion a list allows (its radius is re + SKIN l0)
SLACK = 3               # places beyond a list's last count: room for the candidates it may gain
FRESH = 48              # places for a particle listed for the first time (a lattice has 36 within 3.6 l0)
GROWTH = 1.01           # storage allocated beyond what a build needs (4 places a slot cost 1.6 bytes each %)


@ti.kernel
def _layout(mat: Arr, n: ti.i32, fresh_from: ti.i32, fresh: ti.i32, cnt: Arr, first: Arr, block: Arr,
            total: Arr):
    """first = exclusive scan of each particle's room (cnt + SLACK; ``fresh`` from ``fresh_from`` on;
    none for a removed particle); total[0] = first[n]."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(n):
        room = cnt[i] + SLACK
        if i >= fresh_from:
            room = fresh
        if mat[i] < 0:
            room = 0
        cnt[i] = room
    scan(cnt, first, block, n)
    total[0] = first[n]


@ti.kernel
def _fill(ga: Arr, pos: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, cell_start: Arr, order: Arr,
          radius: float, null: ti.i32, first: Arr, nbr: Arr, cnt: Arr, overflow: Arr):
    """Each list in its room, sorted by index, the rest of the room ``null``; cnt = the true count,
    overflow[0] = 1 where a list did not fit."""
    g = grid_info(ga)
    r2max = radius * radius
    overflow[0] = 0
    for i in range(n):
        m = 0
        base = first[i]
        room = first[i + 1] - base
        if mat[i] >= 0:
            xi = pos[i]
            c = cell_of(g, xi)
            for s in range(SPANS):
                span = neighbour_span(g, c, s, cell_start)
                for k in range(span.x, span.y):
                    j = order[k]
                    if j != i and (i >= nw or j >= nw):
                        d = min_image(g, pos[j] - xi)
                        if d.dot(d) < r2max:
                            if m < room:
                                # insertion by index: the cells come nearly sorted already
                                h = m
                                while h > 0:
                                    if nbr[base + h - 1] < j:
                                        break
                                    nbr[base + h] = nbr[base + h - 1]
                                    h -= 1
                                nbr[base + h] = j
                            m += 1
        if m > room:
            ti.atomic_max(overflow[0], 1)
        for k in range(m, room):
            nbr[base + k] = null
        cnt[i] = m


class NeighbourLists:
    """Compressed lists over ``capacity`` particle slots: the list of i is ``nbr[first[i]:first[i + 1]]``,
    padded with ``null`` (a slot whose material is always -1: ParticleState's slot ``capacity``).
    ``scratch_words``: the storage never holds fewer entries than that many per slot, so that
    ParticleState.reorder can borrow it (the lists are rebuilt after every reorder)."""

    def __init__(self, capacity, radius, null=None, scratch_words=4):
        self.capacity = int(capacity)
        self.radius = float(radius)
        self.null = self.capacity if null is None else int(null)
        self.floor = max(1, int(scratch_words) * self.capacity)
        self.first = ti.ndarray(ti.i32, self.capacity + 1)
        self.cnt = ti.ndarray(ti.i32, max(1, self.capacity))
        self.block = ti.ndarray(ti.i32, max(1, -(-self.capacity // SCAN_BLOCK)))
        self.nbr = ti.ndarray(ti.i32, self.floor)
        self.size = self.floor
        self.listed = 0              # particles [0, listed) have a count from the last build
        self.overflow = np.zeros(1, np.int32)      # written by _fill straight into host memory
        self.total = np.zeros(1, np.int32)         # written by _layout likewise
        self.builds = 0
        self.fills = 0               # fill passes: builds plus the refills of lists that outgrew their room
        self.reallocations = 0       # storage grown after the first build's sizing

    def _lay_out(self, mat, n, fresh_from, fresh):
        _layout(mat, n, fresh_from, fresh, self.cnt, self.first, self.block, self.total)
        need = int(self.total[0])
        if need > self.size:
            self.reallocations += int(self.builds > 0)
            self.size = max(self.floor, int(GROWTH * need))
            self.nbr = ti.ndarray(ti.i32, self.size)

    def build(self, grid, pos, mat, nw, n):
        """Fill the lists from a grid built at the current positions."""
        # many particles without a count (the first build, a restored run): lay out nothing, so the
        # fill only counts, and size the storage from the counts
        fresh = FRESH if n - self.listed < max(1, (n - nw) // 4) else 0
        self._lay_out(mat, n, min(self.listed, n), fresh)
        while True:
            _fill(grid.info, pos, mat, nw, n, grid.start, grid.order, self.radius, self.null, self.first,
                  self.nbr, self.cnt, self.overflow)
            self.fills += 1
            if not self.overflow[0]:
                break
            self._lay_out(mat, n, n, 0)            # every count is true now: the next fill fits
        self.listed = n
        self.builds += 1

    def reorder(self, order, nw, live):
        """The moving particles were sorted into the slots nw, nw + 1, ... in ``order``
        (ParticleState.reorder): each count moves with its particle, for the next layout. The lists
        themselves are stale until the next build, so their storage serves as the scratch."""
        gather_moving(self.cnt, order, nw, live, self.nbr)
        self.listed = nw + live

    def entries(self):
        """Host copies (first, nbr) of the lists."""
        return self.first.to_numpy(), self.nbr.to_numpy()

    def as_lists(self, n):
        """The lists of particles [0, n) as Python lists, padding left out (tests, inspection)."""
        first, nbr = self.entries()
        return [[int(j) for j in nbr[first[i]:first[i + 1]] if j != self.null] for i in range(n)]

    def capture(self, n):
        """Host copies of the lists of particles [0, n), for a checkpoint: a resumed run must sum over
        the very same lists (the compiled loops may split a sum by list position), not rebuilt ones."""
        first, nbr = self.entries()
        return first[: n + 1], nbr[: first[n]], self.cnt.to_numpy()[:n]

    def restore(self, first, nbr, cnt):
        n = len(first) - 1
        if len(nbr) > self.size:
            self.size = max(self.floor, int(GROWTH * len(nbr)))
            self.nbr = ti.ndarray(ti.i32, self.size)
        full = np.zeros(self.size, np.int32)
        full[: len(nbr)] = nbr
        self.nbr.from_numpy(full)
        s = np.zeros(self.capacity + 1, np.int32)
        s[: n + 1] = first
        self.first.from_numpy(s)
        c = np.zeros(max(1, self.capacity), np.int32)
        c[:n] = cnt
        self.cnt.from_numpy(c)
        self.listed = n

    def slots_per_particle(self):
        """Places in the storage per particle slot (entries and padding, spare storage included)."""
        return self.size / max(1, self.capacity)

    def bytes_per_particle(self):
        return 4 * self.size / max(1, self.capacity) + 8 + 4 / SCAN_BLOCK
