"""The Verlet neighbour lists (physics/neighbours.py) against a brute-force search: every particle
within the list radius is listed, nothing else, in increasing index; periodic seams; lists that
outgrow their room laid out again; and a simulation rebuilds them before any particle has moved half
the skin."""
import numpy as np

L0 = 0.01


def _lists(ti, pts, radius, nw=0, periodic=None, mat=None):
    from taichi_mps.physics.grid import REACH, CellGrid
    from taichi_mps.physics.neighbours import NeighbourLists
    n = len(pts)
    pos = ti.Vector.ndarray(2, ti.f32, n)
    pos.from_numpy(pts.astype(np.float32))
    m = ti.ndarray(ti.i32, n + 1)                  # slot n: the free slot the padding points at
    m.from_numpy(np.r_[np.zeros(n, np.int32) if mat is None else mat.astype(np.int32), -1].astype(np.int32))
    if periodic:
        lo, hi = np.array([periodic[0], pts[:, 1].min()]), np.array([periodic[1], pts[:, 1].max()])
    else:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    grid = CellGrid(lo, hi, radius / REACH, n, bool(periodic), periodic)
    grid.build(pos, m, n)
    nl = NeighbourLists(n, radius)
    nl.build(grid, pos, m, nw, n)
    return nl.as_lists(n), nl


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
    got, _ = _lists(ti_session, pts, radius, nw=100)
    want = _brute(pts, radius, nw=100)
    assert got == want
    assert all(a == sorted(a) for a in got)


def test_lists_wrap_a_periodic_seam(ti_session):
    i, j = np.meshgrid(np.arange(12), np.arange(20), indexing="ij")
    pts = (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * L0
    got, _ = _lists(ti_session, pts, 3.6 * L0, periodic=(0.0, 0.12))
    assert got == _brute(pts, 3.6 * L0, period=0.12)


def test_removed_particles_are_neither_listed_nor_list_owners(ti_session):
    rng = np.random.default_rng(4)
    pts = rng.uniform(0.0, 0.2, (800, 2))
    mat = np.where(rng.random(800) < 0.2, -1, 0)
    got, _ = _lists(ti_session, pts, 3.6 * L0, mat=mat)
    assert got == _brute(pts, 3.6 * L0, alive=mat >= 0)


def test_lists_that_outgrow_their_room_are_laid_out_again(ti_session):
    """Lists built on a lattice (about 40 candidates each), then the particles crowded six to a
    spacing squared (about 240) and the lists rebuilt: each list had room for its old count plus
    SLACK, so the build counts, lays out and fills again, and drops nothing. Particles added since the
    last build (an emission) get FRESH places, and fewer or more than that are listed exactly too."""
    from taichi_mps.physics.grid import REACH, CellGrid
    from taichi_mps.physics.neighbours import FRESH, NeighbourLists
    ti = ti_session
    radius = 3.6 * L0
    i, j = np.meshgrid(np.arange(30), np.arange(20), indexing="ij")
    lattice = (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * L0
    n = len(lattice)
    crowded = np.random.default_rng(5).uniform(0.0, 0.1, (n, 2))
    pos = ti.Vector.ndarray(2, ti.f32, n)
    m = ti.ndarray(ti.i32, n + 1)
    m.from_numpy(np.r_[np.zeros(n), -1].astype(np.int32))
    nl = NeighbourLists(n, radius)
    for pts, live in ((lattice, n), (crowded, n), (lattice, n - 50), (crowded, n)):
        pos.from_numpy(pts.astype(np.float32))
        grid = CellGrid(np.zeros(2), np.full(2, 0.3), radius / REACH, n)
        grid.build(pos, m, live)
        nl.build(grid, pos, m, 0, live)
        assert nl.as_lists(live) == _brute(pts[:live], radius)
    assert nl.slots_per_particle() > FRESH       # the storage grew for the crowd
    assert nl.builds == 4 and nl.fills >= 6      # both crowdings refilled (lattice -> crowd)
    assert nl.reallocations >= 1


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
        if k % 20 or sim._moved > 0.5 * SKIN * sim.l0 or sim.reorder_due():
            continue             # rebuilt before the next step anyway
        kept += 1
        s = sim.state
        n, nw = s.n, s.n_wall
        pos, mat = s.pos.to_numpy()[:n], s.mat.to_numpy()[:n]
        lists = sim.lists.as_lists(n)
        for i in range(nw, n):
            if mat[i] < 0:
                continue
            d = np.linalg.norm(pos - pos[i], axis=1)
            need = set(np.nonzero((d < re) & (mat >= 0))[0]) - {i}
            assert need <= set(lists[i]), f"particle {i} misses {need - set(lists[i])}"
    assert kept >= 5
    assert sim.lists.builds < 400


def test_the_reorder_moves_every_bit_through_borrowed_i32_storage(ti_session):
    """ParticleState.reorder gathers each array through the neighbour lists' i32 storage
    (fields.gather_moving): 32- and 64-bit floats, integers and 2-vectors come out bit for bit in the
    new order, the wall slots untouched."""
    from taichi_mps.physics.fields import gather_moving
    ti = ti_session
    rng = np.random.default_rng(7)
    nw, m = 5, 40
    order = ti.ndarray(ti.i32, m)
    perm = (rng.permutation(m) + nw).astype(np.int32)
    order.from_numpy(perm)
    scratch = ti.ndarray(ti.i32, 4 * (nw + m))
    for make, values in ((lambda: ti.ndarray(ti.f32, nw + m), rng.standard_normal(nw + m).astype(np.float32)),
                         (lambda: ti.ndarray(ti.f64, nw + m), rng.standard_normal(nw + m) * 1e300),
                         (lambda: ti.ndarray(ti.i32, nw + m), rng.integers(-2**31, 2**31, nw + m).astype(np.int32)),
                         (lambda: ti.Vector.ndarray(2, ti.f32, nw + m),
                          rng.standard_normal((nw + m, 2)).astype(np.float32)),
                         (lambda: ti.Vector.ndarray(2, ti.f64, nw + m), rng.standard_normal((nw + m, 2)) / 3.0)):
        a = make()
        a.from_numpy(values)
        gather_moving(a, order, nw, m, scratch)
        got = a.to_numpy()
        assert got.tobytes() == np.concatenate([values[:nw], values[perm]]).tobytes()


def test_a_removed_particle_still_listed_counts_for_nothing(simulation, tiny_tank_text):
    """A particle that leaves the domain is marked removed and parked FAR away (integrate.correct),
    and the lists keep it until their next build: the passes then give its neighbours exactly what
    they give with lists rebuilt without it."""
    from taichi_mps.physics.fields import FAR
    sim = simulation(tiny_tank_text)
    for _ in range(3):
        sim.step()
    s = sim.state
    pos, mat = s.pos.to_numpy(), s.mat.to_numpy()
    k = s.n_wall + (s.n - s.n_wall) // 2                  # a particle inside the block
    assert any(k in lst for lst in sim.lists.as_lists(s.n))
    mat[k], pos[k, 1] = -1, FAR
    s.mat.from_numpy(mat)
    s.pos.from_numpy(pos)
    sim._pressure(sim.time_step()[0])
    kept = s.p.to_numpy()[: s.n].copy(), s.wnear.to_numpy()[: s.n].copy()
    sim.build_lists()
    assert not any(k in lst for lst in sim.lists.as_lists(s.n))
    sim._pressure(sim.time_step()[0])
    rebuilt = s.p.to_numpy()[: s.n], s.wnear.to_numpy()[: s.n]
    live = mat[: s.n] >= 0
    assert np.array_equal(kept[0][live], rebuilt[0][live])
    assert np.array_equal(kept[1][live], rebuilt[1][live])
    assert (kept[0][: s.n_wall] == rebuilt[0][: s.n_wall]).all()


def test_the_cell_sort_puts_each_live_particle_in_its_own_cell(ti_session):
    """The counting sort over more cells than one scan block, the last block partial, in both the
    default (sorted) and the atomic in-cell order: each cell's slice holds exactly its live particles,
    and the starts are the exclusive scan of the counts."""
    import taichi as ti
    from taichi_mps.physics.grid import SCAN_BLOCK, CellGrid
    rng = np.random.default_rng(3)
    n = 3000
    pts = rng.uniform(0.0, 1.0, (n, 2)).astype(np.float32)
    alive = rng.uniform(size=n) > 0.1
    pos = ti.Vector.ndarray(2, ti.f32, n)
    pos.from_numpy(pts)
    m = ti.ndarray(ti.i32, n)
    m.from_numpy(np.where(alive, 0, -1).astype(np.int32))
    first = 7                                      # particles below first are left out (walls)
    for det in (True, False):
        grid = CellGrid(np.zeros(2), np.ones(2), 0.03, n, deterministic=det)
        assert grid.ncell > 3 * SCAN_BLOCK and grid.ncell % SCAN_BLOCK
        grid.build(pos, m, n, first)
        lo0, lo1, ih = grid.info.to_numpy()[:3]
        ncx = grid.shape[0]
        cell = np.floor((pts[:, 0] - lo0) * ih).astype(int) + ncx * np.floor((pts[:, 1] - lo1) * ih).astype(int)
        live = alive & (np.arange(n) >= first)
        counts = np.bincount(cell[live], minlength=grid.ncell)
        start, order = grid.start.to_numpy(), grid.order.to_numpy()
        assert np.array_equal(start, np.r_[0, np.cumsum(counts)])
        for c in np.nonzero(counts)[0]:
            got = order[start[c]:start[c + 1]]
            want = np.nonzero(live & (cell == c))[0]
            assert np.array_equal(np.sort(got), want)
            if det:
                assert np.array_equal(got, want)


def test_the_sort_by_cell_waits_for_a_rebuild_that_is_near(simulation, tiny_tank_text):
    """Sorting the particles by cell forces a list rebuild, so it comes at least REORDER_EVERY steps
    after the last sort once the particles have used REORDER_MOTION of the skin, and at the latest
    every REORDER_MAX steps: a tank at rest is sorted only when that bound comes, a slumping block
    whenever its motion calls for new lists anyway."""
    from taichi_mps.physics.neighbours import SKIN
    from taichi_mps.simulation import REORDER_EVERY, REORDER_MAX, REORDER_MOTION
    at_rest = tiny_tank_text.replace("max = [0.1, 0.1]", "max = [0.2, 0.1]")     # fills the tank
    for text, steps in ((at_rest, REORDER_MAX + 40), (tiny_tank_text, 300)):
        sim = simulation(text)
        sorts, moved = [], []
        sort = sim.reorder

        def recording():
            sorts.append(sim.steps)
            moved.append(sim._moved)
            sort()
        sim.reorder = recording
        for _ in range(steps):
            sim.step()
        gaps = np.diff([0] + sorts)
        assert sorts and (gaps >= REORDER_EVERY).all() and (gaps <= REORDER_MAX).all(), sorts
        early = [m for g, m in zip(gaps, moved) if g < REORDER_MAX]
        assert all(m > REORDER_MOTION * 0.5 * SKIN * sim.l0 for m in early)
        if text is at_rest:
            assert sorts == [REORDER_MAX] and sim.lists.builds <= 3
        else:
            assert len(sorts) >= 3              # the slump moves the particles: sorted with its rebuilds
