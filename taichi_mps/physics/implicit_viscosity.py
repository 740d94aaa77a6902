"""Implicit viscous predictor: a matrix-free, Jacobi-preconditioned conjugate-gradient solve.

Unyielded sand needs an apparent viscosity of 10^3 Pa s or more, and an explicit viscous term then
needs steps of 10^-7 s. Instead the predictor solves

    rho_i u*_i + dt K(u*)_i = rho_i (u^n_i + dt (g + f_i)),
    K(u)_i = 2d/(lambda n0) [ sum_j mu_ij (u_i - u_j) w_ij + mu_i sum_walls beta_ij w_ij T_j u_i ],

the backward-Euler form of eq 7-8 (harmonic-mean viscosities, no-slip wall extrapolation with
beta = 1 + s_j/d_i along each wall face, T_j = I - n_j n_j^T, as in viscosity.py; f is the explicit
noise damping). Multiplying each row by rho_i makes the operator symmetric positive definite (K is
a weighted graph Laplacian plus a symmetric non-negative 2 x 2 block per row), so conjugate
gradients apply; the Jacobi preconditioner is its diagonal (per component).
The time step is then set by the acoustic and advective limits alone.

The dot products of CG are summed in a fixed order (per-particle terms, then sums over fixed chunks of
particles, then a serial sum of the chunks), never by float atomics whose order follows thread timing:
the iterates, and so every run of a scene, are reproducible bit for bit (solver.deterministic).
The pair weights do not change during a solve: `start_cg` makes the solve's one neighbour pass
(`cache_row`), storing each list slot's weight w_ij (0 out of range and for walls) and each row's wall
coefficient mu_i sum beta_j w_ij T_j (a 2 x 2 matrix), and the starting residuals, the Jacobi
diagonal and every iteration apply K from them (`cached_row`), without a distance, a square root or a wall lookup per pair: a step of the
poured heap under water at 2.5 mm (17k particles), 80 % of it the solve, is 15-25 % shorter on two
cores than with K recomputed from the positions each iteration, for 4 bytes per list slot (about 150
per particle). A unit test holds K to a host-side evaluation of the formula above.
Storing mu_ij per slot as well (no division per pair) gained nothing measurable on the CPU.
The solve starts from the last step's predictor acceleration, x0 = u^n + dt (u*_prev - u^n_prev) /
dt_prev (the state's pred_acc), where that guess leaves a smaller residual than u^n, and stops when
the residual is `tolerance` times that of u^n (dt times the forces) whichever start it took: the
same accuracy as a start from u^n. Sand that rests or creeps takes about the same predictor step
every step (gravity taken up by the viscous stresses, removed again by the pressure), so the guess
is close: the poured heap under water at 2.5 mm takes 4.7 iterations a step instead of 25 at rest
(6 s) and 13 while it is poured (0.75 s). pred_acc moves with its particle through the sort by cell
and the checkpoint, and is zero for an emitted particle.
One kernel launch (`cg_iterations`) makes CG_BLOCK iterations: its top-level loops run one after
another, the scalars alpha and beta pass between them through a small array, each iteration runs only
while the solve is still active (the stopping test is made on the device), and the host reads back the
residual only between launches; a solve of a few thousand particles is otherwise bound by launches.
"""
import numpy as np
import taichi as ti

from .grid import Arr, GridInfo, VecArr, grid_info, min_image
from . import integrate
from .kernel import weight
from .params import DIM, StepParams, serial_light, step_params
from .viscosity import along_face, face_distance, harmonic_mean

SUM_CHUNK = 256       # particles per partial sum of the fixed-order reductions
CG_BLOCK = 3          # CG iterations per launch (the host reads the residual between launches)
Vec64 = ti.types.vector(3, ti.f64)   # the per-particle terms of up to three fixed-order sums
Vec64Arr = ti.types.ndarray(dtype=Vec64, ndim=1)
Mat2Arr = ti.types.ndarray(dtype=ti.math.mat2, ndim=1)


@ti.func
def cache_row(g: GridInfo, P: StepParams, i, nw, nbr: ti.template(), first: ti.template(),
              pos: ti.template(), mu: ti.template(), wnear: ti.template(), wall_normal: ti.template(),
              wall_depth: ti.template(), slot_w: ti.template(), wall_coef: ti.template()):
    """Row i's constants of K for one solve (a neighbour pass): slot_w[m] = w_ij of each moving
    neighbour in range (0 for the others and for walls), wall_coef[i] = mu_i sum_walls beta_j w_ij
    along_face(n_j) (0 without no-slip; beta_j = 1 + s_j/d_i)."""
    re2 = P.re_l * P.re_l
    xi = pos[i]
    di = face_distance(g, P, i, pos, wnear, wall_normal, wall_depth)
    inv_di = 1.0 / di
    bw = ti.math.mat2(0.0)
    for m in range(first[i], first[i + 1]):
        j = nbr[m]
        d = min_image(g, pos[j] - xi)
        r2 = d.dot(d)
        w = 0.0
        if r2 < re2:
            w = weight(ti.sqrt(r2), P.re_l)
            if j < nw:
                bw += (1.0 + wall_depth[j] * inv_di) * w * along_face(wall_normal[j])
                w = 0.0
        slot_w[m] = w
    wall_coef[i] = ti.math.mat2(0.0)
    if P.no_slip:
        wall_coef[i] = mu[i] * bw


@ti.func
def cached_row(i, nbr: ti.template(), first: ti.template(), mu: ti.template(), slot_w: ti.template(),
               wall_coef: ti.template(), x: ti.template()):
    """(sum_j mu_ij (x_i - x_j) w_ij + walls, and the coefficient of x_i in it) for row i of K, from
    cache_row's constants (the iterations use only the first)."""
    mui = mu[i]
    xv = x[i]
    acc = ti.math.vec2(0.0, 0.0)
    dsum = 0.0
    for m in range(first[i], first[i + 1]):
        w = slot_w[m]
        if w != 0.0:
            j = nbr[m]
            mij = harmonic_mean(mui, mu[j])
            acc += mij * (xv - x[j]) * w
            dsum += mij * w
    wc = wall_coef[i]
    return acc + wc @ xv, dsum + ti.math.vec2(wc[0, 0], wc[1, 1])


@ti.kernel
def start_cg(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr,
             mat: Arr, mat_rho: Arr, mu: Arr, wnear: Arr, wall_normal: VecArr, wall_depth: Arr,
             vel: VecArr, acc: VecArr, pred_acc: VecArr, x: VecArr, diag: VecArr, r: VecArr, z: VecArr,
             p: VecArr, ap: VecArr, terms: Vec64Arr, partial: Vec64Arr, sums: Arr, slot_w: Arr,
             wall_coef: Mat2Arr):
    """The solve's start, b = rho (u^n + dt acc_explicit): the rows' constants (cache_row); the
    reference residual b - A u^n, whose r.z sets the stopping goal (sums[6]), and the residual of the
    guess x0 = u^n + dt pred_acc (the last step's predictor acceleration); x0 is the guess if its r.z
    is the smaller, else u^n (sums[7] = 1 or 0); then r, z = r / diag, p = z and sums[0] = r.z, and
    sums[1] = b.b / diag (the round-off floor), all summed in fixed order."""
    g = grid_info(ga)
    P = step_params(pa, dt)
    coef = 2.0 * DIM / (P.lam * P.n0_lap) * P.dt
    for i in range(nw, n):          # a neighbour pass: parallel
        if mat[i] >= 0:
            cache_row(g, P, i, nw, nbr, first, pos, mu, wnear, wall_normal, wall_depth, slot_w, wall_coef)
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        x[i] = vel[i] + P.dt * pred_acc[i]
    for i in range(nw, n):
        t = Vec64(0.0, 0.0, 0.0)
        if mat[i] >= 0:
            kv, dsum = cached_row(i, nbr, first, mu, slot_w, wall_coef, vel)
            kx = cached_row(i, nbr, first, mu, slot_w, wall_coef, x)[0]
            rho = mat_rho[mat[i]]
            diag[i] = rho + coef * dsum
            b = rho * (vel[i] + P.dt * acc[i])
            r_ref = b - (rho * vel[i] + coef * kv)
            ri = b - (rho * x[i] + coef * kx)
            ap[i] = r_ref           # ap is free until the iterations
            r[i] = ri
            inv = 1.0 / diag[i]
            t = Vec64((r_ref * r_ref * inv).sum(), (ri * ri * inv).sum(), (b * b * inv).sum())
        terms[i] = t
    chunks = (n - nw + SUM_CHUNK - 1) // SUM_CHUNK
    _chunk_sums(terms, partial, nw, n, chunks)
    ti.loop_config(serialize=ti.static(serial_light()))
    for _ in range(1):
        tot = _serial_sum(partial, chunks)
        sums[6] = tot[0]
        sums[7] = ti.select(tot[1] < tot[0], 1.0, 0.0)
        sums[0] = ti.min(tot[0], tot[1])
        sums[1] = tot[2]
        sums[2] = 1.0       # active
        sums[3] = 0.0       # iterations done
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] >= 0:
            if sums[7] == 0.0:
                x[i] = vel[i]
                r[i] = ap[i]
            zi = r[i] / diag[i]
            z[i] = zi
            p[i] = zi


@ti.kernel
def cg_iterations(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr,
                  pos: VecArr, mat: Arr, mat_rho: Arr, mu: Arr, wnear: Arr, wall_normal: VecArr,
                  wall_depth: Arr, diag: VecArr, x: VecArr, r: VecArr, z: VecArr, p: VecArr, ap: VecArr,
                  terms: Vec64Arr, partial: Vec64Arr, sums: Arr, slot_w: Arr, wall_coef: Mat2Arr,
                  goal: ti.f64, max_iterations: ti.i32):
    """CG_BLOCK preconditioned CG iterations, each done only while the solve is active (sums[2]):
    the residual r.z (sums[0]) above ``goal``, fewer than ``max_iterations`` done (sums[3]) and no
    direction of zero curvature met. Each: ap = A p; alpha = r.z / p.ap; x += alpha p; r -= alpha ap;
    z = r / diag; beta = r.z(new) / r.z; p = z + beta p. A direction of zero curvature (converged to
    round-off) leaves x unchanged and stops the solve."""
    P = step_params(pa, dt)
    coef = 2.0 * DIM / (P.lam * P.n0_lap) * P.dt
    chunks = (n - nw + SUM_CHUNK - 1) // SUM_CHUNK
    for _it in ti.static(range(CG_BLOCK)):
        ti.loop_config(serialize=ti.static(serial_light()))
        for _ in range(1):
            go = sums[2] > 0.0 and sums[0] > goal and sums[3] < max_iterations
            sums[2] = ti.select(go, 1.0, 0.0)
        for i in range(nw, n):
            t = Vec64(0.0, 0.0, 0.0)
            if sums[2] > 0.0 and mat[i] >= 0:
                kp = cached_row(i, nbr, first, mu, slot_w, wall_coef, p)[0]
                api = mat_rho[mat[i]] * p[i] + coef * kp
                ap[i] = api
                t[0] = p[i].dot(api)
            terms[i] = t
        _chunk_sums(terms, partial, nw, n, chunks)
        ti.loop_config(serialize=ti.static(serial_light()))
        for _ in range(1):
            if sums[2] > 0.0:
                pap = _serial_sum(partial, chunks)[0]
                sums[4] = 0.0
                if pap > 0.0:
                    sums[4] = sums[0] / pap
        ti.loop_config(serialize=ti.static(serial_light()))
        for i in range(nw, n):
            t = Vec64(0.0, 0.0, 0.0)
            if sums[2] > 0.0 and mat[i] >= 0:
                alpha = sums[4]
                x[i] += alpha * p[i]
                ri = r[i] - alpha * ap[i]
                zi = ri / diag[i]
                r[i] = ri
                z[i] = zi
                t[0] = ri.dot(zi)
            terms[i] = t
        _chunk_sums(terms, partial, nw, n, chunks)
        ti.loop_config(serialize=ti.static(serial_light()))
        for _ in range(1):
            if sums[2] > 0.0:
                rz_new = _serial_sum(partial, chunks)[0]
                sums[5] = 0.0
                if sums[0] > 0.0 and sums[4] != 0.0:
                    sums[5] = rz_new / sums[0]
                sums[0] = rz_new
                sums[3] += 1.0
                if sums[4] == 0.0:
                    sums[2] = 0.0
        ti.loop_config(serialize=ti.static(serial_light()))
        for i in range(nw, n):
            if sums[2] > 0.0 and mat[i] >= 0:
                p[i] = z[i] + sums[5] * p[i]


@ti.func
def _chunk_sum(terms: ti.template(), nw, n, ch):
    """Sum of terms over chunk ch of SUM_CHUNK particles (fixed order: the reductions do not depend
    on thread timing)."""
    s = Vec64(0.0, 0.0, 0.0)
    for i in range(nw + ch * SUM_CHUNK, ti.min(nw + (ch + 1) * SUM_CHUNK, n)):
        s += terms[i]
    return s


@ti.func
def _chunk_sums(terms: ti.template(), partial: ti.template(), nw, n, chunks):
    """partial[ch] = the sum of terms over chunk ch, for every chunk (one loop)."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for ch in range(chunks):
        partial[ch] = _chunk_sum(terms, nw, n, ch)


@ti.func
def _serial_sum(partial: ti.template(), chunks):
    s = Vec64(0.0, 0.0, 0.0)
    for ch in range(chunks):
        s += partial[ch]
    return s


@ti.kernel
def finish_predictor(nw: ti.i32, n: ti.i32, dt: float, mat: Arr, pos: VecArr, vel: VecArr, x: VecArr,
                     acc: VecArr, pred_acc: VecArr, stats: Arr):
    """u* = x, r* = r + dt u* (integrate.predict with the solved velocities, which sets acc = (u* -
    u^n) / dt); pred_acc = acc, the next solve's guess."""
    integrate.predict(nw, n, dt, pos, vel, acc, mat, stats, x, True, ti.math.vec2(0.0, 0.0), False)
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        pred_acc[i] = acc[i]


class ImplicitViscosity:
    """Scratch vectors and the CG loop; `solve` replaces integrate.predict in the step."""

    def __init__(self, capacity, real, tolerance=1e-4, max_iterations=500):
        vec = lambda: ti.Vector.ndarray(2, real, capacity)
        self.x, self.r, self.z, self.p, self.ap = vec(), vec(), vec(), vec(), vec()
        self.diag = ti.Vector.ndarray(2, real, capacity)
        # r.z, b.b/diag, active, iterations done, alpha, beta, r.z of u^n, guess taken: a host array
        # the kernels write into directly (as the step's stats), so reading the residual between
        # launches costs no launch
        self.sums = np.zeros(8, np.float64)
        self.terms = ti.Vector.ndarray(3, ti.f64, capacity)
        self.partial = ti.Vector.ndarray(3, ti.f64, capacity // SUM_CHUNK + 1)
        self.wall_coef = ti.Matrix.ndarray(2, 2, real, capacity)
        self.real = real
        self.slot_w = None        # w_ij per neighbour-list slot, sized to the lists (_slots)
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.iterations = 0       # total over the run
        self.solves = 0
        self.guessed = 0          # solves started from the last step's acceleration (start_cg)

    def bytes_per_particle(self, slots_per_particle=0.0):
        """Scratch bytes per particle slot: x, r, z, p, ap; diag (two) and the wall coefficients (a
        2 x 2 matrix); the f64 terms (three); and w_ij per neighbour slot (``slots_per_particle`` of
        them)."""
        real = 8 if self.x.dtype == ti.f64 else 4
        return 5 * 2 * real + 6 * real + 3 * 8 + slots_per_particle * real

    def _slots(self, nl):
        """The per-slot weights, as large as the neighbour lists' storage (grown with it)."""
        size = nl.nbr.shape[0]
        if self.slot_w is None or self.slot_w.shape[0] < size:
            self.slot_w = ti.ndarray(self.real, size)
        return self.slot_w

    def solve(self, g, nl, P, s, dt):
        """Predictor with the viscous term implicit; s.acc holds gravity plus explicit terms."""
        nw, n = s.n_wall, s.n
        args = (g.info, P, dt, nw, n, nl.nbr, nl.first, s.pos, s.mat, s.mat_rho, s.mu, s.wnear, s.wall_normal,
                s.wall_depth)
        scratch = (self.terms, self.partial, self.sums, self._slots(nl), self.wall_coef)
        start_cg(*args, s.vel, s.acc, s.pred_acc, self.x, self.diag, self.r, self.z, self.p, self.ap,
                 *scratch)
        sums = self.sums
        rz, bb, rz_ref = float(sums[0]), float(sums[1]), float(sums[6])
        self.guessed += int(sums[7])
        # converged when the residual has fallen by `tolerance` from that of u^n (dt times the
        # forces), whatever the guess, or to the round-off floor of the right-hand side
        eps = 1e-7 if self.x.dtype == ti.f32 else 1e-15
        goal = max((self.tolerance ** 2) * rz_ref, (eps ** 2) * bb)
        k = 0
        while rz > goal and k < self.max_iterations:
            cg_iterations(*args, self.diag, self.x, self.r, self.z, self.p, self.ap, *scratch, goal,
                          self.max_iterations)
            k = int(round(sums[3]))
            if sums[2] == 0.0:
                break
            rz = float(sums[0])
        self.iterations += k
        self.solves += 1
        finish_predictor(nw, n, dt, s.mat, s.pos, s.vel, self.x, s.acc, s.pred_acc, s.stats)
        return k
