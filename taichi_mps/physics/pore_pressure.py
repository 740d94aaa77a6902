"""Pore-water pressure, so that the yield stress of submerged sand sees the intergranular pressure.

The grains of saturated sand are held together by the effective stress, the total stress less the
pressure of the water in the pores (Terzaghi). A sand particle of WC-MPS carries the total pressure of
the mixture, so the Mohr-Coulomb yield stress (rheology.py) is taken on

    p_s = p - p_w,      p_w = rho_w |g| max(0, h(x) - y),

the hydrostatic pressure of the pore fluid below its free surface h(x). The free surface is found per
vertical column of width l0: h is the top of the highest pore-fluid particle in the column (its centre
plus half a spacing); columns holding no pore fluid (under an emerged sand body, or where sand fills
the whole column) take the level of the nearest column that holds some, i.e. the water table runs on
horizontally under them. With no pore fluid anywhere, p_w = 0 and the sand is dry. The hydrostatic
form neglects the seepage pressure of a flowing pore fluid; docs/rheology.md discusses when that
matters. Gravity is taken along -y.

`sand_surface` and `overburden_floor` give the yield pressure a floor near the sand's own free
surface (see overburden_floor). The surface is that of the sand body that carries a load and of the
sand resting on it, per column: load-bearing sand (a Bingham particle whose effective pressure exceeds
half a spacing of its buoyant overburden) sets it at its centre plus 1.5 spacings, and a Bingham
particle resting on that surface (its centre less than CONTACT spacings above the centre of the top
row beneath it, in its own column or the next: a gap under it of less than half a spacing) raises it
to its own top, followed up CLIMB_PASSES contacts.
The pressure of a single WC-MPS particle near a free surface scatters by about its overburden (in a
poured heap at rest, 45 % of the sand fails the load-bearing test, most of it in the top rows), yet
every such particle lies on the loaded body, so it belongs to it. Sand falling through the air
carries no pressure and touches no loaded sand, so it sets no surface and gets no floor. Sand sinking
through water does carry a pressure, the stagnation pressure of the water it pushes aside, and a plume
faster than about sqrt(|g| l0) passes the load test on it alone; so submerged sand is neither a seed
nor resting while that pressure reaches the test's threshold (_pushing_water).
"""
import taichi as ti

from .grid import Arr, VecArr
from .params import StepParams, serial_light, step_params

NO_LEVEL = -1.0e30


@ti.func
def column(P: StepParams, x):
    """The index of the vertical column (one spacing wide, from col_x0) holding point x, clamped."""
    return ti.math.clamp(ti.cast(ti.floor((x.x - P.col_x0) / P.l0), ti.i32), 0, P.ncol - 1)


@ti.func
def buoyant_density(P: StepParams, rho, pw):
    """The density less the pore fluid's where the point is submerged (p_w > 0)."""
    return rho - ti.select(pw > 0.0, P.pore_rho, 0.0)


@ti.kernel
def water_table(pa: Arr, dt: float, nw: ti.i32, n: ti.i32, pos: VecArr, mat: Arr, top: Arr):
    """h per column into ``top``: highest pore-fluid particle top, gaps filled from the nearest."""
    P = step_params(pa, dt)
    ti.loop_config(serialize=ti.static(serial_light()))
    for c in range(P.ncol):
        top[c] = NO_LEVEL
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] == P.pore_mat:
            c = column(P, pos[i])
            ti.atomic_max(top[c], pos[i].y + 0.5 * P.l0)
    # fill the gaps from the nearest column with a level, splitting each gap at its middle (one
    # serial task: a few hundred columns)
    ti.loop_config(serialize=ti.static(serial_light()))
    for _ in range(1):
        found = -1
        for c in range(P.ncol):
            if top[c] > 0.5 * NO_LEVEL:
                if found < 0:
                    for k in range(c):
                        top[k] = top[c]
                else:
                    mid = (found + c + 1) // 2
                    for k in range(found + 1, c):
                        top[k] = ti.select(k < mid, top[found], top[c])
                found = c
        if found >= 0:
            for k in range(found + 1, P.ncol):
                top[k] = top[found]


@ti.func
def pore_pressure(P: StepParams, top: ti.template(), x):
    """p_w at x, hydrostatic below the column's pore-fluid level (0 when the scene has none)."""
    pw = 0.0
    if P.pore_mat >= 0:
        c = column(P, x)
        h = top[c]
        if h > 0.5 * NO_LEVEL:
            pw = P.pore_rho * ti.max(-P.gravity.y, 0.0) * ti.max(h - x.y, 0.0)
    return pw


@ti.kernel
def sample(pa: Arr, dt: float, top: Arr, pts: VecArr, out: Arr):
    """p_w at given points (tests and output; not in the step loop)."""
    P = step_params(pa, dt)
    ti.loop_config(serialize=ti.static(serial_light()))
    for k in range(pts.shape[0]):
        out[k] = pore_pressure(P, top, pts[k])


CONTACT = 1.5          # of l0: a particle whose centre is nearer the top particle beneath rests on it
CLIMB_PASSES = 8       # contacts followed up from the load-bearing sand, one per pass


@ti.func
def _half_row(P: StepParams, rho, pw):
    """The load test's threshold: half a spacing of buoyant overburden, rho' |g| l0 / 2."""
    return 0.5 * buoyant_density(P, rho, pw) * ti.max(-P.gravity.y, 0.0) * P.l0


@ti.func
def _pushing_water(P: StepParams, rho, pw, u):
    """Whether submerged sand at velocity u carries a stagnation pressure rho_w u^2 / 2 of at least the
    load test's threshold: then its pressure says nothing of a load it bears, nor its place of a
    contact it rests in (it is sinking or being swept along)."""
    return pw > 0.0 and 0.5 * P.pore_rho * u.norm_sqr() >= _half_row(P, rho, pw)


@ti.func
def _load_bearing_top(P: StepParams, nw, n, pos: ti.template(), vel: ti.template(), mat: ti.template(),
                      mat_kind: ti.template(), mat_rho: ti.template(), p: ti.template(), water: ti.template(),
                      top: ti.template()):
    """Per column, the highest Bingham particle whose effective pressure p - p_w exceeds half a spacing
    of its buoyant overburden, plus 1.5 spacings (the top row above it has the truncated pressure of a
    free surface). Under water, sand moving at u pushes the water aside and carries its stagnation
    pressure rho_w u^2 / 2 whatever load it bears, so a submerged particle counts only while that
    pressure stays below the test's threshold (_pushing_water): rho_w u^2 < rho' |g| l0, u below
    0.22 m/s for sand of 2000 kg/m^3 at 5 mm. A plume sinking through water at 0.3-1.5 m/s passes the
    pressure test on its stagnation pressure alone (in the bundled discharge, 46 of its 66
    submerged particles before it reached the floor) and would set a surface down its length."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for c in range(P.ncol):
        top[c] = NO_LEVEL
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] >= 0 and mat_kind[mat[i]] == 1:
            x = pos[i]
            pw = pore_pressure(P, water, x)
            rho = mat_rho[mat[i]]
            if p[i] - pw > _half_row(P, rho, pw) and not _pushing_water(P, rho, pw, vel[i]):
                c = column(P, x)
                ti.atomic_max(top[c], x.y + 1.5 * P.l0)


@ti.func
def _climb(P: StepParams, nw, n, pos: ti.template(), vel: ti.template(), mat: ti.template(),
           mat_kind: ti.template(), mat_rho: ti.template(), water: ti.template(), below: ti.template(),
           top: ti.template()):
    """One contact up: a Bingham particle whose centre lies less than CONTACT spacings above the centre
    of the top row of the sand found so far (the surface in ``below`` less half a spacing), in its own
    column or a neighbouring one, rests on that sand and raises its column's surface (``top``, a copy
    of ``below`` to begin with) to its own top, unless it is pushing through water (_pushing_water:
    sinking onto the surface or swept over it, not resting on it). Reading one array and writing the
    other keeps the result independent of the order of the threads."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for c in range(P.ncol):
        below[c] = top[c]
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] >= 0 and mat_kind[mat[i]] == 1:
            x = pos[i]
            c = column(P, x)
            support = below[c]
            if c > 0:
                support = ti.max(support, below[c - 1])
            if c < P.ncol - 1:
                support = ti.max(support, below[c + 1])
            if support > 0.5 * NO_LEVEL and x.y - (support - 0.5 * P.l0) < CONTACT * P.l0:
                # the pore pressure is looked up only for a particle in contact
                if not _pushing_water(P, mat_rho[mat[i]], pore_pressure(P, water, x), vel[i]):
                    ti.atomic_max(top[c], x.y + 0.5 * P.l0)


@ti.kernel
def _sand_surface(pa: Arr, dt: float, nw: ti.i32, n: ti.i32, pos: VecArr, vel: VecArr, mat: Arr, mat_kind: Arr,
                  mat_rho: Arr, p: Arr, water: Arr, top: Arr, below: Arr):
    P = step_params(pa, dt)
    _load_bearing_top(P, nw, n, pos, vel, mat, mat_kind, mat_rho, p, water, top)
    for _ in ti.static(range(CLIMB_PASSES)):
        _climb(P, nw, n, pos, vel, mat, mat_kind, mat_rho, water, below, top)


_scratch = {}


def sand_surface(pa, dt, nw, n, pos, vel, mat, mat_kind, mat_rho, p, water, top):
    """The top of the load-bearing sand per column, and of the sand resting on it, into ``top``.

    Seeds: the load-bearing sand (_load_bearing_top). Then CLIMB_PASSES times, a Bingham particle
    resting on that surface (_climb) raises its column's surface to its own top. Sand in free fall
    through the air carries no load and rests on no loaded sand, and submerged sand pushing through
    the water (_pushing_water) counts as neither, so a falling jet or a sinking plume sets no surface
    and gets no floor. One launch; ``below`` is a scratch copy of ``top``."""
    key = (tuple(top.shape), top.dtype)
    below = _scratch.get(key)
    if below is None:
        below = _scratch[key] = ti.ndarray(top.dtype, top.shape)
    _sand_surface(pa, dt, nw, n, pos, vel, mat, mat_kind, mat_rho, p, water, top, below)


SLOPE_COLUMNS = 2      # the surface's slope is read over this many columns on either side


@ti.func
def surface_slope(P: StepParams, stop: ti.template(), c):
    """dh/dx of the column sand surface at column c: the chord over SLOPE_COLUMNS columns on either
    side, one-sided where the columns beyond have no surface (past a toe), 0 where neither has."""
    lo = c
    hi = c
    for k in range(1, SLOPE_COLUMNS + 1):
        if c - k >= 0 and stop[c - k] > 0.5 * NO_LEVEL and lo == c - k + 1:
            lo = c - k
        if c + k < P.ncol and stop[c + k] > 0.5 * NO_LEVEL and hi == c + k - 1:
            hi = c + k
    s = 0.0
    if hi > lo and stop[c] > 0.5 * NO_LEVEL:
        s = (stop[hi] - stop[lo]) / ((hi - lo) * P.l0)
    return s


@ti.func
def overburden_floor(P: StepParams, stop: ti.template(), x, rho):
    """The least yield pressure near the sand's surface: the pressure rho' |g| cos(theta) n of a layer
    parallel to a surface of slope theta at the depth n = d cos(theta) normal to it (d the depth below
    the column's sand surface), n capped at re_n; rho' the density less the pore fluid's where
    submerged. The first particle rows have the low pressure of a free surface in WC-MPS (their number
    density is truncated over re_n normal to the surface), so without it they have almost no strength
    and slide off a heap at any slope; deeper down the particle's own (averaged) pressure rules. On a
    flat surface it is rho' |g| min(d, re_n); the vertical overburden would make a slope's surface
    rows 1 / cos^2(theta) too strong."""
    c = column(P, x)
    d = ti.max(stop[c] - x.y, 0.0)
    s = surface_slope(P, stop, c)
    cos_t = 1.0 / ti.sqrt(1.0 + s * s)
    return rho * ti.max(-P.gravity.y, 0.0) * cos_t * ti.min(d * cos_t, P.re_n)


@ti.kernel
def floor_sample(pa: Arr, dt: float, stop: Arr, pts: VecArr, rho: float, out: Arr):
    """overburden_floor at given points for a material of density ``rho`` (tests; not in the step loop)."""
    P = step_params(pa, dt)
    ti.loop_config(serialize=ti.static(serial_light()))
    for k in range(pts.shape[0]):
        out[k] = overburden_floor(P, stop, pts[k], rho)
