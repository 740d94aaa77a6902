"""The implicit viscous solve (physics/implicit_viscosity.py): its iterations apply the operator K
from per-slot weights and per-row wall coefficients stored once a solve (cache_row, cached_row), and
that must be the operator of operator_row bit for bit, or the solve (and every sand run) would change
with the caching."""
import numpy as np


def test_the_cached_operator_is_the_operator_bit_for_bit(ti_session):
    """Both rows of K on a submerged sand slope at 1 cm (sand at up to the viscosity cap beside water
    at 10^-3 Pa s, tank walls under both), after a few steps, for a random vector: identical arrays."""
    import taichi as ti
    from taichi_mps.physics.grid import Arr, VecArr, grid_info
    from taichi_mps.physics.implicit_viscosity import cache_row, cached_row, operator_row
    from taichi_mps.physics.params import step_params
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES

    @ti.kernel
    def rows(ga: Arr, pa: Arr, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr, mat: Arr,
             mu: Arr, wnear: Arr, wall_normal: VecArr, wall_depth: Arr, slot_w: Arr, wall_coef: Arr,
             x: VecArr, direct: VecArr, cached: VecArr):
        g = grid_info(ga)
        P = step_params(pa, 0.0)
        for i in range(nw, n):
            if mat[i] >= 0:
                cache_row(g, P, i, nw, nbr, first, pos, mu, wnear, wall_normal, wall_depth, slot_w,
                          wall_coef)
        for i in range(nw, n):
            if mat[i] >= 0:
                direct[i] = operator_row(g, P, i, nw, nbr, first, pos, mat, mu, wnear, wall_normal,
                                         wall_depth, x)[0]
                cached[i] = cached_row(i, nbr, first, mu, slot_w, wall_coef, x)

    scene = load_scene(SCENES / "sand_slope_underwater.toml", ["scene.spacing=0.01"])
    sim = Simulation(scene, build_particles(scene))
    assert sim.implicit is not None
    for _ in range(3):
        sim.step()
    s, L = sim.state, sim.lists
    nw, n = s.n_wall, s.n
    mu = s.mu.to_numpy()[nw:n]
    assert mu.max() > 1e3 and mu.min() < 1e-2          # sand at the cap, water beside it
    x = ti.Vector.ndarray(2, s.real, s.pos.shape[0])
    x.from_numpy(np.random.default_rng(4).standard_normal((s.pos.shape[0], 2)).astype(s.np_real))
    direct, cached = (ti.Vector.ndarray(2, s.real, s.pos.shape[0]) for _ in range(2))
    slot_w = ti.ndarray(s.real, L.nbr.shape[0])
    wall_coef = ti.ndarray(s.real, s.pos.shape[0])
    rows(sim.grid.info, sim.step_array, nw, n, L.nbr, L.first, s.pos, s.mat, s.mu, s.wnear,
         s.wall_normal, s.wall_depth, slot_w, wall_coef, x, direct, cached)
    a, b = direct.to_numpy()[nw:n], cached.to_numpy()[nw:n]
    assert np.abs(a).max() > 0
    assert np.array_equal(a, b)
    assert (wall_coef.to_numpy()[nw:n] > 0).any()      # the walls' no-slip part is in it
