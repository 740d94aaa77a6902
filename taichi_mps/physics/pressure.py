"""Number density, pressure and the pressure-gradient correction of WC-MPS (eqs 3-6).

Three passes per step, at the predicted positions r*:
1. `density_pressure`: n_i (eq 4), p_i from the Tait equation (eq 3), and the artificial bulk-viscous
   pressure q_i = -alpha rho_i c0 l0 div(u*)_i, which damps compression waves and particle-scale noise
   but vanishes in shear flow and on a lattice at rest. It also finds each particle's nearest wall
   particle, used by the no-slip extrapolation and the wall-face guard, and, beside a no-slip wall,
   the mirror's slip response B_i v_i that the hyperviscosity takes pairwise (viscosity.py), along
   the faces only, as the mirror itself.
2. `wall_pressure`: wall and dummy particles take the pressure of the fluid around them, extrapolated
   hydrostatically (p_w = sum_f (p_f + rho_f g.(r_w - r_f)) w / sum_f w), so the gradient near a wall
   sees a full, consistent neighbourhood.
3. `pressure_correction`: u' = -dt grad(p)/rho_i with eq 5 and p_hat = min over i and its neighbours
   (eq 6), divided by the particle's own density; plus the bulk-viscous force, and the pairwise
   collision (Lee et al. 2011) of particles closer than `coll_dist` that approach each other.
   Submerged sand with a full support takes eq 5's sum times the corrective matrix (mps.corrected,
   `solver.submerged_sand_gradient`), exact on the deformed lattice its slow slump leaves.
   For Bingham materials it also takes the velocity gradient (eq 5 applied to u*, walls at their
   mirrored no-slip velocity) and the kernel-averaged effective pressure (of p + q: the bulk-viscous
   pressure that pushes the grains apart also presses them together), both over the grains'
   own neighbours (Bingham and wall particles: water flowing past the sand neither shears its
   skeleton nor carries its load), and sets the apparent viscosity of the next step (rheology.py,
   pore_pressure.py). In that average a wall particle mirrors the particle's own p + q, continued
   hydrostatically, as the no-slip mirror continues its velocity: the walls' own pressure (pass 2)
   is the momentum equation's boundary value, floored at 0 and without q, and beside a free
   surface it reads low, so the sand's wall row lost its strength there and slid down the wall.
   The bulk-viscous force uses d/n0 sum_j (q_i + q_j) r_ij/r^2 w, the exact negative adjoint of the
   divergence of pass 1 (wall particles carry q = 0), so it can only remove kinetic energy:
   sum_i u_i . F_i = -alpha c0 l0 sum_i rho_i (div u)_i^2 <= 0.
"""
import taichi as ti

from .eos import tait_pressure
from .grid import GridInfo, Ref, min_image
from .kernel import weight
from .mps import FULL_SUPPORT, corrected, gradient_term, moment_term
from .params import DIM, StepParams
from .pore_pressure import buoyant_density, overburden_floor, pore_pressure
from .rheology import BINGHAM, apparent_viscosity
from .viscosity import (along_face, face_distance, harmonic_mean, fit_basis, mirror_pair, velocity_fit,
    viscous_finish)


@ti.func
def density_pressure(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, nbr: Ref, first: Ref, pos: Ref,
                     vel: Ref, mat: Ref, mat_rho: Ref, wall_layer: Ref, p: Ref, q: Ref, wnear: Ref,
                     wall_normal: Ref, wall_depth: Ref, slip: Ref):
    re2 = P.re_n * P.re_n
    rl2 = P.re_l * P.re_l
    reach = ti.max(P.re_n, P.re_l)
    for i in range(nw, n):
        if mat[i] < 0:
            continue
        xi = pos[i]
        ui = vel[i]
        ni = 0.0
        div = 0.0
        dw = reach
        jw = -1
        sw = ti.math.mat2(0.0)      # over the walls in the Laplacian's support: sum w_ij T_j and
        ssw = ti.math.mat2(0.0)     # sum s_j w_ij T_j, T_j = along_face(n_j)
        for m in range(first[i], first[i + 1]):
            j = nbr[m]
            d = min_image(g, pos[j] - xi)
            r2 = d.dot(d)
            if r2 < re2 and r2 > 0.0:
                w = weight(ti.sqrt(r2), P.re_n)
                ni += w
                du = vel[j] - ui
                div += du.dot(d) * (w / r2)
            if j < nw:                  # one square root for the wall sums and the nearest wall
                r = ti.sqrt(r2)
                if r2 < rl2:
                    wl = weight(r, P.re_l) * along_face(wall_normal[j])
                    sw += wl
                    ssw += wall_depth[j] * wl
                if wall_layer[j] == 0 and r < dw:
                    dw = r
                    jw = j
        pi = tait_pressure(ni, P.n0, mat_rho[mat[i]], P.c0, P.gamma)
        p[i] = pi
        q[i] = -P.bulk * mat_rho[mat[i]] * P.c0 * P.l0 * (DIM / P.n0) * div
        wnear[i] = jw
        # the no-slip mirror's slip response B_i v_i: B_i = sum over walls of beta_j w_ij T_j
        # (beta_j = 1 + s_j / d_i, T_j = along_face(n_j), the part of a velocity the mirror reverses)
        # and v_i the velocity at the wall face, extrapolated from the particle by its quadratic fit;
        # zero for every quadratic profile vanishing at the face (Couette, Poiseuille) and for motion
        # normal to the face, B_i u for a uniform slip u (viscosity.mirror_pair)
        s = ti.math.vec2(0.0, 0.0)
        if P.no_slip and sw[0, 0] + sw[1, 1] > 0.0:
            di = face_distance(g, P, i, pos, wnear, wall_normal, wall_depth)
            v = ui
            if jw >= 0:
                v += velocity_fit(g, P, i, nw, nbr, first, pos, vel, xi, ui).transpose() @ \
                    fit_basis(-di * wall_normal[jw], P.re_l)
            s = (sw + ssw / di) @ v
        slip[i] = s


@ti.func
def wall_pressure(g: GridInfo, P: StepParams, nw: ti.i32, nbr: Ref, first: Ref, pos: Ref, mat: Ref,
                  mat_rho: Ref, p: Ref, q: Ref):
    re2 = P.re_n * P.re_n
    for iw in range(nw):
        xw = pos[iw]
        sw = 0.0
        sp = 0.0
        for m in range(first[iw], first[iw + 1]):
            j = nbr[m]
            if j < nw:
                continue
            d = min_image(g, xw - pos[j])
            r2 = d.dot(d)
            if r2 < re2:
                w = weight(ti.sqrt(r2), P.re_n)
                sw += w
                sp += (p[j] + mat_rho[mat[j]] * P.gravity.dot(d)) * w
        pw = 0.0
        if sw > 0.0:
            pw = ti.max(sp / sw, 0.0)
        p[iw] = pw
        q[iw] = 0.0


@ti.func
def pressure_correction(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, nbr: Ref, first: Ref, pos: Ref,
                        vel: Ref, mat: Ref, mat_rho: Ref, p: Ref, q: Ref, dvel: Ref, mu: Ref, mat_kind: Ref,
                        mat_mu: Ref, mat_coh: Ref, mat_tan: Ref, mat_cap: Ref, mat_inertial: Ref, top: Ref,
                        wnear: Ref, wall_normal: Ref, wall_depth: Ref, stop: Ref, lap_old: Ref, lap_new: Ref,
                        slip: Ref, fused: ti.template(), uniform: ti.template()):
    re2 = P.re_n * P.re_n
    cd2 = P.coll_dist * P.coll_dist
    for i in range(nw, n):
        if mat[i] < 0:
            continue
        xi = pos[i]
        ui = vel[i]
        a = ti.math.vec2(0.0, 0.0)
        b = ti.math.vec2(0.0, 0.0)
        gq = ti.math.vec2(0.0, 0.0)
        coll = ti.math.vec2(0.0, 0.0)
        phat = p[i]
        qi = q[i]
        grad_u = ti.math.mat2(0.0)
        moment = ti.math.mat2(0.0)      # the corrective matrix's sum (mps.corrected)
        ni = 0.0
        pqi = p[i] + qi
        psum = pqi              # the yield pressure: the kernel average of p + q over the grains
        wsum = 1.0
        bingham = P.yield_stress and mat_kind[mat[i]] == BINGHAM
        pw = 0.0
        if bingham:
            pw = pore_pressure(P, top, xi)
        correct = bingham and P.sand_corrected and pw > 0.0    # submerged sand: mps.corrected below
        inv_di = 1.0 / face_distance(g, P, i, pos, wnear, wall_normal, wall_depth)
        mui = mu[i]
        li = lap_old[i]
        lap = ti.math.vec2(0.0, 0.0)       # the fused viscous sums (viscosity.viscous_finish)
        plain = ti.math.vec2(0.0, 0.0)
        hyper = ti.math.vec2(0.0, 0.0)
        bw = ti.math.mat2(0.0)     # sum over walls of beta_j w_ij along_face(n_j)
        bvec = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0])   # sum over walls of fit_basis(r_ij) w_ij
        mirror = ti.math.vec2(0.0, 0.0)
        si = slip[i]
        for m in range(first[i], first[i + 1]):
            j = nbr[m]
            d = min_image(g, pos[j] - xi)
            r2 = d.dot(d)
            if r2 < re2 and r2 > 0.0:
                w = weight(ti.sqrt(r2), P.re_n)
                e = gradient_term(d, r2, w)
                if ti.static(fused):                # re_l = re_n (Simulation.fused)
                    if j < nw:
                        bw += (1.0 + wall_depth[j] * inv_di) * w * along_face(wall_normal[j])
                        bvec += fit_basis(d, P.re_l) * w
                    else:
                        dv = vel[j] - ui
                        if ti.static(not uniform):      # one viscosity: mu_ij = mu, taken below
                            lap += harmonic_mean(mui, mu[j]) * dv * w
                        plain += dv * w
                        hyper += (lap_old[j] - li) * w
                        mirror += mirror_pair(si, slip[j], ui, vel[j]) * w
                if correct:
                    moment += moment_term(d, r2, w)
                    ni += w
                if bingham and (j < nw or mat_kind[mat[j]] == BINGHAM):
                    # the skeleton's own strain rate and pressure: the pore water flowing past the
                    # grains neither shears them nor carries their load
                    pj = 0.0
                    if j < nw:      # a wall mirrors the particle's own p + q, hydrostatically
                        pj = pqi + mat_rho[mat[i]] * P.gravity.dot(d)
                    else:
                        pj = p[j] + q[j]
                    psum += pj * w
                    wsum += w
                    du = vel[j] - ui
                    if j < nw and P.no_slip:
                        # the wall's mirrored velocity: reversed along the face, even normal to it
                        du = -(1.0 + wall_depth[j] * inv_di) * (along_face(wall_normal[j]) @ ui)
                    grad_u += du.outer_product(d) * (w / r2)
                a += p[j] * e
                b += e
                gq += (q[j] + qi) * e
                phat = ti.min(phat, p[j])
                if r2 < cd2:
                    r = ti.sqrt(r2)
                    vn = (vel[j] - ui).dot(d) / r
                    if vn < 0.0:
                        share = 1.0
                        if j >= nw:
                            share = mat_rho[mat[j]] / (mat_rho[mat[i]] + mat_rho[mat[j]])
                        coll += (1.0 + P.restitution) * share * vn * d / r
        gp = a - phat * b
        if correct and ni > FULL_SUPPORT * P.n0:
            # submerged sand: its slow slump deforms the lattice affinely and keeps it so; eq 5 then
            # over-weights the compressed direction, carries the weight at too low a pressure and
            # reads the sideways drive low (docs/rheology.md, "Under water")
            gp = corrected(moment, gp)
        grad = DIM / P.n0 * (gp + gq)
        dvel[i] = -P.dt * grad / mat_rho[mat[i]] + coll
        if ti.static(fused):
            if ti.static(uniform):
                lap = mui * plain
            dvel[i] += P.dt * viscous_finish(g, P, i, nw, nbr, first, pos, vel, mat, mat_kind, mat_rho, xi, ui,
                                             mui, bw, bvec, lap, plain, hyper, mirror, lap_new)
        m = mat[i]
        if bingham:
            # the yield stress on the kernel-averaged effective pressure: WC-MPS pressure scatters
            # from particle to particle, and a particle at p = 0 inside a sand body would flow as a
            # liquid while its neighbours carry the load. It takes p + q: a landing column's
            # compression pressure q pushes its grains aside, and without friction they would slide
            # along the floor on it (docs/rheology-investigations.md, "Why sand runs further")
            floor = overburden_floor(P, stop, xi, buoyant_density(P, mat_rho[mat[i]], pw))
            ps = ti.max(psum / wsum - pw, floor)
            mu[i] = apparent_viscosity(BINGHAM, mat_mu[m], mat_coh[m], mat_tan[m], mat_cap[m], ps,
                                       DIM / P.n0 * grad_u, mat_inertial[m])
