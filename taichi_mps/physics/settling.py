"""Settling of submerged sand through its pore fluid: a pocket of water inside the sand rises out of it,
and sand suspended in water sinks through it.

A sand particle of WC-MPS is the saturated mixture, grains and pore water together (its density is the
mixture's), so it has no way of letting water through. Where free water ends up inside a sand body
(entrained by a plume of sand sinking through water, or left behind where a sand front overran it),
the continuum keeps it there for ever: a water particle surrounded by sand is held in place by the
sand around it, which would have to yield to let it pass. Real grains settle into such a pocket and
the water it held rises out through the pores: the pocket migrates upwards through the bed at about
the speed at which the grains fall into it, their settling velocity (the pocket is a hole in the
skeleton, porosity near one, where a grain falls freely). Left in place, the pockets are weak spots
(pore fluid has no yield stress) and a heap poured under water spreads on them (docs/rheology.md).
The converse holds for sand out in the water, a grain left behind by a plume or shed by a face: it
is a parcel one spacing across, and the flow that would let it sink is at the particle scale, where
the noise damping of viscosity.py makes the water some 10^4 times as viscous as it is, so it hangs
(bench/lone_grain.py: 0.16 cm/s, where its grains settle at 2-13 cm/s).

This pass is that settling as an exchange of places. A pore-fluid particle i is trapped when sand
makes up more than INSIDE of its moving neighbours (kernel-weighted, within re_n); it then trades
places with the sand particle j above it (within REACH spacings and CONE of the upward vertical, the
one nearest the vertical). The exchange swaps the two particles' materials and apparent viscosities
and gives both the pair's mass-weighted mean velocity; the positions do not move, so the number
density, the pressure and the neighbour lists stay as they are. It conserves each material's volume
and mass and the momentum; the sand's mass moves down one row, the water's up. A water particle with
sand beside or below it but none above (water resting on a sand bed, at a heap's flank) is never
trapped, so a sand bed under still water is untouched. Likewise a sand particle is suspended when sand
makes up less than SUSPENDED of its moving neighbours and trades places with the pore-fluid particle
below it, within REACH and CONE of the downward vertical: it sinks one row per pass until it lands on
sand or a wall. On the lattice at the default support (3.1 l0) sand is 0 of a lone particle's
neighbours, 0.14 of a pair's, 0.35 of a 2 x 2 clump's, 0.34 of a grain touching a face and 0.04 of
one two spacings from it: these sink, a grain beside a face down along it. It is 0.34 of a grain
lying on a bed and 0.32 at the apex of a right-angled peak, which have no water below them; 0.41 at
the corner of a vertical face, 0.5-0.74 on a slope's surface and 0.66 on a bed's: these stay. The two rules
run one after the other, each with its own claims, so no particle takes part in two trades.

The rate: each Bingham material with a pore fluid has `settling_velocity` w_s (scene key), and its
exchanges run every l0 / w_s of simulated time, so a pocket rises, and a suspended grain sinks, at
w_s whatever the spacing (on top of whatever the flow itself does). A
pass is one kernel launch over the particles: with w_s = 0.05 m/s and l0 = 5 mm it runs every 0.1 s,
some thousand steps apart. When two trapped (suspended) particles choose the same partner, the one of
lower index takes it (an atomic minimum: the same result whatever the thread order); the other waits for
the next pass.

Limits: the rate is that of a grain falling into a hole, not Darcy seepage of excess pore pressure
through a packed bed (much slower: consolidation), which is not modelled; gravity gives the vertical.
"""
import taichi as ti

from .grid import Arr, GridInfo, Ref, VecArr, grid_info, min_image
from .kernel import weight
from .params import StepParams, step_params
from .rheology import BINGHAM

INSIDE = 0.5        # sand share of a pore-fluid particle's moving neighbours above which it is trapped
REACH = 1.5         # of l0: farthest sand that can drop into the pocket (the lattice's diagonal, 1.41)
SUSPENDED = 0.375   # sand share of a sand particle's moving neighbours below which it is suspended
CONE = 0.5          # least cosine between the vertical and the direction to the partner (60 deg)
NOBODY = 2 ** 31 - 1


@ti.func
def choose(g: GridInfo, P: StepParams, i, nw, nbr: Ref, first: Ref, pos: Ref, mat: Ref, mat_kind: Ref, due, direction,
           want_sand: ti.template()):
    """(share of sand among particle i's moving neighbours, kernel-weighted within re_n; the neighbour
    to trade with: a sand particle whose exchanges are ``due`` (want_sand) or a pore-fluid particle,
    within REACH and CONE of ``direction``, the one nearest that direction; -1 if none)."""
    re2 = P.re_n * P.re_n
    reach = REACH * P.l0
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
            is_sand = mat_kind[mat[j]] == BINGHAM
            if is_sand:
                sand += w
            wanted = mat[j] == P.pore_mat
            if ti.static(want_sand):
                wanted = is_sand and ((due >> mat[j]) & 1) == 1
            c = d.dot(direction) / r
            if wanted and r < reach and c > best_cos:
                best_cos = c
                best = j
    share = 0.0
    if total > 0.0:
        share = sand / total
    return share, best


@ti.func
def trade(i, j, vel: Ref, mat: Ref, mat_rho: Ref, mu: Ref):
    """Particles i and j swap materials and apparent viscosities and leave with the pair's
    mass-weighted mean velocity; neither moves."""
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


@ti.kernel
def exchange(ga: Arr, pa: Arr, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr, vel: VecArr,
             mat: Arr, mat_kind: Arr, mat_rho: Arr, mu: Arr, due: ti.i32, claim: Arr) -> ti.i32:
    """One settling pass; ``due`` has bit k set for each material k whose exchanges are due: first the
    trapped pore fluid rises (each claims the sand above it), then the suspended sand sinks (each
    claims the pore fluid below it), so no particle takes part in two trades of one rule. Returns the
    number of exchanges made."""
    g = grid_info(ga)
    P = step_params(pa, 0.0)
    up = -P.gravity.normalized()
    for j in range(nw, n):
        claim[j] = NOBODY
    for i in range(nw, n):
        if mat[i] == P.pore_mat:
            share, best = choose(g, P, i, nw, nbr, first, pos, mat, mat_kind, due, up, True)
            if best >= 0 and share > INSIDE:
                ti.atomic_min(claim[best], i)
    done = 0
    for j in range(nw, n):
        i = claim[j]
        if i != NOBODY:         # each pore-fluid particle claims one sand particle: no two pairs meet
            trade(i, j, vel, mat, mat_rho, mu)
            done += 1
    for j in range(nw, n):
        claim[j] = NOBODY
    for i in range(nw, n):
        if mat[i] < 0:
            continue
        if mat_kind[mat[i]] == BINGHAM and ((due >> mat[i]) & 1) == 1:
            share, best = choose(g, P, i, nw, nbr, first, pos, mat, mat_kind, due, -up, False)
            if best >= 0 and share < SUSPENDED:
                ti.atomic_min(claim[best], i)
    for j in range(nw, n):
        i = claim[j]
        if i != NOBODY:         # each suspended sand particle claims one pore-fluid particle
            trade(i, j, vel, mat, mat_rho, mu)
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
