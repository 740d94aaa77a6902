"""The viscous term: (1/rho_i) div(mu grad u) by the MPS Laplacian (eq 7) with the harmonic mean
mu_ij = 2 mu_i mu_j / (mu_i + mu_j) of the two viscosities (eq 8), the multiphase force at a viscosity
jump. It is the predictor's own pass (`viscous_acceleration`), or, for an explicit viscous term without
a yield stress (Simulation.fused), summed in the pressure-gradient pass (pressure.py) at the predicted
state; both end in `viscous_finish`.

No-slip walls: a wall or dummy particle j at depth s_j behind the face takes the velocity
u_j = -(s_j / d_i) u_i along the face for the fluid particle i at distance d_i in front of it (Morris
et al. 1997), so the velocity interpolated between them vanishes at the wall face, half a spacing in
front of the wall particle centres, not at the centres themselves. Normal to the face it takes the
particle's own normal velocity (an even mirror; `along_face`): at an impermeable no-slip wall the
normal velocity and, by continuity, its normal derivative both vanish, so the wall exerts no normal
viscous force. The odd mirror of the normal velocity was a viscous dashpot under every particle
approaching or leaving a wall: with sand's capped viscosity (10^4 Pa s) it carried a fifth to a
third of a resting bed's buoyant weight, and its effective pressure, and with it its yield stress,
was that much too low (docs/rheology-investigations.md, "A sand bed at rest"). The pressure, not
the viscosity, holds a particle off a wall. Free-slip walls contribute nothing.

Noise damping: WC-MPS with the minimum-pressure gradient (eq 6) is not energy-conserving, and a tank
at rest slowly fills with particle-scale velocity noise. The predictor therefore adds a
hyperviscosity -nu4 lap(lap u), nu4 = alpha4 c0 l0^3, with lap(u) taken from the previous step
(double-buffered): it damps a disturbance of wavelength 4 l0 at about 15 alpha4 c0/l0 but vanishes
for uniform, linear and quadratic velocity fields, so shear and Poiseuille flows feel nothing of it.
Its outer Laplacian leaves the walls out. In its inner Laplacian (no-slip walls) a wall particle j
takes the particle's own extrapolation u_i + theta_i^T phi(r_ij), a weighted least-squares quadratic
fit over its fluid neighbours (linear where they fix no curvature), so the inner Laplacian is exact
near a wall for every quadratic field, a uniform slip included.
Slip along a wall is answered by the no-slip mirror's slip response, taken pairwise (`mirror_pair`):
s_i = B_i v_i, with B_i = sum over walls of beta_j w_ij T_j (beta_j = 1 + s_j/d_i, the mirror's
weights; T_j = along_face(n_j), since the mirror reverses only the velocity along the face) and v_i
the particle's fit extrapolated to the wall face. Its force on i is HYPER_MIRROR_SHARE nu4
coef^2 sum_j (s_j - s_i) w_ij: zero for every profile satisfying no-slip to second order, a drag on
the wall rows and a push on the rows above for a slipping flow (what damps a tank's sloshing and
circulation along its walls), momentum-conserving pair by pair. A pair whose term would add kinetic
energy ((s_j - s_i).(u_i - u_j) > 0: a wall row slower than the particles above it) is left out. The
mirror inside the inner Laplacian, as before, fed such pairs through the outer one: the thin film at a
dam-break tip ran at 1.4 times Ritter's bound (docs/method.md).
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
HYPER_MIRROR_SHARE = 0.5   # the share of the no-slip mirror's slip response in the hyperviscosity
WELL_POSED = 0.1           # det(sum r r^T w) / (tr/2)^2 below this: no gradient (too one-sided a neighbourhood)
QUADRATIC_POSED = 0.02     # a pivot of the quadratic fit below this share of its diagonal: no curvature


@ti.func
def along_face(nrm):
    """I - n n^T for a wall particle's face normal n: the part of a velocity that the no-slip mirror
    reverses (the normal part is mirrored evenly, see the module docstring). Summed over the walls as
    bw = sum_j beta_j w_ij along_face(n_j), beta_j = 1 + s_j / d_i, the mirror's drag on particle i
    is mu_i bw u_i; in a corner the two faces together hold both components."""
    return ti.Matrix.identity(float, DIM) - nrm.outer_product(nrm)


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
                   mat_kind: Ref, mat_rho: Ref, xi, ui, mui, bw, bvec, lap, plain, hyper, mirror, lap_new: Ref):
    """The viscous acceleration of particle i from its neighbour sums (lap = sum mu_ij du w, plain = sum
    du w, hyper = sum (lap_old_j - lap_old_i) w, mirror = sum of mirror_pair w over the moving
    neighbours; bw = sum beta_j w along_face(n_j), bvec = sum fit_basis(r_ij) w over the walls): the
    walls' no-slip mirror, the hyperviscosity with its wall terms, and lap_new[i] = lap(u)_i for the
    next step's hyperviscosity. Shared by the predictor's pass and the fused pressure-gradient pass (pressure.py)."""
    coef = 2.0 * DIM / (P.lam * P.n0_lap)
    if P.no_slip:
        # the walls' mirrored velocities, -beta_j u_i along each face, summed once (u_i is common)
        lap -= mui * (bw @ ui)
        # the inner Laplacian's wall velocity: the particle's fit, exact for every quadratic field
        if bw.trace() > 0.0:
            plain += velocity_fit(g, P, i, nw, nbr, first, pos, vel, xi, ui).transpose() @ bvec
    lap_new[i] = coef * plain
    return coef * lap / mat_rho[mat[i]] + hyperviscous(P, mat_kind[mat[i]], hyper, mirror)


@ti.func
def fit_basis(r, re):
    """phi(r) = (x, y, x^2/2, x y, y^2/2) in units of the support radius re: u_j - u_i ~ theta^T phi(r_ij)
    is the second-order Taylor expansion about particle i."""
    x = r[0] / re
    y = r[1] / re
    return ti.Vector([x, y, 0.5 * x * x, x * y, 0.5 * y * y])


@ti.func
def velocity_fit(g: GridInfo, P: StepParams, i, nw, nbr: Ref, first: Ref, pos: Ref, vel: Ref, xi, ui):
    """theta (5 x 2), the weighted least-squares fit u_j - u_i = theta^T phi(r_ij) over particle i's
    moving neighbours: quadratic where the neighbourhood fixes a quadratic (exact for every quadratic
    field), linear where it fixes only a gradient (a film one or two particles thick; the last three
    rows zero), zero where it fixes neither. A second pass over the list, made only beside a wall."""
    re2 = P.re_l * P.re_l
    A = ti.Matrix.zero(float, 5, 5)
    B = ti.Matrix.zero(float, 5, 2)
    for m in range(first[i], first[i + 1]):
        j = nbr[m]
        if j < nw:
            continue
        d = min_image(g, pos[j] - xi)
        r2 = d.dot(d)
        if r2 < re2:
            w = weight(ti.sqrt(r2), P.re_l)
            f = fit_basis(d, P.re_l)
            A += w * f.outer_product(f)
            B += w * f.outer_product(vel[j] - ui)
    theta = ti.Matrix.zero(float, 5, 2)
    # the linear fit first, from the gradient block (the fallback)
    M = ti.Matrix([[A[0, 0], A[0, 1]], [A[1, 0], A[1, 1]]])
    tr = M.trace()
    if M.determinant() > WELL_POSED * 0.25 * tr * tr:
        G = M.inverse() @ ti.Matrix([[B[0, 0], B[0, 1]], [B[1, 0], B[1, 1]]])
        for c in ti.static(range(2)):
            theta[0, c] = G[0, c]
            theta[1, c] = G[1, c]
        # the quadratic fit: elimination without pivoting (A is a Gram matrix, symmetric positive
        # semi-definite); a pivot that falls below QUADRATIC_POSED of its diagonal means the
        # neighbourhood does not fix the curvature
        diag = ti.Vector([A[0, 0], A[1, 1], A[2, 2], A[3, 3], A[4, 4]])
        posed = 1
        for k in ti.static(range(5)):
            piv = A[k, k]
            if piv <= QUADRATIC_POSED * diag[k]:
                posed = 0
                piv = 1.0                      # keeps the (discarded) elimination finite
            for r in ti.static(range(k + 1, 5)):
                fct = A[r, k] / piv
                for c in ti.static(range(k, 5)):
                    A[r, c] -= fct * A[k, c]
                for c in ti.static(range(2)):
                    B[r, c] -= fct * B[k, c]
        if posed == 1:
            q = ti.Matrix.zero(float, 5, 2)
            for k in ti.static(range(4, -1, -1)):
                for c in ti.static(range(2)):
                    rhs = B[k, c]
                    for r in ti.static(range(k + 1, 5)):
                        rhs -= A[k, r] * q[r, c]
                    q[k, c] = rhs / A[k, k]
            theta = q
    return theta


@ti.func
def mirror_pair(si, sj, ui, uj):
    """The pair (i, j)'s part of the no-slip mirror's slip response in the hyperviscosity, s_j - s_i
    (s: the slip response of pressure.density_pressure), where it does not add kinetic energy to the
    pair, (s_j - s_i).(u_i - u_j) <= 0; elsewhere (a wall row slower than the particles above it,
    which it would feed) nothing."""
    ds = sj - si
    out = ti.math.vec2(0.0, 0.0)
    if ds.dot(ui - uj) <= 0.0:
        out = ds
    return out


@ti.func
def hyperviscous(P: StepParams, kind, hyper, mirror):
    """-nu4 lap(lap u) from the outer sum `hyper` (of the previous step's inner Laplacians) and the
    no-slip mirror's share HYPER_MIRROR_SHARE of the walls' velocity, the sum over the
    moving neighbours of mirror_pair w (taken pairwise, not inside the inner Laplacian)."""
    coef = 2.0 * DIM / (P.lam * P.n0_lap)
    nu4 = ti.select(kind == BINGHAM, P.hyper_granular, P.hyper)
    a = -nu4 * coef * hyper
    if P.no_slip:
        a += nu4 * coef * coef * HYPER_MIRROR_SHARE * mirror
    return a


@ti.func
def viscous_acceleration(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, nbr: Ref, first: Ref, pos: Ref,
                         vel: Ref, mat: Ref, mat_kind: Ref, mat_rho: Ref, mu: Ref, wnear: Ref, wall_normal: Ref, wall_depth: Ref,
                         lap_old: Ref, lap_new: Ref, slip: Ref, acc: Ref):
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
        bw = ti.math.mat2(0.0)     # sum over walls of beta_j w_ij along_face(n_j)
        bvec = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0])   # sum over walls of fit_basis(r_ij) w_ij
        mirror = ti.math.vec2(0.0, 0.0)
        si = slip[i]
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
                    bw += (1.0 + wall_depth[j] * inv_di) * w * along_face(wall_normal[j])
                    bvec += fit_basis(d, P.re_l) * w
                else:
                    du = vel[j] - ui
                    lap += harmonic_mean(mui, mu[j]) * du * w
                    plain += du * w
                    hyper += (lap_old[j] - li) * w
                    mirror += mirror_pair(si, slip[j], ui, vel[j]) * w
        visc = viscous_finish(g, P, i, nw, nbr, first, pos, vel, mat, mat_kind, mat_rho, xi, ui, mui, bw, bvec,
                              lap, plain, hyper, mirror, lap_new)
        if P.implicit:
            visc = hyperviscous(P, mat_kind[mat[i]], hyper, mirror)   # the rest: implicit_viscosity.py
        acc[i] = visc + P.gravity
