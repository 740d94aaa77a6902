"""Implicit viscous predictor: a matrix-free, Jacobi-preconditioned conjugate-gradient solve.

Unyielded sand needs an apparent viscosity of 10^3 Pa s or more, and an explicit viscous term then
needs steps of 10^-7 s. Instead the predictor solves, per velocity component,

    rho_i u*_i + dt K(u*)_i = rho_i (u^n_i + dt (g + f_i)),
    K(u)_i = 2d/(lambda n0) [ sum_j mu_ij (u_i - u_j) w_ij + sum_walls mu_i beta_ij u_i w_ij ],

the backward-Euler form of eq 7-8 (harmonic-mean viscosities, no-slip wall extrapolation with
beta = 1 + s_j/d_i as in viscosity.py; f is the explicit noise damping). Multiplying each row by
rho_i makes the operator symmetric positive definite (K is a weighted graph Laplacian plus a
non-negative diagonal), so conjugate gradients apply; the Jacobi preconditioner is its diagonal.
The time step is then set by the acoustic and advective limits alone.

The dot products of CG are summed in a fixed order (per-particle terms, then sums over fixed chunks of
particles, then a serial sum of the chunks), never by float atomics whose order follows thread timing:
the iterates, and so every run of a scene, are reproducible bit for bit (solver.deterministic).
"""
import taichi as ti

from .grid import SPANS, Arr, GridInfo, VecArr, cell_of, min_image, neighbour_span
from .kernel import weight
from .params import DIM, StepParams
from .viscosity import face_distance, harmonic_mean

SUM_CHUNK = 256       # particles per partial sum of the fixed-order reductions
Vec64 = ti.types.vector(2, ti.f64)
Vec64Arr = ti.types.ndarray(dtype=Vec64, ndim=1)


@ti.kernel
def apply_operator(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, start: Arr, order: Arr,
                   pos: VecArr, mat: Arr, rho: Arr, mu: Arr, wnear: Arr, wall_normal: VecArr,
                   wall_depth: Arr, x: VecArr, out: VecArr, diag: Arr, want_diag: ti.i32):
    """out = rho x + dt K(x); with want_diag also the diagonal rho + dt K_ii into diag."""
    re2 = P.re_l * P.re_l
    coef = 2.0 * DIM / (P.lam * P.n0_lap) * P.dt
    for i in range(nw, n):
        if mat[i] < 0:
            continue
        xi = pos[i]
        mui = mu[i]
        di = face_distance(g, P, i, pos, wnear, wall_normal, wall_depth)
        c = cell_of(g, xi)
        acc = ti.math.vec2(0.0, 0.0)
        dsum = 0.0
        for s in range(SPANS):
            span = neighbour_span(g, c, s, start)
            if span.y > span.x:
                for k in range(span.x, span.y):
                    j = order[k]
                    if j == i:
                        continue
                    d = min_image(g, pos[j] - xi)
                    r2 = d.dot(d)
                    if r2 < re2:
                        w = weight(ti.sqrt(r2), P.re_l)
                        if j >= nw:
                            if mat[j] >= 0:
                                mij = harmonic_mean(mui, mu[j])
                                acc += mij * (x[i] - x[j]) * w
                                dsum += mij * w
                        elif P.no_slip:
                            b = mui * (1.0 + wall_depth[j] / di) * w
                            acc += b * x[i]
                            dsum += b
        out[i] = rho[i] * x[i] + coef * acc
        if want_diag:
            diag[i] = rho[i] + coef * dsum


@ti.kernel
def start_cg(nw: ti.i32, n: ti.i32, mat: Arr, rho: Arr, vel: VecArr, acc: VecArr, ax: VecArr,
             diag: Arr, r: VecArr, z: VecArr, p: VecArr, dt: float, terms: Vec64Arr):
    """r = b - A x0 with b = rho (u + dt acc_explicit), x0 = u; z = r / diag; p = z;
    terms = (r.z, b.b / diag) per particle, for fixed_order_sum."""
    for i in range(nw, n):
        t = Vec64(0.0, 0.0)
        if mat[i] >= 0:
            b = rho[i] * (vel[i] + dt * acc[i])
            ri = b - ax[i]
            zi = ri / diag[i]
            r[i] = ri
            z[i] = zi
            p[i] = zi
            t = Vec64(ri.dot(zi), b.dot(b) / diag[i])
        terms[i] = t


@ti.kernel
def dot_p_ap(nw: ti.i32, n: ti.i32, mat: Arr, p: VecArr, ap: VecArr, terms: Vec64Arr):
    """terms = (p.Ap, 0) per particle."""
    for i in range(nw, n):
        t = Vec64(0.0, 0.0)
        if mat[i] >= 0:
            t[0] = p[i].dot(ap[i])
        terms[i] = t


@ti.kernel
def step_cg(nw: ti.i32, n: ti.i32, mat: Arr, diag: Arr, x: VecArr, r: VecArr, z: VecArr, p: VecArr,
            ap: VecArr, alpha: float, terms: Vec64Arr):
    """x += alpha p; r -= alpha A p; z = r / diag; terms = (r.z, 0) per particle."""
    for i in range(nw, n):
        t = Vec64(0.0, 0.0)
        if mat[i] >= 0:
            x[i] += alpha * p[i]
            ri = r[i] - alpha * ap[i]
            zi = ri / diag[i]
            r[i] = ri
            z[i] = zi
            t[0] = ri.dot(zi)
        terms[i] = t


@ti.kernel
def fixed_order_sum(nw: ti.i32, n: ti.i32, terms: Vec64Arr, partial: Vec64Arr, sums: Arr, slot: ti.i32):
    """sums[slot], sums[slot + 1] = the two components of terms summed over [nw, n), in an order that
    depends on n only: chunks of SUM_CHUNK in parallel, then the chunk sums serially."""
    chunks = (n - nw + SUM_CHUNK - 1) // SUM_CHUNK
    for c in range(chunks):
        s = Vec64(0.0, 0.0)
        for i in range(nw + c * SUM_CHUNK, ti.min(nw + (c + 1) * SUM_CHUNK, n)):
            s += terms[i]
        partial[c] = s
    ti.loop_config(serialize=True)
    for _ in range(1):
        s = Vec64(0.0, 0.0)
        for c in range(chunks):
            s += partial[c]
        sums[slot] = s[0]
        sums[slot + 1] = s[1]


@ti.kernel
def next_direction(nw: ti.i32, n: ti.i32, mat: Arr, z: VecArr, p: VecArr, beta: float):
    for i in range(nw, n):
        if mat[i] >= 0:
            p[i] = z[i] + beta * p[i]


@ti.kernel
def finish_predictor(nw: ti.i32, n: ti.i32, dt: float, mat: Arr, pos: VecArr, vel: VecArr, x: VecArr,
                     acc: VecArr):
    """u* = x, r* = r + dt u*; acc becomes (u* - u^n)/dt for the acceleration limit."""
    for i in range(nw, n):
        if mat[i] >= 0:
            u = x[i]
            acc[i] = (u - vel[i]) / dt
            vel[i] = u
            pos[i] += dt * u


class ImplicitViscosity:
    """Scratch vectors and the CG loop; `solve` replaces integrate.predict in the step."""

    def __init__(self, capacity, real, tolerance=1e-4, max_iterations=500):
        vec = lambda: ti.Vector.ndarray(2, real, capacity)
        self.x, self.r, self.z, self.p, self.ap = vec(), vec(), vec(), vec(), vec()
        self.diag = ti.ndarray(real, capacity)
        self.sums = ti.ndarray(ti.f64, 4)
        self.terms = ti.Vector.ndarray(2, ti.f64, capacity)
        self.partial = ti.Vector.ndarray(2, ti.f64, capacity // SUM_CHUNK + 1)
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.iterations = 0       # total over the run
        self.solves = 0

    def solve(self, g, P, s, dt):
        """Predictor with the viscous term implicit; s.acc holds gravity plus explicit terms."""
        nw, n = s.n_wall, s.n
        args = (g.info, P, nw, n, g.start, g.order, s.pos, s.mat, s.rho, s.mu, s.wnear, s.wall_normal,
                s.wall_depth)
        _copy(nw, n, s.mat, s.vel, self.x)
        apply_operator(*args, self.x, self.ap, self.diag, 1)
        start_cg(nw, n, s.mat, s.rho, s.vel, s.acc, self.ap, self.diag, self.r, self.z, self.p, dt,
                 self.terms)
        fixed_order_sum(nw, n, self.terms, self.partial, self.sums, 0)
        sums = self.sums.to_numpy()
        rz, bb = float(sums[0]), float(sums[1])
        # converged when the residual has fallen by `tolerance` from its start (r0 = dt times the
        # forces), or to the round-off floor of the right-hand side
        eps = 1e-7 if self.x.dtype == ti.f32 else 1e-15
        goal = max((self.tolerance ** 2) * rz, (eps ** 2) * bb)
        k = 0
        while rz > goal and k < self.max_iterations:
            apply_operator(*args, self.p, self.ap, self.diag, 0)
            dot_p_ap(nw, n, s.mat, self.p, self.ap, self.terms)
            fixed_order_sum(nw, n, self.terms, self.partial, self.sums, 2)
            pap = float(self.sums[2])
            if pap <= 0.0:
                break
            step_cg(nw, n, s.mat, self.diag, self.x, self.r, self.z, self.p, self.ap, rz / pap,
                    self.terms)
            fixed_order_sum(nw, n, self.terms, self.partial, self.sums, 2)
            rz_new = float(self.sums[2])
            next_direction(nw, n, s.mat, self.z, self.p, rz_new / rz)
            rz = rz_new
            k += 1
        self.iterations += k
        self.solves += 1
        finish_predictor(nw, n, dt, s.mat, s.pos, s.vel, self.x, s.acc)
        return k


@ti.kernel
def _copy(nw: ti.i32, n: ti.i32, mat: Arr, src: VecArr, dst: VecArr):
    for i in range(nw, n):
        dst[i] = src[i]
