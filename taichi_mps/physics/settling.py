"""Settling of submerged sand into trapped pore fluid: a pocket of water inside the sand rises out of it.

A sand particle of WC-MPS is the saturated mixture, grains and pore water together (its density is the
mixture's), so it has no way of letting water through. Where free water ends up inside a sand body
(entrained by a plume of sand sinking through water, or left behind where a sand front overran it),
the continuum keeps it there for ever: a water particle surrounded by sand is held in place by the
sand around it, which would have to yield to let it pass. Real grains settle into such a pocket and
the water it held rises out through the pores: the pocket migrates upwards through the bed at about
the speed at which the grains fall into it, their settling velocity (the pocket is a hole in the
skeleton, porosity near one, where a grain falls freely). Left in place, the pockets are weak spots
(pore fluid has no yield stress) and a heap poured under water spreads on them (docs/rheology.md).

This pass is that settling as an exchange of places. A pore-fluid particle i is trapped when sand
makes up more than INSIDE of its moving neighbours (kernel-weighted, within re_n); it then trades
places with the sand particle j above it (within REACH spacings and CONE of the upward vertical, the
one nearest the vertical). The exchange swaps the two particles' materials and apparent viscosities
and gives both the pair's mass-weighted mean velocity; the positions do not move, so the number
density, the pressure and the neighbour lists stay as they are. It conserves each material's volume
and mass and the momentum; the sand's mass moves down one row, the water's up. A water particle with
sand beside or below it but none above (water resting on a sand bed, at a heap's flank) is never
trapped, so a sand bed under still water is untouched.

The rate: each Bingham material with a pore fluid has `settling_velocity` w_s (scene key), and its
exchanges run every l0 / w_s of simulated time, so a pocket rises at w_s whatever the spacing. A
pass is one kernel launch over the particles: with w_s = 0.05 m/s and l0 = 5 mm it runs every 0.1 s,
some thousand steps apart. When two trapped particles choose the same sand particle, the one of lower
index takes it (an atomic minimum: the same result whatever the thread order); the other waits for
the next pass.

Limits: the rate is that of a grain falling into a hole, not Darcy seepage of excess pore pressure
through a packed bed (much slower: consolidation), which is not modelled; gravity gives the vertical.
"""
import taichi as ti

from .grid import Arr, VecArr, grid_info, min_image
from .kernel import weight
from .params import step_params
from .rheology import BINGHAM

INSIDE = 0.5        # sand share of a pore-fluid particle's moving neighbours above which it is trapped
REACH = 1.5         # of l0: farthest sand that can drop into the pocket (the lattice's diagonal, 1.41)
CONE = 0.5          # least cosine between the upward vertical and the direction to it (60 deg)
NOBODY = 2 ** 31 - 1


@ti.kernel
def exchange(ga: Arr, pa: Arr, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr, vel: VecArr,
             mat: Arr, mat_kind: Arr, mat_rho: Arr, mu: Arr, due: ti.i32, claim: Arr) -> ti.i32:
    """One settling pass; ``due`` has bit k set for each material k whose exchanges are due. Returns
    the number of exchanges made."""
    g = grid_info(ga)
    P = step_params(pa, 0.0)
    re2 = P.re_n * P.re_n
    reach = REACH * P.l0
    up = -P.gravity.normalized()
    for j in range(nw, n):
        claim[j] = NOBODY
    for i in range(nw, n):
        if mat[i] != P.pore_mat:
            continue
        xi = pos[i]
        sand = 0.0
        total = 0.0
        best = -1
        best_cos = CONE
        for m in range(first[i], first[i + 1]):
            j = nbr[m]
            if j < nw or mat[j] < 0:
                continue
            d = min_image(g, pos[j] - xi)
            r2 = d.dot(d)
            if r2 < re2 and r2 > 0.0:
                r = ti.sqrt(r2)
                w = weight(r, P.re_n)
                total += w
                if mat_kind[mat[j]] == BINGHAM:
                    sand += w
                    c = d.dot(up) / r
                    if r < reach and c > best_cos and ((due >> mat[j]) & 1) == 1:
                        best_cos = c
                        best = j
        if best >= 0 and sand > INSIDE * total:
            ti.atomic_min(claim[best], i)
    done = 0
    for j in range(nw, n):
        i = claim[j]
        if i != NOBODY:         # each pore-fluid particle claims one sand particle: no two pairs meet
            mi, mj = mat[i], mat[j]
            ri, rj = mat_rho[mi], mat_rho[mj]
            v = (ri * vel[i] + rj * vel[j]) / (ri + rj)
            mat[i] = mj
            mat[j] = mi
            mu_i = mu[i]
            mu[i] = mu[j]
            mu[j] = mu_i
            vel[i] = v
            vel[j] = v
            done += 1
    return done


class Settling:
    """The clocks of the settling exchanges (one per Bingham material with a settling velocity) and the
    claim array the pass needs; absent (None from `make`) where nothing can settle."""

    def __init__(self, capacity, l0, velocities):
        self.interval = {k: l0 / w for k, w in velocities.items()}   # material index -> s between passes
        self.clock = {k: 0.0 for k in velocities}
        self.exchanges = 0
        self.claim = ti.ndarray(ti.i32, capacity + 1)

    @staticmethod
    def make(capacity, l0, pore_mat, kinds, settling_velocities):
        """A Settling for the Bingham materials with w_s > 0 when the scene has a pore fluid, else None."""
        if pore_mat < 0:
            return None
        v = {k: float(w) for k, (kind, w) in enumerate(zip(kinds, settling_velocities))
             if kind == BINGHAM and w > 0.0}
        return Settling(capacity, l0, v) if v else None

    def advance(self, dt):
        """Run the clocks on by dt; the bit mask of the materials whose pass is due (clocks wound back)."""
        due = 0
        for k, every in self.interval.items():
            self.clock[k] += dt
            if self.clock[k] >= every:
                # one row per pass: a step longer than the interval does not make the pocket jump
                self.clock[k] = min(self.clock[k] - every, every)
                due |= 1 << k
        return due

    def run(self, ga, pa, state, lists, due):
        s = state
        self.exchanges += int(exchange(ga, pa, s.n_wall, s.n, lists.nbr, lists.first, s.pos, s.vel, s.mat,
                                       s.mat_kind, s.mat_rho, s.mu, due, self.claim))

    def bytes_per_particle(self):
        return 4
