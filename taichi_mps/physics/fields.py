"""Particle state as a struct of Taichi ndarrays with preallocated capacity.

Layout: wall and dummy particles occupy indices [0, n_wall) and never move; moving particles follow
in [n_wall, n). A removed particle keeps its slot with material -1 until `reorder` sorts the live
particles by cell (every few steps, in kernels) and drops it. Ndarrays (not fields) are passed to kernels so each kernel
compiles once per process, whatever the number of scenes run in it.
"""
import numpy as np
import taichi as ti

from .params import real_type, serial_light

STATS = 8           # per-step reductions read back by the host: see integrate.STAT_*
FAR = 1e30          # [m] the height a removed particle (and the free slot) is parked at
PER_PARTICLE = ("pos", "vel", "acc", "dvel", "lap", "lap_next", "mu", "p", "q", "mat", "wnear", "slip",
                "pred_acc")


@ti.kernel
def _mark_removed(mat: ti.types.ndarray(), a: ti.i32, b: ti.i32):
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(a, b):
        mat[i] = -1


@ti.func
def _to_words(v, scratch: ti.template(), at, wide: ti.template()):
    """A 32- or 64-bit value into one or two i32 words of ``scratch``, bit for bit."""
    if ti.static(wide):
        b = ti.bit_cast(v, ti.i64)
        scratch[at] = ti.cast(b & ti.i64(0xFFFFFFFF), ti.i32)
        scratch[at + 1] = ti.cast(b >> 32, ti.i32)
    else:
        scratch[at] = ti.bit_cast(v, ti.i32)


@ti.func
def _from_words(scratch: ti.template(), at, dtype: ti.template(), wide: ti.template()):
    if ti.static(wide):
        lo = ti.cast(scratch[at], ti.i64) & ti.i64(0xFFFFFFFF)
        return ti.bit_cast((ti.cast(scratch[at + 1], ti.i64) << 32) | lo, dtype)
    else:
        return ti.bit_cast(scratch[at], dtype)


@ti.kernel
def _gather(src: ti.types.ndarray(), scratch: ti.types.ndarray(), order: ti.types.ndarray(), nw: ti.i32,
            m: ti.i32, comps: ti.template(), dtype: ti.template(), wide: ti.template()):
    """src[nw + k] = src[order[k]] for k < m, through the i32 words of ``scratch`` (``comps``
    components of ``wide`` (64-bit) or 32-bit ``dtype`` each)."""
    w = ti.static(2 if wide else 1)
    ti.loop_config(serialize=ti.static(serial_light()))
    for k in range(m):
        v = src[order[k]]
        if ti.static(comps == 1):
            _to_words(v, scratch, k * w, wide)
        else:
            for c in ti.static(range(comps)):
                _to_words(v[c], scratch, (k * comps + c) * w, wide)
    ti.loop_config(serialize=ti.static(serial_light()))
    for k in range(m):
        if ti.static(comps == 1):
            src[nw + k] = _from_words(scratch, k * w, dtype, wide)
        else:
            for c in ti.static(range(comps)):
                src[nw + k][c] = _from_words(scratch, (k * comps + c) * w, dtype, wide)


def gather_moving(array, order, nw, m, scratch):
    """Move the moving particles' entries of ``array`` (a 32- or 64-bit scalar or vector ndarray) into
    the slots nw, nw + 1, ... in ``order``, using the i32 ndarray ``scratch`` (at least m * components *
    words entries) as the temporary: ParticleState.reorder borrows the neighbour lists' storage,
    which is rebuilt after every reorder, so sorting the particles costs no memory of its own."""
    comps = getattr(array, "n", 1)
    dtype = array.dtype
    _gather(array, scratch, order, nw, m, comps, dtype, dtype == ti.f64)


class ParticleState:
    def __init__(self, capacity, n_wall, n_materials, fused=False, implicit=False):
        real = real_type()
        self.real = real
        self.np_real = np.float64 if real == ti.f64 else np.float32
        self.capacity = int(capacity)
        self.n_wall = int(n_wall)
        self.n = int(n_wall)
        # one slot more than the capacity, never used (material -1, parked FAR above the domain): the
        # neighbour lists' padding points at it (neighbours.py), and every pass's distance test drops it
        self.null = self.capacity
        slots = self.capacity + 1
        vec = lambda: ti.Vector.ndarray(2, real, slots)
        sca = lambda: ti.ndarray(real, slots)
        self.pos, self.vel, self.acc, self.dvel = vec(), vec(), vec(), vec()
        self.lap, self.lap_next = vec(), vec()     # lap(u) of this and the next step (swapped)
        self.mu, self.p, self.q = (sca() for _ in range(3))
        self.mat = ti.ndarray(ti.i32, slots)
        self.wnear = ti.ndarray(ti.i32, slots)
        nw = max(1, self.n_wall)
        self.wall_normal = ti.Vector.ndarray(2, real, nw)
        self.wall_depth = ti.ndarray(real, nw)
        self.wall_layer = ti.ndarray(ti.i32, nw)
        # the fused step (Simulation.fused) has gravity as its predictor's only acceleration and reads
        # no per-particle acc: that array then holds the slip response instead of a ninth 2-vector
        self.fused = bool(fused)
        self.slip = self.acc if self.fused else vec()   # the no-slip mirror's slip response (pressure.py)
        # the implicit viscous solve's last predictor acceleration (u* - u^n) / dt, the next solve's
        # starting guess (implicit_viscosity.py); kept with the particle through sorts and checkpoints.
        # Without the implicit solve nothing reads it, and it shares acc's storage
        self.implicit = bool(implicit)
        self.pred_acc = vec() if self.implicit else self.acc
        k = max(1, n_materials)
        self.mat_rho, self.mat_mu = ti.ndarray(real, k), ti.ndarray(real, k)
        self.mat_coh, self.mat_tan, self.mat_cap = ti.ndarray(real, k), ti.ndarray(real, k), ti.ndarray(real, k)
        self.mat_kind = ti.ndarray(ti.i32, k)
        self.mat_inertial = ti.Vector.ndarray(3, real, k)     # mu(I): (delta_mu, d sqrt(rho_g), I0)
        # a host array the corrector writes into directly: no read-back launch per step (on a GPU
        # Taichi copies these few numbers back after the launch, the one sync a step needs)
        self.stats = np.zeros(STATS, self.np_real)

    @property
    def n_moving(self):
        return self.n - self.n_wall

    def bytes_per_particle(self):
        b = 8 if self.real == ti.f64 else 4
        walls = (2 * b + b + 4) * self.n_wall / max(1, self.capacity)   # normal, depth, layer
        vectors = (6 if self.fused else 7) + self.implicit   # slip shares acc's storage in the fused
        # step, and pred_acc without the implicit solve
        return vectors * 2 * b + 3 * b + 2 * 4 + walls   # the per-particle arrays above (reorder: no scratch)

    def upload(self, wall_pos, wall_normal, wall_depth, wall_layer, pos, vel, mat, mat_rho, rheology):
        """Fill the arrays; ``rheology`` is rheology.material_tables(...)."""
        kind, mat_mu, coh, tan_phi, cap, inertial = rheology
        nw, nm = len(wall_pos), len(pos)
        if nw != self.n_wall:
            raise ValueError("wall count differs from the allocation")
        if nw + nm > self.capacity:
            raise ValueError("capacity exceeded")
        r = self.np_real
        allpos = np.zeros((self.capacity + 1, 2), r)
        allpos[:nw], allpos[nw:nw + nm] = wall_pos, pos
        allpos[nw + nm:, 1] = FAR
        allvel = np.zeros((self.capacity + 1, 2), r)
        allvel[nw:nw + nm] = vel
        allmat = np.full(self.capacity + 1, -1, np.int32)
        allmat[:nw] = 0
        allmat[nw:nw + nm] = mat
        self.pos.from_numpy(allpos)
        self.vel.from_numpy(allvel)
        self.mat.from_numpy(allmat)
        self.mat_rho.from_numpy(np.asarray(mat_rho, r))
        self.mat_mu.from_numpy(np.asarray(mat_mu, r))
        self.mat_coh.from_numpy(np.asarray(coh, r))
        self.mat_tan.from_numpy(np.asarray(tan_phi, r))
        self.mat_cap.from_numpy(np.asarray(cap, r))
        self.mat_kind.from_numpy(np.asarray(kind, np.int32))
        self.mat_inertial.from_numpy(np.asarray(inertial, r).reshape(-1, 3))
        mu = np.zeros(self.capacity + 1, r)
        mu[nw:nw + nm] = np.asarray(mat_mu)[mat]
        self.mu.from_numpy(mu)
        if nw:
            self.wall_normal.from_numpy(np.asarray(wall_normal, r))
            self.wall_depth.from_numpy(np.asarray(wall_depth, r))
            self.wall_layer.from_numpy(np.asarray(wall_layer, np.int32))
        self.n = nw + nm

    def reorder(self, order, live, scratch):
        """Move the live moving particles into the slots nw, nw + 1, ... in the order given (by cell,
        from CellGrid.build(first=n_wall)): neighbours then sit close in memory, and removed particles
        are dropped. ``scratch``: an i32 ndarray of at least 4 entries per slot (gather_moving)."""
        for name in self.per_particle():
            gather_moving(getattr(self, name), order, self.n_wall, live, scratch)
        if self.n > self.n_wall + live:
            _mark_removed(self.mat, self.n_wall + live, self.n)
        self.n = self.n_wall + live

    def per_particle(self):
        """The names of PER_PARTICLE that hold arrays of their own (slip shares acc's when fused,
        pred_acc without the implicit solve)."""
        return [name for name in PER_PARTICLE if not ((self.fused and name == "slip")
                                                       or (not self.implicit and name == "pred_acc"))]

    def moving_arrays(self):
        """Host copies of the moving particles (for output; never called inside the step loop)."""
        s = slice(self.n_wall, self.n)
        mat = self.mat.to_numpy()[s]
        alive = mat >= 0
        return {"position": self.pos.to_numpy()[s][alive], "velocity": self.vel.to_numpy()[s][alive],
                "pressure": self.p.to_numpy()[s][alive], "material": mat[alive],
                "viscosity": self.mu.to_numpy()[s][alive]}

    def wall_positions(self):
        return self.pos.to_numpy()[: self.n_wall]
