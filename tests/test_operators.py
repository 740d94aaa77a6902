"""MPS operators on lattices where the exact answer is known (eqs 4-7), and the neighbour search."""
import math

import numpy as np
import pytest

from taichi_mps.physics.kernel import lattice_constants, weight_np

L0 = 0.01


def _lattice(n, l0=L0):
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * l0


def _setup(ti, pts, ratio, periodic=False):
    from taichi_mps.physics.grid import REACH, CellGrid
    n = len(pts)
    pos = ti.Vector.ndarray(2, ti.f32, n)
    pos.from_numpy(pts.astype(np.float32))
    mat = ti.ndarray(ti.i32, n)
    mat.from_numpy(np.zeros(n, np.int32))
    lo, hi = pts.min(axis=0) - 0.5 * L0, pts.max(axis=0) + 0.5 * L0
    grid = CellGrid(lo, hi, (ratio + 0.5) * L0 / REACH, n, periodic, (lo[0], hi[0]))
    grid.build(pos, mat, n)
    return grid, pos, mat


def _interior(pts, ratio, n_side):
    margin = (math.ceil(ratio) + 1) * L0
    return np.all((pts > margin) & (pts < n_side * L0 - margin), axis=1)


def test_lattice_constants_match_direct_sum():
    for ratio in (2.1, 3.1, 4.0):
        n0, lam = lattice_constants(ratio)
        offs = [(i, j) for i in range(-5, 6) for j in range(-5, 6) if (i, j) != (0, 0)]
        w = np.array([weight_np(math.hypot(i, j), ratio) for i, j in offs])
        r2 = np.array([i * i + j * j for i, j in offs], float)
        assert n0 == pytest.approx(w.sum(), rel=1e-12)
        assert lam == pytest.approx((r2 * w).sum() / w.sum(), rel=1e-12)
    # the kernel (1 - r/re)^3 with re = 2.1 l0: neighbours at 1 and sqrt(2) l0 only
    expected = 4 * (1 - 1 / 2.1) ** 3 + 4 * (1 - math.sqrt(2) / 2.1) ** 3 + 4 * (1 - 2 / 2.1) ** 3
    assert lattice_constants(2.1)[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("ratio", [2.1, 3.1])
def test_number_density_of_interior_particles_is_n0(ti_session, ratio):
    from taichi_mps.physics import mps
    ti = ti_session
    n_side = 20
    pts = _lattice(n_side)
    grid, pos, mat = _setup(ti, pts, ratio)
    out = ti.ndarray(ti.f32, len(pts))
    mps.number_density(grid.info, pos, mat, len(pts), grid.start, grid.order, ratio * L0, out)
    nd = out.to_numpy()
    inner = _interior(pts, ratio, n_side)
    n0, _ = lattice_constants(ratio)
    assert np.allclose(nd[inner], n0, rtol=1e-4)
    assert nd[~inner].min() < 0.9 * n0          # edge particles miss neighbours


GRAD = (3.0, -2.0)      # the linear field's gradient: phi = 3 x - 2 y + 5


def _linear_field_gradient(ti, pts, ratio, use_min, correct):
    """mps.gradient of phi = GRAD . x + 5 at every particle of ``pts``."""
    from taichi_mps.physics import mps
    grid, pos, mat = _setup(ti, pts, ratio)
    phi = ti.ndarray(ti.f32, len(pts))
    phi.from_numpy((pts @ np.array(GRAD) + 5.0).astype(np.float32))
    out = ti.Vector.ndarray(2, ti.f32, len(pts))
    n0, _ = lattice_constants(ratio)
    mps.gradient(grid.info, pos, mat, len(pts), grid.start, grid.order, ratio * L0, n0, phi, use_min, correct,
                 out)
    return out.to_numpy()


@pytest.mark.parametrize("use_min", [0, 1])
@pytest.mark.parametrize("correct", [0, 1])
def test_gradient_of_linear_field_is_exact(ti_session, use_min, correct):
    """Eq 5 (and its corrected form, the same on a lattice) of a linear field on the square lattice."""
    ratio, n_side = 3.1, 20
    pts = _lattice(n_side)
    g = _linear_field_gradient(ti_session, pts, ratio, use_min, correct)[_interior(pts, ratio, n_side)]
    assert np.allclose(g, GRAD, rtol=0.01)


@pytest.mark.parametrize("use_min", [0, 1])
def test_corrected_gradient_is_exact_on_a_stretched_lattice(ti_session, use_min):
    """A lattice stretched along x by 1.25 and compressed along y by 1/1.25 (the affine slump of
    unyielded sand, docs/rheology.md): eq 5 of a linear field reads it multiplied by the
    neighbourhood's moment matrix, (d/n0) M grad, 18 % and more off; the corrected form
    (mps.corrected) gives the gradient itself."""
    ratio, n_side, s = 3.1, 24, 1.25
    pts = _lattice(n_side) * np.array([s, 1.0 / s])
    margin = (math.ceil(ratio) + 1) * L0 * s
    inner = np.all((pts > margin) & (pts < pts.max(axis=0) - margin), axis=1)
    # the moment matrix M = sum r r^T w / r^2 of one interior particle, summed here directly
    d = pts - pts[inner][0]
    r = np.hypot(d[:, 0], d[:, 1])
    near = (r > 0) & (r < ratio * L0)
    w = (1 - r[near] / (ratio * L0)) ** 3
    m = np.einsum("ki,kj,k->ij", d[near], d[near], w / r[near] ** 2)
    plain = (2 / lattice_constants(ratio)[0]) * m @ np.array(GRAD)
    assert np.all(np.abs(plain / np.array(GRAD) - 1) > 0.15)        # eq 5 is off
    assert np.allclose(_linear_field_gradient(ti_session, pts, ratio, use_min, 0)[inner], plain, rtol=0.01)
    assert np.allclose(_linear_field_gradient(ti_session, pts, ratio, use_min, 1)[inner], GRAD, rtol=0.01)


def test_laplacian_of_quadratic_field_is_exact(ti_session):
    from taichi_mps.physics import mps
    ti = ti_session
    ratio, n_side = 3.1, 24
    pts = _lattice(n_side)
    grid, pos, mat = _setup(ti, pts, ratio)
    x, y = pts[:, 0], pts[:, 1]
    phi = ti.ndarray(ti.f32, len(pts))
    phi.from_numpy((2.0 * x * x + 3.0 * y * y + x * y + x).astype(np.float32))     # lap = 4 + 6 = 10
    out = ti.ndarray(ti.f32, len(pts))
    n0, lam = lattice_constants(ratio)
    mps.laplacian(grid.info, pos, mat, len(pts), grid.start, grid.order, ratio * L0, n0, lam * L0 * L0,
                  phi, out)
    lap = out.to_numpy()[_interior(pts, ratio, n_side)]
    assert np.allclose(lap, 10.0, rtol=0.01)


def test_periodic_neighbours_wrap_along_x(ti_session):
    """A strip periodic in x has a full support across the seam: n = n0 in every column."""
    from taichi_mps.physics import mps
    ti = ti_session
    ratio = 3.1
    i, j = np.meshgrid(np.arange(12), np.arange(20), indexing="ij")
    pts = (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * L0
    from taichi_mps.physics.grid import REACH, CellGrid
    n = len(pts)
    pos = ti.Vector.ndarray(2, ti.f32, n)
    pos.from_numpy(pts.astype(np.float32))
    mat = ti.ndarray(ti.i32, n)
    mat.from_numpy(np.zeros(n, np.int32))
    grid = CellGrid([0.0, 0.0], [0.12, 0.2], (ratio + 0.5) * L0 / REACH, n, True, (0.0, 0.12))
    grid.build(pos, mat, n)
    out = ti.ndarray(ti.f32, n)
    mps.number_density(grid.info, pos, mat, n, grid.start, grid.order, ratio * L0, out)
    nd = out.to_numpy()
    rows = (pts[:, 1] > 0.05) & (pts[:, 1] < 0.15)
    assert np.allclose(nd[rows], lattice_constants(ratio)[0], rtol=1e-4)


@pytest.mark.parametrize("ncell", [1, 255, 256, 257, 5000])
def test_exclusive_scan_matches_numpy(ti_session, ncell):
    from taichi_mps.physics.grid import SCAN_BLOCK, exclusive_scan
    ti = ti_session
    rng = np.random.default_rng(ncell)
    counts = rng.integers(0, 7, ncell).astype(np.int32)
    c = ti.ndarray(ti.i32, ncell)
    c.from_numpy(counts)
    start = ti.ndarray(ti.i32, ncell + 1)
    block = ti.ndarray(ti.i32, (ncell + SCAN_BLOCK - 1) // SCAN_BLOCK)
    exclusive_scan(c, start, block, ncell)
    expected = np.concatenate([[0], np.cumsum(counts)])
    assert np.array_equal(start.to_numpy(), expected)


def test_cell_sort_lists_every_particle_in_its_cell(ti_session):
    ti = ti_session
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 0.3, (2000, 2))
    grid, pos, mat = _setup(ti, pts, 3.1)
    order = grid.order.to_numpy()
    start = grid.start.to_numpy()
    assert sorted(order.tolist()) == list(range(len(pts)))
    lo0, lo1, ihx, ihy, ncx, ncy = grid.info.to_numpy()[:6]
    x = pts.astype(np.float32)                           # as the kernel sees them
    cx = np.clip(np.floor((x[:, 0] - lo0) * ihx), 0, ncx - 1)
    cy = np.clip(np.floor((x[:, 1] - lo1) * ihy), 0, ncy - 1)
    cell = (cx + ncx * cy).astype(int)
    for c in rng.integers(0, grid.ncell, 50):
        members = order[start[c]:start[c + 1]]
        assert np.all(cell[members] == c)
