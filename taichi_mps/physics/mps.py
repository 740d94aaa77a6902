"""MPS operators on particles (Shakibaeinia & Jin, eqs 4-7), as Taichi functions and test kernels.

- number density   n_i = sum_j w(r_ij)                                           (eq 4)
- gradient         <grad phi>_i = d/n0 sum_j (phi_j - phi_hat_i) r_ij / |r_ij|^2 w_ij   (eq 5)
  with phi_hat_i the minimum of phi over i and its neighbours (eq 6) for the pressure,
  or phi_hat_i = phi_i for the consistent form
- Laplacian        <lap phi>_i = 2d/(lambda n0) sum_j (phi_j - phi_i) w_ij               (eq 7)
- corrected gradient: eq 5 with the sum multiplied by (tr M / d) M^-1, M = sum_j r_ij r_ij^T / |r_ij|^2 w_ij
  (the corrective matrix of Khayyer & Gotoh 2011 after Randles & Libersky 1996): eq 5 itself where
  the neighbourhood is isotropic (M = (n / d) I, as on a lattice), exact for a linear field on any
  neighbourhood that spans the plane

The solver passes (pressure.py, viscosity.py) fuse these sums; the kernels here evaluate each operator
alone, so they can be checked on lattices where the exact answer is known.
"""
import taichi as ti

from .grid import SPANS, Arr, VecArr, cell_of, grid_info, min_image, neighbour_span
from .kernel import weight
from .params import DIM


FULL_SUPPORT = 0.97     # n / n0 above which a particle's support is taken as full (not cut by a surface)
SINGULAR = 0.1          # det M below this fraction of (tr M / d)^2: too one-sided a neighbourhood to correct


@ti.func
def gradient_term(d, r2, w):
    """r_ij / |r_ij|^2 w_ij: the vector weight of one neighbour in eq 5."""
    return d * (w / r2)


@ti.func
def moment_term(d, r2, w):
    """r_ij r_ij^T / |r_ij|^2 w_ij: one neighbour's part of the corrective matrix M."""
    return d.outer_product(d) * (w / r2)


@ti.func
def corrected(moment, v):
    """The sum v of eq 5 multiplied by (tr M / d) M^-1; v itself where M is near singular."""
    tr = moment.trace() / DIM
    out = v
    if moment.determinant() > SINGULAR * tr * tr:
        out = tr * (moment.inverse() @ v)
    return out


@ti.kernel
def number_density(ga: Arr, pos: VecArr, mat: Arr, n: ti.i32, start: Arr, order: Arr, re: float,
                   out: Arr):
    g = grid_info(ga)
    for i in range(n):
        xi = pos[i]
        c = cell_of(g, xi)
        acc = 0.0
        for s in range(SPANS):
            span = neighbour_span(g, c, s, start)
            if span.y > span.x:
                for k in range(span.x, span.y):
                    j = order[k]
                    if j != i:
                        d = min_image(g, pos[j] - xi)
                        acc += weight(d.norm(), re)
        out[i] = acc


@ti.kernel
def gradient(ga: Arr, pos: VecArr, mat: Arr, n: ti.i32, start: Arr, order: Arr, re: float, n0: float,
             phi: Arr, use_min: ti.i32, correct: ti.i32, out: VecArr):
    g = grid_info(ga)
    for i in range(n):
        xi = pos[i]
        c = cell_of(g, xi)
        a = ti.math.vec2(0.0, 0.0)
        b = ti.math.vec2(0.0, 0.0)
        moment = ti.math.mat2(0.0)
        lo = phi[i]
        for s in range(SPANS):
            span = neighbour_span(g, c, s, start)
            if span.y > span.x:
                for k in range(span.x, span.y):
                    j = order[k]
                    if j != i:
                        d = min_image(g, pos[j] - xi)
                        r2 = d.dot(d)
                        if r2 < re * re and r2 > 0.0:
                            w = weight(ti.sqrt(r2), re)
                            e = gradient_term(d, r2, w)
                            moment += moment_term(d, r2, w)
                            a += phi[j] * e
                            b += e
                            lo = ti.min(lo, phi[j])
        hat = lo if use_min else phi[i]
        s = a - hat * b
        if correct:
            s = corrected(moment, s)
        out[i] = DIM / n0 * s


@ti.kernel
def laplacian(ga: Arr, pos: VecArr, mat: Arr, n: ti.i32, start: Arr, order: Arr, re: float, n0: float,
              lam: float, phi: Arr, out: Arr):
    g = grid_info(ga)
    for i in range(n):
        xi = pos[i]
        c = cell_of(g, xi)
        acc = 0.0
        for s in range(SPANS):
            span = neighbour_span(g, c, s, start)
            if span.y > span.x:
                for k in range(span.x, span.y):
                    j = order[k]
                    if j != i:
                        d = min_image(g, pos[j] - xi)
                        acc += (phi[j] - phi[i]) * weight(d.norm(), re)
        out[i] = 2.0 * DIM / (lam * n0) * acc
