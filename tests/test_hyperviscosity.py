"""The wall terms of the hyperviscosity (physics/viscosity.py). In the inner Laplacian a wall particle
takes the particle's linear extrapolation, exact for every linear profile: a linear profile vanishing
at the wall face and a uniform slip have no inner Laplacian. The no-slip mirror's share is taken
pairwise (viscosity.mirror_pair): it never adds kinetic energy, conserves momentum, and answers a
uniform slip by dragging the wall rows and pushing the rows above them."""
import numpy as np
import pytest


def _copy(array):
    """An array of its own with the same contents: a fused simulation keeps the slip response in the
    acceleration array, which the (unfused) predictor called here writes."""
    import taichi as ti
    out = ti.Vector.ndarray(2, array.dtype, array.shape[0])
    out.from_numpy(array.to_numpy())
    return out


def _inner_laplacian(ti_session, velocity, overrides=()):
    """(positions, the inner Laplacian of the hyperviscosity, the viscous acceleration) of the
    Poiseuille channel (walls at y = 0 and 0.02 m, l0 = 1 mm) for the velocity field given."""
    from taichi_mps.physics import step
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES
    scene = load_scene(SCENES / "poiseuille.toml", ["scene.gravity=[0.0, 0.0]", *overrides])
    sim = Simulation(scene, build_particles(scene))
    assert sim.implicit is None
    s, g = sim.state, sim.grid
    sim.refresh()
    n, nw = s.n, s.n_wall
    vel = s.vel.to_numpy()
    pos = s.pos.to_numpy()
    vel[nw:n] = velocity(pos[nw:n])
    s.vel.from_numpy(vel)
    sim._pressure(0.0)                                    # the slip response of this velocity field
    L, A = sim.lists, sim.step_array
    step.predictor(g.info, A, 0.0, nw, n, L.nbr, L.first, s.pos, s.vel, s.mat, s.mat_kind, s.mat_rho, s.mu,
                   s.wnear, s.wall_normal, s.wall_depth, s.lap, s.lap_next, _copy(s.slip), s.acc, s.stats,
                   False)
    return pos[nw:n], s.lap_next.to_numpy()[nw:n], s.acc.to_numpy()[nw:n], sim


def test_linear_profile_vanishing_at_the_face_has_no_inner_laplacian(ti_session):
    gamma = 10.0                                          # u = gamma y: zero at the bottom face
    pos, lap, _, sim = _inner_laplacian(ti_session, lambda p: np.stack([gamma * p[:, 1], 0 * p[:, 1]], 1))
    near = pos[:, 1] < 3 * sim.l0                         # rows that see the bottom wall
    assert near.sum() >= 40
    scale = gamma / sim.l0                                # the size of a first-order error
    assert np.abs(lap[near]).max() < 0.05 * scale, np.abs(lap[near]).max() / scale


def _hyperviscous(ti_session, velocity):
    """(positions, velocities, the hyperviscous acceleration) of the Poiseuille channel for the velocity
    field given, with no previous inner Laplacian: the no-slip mirror's pairwise term alone."""
    pos, _, acc, sim = _inner_laplacian(ti_session, velocity)
    _, _, acc0, _ = _inner_laplacian(ti_session, velocity, ["solver.hyperviscosity=0"])
    return pos, velocity(pos), acc - acc0, sim


def test_uniform_slip_has_no_inner_laplacian_and_the_mirror_drags_the_wall_rows(ti_session):
    slip = 0.01
    uniform = lambda p: np.stack([slip + 0 * p[:, 0], 0 * p[:, 0]], 1)
    pos, lap, _, sim = _inner_laplacian(ti_session, uniform)
    assert np.abs(lap).max() < 1e-4 * slip / sim.l0 ** 2
    pos, u, a, sim = _hyperviscous(ti_session, uniform)
    y = np.minimum(pos[:, 1], 0.02 - pos[:, 1])            # distance from the nearer face
    first = y < sim.l0                                    # the wall rows
    assert first.sum() >= 40
    assert np.all(a[first, 0] < 0), "the wall rows are not dragged"
    assert a[(y > 1.5 * sim.l0) & (y < 2.5 * sim.l0), 0].mean() > 0, "the next rows are not pushed"
    scale = np.abs(a[:, 0]).sum()
    assert scale > 0
    assert abs(a[:, 0].sum()) < 1e-4 * scale              # momentum: what the wall rows lose, the rows above gain
    assert abs(np.sum(u * a)) < 1e-4 * slip * scale       # and no energy either way


def test_motion_normal_to_a_wall_has_no_slip_response(ti_session):
    """The no-slip mirror reverses only the velocity along a face (viscosity.along_face), so its slip
    response B_i v_i (pressure.density_pressure) is along the face too: a channel's fluid moving
    uniformly towards one wall and away from the other has none, where a slip along the walls of the
    same speed has one at every wall row. Taken whole (B_i = sum beta_j w_ij I), the response to the
    normal motion was a hyperviscous drag against a particle's approach to a wall."""
    speed = 0.01
    _, _, _, sim = _inner_laplacian(ti_session, lambda p: np.stack([0 * p[:, 0], speed + 0 * p[:, 0]], 1))
    s = sim.state
    normal = s.slip.to_numpy()[s.n_wall:s.n]
    _, _, _, sim = _inner_laplacian(ti_session, lambda p: np.stack([speed + 0 * p[:, 0], 0 * p[:, 0]], 1))
    along = sim.state.slip.to_numpy()[s.n_wall:s.n]
    scale = np.abs(along[:, 0]).max()
    assert scale > 0 and np.count_nonzero(np.abs(along[:, 0]) > 0.1 * scale) >= 40
    assert np.abs(normal).max() < 1e-6 * scale, np.abs(normal).max() / scale


@pytest.mark.parametrize("field", ["boundary layer", "noise"])
def test_the_wall_term_never_adds_kinetic_energy(ti_session, field):
    """A boundary layer, faster away from the wall, is where a mirror term inside the inner Laplacian
    fed the faster rows (the dam break's tip ran at 1.4 times Ritter's bound); the pairwise form may
    only remove energy, for any field."""
    rng = np.random.default_rng(7)
    if field == "boundary layer":
        velocity = lambda p: np.stack([0.01 * np.sqrt(np.minimum(p[:, 1], 0.02 - p[:, 1]) / 0.01), 0 * p[:, 1]], 1)
    else:
        cache = {}
        velocity = lambda p: cache.setdefault("u", 0.01 * rng.standard_normal(p.shape))
    pos, u, a, sim = _hyperviscous(ti_session, velocity)
    power = np.sum(u * a)
    assert np.abs(a).max() > 0
    assert power <= 1e-6 * np.abs(u * a).sum(), f"the wall term adds energy: {power:.3g}"


def test_the_fused_pass_adds_the_predictors_viscous_term(ti_session):
    """For an explicit viscous term the corrector's one pass adds dt times the viscous acceleration
    (Simulation.fused, pressure.py): the same Laplacian, walls and hyperviscosity as the predictor's
    own pass (viscosity.py) on the same state, and the same lap(u) for the next step."""
    from taichi_mps.physics import step
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES
    sim = Simulation(*(lambda sc: (sc, build_particles(sc)))(load_scene(SCENES / "poiseuille.toml", [])))
    assert sim.fused
    s, g, L, A = sim.state, sim.grid, sim.lists, sim.step_array
    n, nw = s.n, s.n_wall
    pos = s.pos.to_numpy()
    vel = np.zeros_like(pos)
    y = pos[nw:n, 1]
    vel[nw:n, 0] = 0.01 * np.sin(40.0 * y) + 0.002 * np.cos(300.0 * pos[nw:n, 0])
    vel[nw:n, 1] = 0.001 * np.sin(200.0 * pos[nw:n, 0])
    s.vel.from_numpy(vel.astype(s.np_real))
    lap_old = np.random.default_rng(2).standard_normal(pos.shape).astype(s.np_real)
    s.lap.from_numpy(lap_old)
    sim.refresh()
    step.predictor(g.info, A, 0.0, nw, n, L.nbr, L.first, s.pos, s.vel, s.mat, s.mat_kind, s.mat_rho, s.mu,
                   s.wnear, s.wall_normal, s.wall_depth, s.lap, s.lap_next, _copy(s.slip), s.acc, s.stats,
                   False)
    visc = s.acc.to_numpy()[nw:n] - sim.gravity
    lap_next = s.lap_next.to_numpy()[nw:n]
    dt = 1e-5
    sim._pressure(dt)
    start = s.pos.to_numpy(), s.vel.to_numpy()
    dvel = []
    # the pressure gradient alone, then fused with the harmonic mean per pair, then fused with one
    # viscosity taken from the plain sum (Simulation.uniform_viscosity: the Poiseuille scene has one)
    assert sim.uniform_viscosity
    for fused, uniform in ((False, False), (True, False), (True, True)):
        s.pos.from_numpy(start[0])
        s.vel.from_numpy(start[1])
        s.lap_next.from_numpy(np.zeros_like(lap_old))
        step.corrector(g.info, A, dt, nw, n, L.nbr, L.first, s.pos, s.vel, s.acc, s.mat, s.mat_rho, s.p, s.q,
                       s.dvel, s.mu, s.mat_kind, s.mat_mu, s.mat_coh, s.mat_tan, s.mat_cap, s.mat_inertial,
                       sim.water_top, s.wnear, s.wall_normal, s.wall_depth, sim.sand_top, s.stats, s.lap, s.lap_next,
                       s.slip, fused, uniform)
        dvel.append(s.dvel.to_numpy()[nw:n].astype(float))
    scale = np.abs(visc).max()
    assert scale > 0
    for k in (1, 2):
        added = (dvel[k] - dvel[0]) / dt
        assert np.abs(added - visc).max() < 2e-6 * scale        # round-off: 1e-7 here
    assert np.allclose(s.lap_next.to_numpy()[nw:n], lap_next, rtol=1e-5, atol=1e-6 * np.abs(lap_next).max())
