"""The Verlet neighbour lists (physics/neighbours.py) against a brute-force search: every particle
within the list radius is listed, nothing else, in increasing index; periodic seams; growth when a
particle has more candidates than the lists hold; and a simulation rebuilds them before any particle
has moved half the skin."""
import numpy as np

L0 = 0.01


def _lists(ti, pts, radius, nw=0, periodic=None, cap=48, mat=None):
    from taichi_mps.physics.grid import REACH, CellGrid
    from taichi_mps.physics.neighbours import NeighbourLists
    n = len(pts)
    pos = ti.Vector.ndarray(2, ti.f32, n)
    pos.from_numpy(pts.astype(np.float32))
    m = ti.ndarray(ti.i32, n)
    m.from_numpy(np.zeros(n, np.int32) if mat is None else mat.astype(np.int32))
    if periodic:
        lo, hi = np.array([periodic[0], pts[:, 1].min()]), np.array([periodic[1], pts[:, 1].max()])
    else:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    grid = CellGrid(lo, hi, radius / REACH, n, bool(periodic), periodic)
    grid.build(pos, m, n)
    nl = NeighbourLists(n, radius, cap=cap)
    grown = nl.build(grid, pos, m, nw, n)
    cnt = nl.cnt.to_numpy()
    nbr = nl.nbr.to_numpy().reshape(n, nl.cap)
    return [list(nbr[i, :cnt[i]]) for i in range(n)], grown, nl


def _brute(pts, radius, nw=0, period=None, alive=None):
    d = pts[None, :, :] - pts[:, None, :]
    if period:
        d[..., 0] -= period * np.round(d[..., 0] / period)
    near = (d ** 2).sum(-1) < radius ** 2
    np.fill_diagonal(near, False)
    n = len(pts)
    out = []
    for i in range(n):
        js = np.nonzero(near[i])[0]
        if i < nw:
            js = js[js >= nw]            # walls list moving particles only
        if alive is not None:
            js = js[alive[js]] if alive[i] else js[:0]
        out.append(list(js))
    return out


def test_lists_hold_exactly_the_particles_within_the_radius_in_index_order(ti_session):
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 0.25, (1500, 2))
    radius = 3.6 * L0
    got, grown, _ = _lists(ti_session, pts, radius, nw=100, cap=200)
    want = _brute(pts, radius, nw=100)
    assert not grown
    assert got == want
    assert all(a == sorted(a) for a in got)


def test_lists_wrap_a_periodic_seam(ti_session):
    i, j = np.meshgrid(np.arange(12), np.arange(20), indexing="ij")
    pts = (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * L0
    got, _, _ = _lists(ti_session, pts, 3.6 * L0, periodic=(0.0, 0.12))
    assert got == _brute(pts, 3.6 * L0, period=0.12)


def test_removed_particles_are_neither_listed_nor_list_owners(ti_session):
    rng = np.random.default_rng(4)
    pts = rng.uniform(0.0, 0.2, (800, 2))
    mat = np.where(rng.random(800) < 0.2, -1, 0)
    got, _, _ = _lists(ti_session, pts, 3.6 * L0, mat=mat)
    assert got == _brute(pts, 3.6 * L0, alive=mat >= 0)


def test_lists_grow_instead_of_dropping_a_neighbour(ti_session):
    rng = np.random.default_rng(5)
    pts = rng.uniform(0.0, 0.1, (600, 2))          # six particles per l0^2: ~240 within 3.6 l0
    got, grown, nl = _lists(ti_session, pts, 3.6 * L0, cap=16)
    assert grown and nl.cap > 16
    assert got == _brute(pts, 3.6 * L0)


def test_lists_kept_for_the_next_step_still_hold_every_neighbour(simulation, tiny_tank_text):
    """A slumping block stepped 400 times (the lists are rebuilt only when the displacement since the
    last build could bring a missing particle within re): whenever the simulation keeps its lists for
    the next step, they hold every pair closer than the largest support at the current positions."""
    sim = simulation(tiny_tank_text)
    re = max(sim.re_n, sim.re_l)
    from taichi_mps.physics.neighbours import SKIN
    kept = 0
    for k in range(400):
        sim.step()
        if k % 20 or sim._moved > 0.5 * SKIN * sim.l0 or sim.steps % 16 == 0:
            continue             # rebuilt before the next step anyway
        kept += 1
        s = sim.state
        n, nw = s.n, s.n_wall
        pos, mat = s.pos.to_numpy()[:n], s.mat.to_numpy()[:n]
        cnt, nbr = sim.lists.cnt.to_numpy(), sim.lists.nbr.to_numpy().reshape(-1, sim.lists.cap)
        for i in range(nw, n):
            if mat[i] < 0:
                continue
            d = np.linalg.norm(pos - pos[i], axis=1)
            need = set(np.nonzero((d < re) & (mat >= 0))[0]) - {i}
            assert need <= set(nbr[i, :cnt[i]]), f"particle {i} misses {need - set(nbr[i, :cnt[i]])}"
    assert kept >= 5
    assert sim.lists.builds < 400
