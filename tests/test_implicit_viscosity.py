"""The implicit viscous solve (physics/implicit_viscosity.py): its operator K, applied from per-slot
weights and per-row wall coefficients stored once a solve (cache_row, cached_row), against the
formula of the module's docstring evaluated on the host pair by pair:

    K(x)_i = sum_j mu_ij (x_i - x_j) w_ij + mu_i sum_walls beta_j w_ij T_j x_i,   beta_j = 1 + s_j / d_i,

T_j = I - n_j n_j^T (the mirror reverses the velocity along each wall's face only), with its
diagonal sum_j mu_ij w_ij + mu_i sum_walls beta_j w_ij diag(T_j) (the Jacobi preconditioner)."""
import numpy as np

from taichi_mps.physics.params import STEP_LAYOUT
from taichi_mps.physics.viscosity import FACE_PATCH, MIN_FACE_DISTANCE


def _reference_rows(nw, n, nbr, first, pos, mu, wnear, wall_normal, wall_depth, x, re, l0):
    """K(x)_i and its diagonal for the moving particles i (non-periodic domain), in float64."""
    K = np.zeros((n, 2))
    D = np.zeros((n, 2))
    for i in range(nw, n):
        di = re
        jw = wnear[i]
        if jw >= 0:
            d = pos[i] - pos[jw]
            dn = d @ wall_normal[jw]
            if np.linalg.norm(d - dn * wall_normal[jw]) <= FACE_PATCH * l0:
                di = dn - wall_depth[jw]
        di = max(di, MIN_FACE_DISTANCE * l0)
        bw = np.zeros((2, 2))
        for j in nbr[first[i]:first[i + 1]]:
            r = np.linalg.norm(pos[j] - pos[i])
            if r >= re:
                continue
            w = (1.0 - r / re) ** 3
            if j < nw:
                nj = wall_normal[j]
                bw += (1.0 + wall_depth[j] / di) * w * (np.eye(2) - np.outer(nj, nj))
            else:
                mij = 2 * mu[i] * mu[j] / (mu[i] + mu[j]) if mu[i] + mu[j] > 0 else 0.0
                K[i] += mij * (x[i] - x[j]) * w
                D[i] += mij * w
        K[i] += mu[i] * bw @ x[i]
        D[i] += mu[i] * np.diag(bw)
    return K[nw:], D[nw:]


def test_the_operator_of_the_implicit_solve_is_the_harmonic_mean_laplacian_with_no_slip_walls(ti_session):
    """Both parts of row i of K on a submerged sand slope at 1 cm (sand at up to the viscosity cap
    beside water at 10^-3 Pa s, tank walls under both), after a few steps, for a random vector: within
    single-precision round-off of the host's evaluation."""
    import taichi as ti
    from taichi_mps.physics.grid import Arr, VecArr, grid_info
    from taichi_mps.physics.implicit_viscosity import Mat2Arr, cache_row, cached_row
    from taichi_mps.physics.params import step_params
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES

    @ti.kernel
    def rows(ga: Arr, pa: Arr, nw: ti.i32, n: ti.i32, nbr: Arr, first: Arr, pos: VecArr, mat: Arr,
             mu: Arr, wnear: Arr, wall_normal: VecArr, wall_depth: Arr, slot_w: Arr, wall_coef: Mat2Arr,
             x: VecArr, kx: VecArr, dsum: VecArr):
        g = grid_info(ga)
        P = step_params(pa, 0.0)
        for i in range(nw, n):
            if mat[i] >= 0:
                cache_row(g, P, i, nw, nbr, first, pos, mu, wnear, wall_normal, wall_depth, slot_w,
                          wall_coef)
        for i in range(nw, n):
            if mat[i] >= 0:
                kx[i], dsum[i] = cached_row(i, nbr, first, mu, slot_w, wall_coef, x)

    scene = load_scene(SCENES / "sand_slope_underwater.toml", ["scene.spacing=0.01"])
    sim = Simulation(scene, build_particles(scene))
    assert sim.implicit is not None
    for _ in range(3):
        sim.step()
    s, L = sim.state, sim.lists
    nw, n = s.n_wall, s.n
    mu = s.mu.to_numpy().astype(np.float64)       # whole arrays: the lists' null index too
    assert mu[nw:n].max() > 1e3 and mu[nw:n].min() < 1e-2          # sand at the cap, water beside it
    assert (s.mat.to_numpy()[nw:n] >= 0).all()
    size = s.pos.shape[0]
    xs = np.random.default_rng(4).standard_normal((size, 2)).astype(s.np_real)
    x = ti.Vector.ndarray(2, s.real, size)
    x.from_numpy(xs)
    kx = ti.Vector.ndarray(2, s.real, size)
    dsum = ti.Vector.ndarray(2, s.real, size)
    slot_w = ti.ndarray(s.real, L.nbr.shape[0])
    wall_coef = ti.Matrix.ndarray(2, 2, s.real, size)
    rows(sim.grid.info, sim.step_array, nw, n, L.nbr, L.first, s.pos, s.mat, s.mu, s.wnear,
         s.wall_normal, s.wall_depth, slot_w, wall_coef, x, kx, dsum)

    params = dict(zip(STEP_LAYOUT, sim.step_array.to_numpy()))
    assert params["no_slip"] == 1
    pos = s.pos.to_numpy().astype(np.float64)
    K_ref, D_ref = _reference_rows(nw, n, L.nbr.to_numpy(), L.first.to_numpy(), pos, mu,
                                   s.wnear.to_numpy(), s.wall_normal.to_numpy().astype(np.float64),
                                   s.wall_depth.to_numpy().astype(np.float64), xs.astype(np.float64),
                                   float(params["re_l"]), float(params["l0"]))
    K, D = kx.to_numpy()[nw:n], dsum.to_numpy()[nw:n]
    # round-off: each row sums terms of size up to D_i |x|, so compare against that scale
    scale = D_ref.max(axis=1) * (np.abs(xs[nw:n]).max(axis=1) + np.abs(xs).max()) + 1e-30
    assert np.abs(K_ref).max() > 0
    assert (np.abs(K - K_ref).max(axis=1) / scale).max() < 1e-5
    assert (np.abs(D - D_ref) / (D_ref + 1e-30)).max() < 1e-5
    wc = wall_coef.to_numpy()[nw:n]
    wall_rows = np.abs(wc).max(axis=(1, 2)) > 0
    assert wall_rows.any()                                      # the walls' no-slip part is in it
    assert wall_rows.sum() < n - nw                              # and not in every row


def test_a_solve_started_from_the_last_acceleration_meets_the_goal_of_a_start_from_u_n(ti_session):
    """The solve's start (start_cg): x0 = u^n + dt pred_acc, the last step's predictor acceleration.
    On a submerged sand slope at 1 cm, resting, one step's solve is made twice from the same state,
    from that guess (the step's own) and from u^n (pred_acc zeroed). Both leave a residual, evaluated
    on the host with the reference K above, below twice the tolerance times that of u^n (dt times the
    forces): the guess changes where CG starts, not where it stops. The guess is taken, and needs at
    most 0.6 times the iterations (6 against 13 today)."""
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    from taichi_mps.validation import SCENES

    scene = load_scene(SCENES / "sand_slope_underwater.toml", ["scene.spacing=0.01"])
    sim = Simulation(scene, build_particles(scene))
    for _ in range(30):
        sim.step()
    imp, s = sim.implicit, sim.state
    solve = imp.solve
    seen = {}

    def both(g, nl, P, st, dt):
        keep = {k: getattr(st, k).to_numpy() for k in ("pos", "vel", "acc", "pred_acc", "mu", "wnear")}
        st.pred_acc.fill(0.0)
        seen["cold"] = (solve(g, nl, P, st, dt), imp.x.to_numpy(), int(imp.sums[7]))
        for k, v in keep.items():
            getattr(st, k).from_numpy(v)
        seen["warm"] = (solve(g, nl, P, st, dt), imp.x.to_numpy(), int(imp.sums[7]))
        seen["state"], seen["dt"], seen["lists"] = keep, dt, (nl.nbr.to_numpy(), nl.first.to_numpy())

    imp.solve = both
    sim.step()
    imp.solve = solve

    nw, n = s.n_wall, s.n
    keep, dt = seen["state"], seen["dt"]
    params = dict(zip(STEP_LAYOUT, sim.step_array.to_numpy()))
    rho = sim.mat_rho[s.mat.to_numpy()[nw:n]][:, None]
    coef = 4.0 / (params["lam"] * params["n0_lap"]) * dt
    pos = keep["pos"].astype(np.float64)
    vel = keep["vel"].astype(np.float64)
    args = (nw, n, *seen["lists"], pos, keep["mu"].astype(np.float64), keep["wnear"],
            s.wall_normal.to_numpy().astype(np.float64), s.wall_depth.to_numpy().astype(np.float64))
    re, l0 = float(params["re_l"]), float(params["l0"])
    b = rho * (vel[nw:n] + dt * keep["acc"][nw:n])

    def residual(x):
        K, D = _reference_rows(*args, x, re, l0)
        r = b - (rho * x[nw:n] + coef * K)
        return np.sqrt((r * r / (rho + coef * D)).sum())

    ref = residual(vel)
    assert ref > 0
    for name in ("cold", "warm"):
        x = seen[name][1].astype(np.float64)
        assert residual(x) < 2.0 * imp.tolerance * ref, name
    (k_cold, _, took_cold), (k_warm, _, took_warm) = seen["cold"], seen["warm"]
    assert took_cold == 0 and took_warm == 1
    assert k_warm <= 0.6 * k_cold, (k_warm, k_cold)
