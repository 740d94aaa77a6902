"""Settling of submerged sand through its pore fluid (physics/settling.py): a water particle inside a
sand bed trades places with the sand above it, one row per pass, until it reaches the bed's surface,
and a sand particle suspended in the water trades places with the water below it until it lands on
the bed; water resting on sand, and a sand body's faces and corners, are never moved; each material's
count, and the momentum, are kept; the passes run every l0 / w_s, so a pocket rises, and a lone grain
sinks, at the settling velocity."""
import json

import numpy as np
import pytest

from conftest import BASE, box, material, tank

SAND = material("sand", density=2000.0, rheology="bingham", viscosity=0.1, friction_angle=30.0,
                max_viscosity=1000.0)
# a 0.1 m tank: a sand bed 6 rows deep under water to 0.1 m, and (first region wins) one water
# particle in the bed's second row, at (0.045, 0.015)
POCKET = box((0.04, 0.01), (0.05, 0.02)) + box((0.0, 0.0), (0.1, 0.06), "sand") + box((0.0, 0.0), (0.1, 0.1))
SCENE = BASE + SAND + tank((0.0, 0.0), (0.1, 0.15)) + POCKET


def _water_in_the_bed(sim):
    """Positions of the water particles below the bed's surface (y < 0.06 m)."""
    a = sim.state.moving_arrays()
    water = a["material"] == sim.particles.material_names.index("water")
    x = a["position"][water]
    return x[x[:, 1] < 0.06]


def _counts(sim):
    return np.bincount(sim.state.moving_arrays()["material"], minlength=2)


def _heights_over_passes(sim, find, passes=6, x=0.045):
    """The height after each of ``passes`` settling passes of the one particle ``find(sim)`` returns,
    which must keep to x (each pass exchanges one pair at most)."""
    heights = []
    for _ in range(passes):
        n0 = sim.settling.exchanges
        sim.settling.run(sim.grid.info, sim.step_array, sim.state, sim.lists,
                         1 << sim.particles.material_names.index("sand"))
        assert sim.settling.exchanges - n0 <= 1
        found = find(sim)
        assert len(found) == 1
        assert found[0][0] == pytest.approx(x, abs=1e-6)
        heights.append(round(float(found[0][1]), 6))
    return heights


def test_a_trapped_water_particle_rises_row_by_row_to_the_bed_surface(ti_session, simulation):
    """On the lattice at rest: each pass moves the pocket up one row (the sand above drops into it),
    up to the top row of the bed (y = 0.055 m), where water lies above it and it stops; no other pair
    exchanges (the water on the bed stays), and the counts of both materials are unchanged."""
    sim = simulation(SCENE, ["solver.start=rest"])
    before = _counts(sim)
    assert sim.settling is not None
    assert _heights_over_passes(sim, _water_in_the_bed) == [0.025, 0.035, 0.045, 0.055, 0.055, 0.055]
    assert sim.settling.exchanges == 4
    np.testing.assert_array_equal(_counts(sim), before)


# a sand bed 2 rows deep under water to 0.1 m and (first region wins) one sand particle at
# (0.045, 0.065) in the water, four rows above the bed's top row (y = 0.015)
GRAIN = box((0.04, 0.06), (0.05, 0.07), "sand") + box((0.0, 0.0), (0.1, 0.02), "sand") + \
    box((0.0, 0.0), (0.1, 0.1))


def _sand_above_the_bed(sim):
    a = sim.state.moving_arrays()
    x = a["position"][a["material"] == sim.particles.material_names.index("sand")]
    return x[x[:, 1] > 0.02]


def test_a_suspended_sand_particle_sinks_row_by_row_onto_the_bed(ti_session, simulation):
    """On the lattice at rest: a lone sand particle in the water (sand is none of its neighbours)
    drops one row per pass, straight down, and comes to rest on the bed's top row (y = 0.025 m): there
    it has sand below it, not water. The bed's own surface particles (sand 0.66 of their neighbours)
    stay, and the counts of both materials are unchanged."""
    sim = simulation(BASE + SAND + tank((0.0, 0.0), (0.1, 0.15)) + GRAIN, ["solver.start=rest"])
    before = _counts(sim)
    assert _heights_over_passes(sim, _sand_above_the_bed) == [0.055, 0.045, 0.035, 0.025, 0.025, 0.025]
    assert sim.settling.exchanges == 4
    np.testing.assert_array_equal(_counts(sim), before)


def test_a_sand_block_in_water_keeps_its_faces_and_corners(ti_session, simulation):
    """A block of sand standing in water, its top corners and vertical faces bare (sand 0.41 and 0.5
    of their neighbours, above the suspended share 0.375): no pass exchanges anything; a 2 x 2 clump
    (0.35) sinks, each particle by a row per pass."""
    block = box((0.03, 0.0), (0.07, 0.05), "sand") + box((0.0, 0.0), (0.1, 0.1))
    sim = simulation(BASE + SAND + tank((0.0, 0.0), (0.1, 0.15)) + block, ["solver.start=rest"])
    for _ in range(3):
        sim.settling.run(sim.grid.info, sim.step_array, sim.state, sim.lists,
                         1 << sim.particles.material_names.index("sand"))
    assert sim.settling.exchanges == 0
    clump = box((0.04, 0.06), (0.06, 0.08), "sand") + box((0.0, 0.0), (0.1, 0.02), "sand") + box((0.0, 0.0), (0.1, 0.1))
    sim = simulation(BASE + SAND + tank((0.0, 0.0), (0.1, 0.15)) + clump, ["solver.start=rest"])
    sim.settling.run(sim.grid.info, sim.step_array, sim.state, sim.lists,
                     1 << sim.particles.material_names.index("sand"))
    assert sim.settling.exchanges == 4
    heights = sorted(float(y) for y in _sand_above_the_bed(sim)[:, 1])
    assert heights == pytest.approx([0.055, 0.055, 0.065, 0.065], abs=1e-6)


def test_an_exchange_keeps_the_momentum(ti_session, simulation):
    """The two particles leave with the pair's mass-weighted mean velocity: the momentum of the pair
    (and so of the whole) is unchanged, as are the materials' masses."""
    sim = simulation(SCENE, ["solver.start=rest"])
    s = sim.state
    rng = np.random.default_rng(1)
    vel = s.vel.to_numpy()
    vel[s.n_wall:s.n] = rng.normal(0.0, 0.01, (s.n - s.n_wall, 2))
    s.vel.from_numpy(vel)
    rho = np.asarray(sim.mat_rho)

    def momentum():
        a = s.moving_arrays()
        return (rho[a["material"]][:, None] * a["velocity"]).sum(axis=0)

    p0 = momentum()
    sim.settling.run(sim.grid.info, sim.step_array, s, sim.lists, 1 << sim.particles.material_names.index("sand"))
    assert sim.settling.exchanges == 1
    np.testing.assert_allclose(momentum(), p0, rtol=0, atol=1e-6 * np.abs(p0).max() + 1e-9)


def test_the_clock_runs_a_pass_every_spacing_over_the_settling_velocity(ti_session):
    """w_s = 0.05 m/s at l0 = 5 mm: a pass every 0.1 s, so 10 passes in 1 s of steps of 0.003 s; a
    material without a settling velocity, or a scene without a pore fluid, gets none."""
    from taichi_mps.physics.settling import Settling
    s = Settling(10, 0.005, {1: 0.05})
    passes = sum(1 for _ in range(334) if s.advance(0.003) == 0b10)
    assert passes == 10
    assert Settling.make(10, 0.005, -1, [0, 1], [0.0, 0.05]) is None
    assert Settling.make(10, 0.005, 0, [0, 1], [0.0, 0.0]) is None


def test_a_run_lifts_the_pocket_at_the_settling_velocity(ti_session, tmp_path):
    """The step loop runs the passes: w_s = 0.6 m/s at l0 = 1 cm is a pass every 1/60 s, so in 0.06 s
    three passes lift the pocket three rows (run.json counts the exchanges), to y = 0.045 m."""
    from taichi_mps.runner import run_scene
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    path = tmp_path / "pocket.toml"
    path.write_text(SCENE.replace("end_time = 0.05", "end_time = 0.06") + "\n[output]\nevery = 0.03\n")
    scene = load_scene(path, ["materials.sand.settling_velocity=0.6"])
    assert run_scene(scene, build_particles(scene), tmp_path / "out", video=False, quiet=True) == 0
    assert json.loads((tmp_path / "out" / "run.json").read_text())["settling_exchanges"] == 3
    z = np.load(tmp_path / "out" / "final.npz")
    water = z["position"][z["material"] == list(z["material_names"]).index("water")]
    pocket = water[water[:, 1] < 0.06]
    assert len(pocket) == 1
    assert pocket[0][1] == pytest.approx(0.045, abs=0.003)


def test_a_run_sinks_a_lone_grain_at_the_settling_velocity(ti_session, tmp_path):
    """The step loop runs the sinking passes too: w_s = 0.6 m/s at l0 = 1 cm, three passes in 0.06 s
    take the lone grain three rows down (it would hardly move by itself: the particle-scale damping
    holds a parcel one spacing across), to y = 0.035 m."""
    from taichi_mps.runner import run_scene
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    path = tmp_path / "grain.toml"
    path.write_text((BASE + SAND + tank((0.0, 0.0), (0.1, 0.15)) + GRAIN).replace("end_time = 0.05", "end_time = 0.06")
                    + "\n[output]\nevery = 0.03\n")
    scene = load_scene(path, ["materials.sand.settling_velocity=0.6"])
    assert run_scene(scene, build_particles(scene), tmp_path / "out", video=False, quiet=True) == 0
    assert json.loads((tmp_path / "out" / "run.json").read_text())["settling_exchanges"] == 3
    z = np.load(tmp_path / "out" / "final.npz")
    sand = z["position"][z["material"] == list(z["material_names"]).index("sand")]
    grain = sand[sand[:, 1] > 0.02]
    assert len(grain) == 1
    assert grain[0][1] == pytest.approx(0.035, abs=0.003)
