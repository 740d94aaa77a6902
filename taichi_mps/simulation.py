"""The simulation: owns the particle state and the cell grid, and is the one place that knows the order
of a WC-MPS step (see physics/integrate.py for the scheme)."""
import math
import time

import numpy as np

from .errors import Diverged
from .physics import integrate, pore_pressure, shifting, step
from .physics.eos import GAMMA
from .physics.emitters import Emitters
from .physics.fields import ParticleState
from .physics.grid import REACH, CellGrid
from .physics.neighbours import SKIN, NeighbourLists
from .physics.implicit_viscosity import ImplicitViscosity
from .physics.initial import default_sound_speed, hydrostatic_start, hydrostatic_walls
from .physics.kernel import lattice_constants, vertical_compression_gain
from .physics.params import STEP_LAYOUT, pack_step
from .physics.rheology import BINGHAM, material_tables, pore_fluid_index
from .physics.settling import Settling

CLEARANCE = 0.1         # of l0: least distance a particle keeps from a wall face
# Sorting the particles by cell (memory locality; it also drops removed particles) forces a list
# rebuild, so it waits for one that is near anyway: at least REORDER_EVERY steps after the last sort,
# once the particles have used REORDER_MOTION of the lists' skin, and at the latest every REORDER_MAX
# steps (a scene near rest, whose lists would otherwise live on, still gets its removed slots back)
REORDER_EVERY = 16
REORDER_MOTION = 0.5
REORDER_MAX = 256


class Simulation:
    def __init__(self, scene, particles, extra_capacity=0):
        self.scene = scene
        self.particles = particles
        cfg = scene.solver
        self.cfg = cfg
        l0 = scene.spacing
        self.l0 = l0
        self.re_n = cfg["support_radius"] * l0
        self.re_l = cfg["laplacian_radius"] * l0
        self.n0, _ = lattice_constants(cfg["support_radius"])
        self.n0_lap, lam = lattice_constants(cfg["laplacian_radius"])
        self.lam = lam * l0 * l0
        self.c0 = cfg["sound_speed"] or default_sound_speed(scene, particles)
        names = particles.material_names
        mats = [scene.materials[m] for m in names]
        self.mat_rho = np.array([m["density"] for m in mats])
        self.rheology = material_tables(mats)
        self.mu_max = float(self.rheology[4].max())
        self.gravity = np.array(scene.gravity, float)
        self.dmin, self.dmax = particles.domain_min, particles.domain_max

        pos = particles.position
        wall_pos, wall_depth = particles.wall_position, particles.wall_depth
        if cfg["start"] == "hydrostatic" and len(pos):
            gain = vertical_compression_gain(cfg["support_radius"])
            pos, runs = hydrostatic_start(pos, self.mat_rho[particles.material], l0, self.gravity[1], self.c0,
                                          gain)
            wall_pos, wall_depth = hydrostatic_walls(runs, l0, wall_pos, particles.wall_normal, wall_depth)
        nw = len(particles.wall_position)
        self.capacity = nw + len(pos) + int(extra_capacity)
        self.has_sand = bool((self.rheology[0] == BINGHAM).any())
        implicit = self._viscosity_is_implicit()
        # the viscous term in the pressure-gradient pass (pressure.py), two neighbour passes a step
        # instead of three: for an explicit viscous term of viscosities that stay put (the pass reads
        # its neighbours' mu, which the yield stress would rewrite in that same pass) on one support
        self.fused = not implicit and not self.has_sand and self.re_n == self.re_l
        # one viscosity for every material: the fused pass takes mu lap(u) from the plain sum, without
        # the harmonic mean of eq 8 per pair (which is then mu itself)
        self.uniform_viscosity = self.fused and len(set(self.rheology[1].tolist())) == 1
        self.state = ParticleState(self.capacity, nw, len(names), fused=self.fused, implicit=implicit)
        self.state.upload(wall_pos, particles.wall_normal, wall_depth,
                          particles.wall_layer, pos, particles.velocity, particles.material,
                          self.mat_rho, self.rheology)
        lo = np.minimum(self.dmin, particles.wall_position.min(axis=0) if nw else self.dmin)
        hi = np.maximum(self.dmax, particles.wall_position.max(axis=0) if nw else self.dmax)
        list_radius = max(self.re_n, self.re_l) + SKIN * l0
        self.grid = CellGrid(lo, hi, list_radius / REACH, self.capacity, particles.periodic_x,
                             (self.dmin[0], self.dmax[0]), deterministic=cfg.get("deterministic", False))
        words = 4 if self.state.np_real == np.float64 else 2     # a 2-vector's words, for the reorder
        self.lists = NeighbourLists(self.capacity, list_radius, null=self.state.null, scratch_words=words)
        self._moved = math.inf          # largest displacement since the lists were built (inf: rebuild)
        self.list_motion_bound = 0.5 * SKIN * l0      # the displacement a list allows (half its skin)
        self.shifting = float(cfg["particle_shifting"])     # physics/shifting.py; 0: off
        self.reordered_at = 0           # the step of the last sort by cell
        # the water table of submerged sand (pore_pressure.py): one column per spacing
        import taichi as ti
        self.pore_mat = pore_fluid_index(names, scene.materials)
        self.col_x0 = float(lo[0])
        self.ncol = int(math.ceil((hi[0] - lo[0]) / l0)) + 1
        self.water_top = ti.ndarray(self.state.real, self.ncol)
        self.sand_top = ti.ndarray(self.state.real, self.ncol)     # the sand's surface, same columns
        # pockets of pore fluid trapped in submerged sand rise out of it, and sand suspended in the
        # pore fluid sinks through it (settling.py)
        self.settling = None
        if self.gravity.any():
            self.settling = Settling.make(self.capacity, l0, self.pore_mat, self.rheology[0],
                                          [m.get("settling_velocity", 0.0) for m in mats])
        self.time = 0.0
        self.steps = 0
        self.removed = 0
        self.limit_steps = {}
        self.umax = float(np.linalg.norm(particles.velocity, axis=1).max()) if len(pos) else 0.0
        self.amax = float(np.linalg.norm(self.gravity))
        self.max_mach = 0.0
        self.step_seconds = 0.0
        self.first_step_seconds = 0.0
        self.profile = False
        self.emitters = Emitters(scene, names)
        self.implicit = None
        if implicit:
            self.implicit = ImplicitViscosity(self.capacity, self.state.real)
        self.phase_seconds = {}
        self.refresh()

    # ------------------------------------------------------------ the step

    @property
    def step_array(self):
        """The same constants packed for params.step_params (uploaded once; dt goes as a scalar)."""
        if getattr(self, "_step_array", None) is None:
            import taichi as ti
            self._step_array = ti.ndarray(self.state.real, len(STEP_LAYOUT))
            self._step_array.from_numpy(pack_step(self._param_values(), self.state.np_real))
        return self._step_array

    def _param_values(self):
        c = self.cfg
        return dict(l0=self.l0, re_n=self.re_n, re_l=self.re_l, n0=self.n0, n0_lap=self.n0_lap,
                    lam=self.lam, c0=self.c0, gamma=GAMMA, bulk=c["bulk_viscosity"],
                    hyper=c["hyperviscosity"] * self.c0 * self.l0 ** 3,
                    hyper_granular=c["granular_hyperviscosity"] * self.c0 * self.l0 ** 3,
                    coll_dist=c["collision_distance"] * self.l0, restitution=c["restitution"],
                    gravity=tuple(self.gravity), no_slip=int(c["wall_slip"] == "no-slip"),
                    implicit=int(self.implicit is not None),
                    yield_stress=int((self.rheology[0] == BINGHAM).any()),
                    dmin=tuple(self.dmin), dmax=tuple(self.dmax),
                    clearance=CLEARANCE * self.l0, pore_mat=self.pore_mat,
                    pore_rho=float(self.mat_rho[self.pore_mat]) if self.pore_mat >= 0 else 0.0,
                    col_x0=self.col_x0, ncol=self.ncol,
                    sand_corrected=int(c["submerged_sand_gradient"] == "corrected"))

    def time_step(self):
        mu = 0.0 if self.implicit is not None else self.mu_max
        lim = integrate.time_step_limits(self.l0, self.c0, self.umax, self.amax, self.mat_rho.min(), mu,
                                         self.cfg)
        name = min(lim, key=lim.get)
        return lim[name], name

    def step(self, dt_cap=math.inf):
        """Advance one step of at most dt_cap; returns the step taken."""
        dt, name = self.time_step()
        if dt_cap < dt:
            dt, name = dt_cap, "output"
        self.limit_steps[name] = self.limit_steps.get(name, 0) + 1
        t0 = time.perf_counter()
        s, g = self.state, self.grid
        mark = self._phase_clock()
        if self.reorder_due():
            self.reorder()
        nw, n = s.n_wall, s.n
        if self._moved > self.list_motion_bound:
            self.build_lists()
        mark("neighbour search")
        L, A = self.lists, self.step_array
        step.predictor(g.info, A, dt, nw, n, L.nbr, L.first, s.pos, s.vel, s.mat, s.mat_kind, s.mat_rho, s.mu,
                       s.wnear, s.wall_normal, s.wall_depth, s.lap, s.lap_next, s.slip, s.acc, s.stats,
                       self.fused)
        if not self.fused:
            s.lap, s.lap_next = s.lap_next, s.lap
        if self.implicit is not None:
            mark("viscosity and rheology")
            self.implicit.solve(g, L, A, s, dt)
        mark("viscosity and rheology")
        # the passes at r* need lists good for the predictor's motion too
        rebuilt = self._moved + s.stats[integrate.STAT_PREDICTED] > self.list_motion_bound
        if rebuilt:
            self.build_lists()
            L = self.lists
            mark("neighbour search")
        self._pressure(dt)
        mark("number density and pressure")
        if self.has_sand:
            pore_pressure.sand_surface(A, dt, nw, n, s.pos, s.vel, s.mat, s.mat_kind, s.mat_rho, s.p, self.water_top,
                                       self.sand_top)
        step.corrector(g.info, A, dt, nw, n, L.nbr, L.first, s.pos, s.vel, s.acc, s.mat, s.mat_rho, s.p, s.q,
                       s.dvel, s.mu, s.mat_kind, s.mat_mu, s.mat_coh, s.mat_tan, s.mat_cap, s.mat_inertial,
                       self.water_top, s.wnear, s.wall_normal, s.wall_depth, self.sand_top, s.stats, s.lap,
                       s.lap_next, s.slip, self.fused, self.uniform_viscosity)
        if self.fused:
            s.lap, s.lap_next = s.lap_next, s.lap
        shifted = 0.0
        if self.shifting > 0.0:
            shifted = shifting.shift(g.info, A, dt, nw, n, L.nbr, L.first, s.pos, s.vel, s.mat, s.mat_kind,
                                     self.sand_top, self.shifting, s.dvel)
        st = s.stats
        mark("pressure gradient and integration")
        elapsed = time.perf_counter() - t0
        self.step_seconds += elapsed
        if self.steps == 0:
            self.first_step_seconds = elapsed
        self._moved = shifted + (float(st[integrate.STAT_CORRECTED]) if rebuilt else
                                 self._moved + float(st[integrate.STAT_MOVED]))
        if self.settling is not None:
            self._settle(dt)
        if self.emitters and self.emitters.emit(s, self.time, dt):
            self.positions_changed()        # new particles: the lists must include them
        self.time += dt
        self.steps += 1
        self.umax, self.amax = float(st[integrate.STAT_SPEED]), float(st[integrate.STAT_ACCEL])
        self.removed = int(round(st[integrate.STAT_REMOVED]))
        self.max_mach = max(self.max_mach, self.umax / self.c0)
        if st[integrate.STAT_BAD] > 0 or self.umax > self.cfg["divergence_speed"] * self.c0:
            raise Diverged(self.diagnose(int(st[integrate.STAT_BAD])))
        return dt

    def _settle(self, dt):
        """The settling exchanges that are due after a step of dt (settling.py): materials only, no
        particle moves, so the lists stay valid (they are rebuilt first if the step outran them)."""
        due = self.settling.advance(dt)
        if due:
            if self._moved > self.list_motion_bound:
                self.build_lists()
            self.settling.run(self.grid.info, self.step_array, self.state, self.lists, due)

    def _viscous_is_stiff(self):
        """True when the explicit viscous limit would be below the acoustic one."""
        c = self.cfg
        return c["viscous_number"] * self.mat_rho.min() * self.l0 ** 2 / max(self.mu_max, 1e-300) < \
            c["courant"] * self.l0 / self.c0

    def _viscosity_is_implicit(self):
        mode = self.cfg["viscous_solver"]
        return mode == "implicit" or (mode == "auto" and self._viscous_is_stiff())

    def _phase_clock(self):
        """With ``self.profile`` set, a function that syncs the device and adds the time since its last
        call to ``self.phase_seconds[name]`` (for bench/run.py); otherwise a no-op."""
        if not self.profile:
            return lambda name: None
        import taichi as ti
        last = [time.perf_counter()]

        def mark(name):
            ti.sync()
            now = time.perf_counter()
            self.phase_seconds[name] = self.phase_seconds.get(name, 0.0) + now - last[0]
            last[0] = now
        return mark

    def _pressure(self, dt):
        s, g, L, A = self.state, self.grid, self.lists, self.step_array
        if self.pore_mat >= 0:
            pore_pressure.water_table(A, dt, s.n_wall, s.n, s.pos, s.mat, self.water_top)
        step.number_density_and_pressure(g.info, A, dt, s.n_wall, s.n, L.nbr, L.first,
                                         s.pos, s.vel, s.mat, s.mat_rho, s.wall_layer, s.p, s.q, s.wnear,
                                         s.wall_normal, s.wall_depth, s.slip)

    def refresh(self):
        """Number density and pressure at the current positions (before the first step)."""
        self.build_lists()
        self._pressure(0.0)

    def positions_changed(self):
        """Call after setting the particle arrays from outside the step (a restored checkpoint): the
        neighbour lists are rebuilt before the next pass."""
        self._moved = math.inf

    def set_list_motion(self, moved):
        """The displacement since the neighbour lists were built (a restored checkpoint's)."""
        self._moved = moved

    def build_lists(self):
        """The cell grid and the neighbour lists at the current positions."""
        s = self.state
        self.grid.build(s.pos, s.mat, s.n)
        self.lists.build(self.grid, s.pos, s.mat, s.n_wall, s.n)
        self._moved = 0.0

    def reorder_due(self):
        """Whether this step starts with a sort by cell (REORDER_EVERY, REORDER_MOTION, REORDER_MAX)."""
        since = self.steps - self.reordered_at
        return since >= REORDER_MAX or (since >= REORDER_EVERY
                                        and self._moved > REORDER_MOTION * self.list_motion_bound)

    def reorder(self):
        """Sort the moving particles by cell (and drop removed ones); kernels only, no host copy
        but the one live count."""
        s = self.state
        self.reordered_at = self.steps
        self.grid.build(s.pos, s.mat, s.n, first=s.n_wall)
        live = self.grid.live_count()
        # the lists' storage is free until they are rebuilt, right after: the sort's scratch
        s.reorder(self.grid.order, live, self.lists.nbr)
        self.lists.reorder(self.grid.order, s.n_wall, live)
        self.positions_changed()            # the particles moved to other slots

    # ------------------------------------------------------------ reporting

    def bytes_per_particle(self):
        """Device memory per particle slot: the particle arrays, the cell grid and the neighbour lists
        (the implicit solve's scratch vectors too, where it is on)."""
        b = self.state.bytes_per_particle() + self.grid.bytes_per_particle() + self.lists.bytes_per_particle()
        if self.implicit is not None:
            b += self.implicit.bytes_per_particle(self.lists.slots_per_particle())
        if self.settling is not None:
            b += self.settling.bytes_per_particle()
        return b

    @property
    def fluid_count(self):
        return int((self.state.mat.to_numpy()[self.state.n_wall:self.state.n] >= 0).sum())

    def diagnose(self, bad):
        """When, where and what to change, for a run that blew up."""
        a = self.state.moving_arrays()
        speed = np.linalg.norm(a["velocity"], axis=1)
        nonfinite = ~np.isfinite(speed) | ~np.all(np.isfinite(a["position"]), axis=1)
        k = int(np.nonzero(nonfinite)[0][0]) if nonfinite.any() else int(np.nanargmax(speed))
        name = self.particles.material_names[a["material"][k]] if a["material"][k] >= 0 else "?"
        x, y = a["position"][k]
        what = "NaN or infinite velocity" if bad else f"speed {speed[k]:.3g} m/s above " \
               f"{self.cfg['divergence_speed']:g} c0 = {self.cfg['divergence_speed'] * self.c0:.3g} m/s"
        causes = []
        if self.max_mach > 0.1:
            causes.append(f"the flow reached {self.max_mach:.2f} c0, above the weakly-compressible limit "
                          f"0.1 c0: raise solver.sound_speed (now {self.c0:.3g} m/s)")
        if np.isfinite([x, y]).all() and self.wall_distance_of([x, y]) < 0.5 * self.l0:
            causes.append("the particle was pressed against a wall: refine scene.spacing near it, or "
                          "lower solver.courant")
        if a["material"][k] >= 0 and self.rheology[0][a["material"][k]] == BINGHAM and self.implicit is None:
            causes.append(f"the stiff viscosity of unyielded {name} (cap {self.mu_max:g} Pa s) in an explicit "
                          "viscous step: set solver.viscous_solver = \"implicit\" (or lower max_viscosity)")
        causes.append(f"a time step too large for the forces: lower solver.courant (now "
                      f"{self.cfg['courant']:g}) or solver.acceleration_number")
        return (f"diverged at t = {self.time:.6g} s (step {self.steps}): {what} for a {name} particle at "
                f"({x:.4g}, {y:.4g}) m. Likely: " + "; or ".join(causes) + ".")

    def wall_distance_of(self, x):
        d = self.particles.face_distance(np.asarray([x]))
        return float(d[0]) if len(d) else math.inf
