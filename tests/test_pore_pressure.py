"""The pore-water pressure behind the effective-stress yield of submerged sand (pore_pressure.py):
hydrostatic below the water table, zero above it and in dry sand, and the water table carried on
under sand that rises out of the water; and the sand surface of the overburden floor."""
import numpy as np
import pytest
import taichi as ti

from conftest import BASE, box, tank

SAND = """
[materials.sand]
density = 2000.0
rheology = "bingham"
viscosity = 0.1
friction_angle = 30.0
max_viscosity = 1000.0
"""


REST = ["solver.start=rest"]


def _pore(sim, pts):
    from taichi_mps.physics import pore_pressure
    p = ti.Vector.ndarray(2, sim.state.real, len(pts))
    p.from_numpy(np.asarray(pts, sim.state.np_real))
    out = ti.ndarray(sim.state.real, len(pts))
    pore_pressure.sample(sim.step_array, 0.0, sim.water_top, p, out)
    return out.to_numpy()


def _tank(sand_top, water=True):
    """A 0.3 m tank, a sand column 0.1 m wide up to ``sand_top`` and (first region wins) water to 0.1 m."""
    body = tank((0.0, 0.0), (0.3, 0.3)) + box((0.1, 0.0), (0.2, sand_top), "sand")
    return body + box((0.0, 0.0), (0.3, 0.1)) if water else body


def test_hydrostatic_below_the_water_table(ti_session, simulation):
    """Sand under 0.06 m of water: p_w = rho_w g (h - y) at any depth, 0 above the surface h = 0.1 m."""
    sim = simulation(BASE + SAND + _tank(0.04), REST)
    assert sim.pore_mat == sim.particles.material_names.index("water")
    pts = [[0.15, 0.01], [0.15, 0.035], [0.05, 0.05], [0.15, 0.12]]
    expected = 1000.0 * 9.81 * np.maximum(0.1 - np.array(pts)[:, 1], 0.0)
    np.testing.assert_allclose(_pore(sim, pts), expected, rtol=1e-4, atol=1e-3)


def test_water_table_runs_on_under_emerged_sand(ti_session, simulation):
    """Sand rising above the water (no water particle in its columns) still has the pore pressure of
    the surrounding water level below it."""
    sim = simulation(BASE + SAND + _tank(0.16), REST)
    pts = [[0.15, 0.02], [0.12, 0.08], [0.15, 0.14]]
    expected = 1000.0 * 9.81 * np.maximum(0.1 - np.array(pts)[:, 1], 0.0)
    np.testing.assert_allclose(_pore(sim, pts), expected, rtol=1e-4, atol=1e-3)


def test_dry_sand_has_no_pore_pressure(ti_session, load, simulation):
    """With pore_fluid = "none" the yield sees the total pressure; with no water particles (yet: an
    emitter may bring some) the pore pressure is zero."""
    wet = BASE + SAND.replace("max_viscosity", 'pore_fluid = "none"\nmax_viscosity') + _tank(0.04)
    assert load(wet).materials["sand"]["pore_fluid"] == "none"
    sim = simulation(BASE + SAND + _tank(0.04, water=False), REST)
    assert np.all(_pore(sim, [[0.15, 0.01], [0.15, 0.03]]) == 0.0)


def _surface(sim, particles, velocity=None):
    """pore_pressure.sand_surface over ``particles``, (x, y, p) rows of sand (no walls), at rest or
    with one ``velocity`` (u, v) for all: the column levels (NO_LEVEL where there is none)."""
    from taichi_mps.physics import pore_pressure
    real, k = sim.state.np_real, len(particles)
    rows = np.asarray(particles, float)
    pos = ti.Vector.ndarray(2, sim.state.real, k)
    pos.from_numpy(rows[:, :2].astype(real))
    mat = ti.ndarray(ti.i32, k)
    mat.from_numpy(np.full(k, sim.particles.material_names.index("sand"), np.int32))
    rho, p = ti.ndarray(sim.state.real, k), ti.ndarray(sim.state.real, k)
    rho.from_numpy(np.full(k, 2000.0, real))
    p.from_numpy(rows[:, 2].astype(real))
    vel = ti.Vector.ndarray(2, sim.state.real, k)
    vel.from_numpy(np.tile(np.asarray(velocity or (0.0, 0.0), real), (k, 1)))
    top = ti.ndarray(sim.state.real, sim.ncol)
    pore_pressure.sand_surface(sim.step_array, 0.0, 0, k, pos, vel, mat, sim.state.mat_kind, rho, p,
                               sim.water_top, top)
    return top.to_numpy()


def test_sand_surface_follows_sand_resting_on_load_bearing_sand(ti_session, simulation):
    """The sand surface under the overburden floor (pore_pressure.sand_surface): a stack whose lower
    three particles carry load and whose upper two, at p = 0 like the top rows of a heap, rest on them
    reaches the top of the upper two, and so does a particle resting against its side in the next
    column; a particle falling with a gap of four spacings under it, and a string of touching particles
    that carries no load anywhere (the start of a jet), set no surface."""
    from taichi_mps.physics.pore_pressure import NO_LEVEL
    sim = simulation(BASE + SAND + _tank(0.04, water=False), REST)
    load = 10 * 2000.0 * 9.81 * 0.01
    col = lambda x: int(np.floor((x - sim.col_x0) / 0.01))
    stack = [(0.155, 0.005, load), (0.155, 0.015, load), (0.155, 0.025, load), (0.155, 0.035, 0.0),
             (0.155, 0.045, 0.0), (0.155, 0.095, 0.0), (0.165, 0.035, 0.0)]
    jet = [(0.255, 0.1 + 0.01 * k, 0.0) for k in range(6)]
    top = _surface(sim, stack + jet)
    assert top[col(0.155)] == pytest.approx(0.05, abs=1e-6)
    assert top[col(0.165)] == pytest.approx(0.04, abs=1e-6)
    assert top[col(0.255)] < 0.5 * NO_LEVEL
    assert top[col(0.145)] < 0.5 * NO_LEVEL


def test_sand_sinking_through_water_sets_no_surface(ti_session, simulation):
    """Under water a stack whose lower particles pass the load test sets the surface while it rests or
    creeps, and none while it sinks fast enough that the stagnation pressure of the water it pushes
    aside, rho_w u^2 / 2, reaches the test's threshold rho' |g| l0 / 2 (here u = 0.31 m/s for sand of
    2000 kg/m^3 at l0 = 1 cm): its pressure is then no evidence of a load. In the air the same speed
    changes nothing (no water to push)."""
    from taichi_mps.physics.pore_pressure import NO_LEVEL
    g, l0 = 9.81, 0.01
    u_limit = np.sqrt((2000.0 - 1000.0) * g * l0 / 1000.0)
    x = 0.255                                       # beside the tank's sand column, under 10 cm of water
    pw = lambda y: 1000.0 * g * (0.1 - y)
    stack = [(x, 0.015 + l0 * k, pw(0.015 + l0 * k) + 2 * 1000.0 * g * l0) for k in range(3)]
    wet = simulation(BASE + SAND + _tank(0.04), REST)
    c = int(np.floor((x - wet.col_x0) / l0))
    assert _surface(wet, stack)[c] == pytest.approx(0.035 + 1.5 * l0, abs=1e-6)
    assert _surface(wet, stack, (0.0, -0.9 * u_limit))[c] == pytest.approx(0.035 + 1.5 * l0, abs=1e-6)
    assert _surface(wet, stack, (0.0, -1.1 * u_limit))[c] < 0.5 * NO_LEVEL
    dry = simulation(BASE + SAND + _tank(0.04, water=False), REST)
    assert _surface(dry, stack, (0.0, -1.1 * u_limit))[c] == pytest.approx(0.035 + 1.5 * l0, abs=1e-6)


def test_water_flowing_past_resting_sand_does_not_shear_it(ti_session, simulation):
    """The strain rate and the averaged pressure of the yield test are the grains' own (sand and walls):
    water sliding over a sand bed at rest, 0.2 m/s one spacing above it, leaves every sand particle at
    rest at its viscosity cap. Taken over all neighbours (as before), the water's velocity softened
    the two top rows to 16-510 Pa s against the cap's 1000, and a bed's surface flowed under any
    current."""
    sim = simulation(BASE + SAND + _tank(0.04))
    names = sim.particles.material_names
    nw, n = sim.state.n_wall, sim.state.n
    pos = sim.state.pos.to_numpy()
    mat = sim.state.mat.to_numpy()
    vel = np.zeros_like(pos)
    slot = np.arange(len(mat))
    water = (slot >= nw) & (slot < n) & (mat == names.index("water"))
    above = water & (pos[:, 1] > 0.04) & (pos[:, 0] > 0.1) & (pos[:, 0] < 0.2)
    vel[above, 0] = 0.2 * np.minimum((pos[above, 1] - 0.04) / 0.01, 3.0)
    sim.state.vel.from_numpy(vel.astype(sim.state.np_real))
    sim.step(dt_cap=1e-5)
    mu = sim.state.mu.to_numpy()
    pos, mat = sim.state.pos.to_numpy(), sim.state.mat.to_numpy()       # the step sorts the particles
    sand = (np.arange(len(mat)) >= nw) & (np.arange(len(mat)) < n) & (mat == names.index("sand"))
    top = sand & (pos[:, 1] > 0.02)
    assert top.sum() >= 20
    np.testing.assert_allclose(mu[top], 1000.0, rtol=1e-3)


@pytest.mark.parametrize("angle", [0.0, 25.0, 40.0])
def test_overburden_floor_is_the_pressure_normal_to_a_slope(ti_session, simulation, angle):
    """The floor near the sand's surface (pore_pressure.overburden_floor) on a column surface of slope
    theta is the pressure of a layer parallel to it, rho |g| cos(theta) n at the depth n = d cos(theta)
    normal to it (d the vertical depth), n capped at the support re_n; one-sided at the toe, where the
    columns beyond have no surface. The vertical overburden rho |g| d would make the surface rows of a
    35 deg slope 1.5 times too strong."""
    from taichi_mps.physics import pore_pressure
    from taichi_mps.physics.pore_pressure import NO_LEVEL
    sim = simulation(BASE + SAND + _tank(0.04, water=False), REST)
    l0, x0, tan_t = 0.01, sim.col_x0, np.tan(np.radians(angle))
    centres = x0 + (np.arange(sim.ncol) + 0.5) * l0
    level = 0.1 + tan_t * (centres - centres[0])
    level[centres > 0.25] = NO_LEVEL                  # past the toe of the surface
    top = ti.ndarray(sim.state.real, sim.ncol)
    top.from_numpy(level.astype(sim.state.np_real))
    k = np.append(np.searchsorted(centres, [0.1, 0.15]), np.flatnonzero(centres <= 0.25)[-1])   # the toe
    depths = np.array([0.5 * l0, 0.02, 0.01])          # the first (0.1 m) also below the cap (re_n = 3.1 cm)
    pts = np.stack([centres[k], level[k] - depths], axis=1)
    pts = np.vstack([pts, [centres[k[0]], level[k[0]] - 0.08]])
    depths = np.append(depths, 0.08)
    p = ti.Vector.ndarray(2, sim.state.real, len(pts))
    p.from_numpy(pts.astype(sim.state.np_real))
    out = ti.ndarray(sim.state.real, len(pts))
    pore_pressure.floor_sample(sim.step_array, 0.0, top, p, 2000.0, out)
    cos_t = np.cos(np.radians(angle))
    expected = 2000.0 * 9.81 * cos_t * np.minimum(depths * cos_t, 3.1 * l0)
    np.testing.assert_allclose(out.to_numpy(), expected, rtol=2e-3)


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_yield_pressure_takes_the_bulk_viscous_pressure_of_a_compression(ti_session, simulation, sign):
    """The yield stress rests on the kernel average of p + q (pressure.pressure_correction): the
    bulk-viscous pressure q = -alpha rho c0 l0 div(u) pushes compressed grains apart, and it presses
    them together as much. A weightless dry sand block squeezed sideways, u = -eps (x - x_c), has
    gamma_dot = eps and, inside, p + q of some 300 Pa: its apparent viscosity is mu_B + tan(phi)
    (p + q) / eps within 5 % (87 Pa s here; 4-6 Pa s with the yield on p alone); pulled apart
    (q < 0) it has no confinement and flows at mu_B."""
    eps = 2.0
    sim = simulation(BASE + SAND + tank((0.0, 0.0), (0.3, 0.3)) + box((0.1, 0.0), (0.2, 0.1), "sand"),
                     ["scene.gravity=[0.0, 0.0]", "solver.sound_speed=20.0"])
    s = sim.state
    nw, n = s.n_wall, s.n
    pos = s.pos.to_numpy()
    vel = np.zeros_like(pos)
    vel[nw:n, 0] = sign * eps * (pos[nw:n, 0] - 0.15)
    s.vel.from_numpy(vel.astype(s.np_real))
    sim.step(dt_cap=1e-5)
    pos, mu, p, q = (a.to_numpy() for a in (s.pos, s.mu, s.p, s.q))    # the step sorts the particles
    slot = np.arange(len(mu))
    inner = (slot >= nw) & (slot < n) & (np.abs(pos[:, 0] - 0.15) < 0.02) & (np.abs(pos[:, 1] - 0.05) < 0.02)
    assert inner.sum() >= 12
    confining = np.maximum(p[inner] + q[inner], 0.0)
    if sign < 0:
        assert confining.min() > 200.0
    else:
        assert confining.max() == 0.0
    np.testing.assert_allclose(mu[inner], 0.1 + np.tan(np.radians(30.0)) * confining / eps, rtol=0.05)


def _sheared_block(simulation, overrides=()):
    """A weightless dry sand block on the floor of a tank, sheared along the floor and squeezed
    sideways, u = (gamma y - eps (x - x_c), 0) with gamma = eps = 2 /s, after one step: (positions,
    apparent viscosities, p + q) of its particles, ordered by position."""
    sim = simulation(BASE + SAND + tank((0.0, 0.0), (0.3, 0.3)) + box((0.1, 0.0), (0.2, 0.1), "sand"),
                     ["scene.gravity=[0.0, 0.0]", "solver.sound_speed=20.0", *overrides])
    s = sim.state
    nw, n = s.n_wall, s.n
    pos = s.pos.to_numpy()
    vel = np.zeros_like(pos)
    vel[nw:n, 0] = 2.0 * pos[nw:n, 1] - 2.0 * (pos[nw:n, 0] - 0.15)
    s.vel.from_numpy(vel.astype(s.np_real))
    sim.step(dt_cap=1e-5)
    pos, mu, p, q = (a.to_numpy()[nw:n] for a in (s.pos, s.mu, s.p, s.q))    # the step sorts them
    order = np.lexsort((pos[:, 0], pos[:, 1]))
    return pos[order], mu[order], (p + q)[order]


def test_yield_pressure_mirrors_the_particles_own_pressure_into_the_walls(ti_session, simulation):
    """In the yield average a wall particle stands for the particle's own p + q, continued
    hydrostatically (pressure.pressure_correction), not for the walls' extrapolated pressure: that is
    the momentum equation's boundary value, built from every fluid in the wall's support, floored at
    0 and without a bulk-viscous part, so that beside a free surface or in a compression it reads low
    and the wall row loses its strength. The yield pressure is read back from two runs of a sheared,
    squeezed block (_sheared_block): with cohesion alone (tau_y = c, 100 Pa) the apparent viscosity
    gives each particle's shear rate, gamma_dot = c / (mu - mu_B), and with friction alone the yield
    pressure p_s = (mu - mu_B) gamma_dot / tan(phi). In the bottom row, which sees the floor in its
    support, and in the rows above, p_s is the particle's own p + q within 10 % (1.05 and 0.96-1.0);
    with the walls' extrapolated pressure in the average the bottom row read 0.83."""
    pos, mu_c, _ = _sheared_block(simulation, ["materials.sand.friction_angle=0", "materials.sand.cohesion=100"])
    pos_f, mu, confining = _sheared_block(simulation)
    np.testing.assert_allclose(pos_f, pos, atol=1e-9)
    rate = 100.0 / (mu_c - 0.1)
    ps = (mu - 0.1) * rate / np.tan(np.radians(30.0))
    middle = np.abs(pos[:, 0] - 0.15) < 0.02
    for rows in ((0.0, 0.01), (0.01, 0.07)):           # the bottom row, and rows clear of the floor
        sel = middle & (pos[:, 1] > rows[0]) & (pos[:, 1] < rows[1])
        assert sel.sum() >= 4 and confining[sel].min() > 200.0
        np.testing.assert_allclose(ps[sel], confining[sel], rtol=0.10)
