"""The wall treatment of the hyperviscosity's inner Laplacian (physics/viscosity.py): a wall particle
takes the mean of the no-slip mirror and the particle's linear extrapolation. Both are exact for a
linear profile that vanishes at the wall face, so there the inner Laplacian vanishes; a uniform slip
along the wall, which the mirror alone sees in full (as the physical viscous term does), is seen by
half."""
import numpy as np
import pytest


def _inner_laplacian(ti_session, velocity):
    """(positions, the inner Laplacian of the hyperviscosity, the viscous acceleration) of the
    Poiseuille channel (walls at y = 0 and 0.02 m, l0 = 1 mm) for the velocity field given."""
    from taichi_mps.physics import step
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES
    scene = load_scene(SCENES / "poiseuille.toml", ["scene.gravity=[0.0, 0.0]"])
    sim = Simulation(scene, build_particles(scene))
    assert sim.implicit is None
    s, g = sim.state, sim.grid
    sim.refresh()
    n, nw = s.n, s.n_wall
    vel = s.vel.to_numpy()
    pos = s.pos.to_numpy()
    vel[nw:n] = velocity(pos[nw:n])
    s.vel.from_numpy(vel)
    L, A = sim.lists, sim.step_array
    step.predictor(g.info, A, 0.0, nw, n, L.nbr, L.first, s.pos, s.vel, s.mat, s.mat_kind, s.mat_rho, s.mu,
                   s.wnear, s.wall_normal, s.wall_depth, s.lap, s.lap_next, s.acc, s.stats, False)
    return pos[nw:n], s.lap_next.to_numpy()[nw:n], s.acc.to_numpy()[nw:n], sim


def test_linear_profile_vanishing_at_the_face_has_no_inner_laplacian(ti_session):
    gamma = 10.0                                          # u = gamma y: zero at the bottom face
    pos, lap, _, sim = _inner_laplacian(ti_session, lambda p: np.stack([gamma * p[:, 1], 0 * p[:, 1]], 1))
    near = pos[:, 1] < 3 * sim.l0                         # rows that see the bottom wall
    assert near.sum() >= 40
    scale = gamma / sim.l0                                # the size of a first-order error
    assert np.abs(lap[near]).max() < 0.05 * scale, np.abs(lap[near]).max() / scale


def test_uniform_slip_is_seen_by_half_the_mirror(ti_session):
    slip = 0.01
    pos, lap, acc, sim = _inner_laplacian(ti_session, lambda p: np.stack([slip + 0 * p[:, 0], 0 * p[:, 0]], 1))
    nu = 0.1 / 1000.0                                     # the scene's kinematic viscosity
    mirror = acc[:, 0] / nu                               # the viscous term's Laplacian: the full mirror
    beside = np.abs(mirror) > 1e-3 * slip / sim.l0 ** 2   # particles with walls in their support
    assert beside.sum() >= 40
    assert lap[:, 0] == pytest.approx(0.5 * mirror, rel=1e-3, abs=1e-4 * slip / sim.l0 ** 2)
    assert np.abs(lap[:, 1]).max() < 1e-4 * slip / sim.l0 ** 2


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
                   s.wnear, s.wall_normal, s.wall_depth, s.lap, s.lap_next, s.acc, s.stats, False)
    visc = s.acc.to_numpy()[nw:n] - sim.gravity
    lap_next = s.lap_next.to_numpy()[nw:n]
    dt = 1e-5
    sim._pressure(dt)
    start = s.pos.to_numpy(), s.vel.to_numpy()
    dvel = []
    for fused in (False, True):
        s.pos.from_numpy(start[0])
        s.vel.from_numpy(start[1])
        s.lap_next.from_numpy(np.zeros_like(lap_old))
        step.corrector(g.info, A, dt, nw, n, L.nbr, L.first, s.pos, s.vel, s.acc, s.mat, s.mat_rho, s.p, s.q,
                       s.dvel, s.mu, s.mat_kind, s.mat_mu, s.mat_coh, s.mat_tan, s.mat_cap, sim.water_top,
                       s.wnear, s.wall_normal, s.wall_depth, sim.sand_top, s.stats, s.lap, s.lap_next, fused)
        dvel.append(s.dvel.to_numpy()[nw:n].astype(float))
    added = (dvel[1] - dvel[0]) / dt
    scale = np.abs(visc).max()
    assert scale > 0
    assert np.abs(added - visc).max() < 2e-6 * scale        # round-off: 1e-7 here
    assert np.allclose(s.lap_next.to_numpy()[nw:n], lap_next, rtol=1e-5, atol=1e-6 * np.abs(lap_next).max())
