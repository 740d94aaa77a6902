"""Time integration of WC-MPS: the predictor-corrector of Shakibaeinia & Jin and the time-step limits.

Per step (simulation.py keeps the order):
  predictor   u* = u^n + dt (viscous + gravity),   r* = r^n + dt u*
  pressure    n*, p^{n+1} at r* (eq 3-4)
  corrector   u^{n+1} = u* + u',   r^{n+1} = r* + dt u'   with u' = -dt grad p / rho (eq 5-6)
(with an explicit viscous term and no yield stress the predictor takes gravity alone, and u' adds
dt times the viscous term at r*, u*: Simulation.fused, docs/method.md)
The corrector also keeps every particle at least `clearance` in front of the nearest wall face (it
can never cross one), wraps x-periodic domains, removes particles leaving the domain (material -1,
parked FAR above it, where no neighbour list still holding them can see them), and reduces the
largest speed and acceleration for the next time step and the divergence check, and the largest
displacements of the step, by which the simulation decides when to rebuild the neighbour lists.
"""
import math

import taichi as ti

from .grid import GridInfo, Ref, min_image
from .params import StepParams, serial_light
from .fields import FAR
from .viscosity import wall_face

STAT_SPEED, STAT_ACCEL, STAT_BAD, STAT_REMOVED, STAT_CLAMPED = 0, 1, 2, 3, 4
STAT_MOVED, STAT_CORRECTED, STAT_PREDICTED = 5, 6, 7    # largest |r^{n+1} - r^n|, |r^{n+1} - r*|, |r* - r^n|
REDUCE_BLOCKS = 256     # parallel blocks of the corrector, each reducing its own maxima


@ti.func
def block_range(b, nw, n):
    """The particles [lo, hi) of block b of REDUCE_BLOCKS."""
    size = (n - nw + REDUCE_BLOCKS - 1) // REDUCE_BLOCKS
    return nw + b * size, ti.min(nw + (b + 1) * size, n)


@ti.func
def predict(nw: ti.i32, n: ti.i32, dt: float, pos: Ref, vel: Ref, acc: Ref, mat: Ref, stats: Ref, solved: Ref,
            implicit: ti.template(), gravity, fused: ti.template()):
    """u* = u + dt a (explicit; with ``fused`` a = gravity, the array acc not read), or u* = ``solved``
    (the implicit viscous solve, which then sets acc = (u* - u^n)/dt for the acceleration limit);
    r* = r + dt u*; stats[STAT_PREDICTED] = the largest dt |u*| (for the neighbour lists)."""
    stats[STAT_PREDICTED] = 0.0
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(REDUCE_BLOCKS):
        lo, hi = block_range(b, nw, n)
        big = 0.0
        for i in range(lo, hi):
            if mat[i] >= 0:
                u = vel[i]
                if ti.static(implicit):
                    u = solved[i]
                    acc[i] = (u - vel[i]) / dt
                elif ti.static(fused):
                    u += dt * gravity
                else:
                    u += dt * acc[i]
                vel[i] = u
                pos[i] += dt * u
                big = ti.max(big, u.norm())
        ti.atomic_max(stats[STAT_PREDICTED], dt * big)


@ti.func
def correct(g: GridInfo, P: StepParams, nw: ti.i32, n: ti.i32, pos: Ref, vel: Ref, acc: Ref, dvel: Ref,
            mat: Ref, wnear: Ref, wall_normal: Ref, wall_depth: Ref, stats: Ref, fused: ti.template()):
    stats[STAT_SPEED] = 0.0
    stats[STAT_ACCEL] = 0.0
    stats[STAT_BAD] = 0.0
    stats[STAT_CLAMPED] = 0.0
    stats[STAT_MOVED] = 0.0
    stats[STAT_CORRECTED] = 0.0
    # blocks of particles keep their own maxima and counts, so the reductions cost one atomic per
    # block instead of one per particle
    ti.loop_config(serialize=ti.static(serial_light()))
    for b in range(REDUCE_BLOCKS):
        lo, hi = block_range(b, nw, n)
        smax = 0.0
        amax = 0.0
        bad = 0.0
        clamped = 0.0
        removed = 0.0
        moved = 0.0
        corrected = 0.0
        for i in range(lo, hi):
            if mat[i] < 0:
                continue
            du = dvel[i]
            u = vel[i] + du
            x = pos[i] + P.dt * du
            x_start = pos[i] - P.dt * vel[i]         # r^n, before the predictor's r* = r^n + dt u*
            jw = wnear[i]
            if jw >= 0:
                nrm = wall_normal[jw]
                dist, opposite = wall_face(g, P, x, jw, pos, wall_normal, wall_depth)
                if opposite and dist < P.clearance:
                    x += (P.clearance - dist) * nrm
                    vn = u.dot(nrm)
                    if vn < 0.0:
                        u -= vn * nrm
                    clamped += 1.0
            if g.periodic:
                x0 = P.dmin.x
                x.x = x0 + (x.x - x0) - g.period * ti.floor((x.x - x0) / g.period)
            speed = u.norm()
            a0 = P.gravity
            if ti.static(not fused):
                a0 = acc[i]
            a = (a0 + du / P.dt).norm()
            if not (speed < 1e30 and a < 1e30):      # NaN or inf
                bad += 1.0
            if x.x < P.dmin.x or x.y < P.dmin.y or x.x > P.dmax.x or x.y > P.dmax.y:
                mat[i] = -1
                removed += 1.0
                x.y = FAR        # parked beyond every support: lists still holding it never see it
            else:
                smax = ti.max(smax, speed)
                amax = ti.max(amax, a)
                moved = ti.max(moved, min_image(g, x - x_start).norm())
                corrected = ti.max(corrected, min_image(g, x - pos[i]).norm())
            vel[i] = u
            pos[i] = x
        ti.atomic_max(stats[STAT_MOVED], moved)
        ti.atomic_max(stats[STAT_CORRECTED], corrected)
        ti.atomic_max(stats[STAT_SPEED], smax)
        ti.atomic_max(stats[STAT_ACCEL], amax)
        ti.atomic_add(stats[STAT_BAD], bad)
        ti.atomic_add(stats[STAT_CLAMPED], clamped)
        ti.atomic_add(stats[STAT_REMOVED], removed)


def time_step_limits(l0, c0, umax, amax, rho_min, mu_max, cfg):
    """The candidate time steps [s] by name; the run takes the smallest (docs/method.md)."""
    lim = {"acoustic": cfg["courant"] * l0 / c0}
    if umax > 0:
        lim["velocity"] = cfg["velocity_courant"] * l0 / umax
    if mu_max > 0:
        lim["viscous"] = cfg["viscous_number"] * rho_min * l0 * l0 / mu_max
    if amax > 0:
        lim["acceleration"] = cfg["acceleration_number"] * math.sqrt(l0 / amax)
    if cfg.get("max_time_step"):
        lim["maximum"] = cfg["max_time_step"]
    return lim
