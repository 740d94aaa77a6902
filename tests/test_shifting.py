"""Particle shifting (physics/shifting.py, `solver.particle_shifting`): nothing moves on a uniform
lattice or at rest, a displaced particle is moved back towards its place, and a sheared film keeps
Nusselt's speed where without shifting its rows break up."""
import math

import numpy as np
import pytest

from taichi_mps import validation as V


def _channel(ti_session):
    """The Poiseuille channel (periodic along x, walls above and below) on its start lattice."""
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    scene = load_scene(V.SCENES / "poiseuille.toml", ['solver.start="rest"'])
    sim = Simulation(scene, build_particles(scene))
    sim.refresh()
    return sim


def _shift(sim, vel, coef=6.0, dt=1e-3):
    from taichi_mps.physics import shifting
    s, L = sim.state, sim.lists
    s.vel.from_numpy(vel.astype(s.np_real))
    before = s.pos.to_numpy()[s.n_wall:s.n].astype(float)
    largest = shifting.shift(sim.grid.info, sim.step_array, dt, s.n_wall, s.n, L.nbr, L.first, s.pos, s.vel,
                             s.mat, s.mat_kind, sim.sand_top, coef, s.dvel)
    return before, s.pos.to_numpy()[s.n_wall:s.n].astype(float) - before, largest


def test_shifting_moves_nothing_on_a_lattice_or_at_rest(ti_session):
    sim = _channel(ti_session)
    vel = np.zeros_like(sim.state.pos.to_numpy())
    _, moved, largest = _shift(sim, vel)
    assert largest == 0.0 and np.abs(moved).max() == 0.0          # at rest: |u| = 0
    vel[sim.state.n_wall:sim.state.n, 0] = 0.1
    _, moved, largest = _shift(sim, vel)
    assert largest < 1e-4 * sim.l0, f"the start lattice shifted by {largest / sim.l0:.2e} l0"


def test_shifting_moves_a_displaced_particle_back(ti_session):
    """One particle pushed 0.2 l0 towards its right-hand neighbour, all moving at 0.1 m/s: the shift
    moves it back to the left, by A l0 |u| dt |grad C| (about 1e-3 l0 here), and its neighbours away
    from it."""
    sim = _channel(ti_session)
    s = sim.state
    pos = s.pos.to_numpy()
    inner = np.arange(s.n_wall, s.n)
    centre = np.array([0.5 * (pos[inner, 0].min() + pos[inner, 0].max()), 0.5 * (pos[inner, 1].min() +
                                                                                 pos[inner, 1].max())])
    k = inner[np.argmin(np.linalg.norm(pos[inner] - centre, axis=1))]
    pos[k, 0] += 0.2 * sim.l0
    s.pos.from_numpy(pos.astype(s.np_real))
    sim.refresh()
    vel = np.zeros_like(pos)
    vel[s.n_wall:s.n, 0] = 0.1
    before, moved, largest = _shift(sim, vel)
    i = k - s.n_wall
    assert moved[i, 0] < 0.0 and abs(moved[i, 1]) < 1e-3 * abs(moved[i, 0])
    assert largest == pytest.approx(np.linalg.norm(moved, axis=1).max(), rel=1e-4)
    right = np.argmin(np.linalg.norm(before - (before[i] + [0.8 * sim.l0, 0.0]), axis=1))
    assert moved[right, 0] > 0.0, "the crowded neighbour was not moved away"


@pytest.mark.slow
def test_sheared_film_keeps_nusselts_speed_with_shifting(ti_session, tmp_path):
    """scenes/granular_incline.toml as a Newtonian film of 1 Pa s (1 mm, 2 s, 1.5 minutes): Nusselt's
    surface speed rho g sin(theta) H^2 / (2 mu) for the film's depth as built, H = 1 cm (0.311 m/s).
    Without shifting the rows break up at 0.5 s and the film runs at 0.22-0.28 m/s (docs/method.md);
    with A = 6, measured 2026-12-14, at 0.305-0.308 m/s from 0.4 s on, while the layer thins by
    2.7 % (the rows rearrange into a closer packing at the same number density). Held to 3 % from
    0.5 s to the end."""
    scene, out = V.run("granular_incline", tmp_path, [
        "scene.spacing=0.001", "scene.end_time=2.0", "output.every=0.1", 'materials.sand.rheology="newtonian"',
        "materials.sand.viscosity=1.0", "solver.particle_shifting=6.0"])
    f = scene.fluids[0]
    depth = f["max"][1] - f["min"][1]
    nusselt = scene.materials["sand"]["density"] * scene.gravity[0] * depth ** 2 / (2.0 * 1.0)
    for z in V.snapshots(out):
        if float(z["time"]) < 0.5:
            continue
        y = z["position"][:, 1]
        top = z["velocity"][y > y.max() - scene.spacing, 0].mean()
        assert top == pytest.approx(nusselt, rel=0.03), f"at {float(z['time']):.1f} s the surface runs at {top:.3f} m/s"


@pytest.mark.slow
def test_mu_of_i_layer_reaches_bagnolds_profile_from_rest_with_shifting(ti_session, tmp_path):
    """The mu(I) layer of the incline started from rest (0.5 mm, 2 s, 5 minutes), with shifting (A = 6):
    it reaches a steady profile of Bagnold's shape, n within 0.15 of 3/2, and a friction within 0.007
    of mu(I). Measured 2026-12-14: n = 1.50, friction excess +0.0051 over 1.2-2 s (the surface 8.5 %
    slow), the pressure's scatter near the bed 2-4 Pa throughout; without shifting n = 1.15 and
    +0.0137, the scatter 35-53 Pa from 1.4 s, as the rows break up."""
    r = V.granular_incline(tmp_path, ["scene.end_time=2.0", "output.every=0.1", "solver.particle_shifting=6.0"],
                           from_rest=True)
    assert abs(r["exponent"] - 1.5) < 0.15, f"the profile's exponent is {r['exponent']:.2f}"
    assert abs(r["friction_error"]) < 0.007, f"the profile implies a friction {r['friction_error']:+.4f} off mu(I)"
