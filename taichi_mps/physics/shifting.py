"""Fickian particle shifting (Lind, Xu, Stansby & Rogers 2012), an option off by default.

Under sustained shear the rows of the start lattice break up (docs/method.md, "A layer under sustained
shear"), and the disordered particles carry a noisy pressure. Shifting moves each particle a little
down the gradient of the particle concentration C = n / n0 after every step,

    delta r_i = -A l0 |u_i| dt grad C_i,   grad C_i = (1/n0) sum_j (-dw/dr)(r_ij) r_ij / r_ij,

so that crowded particles spread into sparse places; on a uniform lattice grad C = 0 and nothing
moves, and a particle at rest is not moved. Not shifted: particles whose support is cut by a free
surface (n < 0.97 n0), whose gradient points out of the fluid, and sand within two supports of its
surface (pore_pressure.sand_surface), where the yield pressure of a pressure-dependent material is
read. The velocity is left as it is (first order in the shift). A is `solver.particle_shifting`;
each shift is capped at a tenth of a spacing.
"""
import taichi as ti

from .grid import Arr, VecArr, grid_info, min_image
from .kernel import weight
from .mps import FULL_SUPPORT
from .params import step_params
from .pore_pressure import column
from .rheology import BINGHAM

MAX_SHIFT = 0.1         # of l0, per step
SAND_SKIN = 2.0         # supports below the sand's surface within which sand is not shifted


@ti.kernel
def shift(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr,
          vel: VecArr, mat: Arr, mat_kind: Arr, sand_top: Arr, coef: float, scratch: VecArr) -> float:
    """Shift the moving particles (Jacobi: every gradient from the positions before the shift);
    returns the largest shift, which the neighbour lists must allow for."""
    g = grid_info(ga)
    P = step_params(pa, dt)
    re = P.re_n
    for i in range(nw, n):
        move = ti.math.vec2(0.0, 0.0)
        if mat[i] >= 0:
            xi = pos[i]
            ni = 0.0
            grad = ti.math.vec2(0.0, 0.0)
            for m in range(first[i], first[i + 1]):
                d = min_image(g, pos[nbr[m]] - xi)
                r2 = d.dot(d)
                if r2 < re * re and r2 > 0.0:
                    r = ti.sqrt(r2)
                    s = 1.0 - r / re
                    ni += weight(r, re)
                    grad += (3.0 * s * s / re) * d / r      # -dw/dr of eq 4 along r_ij: towards the neighbours
            free = ni > FULL_SUPPORT * P.n0
            if mat_kind[mat[i]] == BINGHAM and sand_top[column(P, xi)] - xi.y < SAND_SKIN * re:
                free = False
            if free:
                move = -coef * P.l0 * vel[i].norm() * dt * grad / P.n0
                big = move.norm()
                if big > MAX_SHIFT * P.l0:
                    move *= MAX_SHIFT * P.l0 / big
        scratch[i] = move
    largest = 0.0
    for i in range(nw, n):
        pos[i] += scratch[i]
        ti.atomic_max(largest, scratch[i].norm())
    return largest
