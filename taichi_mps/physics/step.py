"""The kernels of one WC-MPS step, each fusing the passes that follow one another (integrate.py gives the
scheme). A kernel launch costs the host far more than a pass over a few thousand particles (the
arguments are checked and passed one by one), so the step makes four launches, not ten: the passes
of one kernel run one after another, each over all particles, exactly as separate kernels would.

1. `predictor`: the viscous and gravity acceleration (viscosity.py), then u* = u + dt a, r* = r + dt u*
   unless the viscous term is implicit (implicit_viscosity.py then does the predictor). With ``fused``
   (Simulation.fused: explicit viscosity, no yield stress) gravity alone: the viscous term comes in 3.
2. `number_density_and_pressure`: n*, p and q of the moving particles, then the walls' pressure
   (pressure.py).
3. `corrector`: the pressure-gradient correction (with ``fused``, plus dt times the viscous term at r*
   and u*; ``uniform``: every material has the same viscosity), the yield viscosity of the next step
   (pressure.py), then u^{n+1} = u* + u', r^{n+1} = r* + dt u', the wall guard and the step's
   reductions (integrate.py).
"""
import taichi as ti

from . import integrate, pressure, viscosity
from .grid import Arr, Vec3Arr, VecArr, grid_info
from .params import step_params


@ti.kernel
def predictor(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr,
              vel: VecArr, mat: Arr, mat_kind: Arr, mat_rho: Arr, mu: Arr, wnear: Arr, wall_normal: VecArr,
              wall_depth: Arr, lap_old: VecArr, lap_new: VecArr, slip: VecArr, acc: VecArr, stats: Arr,
              fused: ti.template()):
    g = grid_info(ga)
    P = step_params(pa, dt)
    if ti.static(not fused):             # fused: gravity alone, the viscous term comes in pass 3
        viscosity.viscous_acceleration(g, P, nw, n, nbr, first, pos, vel, mat, mat_kind, mat_rho, mu, wnear,
                                       wall_normal, wall_depth, lap_old, lap_new, slip, acc)
    integrate.predict(nw, ti.select(P.implicit, nw, n), P.dt, pos, vel, acc, mat, stats, acc, False,
                      P.gravity, fused)


@ti.kernel
def number_density_and_pressure(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr,
                                first: Arr, pos: VecArr, vel: VecArr, mat: Arr, mat_rho: Arr,
                                wall_layer: Arr, p: Arr, q: Arr, wnear: Arr, wall_normal: VecArr,
                                wall_depth: Arr, slip: VecArr):
    g = grid_info(ga)
    P = step_params(pa, dt)
    pressure.density_pressure(g, P, nw, n, nbr, first, pos, vel, mat, mat_rho, wall_layer, p, q, wnear,
                              wall_normal, wall_depth, slip)
    pressure.wall_pressure(g, P, nw, nbr, first, pos, mat, mat_rho, p, q)


@ti.kernel
def corrector(ga: Arr, pa: Arr, dt: float, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr,
              vel: VecArr, acc: VecArr, mat: Arr, mat_rho: Arr, p: Arr, q: Arr, dvel: VecArr, mu: Arr,
              mat_kind: Arr, mat_mu: Arr, mat_coh: Arr, mat_tan: Arr, mat_cap: Arr, mat_inertial: Vec3Arr,
              water_top: Arr, wnear: Arr, wall_normal: VecArr, wall_depth: Arr, sand_top: Arr, stats: Arr,
              lap_old: VecArr, lap_new: VecArr, slip: VecArr, fused: ti.template(), uniform: ti.template()):
    g = grid_info(ga)
    P = step_params(pa, dt)
    pressure.pressure_correction(g, P, nw, n, nbr, first, pos, vel, mat, mat_rho, p, q, dvel, mu, mat_kind,
                                 mat_mu, mat_coh, mat_tan, mat_cap, mat_inertial, water_top, wnear, wall_normal,
                                 wall_depth, sand_top, lap_old, lap_new, slip, fused, uniform)
    integrate.correct(g, P, nw, n, pos, vel, acc, dvel, mat, wnear, wall_normal, wall_depth, stats, fused)
