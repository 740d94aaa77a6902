"""The viscous term: (1/rho_i) div(mu grad u) by the MPS Laplacian (eq 7) with the harmonic mean
mu_ij = 2 mu_i mu_j / (mu_i + mu_j) of the two viscosities (eq 8), the multiphase force at a viscosity
jump. It is the predictor's own pass (`viscous_acceleration`), or, for an explicit viscous term without
a yield stress (Simulation.fused), summed in the pressure-gradient pass (pressure.py) at the predicted
state; both end in `viscous_finish`.

No-slip walls: a wall or dummy particle j at depth s_j behind the face takes the velocity
u_j = -(s_j / d_i) u_i for the fluid particle i at distance d_i in front of it (Morris et al. 1997),
so the velocity interpolated between them vanishes at the wall face, half a spacing in front of the
wall particle centres, not at the centres themselves. Free-slip walls contribute nothing.

Noise damping: WC-MPS with the minimum-pressure gradient (eq 6) is not energy-conserving, and a tank
at rest slowly fills with particle-scale velocity noise. The predictor therefore adds a
hyperviscosity -nu4 lap(lap u), nu4 = alpha4 c0 l0^3, with lap(u) taken from the previous step
(double-buffered): it damps a disturbance of wavelength 4 l0 at about 15 alpha4 c0/l0 but vanishes
for uniform, linear and quadratic velocity fields, so shear and Poiseuille flows feel nothing of it.
Its outer Laplacian leaves the walls out. In its inner Laplacian (no-slip walls) a wall particle j
takes the mean of two velocities that are both exact for a linear profile vanishing at the face: the
Morris mirror -(s_j/d_i) u_i and the particle's own linear extrapolation u_i + G_i r_ij, with G_i the
corrected velocity gradient of its fluid neighbours (sum du r^T w times the inverse of sum r r^T w).
The mirror alone sees a particle slipping along a wall as a Laplacian -(beta_j) u_i, beta_j = 1 + s_j/d_i
up to 13, so it both drags wall rows (a dam-break column holds to the back wall) and, because inner and
outer operators differ, can feed a flow slipping along the wall; the extrapolation alone sees no slip
and no longer damps the tank's sloshing and circulation along the walls (measured, docs/method.md).
The mean halves the slip response: HYPER_WALL_EXTRAPOLATION is the extrapolation's share.
alpha4 depends on particle i's rheology: solver.hyperviscosity for Newtonian fluids (0.08, which the
tank at rest needs), solver.granular_hyperviscosity for Bingham sand (0.02: at 0.08 it holds a sand
jet back in the air, shortens a granular collapse's runout and keeps an underwater pile moving).
"""
import taichi as ti

from .grid import GridInfo, Ref, min_image
from .kernel import weight
from .params import DIM, StepParams
from .rheology import BINGHAM

MIN_FACE_DISTANCE = 0.25   # of l0: the no-slip extrapolation never divides by less
FACE_PATCH = 0.55          # of l0: half the face a wall particle stands for (its neighbours are l0 apart)
HYPER_WALL_EXTRAPOLATION = 0.5   # share of the linear extrapolation in the hyperviscosity's wall velocity
WELL_POSED = 0.1           # det(sum r r^T w) / (tr/2)^2 below this: no gradient (too one-sided a neighbourhood)


@ti.func
def harmonic_mean(mui, muj):
    """Eq 8: mu_ij = 2 mu_i mu_j / (mu_i + mu_j), zero where both vanish."""
    mij = 0.0
    if mui + muj > 0.0:
        mij = 2.0 * mui * muj / (mui + muj)
    return mij


@ti.func
def wall_face(g: GridInfo, P: StepParams, x, jw, pos: ti.template(), wall_normal: ti.template(),
              wall_depth: ti.template()):
    """(signed distance of x in front of the face of wall particle jw, whether x lies opposite that
    particle's patch of face). Beyond the end of a wall (a hopper's lip, a nozzle's tip) the nearest
    wall particle's face does not extend to x: its normal there would push a particle sideways by up
    to a spacing, so such particles are not held to it."""
    d = min_image(g, x - pos[jw])
    nrm = wall_normal[jw]
    dn = d.dot(nrm)
    return dn - wall_depth[jw], (d - dn * nrm).norm() <= FACE_PATCH * P.l0


@ti.func
def face_distance(g: GridInfo, P: StepParams, i, pos: ti.template(), wnear: ti.template(),
                  wall_normal: ti.template(), wall_depth: ti.template()):
    """Distance d_i of particle i in front of its nearest wall face (from the nearest wall-layer
    particle), never below MIN_FACE_DISTANCE l0; the support radius where no wall is near or the
    particle is beyond the end of the wall."""
    di = P.re_l
    jw = wnear[i]
    if jw >= 0:
        dist, opposite = wall_face(g, P, pos[i], jw, pos, wall_normal, wall_depth)
        if opposite:
            di = dist
    return ti.max(di, MIN_FACE_DISTANCE * P.l0)


@ti.func
def viscous_finish(g: GridInfo, P: StepParams, i, nw, nbr: Ref, first: Ref, pos: Ref, vel: Ref, mat: Ref,
                   mat_kind: Ref, mat_rho: Ref, xi, ui, mui, bw, bvec, lap, plain, hyper, lap_new: Ref):
    """The viscous acceleration of particle i from its neighbour sums (lap = sum mu_ij du w, plain = sum
    du w, hyper = sum (lap_old_j - lap_old_i) w over the moving neighbours; bw = sum beta_j w, bvec = sum
    r_ij w over the walls): the walls' no-slip mirror, the hyperviscosity's wall velocity, and
    lap_new[i] = lap(u)_i for the next step's hyperviscosity. Shared by the predictor's pass and the
    fused pressure-gradient pass (pressure.py)."""
    re2 = P.re_l * P.re_l
    coef = 2.0 * DIM / (P.lam * P.n0_lap)
    if P.no_slip:
        # the walls' mirrored velocities -beta_j u_i, summed once (u_i is common to them)
        lap -= mui * bw * ui
        # the hyperviscosity's wall velocity: the mirror's and the extrapolation's mean
        share = HYPER_WALL_EXTRAPOLATION
        plain -= (1.0 - share) * bw * ui
        if bw > 0.0:
            # the extrapolation needs the particle's velocity gradient: a second pass over the
            # list, made only beside a wall (the sums of the first pass stay as light as before)
            S = ti.math.mat2(0.0)              # sum over fluid of (u_j - u_i) r_ij^T w_ij
            M = ti.math.mat2(0.0)              # sum over fluid of r_ij r_ij^T w_ij
            for m in range(first[i], first[i + 1]):
                j = nbr[m]
                if j < nw:
                    continue
                d = min_image(g, pos[j] - xi)
                r2 = d.dot(d)
                if r2 < re2:
                    w = weight(ti.sqrt(r2), P.re_l)
                    S += (vel[j] - ui).outer_product(d) * w
                    M += d.outer_product(d) * w
            tr = M.trace()
            if M.determinant() > WELL_POSED * 0.25 * tr * tr:
                plain += share * (S @ M.inverse() @ bvec)      # sum over walls of (G_i r_ij) w_ij
    lap_new[i] = coef * plain
    nu4 = ti.select(mat_kind[mat[i]] == BINGHAM, P.hyper_granular, P.hyper)
    return coef * lap / mat_rho[mat[i]] - nu4 * coef * hyper


@ti.func
def viscous_acceleration(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, nbr: Ref, first: Ref, pos: Ref,
                         vel: Ref, mat: Ref, mat_kind: Ref, mat_rho: Ref, mu: Ref, wnear: Ref, wall_normal: Ref, wall_depth: Ref,
                         lap_old: Ref, lap_new: Ref, acc: Ref):
    re2 = P.re_l * P.re_l
    for i in range(nw, n):
        if mat[i] < 0:
            continue
        xi = pos[i]
        ui = vel[i]
        mui = mu[i]
        di = face_distance(g, P, i, pos, wnear, wall_normal, wall_depth)
        lap = ti.math.vec2(0.0, 0.0)
        plain = ti.math.vec2(0.0, 0.0)
        hyper = ti.math.vec2(0.0, 0.0)
        li = lap_old[i]
        inv_di = 1.0 / di
        bw = 0.0
        bvec = ti.math.vec2(0.0, 0.0)              # sum over walls of r_ij w_ij
        for m in range(first[i], first[i + 1]):
            j = nbr[m]
            if mat[j] < 0:
                continue        # removed since the build: parked FAR away, so the distance test would
                #                 drop it too, but this pass ran twice as slowly without the skip
            d = min_image(g, pos[j] - xi)
            r2 = d.dot(d)
            if r2 < re2:
                w = weight(ti.sqrt(r2), P.re_l)
                if j < nw:
                    bw += (1.0 + wall_depth[j] * inv_di) * w      # beta_j w_j
                    bvec += d * w
                else:
                    du = vel[j] - ui
                    lap += harmonic_mean(mui, mu[j]) * du * w
                    plain += du * w
                    hyper += (lap_old[j] - li) * w
        visc = viscous_finish(g, P, i, nw, nbr, first, pos, vel, mat, mat_kind, mat_rho, xi, ui, mui, bw, bvec,
                              lap, plain, hyper, lap_new)
        if P.implicit:
            visc = -ti.select(mat_kind[mat[i]] == BINGHAM, P.hyper_granular, P.hyper) * \
                2.0 * DIM / (P.lam * P.n0_lap) * hyper     # the rest is solved in implicit_viscosity.py
        acc[i] = visc + P.gravity
