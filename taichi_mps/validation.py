"""Validation cases: run a bundled scene in-process, measure, and compare with its reference.

Each case returns a dict of measured quantities, reference values and errors; the tests assert on
them and `docs/make_validation.py` turns them into docs/validation.md with figures.
"""
import csv
import math
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parent.parent / "scenes"
REFERENCE = Path(__file__).resolve().parent.parent.parent / "shared" / "reference"


def run(scene_name, out_dir, overrides=(), prepare=None):
    """Run a bundled scene (no video) into out_dir; returns (scene, out_dir). ``prepare(scene,
    particles)``, if given, may set the built particles' initial state (an analytical velocity field)."""
    from .cli import init_taichi
    from .scene.build import build_particles
    from .scene.load import load_scene
    scene = load_scene(SCENES / f"{scene_name}.toml", list(overrides))
    init_taichi("cpu", scene.solver["precision"])
    from .runner import run_scene
    particles = build_particles(scene)
    if prepare is not None:
        prepare(scene, particles)
    code = run_scene(scene, particles, out_dir, video=False, quiet=True)
    if code != 0:
        raise RuntimeError(f"{scene_name} ended with exit code {code}")
    return scene, Path(out_dir)


def read_probes(out_dir):
    with open(Path(out_dir) / "probes.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def snapshots(out_dir):
    for f in sorted((Path(out_dir) / "snapshots").glob("*.npz")):
        yield np.load(f)


# ---------------------------------------------------------------- hydrostatics

HYDROSTATIC_WINDOW = 0.2     # [s] the end of the run over which a probe's pressure is averaged
HYDROSTATIC_SAMPLING = 0.01  # [s] the probes' output interval there (the tank rings at about 0.05 s)


def column_surface(position, l0):
    """The free surface of fluid at rest: the mean over the lattice columns of the top particle's
    centre plus half a spacing (one particle lifted off the surface does not move it)."""
    from .physics.initial import lattice_column
    col = lattice_column(position[:, 0], l0)
    order = np.lexsort((position[:, 1], col))
    last = np.r_[np.nonzero(np.diff(col[order]))[0], len(order) - 1]
    return float(position[order[last], 1].mean()) + 0.5 * l0


def settled_pressure(probes, name):
    """A pressure probe's mean over the last HYDROSTATIC_WINDOW of a run at rest (see hydrostatic)."""
    late = probes["time"] >= probes["time"][-1] - HYDROSTATIC_WINDOW
    return float(np.mean(probes[name][late]))


def hydrostatic(out_dir, overrides=()):
    """Tank at rest: pressure at depth against rho g h, and the largest speed against sqrt(g H).
    The pressure is a probe's mean over the last HYDROSTATIC_WINDOW of the run: a weakly
    compressible tank rings acoustically about its rest state, and a single sample reads the phase
    of the ringing (+-1.5 % at 20 mm under the start that left the walls uncompressed, docs/method.md).
    h is taken below column_surface."""
    scene, out = run("hydrostatic", out_dir, [f"output.every={HYDROSTATIC_SAMPLING}"] + list(overrides))
    z = np.load(out / "final.npz")
    g = -scene.gravity[1]
    rho = scene.materials["water"]["density"]
    surface = column_surface(z["position"], scene.spacing)
    depth0 = scene.fluids[0]["max"][1] - scene.fluids[0]["min"][1]
    probes = read_probes(out)
    rows = []
    for p in scene.probes:
        if p["kind"] == "pressure":
            expected = rho * g * (surface - p["position"][1])
            measured = settled_pressure(probes, p["name"])
            rows.append({"depth": surface - p["position"][1], "measured": measured, "expected": expected,
                         "error": measured / expected - 1.0})
    speed = float(np.linalg.norm(z["velocity"], axis=1).max())
    return {"pressures": rows, "max_speed": speed, "speed_scale": math.sqrt(g * depth0),
            "speed_ratio": speed / math.sqrt(g * depth0), "time": float(probes["time"][-1])}


def stratified(out_dir, overrides=()):
    """Light over heavy at rest: pressure against g sum rho_k h_k, and a flat interface. The
    pressure and the surface are read as in hydrostatic."""
    scene, out = run("stratified", out_dir, [f"output.every={HYDROSTATIC_SAMPLING}"] + list(overrides))
    z = np.load(out / "final.npz")
    names = list(z["material_names"])
    g = -scene.gravity[1]
    layers = sorted(scene.fluids, key=lambda f: -f["max"][1])     # top first
    pos, mat = z["position"], z["material"]
    surface = column_surface(pos, scene.spacing)
    light = names.index(layers[0]["material"])
    heavy = names.index(layers[1]["material"])
    # the interface: midway between the lowest light and the highest heavy particle of each column
    l0 = scene.spacing
    col = np.rint(pos[:, 0] / l0 - 0.5).astype(int)
    heights = []
    for c in np.unique(col):
        lo = pos[(col == c) & (mat == light), 1]
        hi = pos[(col == c) & (mat == heavy), 1]
        if len(lo) and len(hi):
            heights.append(0.5 * (lo.min() + hi.max()))
    heights = np.array(heights)
    interface = float(np.median(heights))
    probes = read_probes(out)
    rows = []
    rho_l = scene.materials[layers[0]["material"]]["density"]
    rho_h = scene.materials[layers[1]["material"]]["density"]
    for p in scene.probes:
        if p["kind"] == "pressure":
            y = p["position"][1]
            if y >= interface:
                expected = rho_l * g * (surface - y)
            else:
                expected = g * (rho_l * (surface - interface) + rho_h * (interface - y))
            measured = settled_pressure(probes, p["name"])
            rows.append({"depth": surface - y, "measured": measured, "expected": expected,
                         "error": measured / expected - 1.0})
    return {"pressures": rows, "interface_spread": float(heights.max() - heights.min()),
            "interface": interface, "spacing": l0}


# ---------------------------------------------------------------- dam break

def body_front(pos, l0, gap=2.0):
    """Leading edge of the contiguous water body: walking along x from the back, the first gap wider
    than ``gap`` spacings ends it (single particles sliding ahead, an unresolved film, are left out)."""
    x = np.sort(pos[:, 0])
    jumps = np.nonzero(np.diff(x) > gap * l0)[0]
    return float(x[jumps[0]] if len(jumps) else x[-1]) + 0.5 * l0


def dam_break(out_dir, overrides=(), reference=None):
    """Surge front Z = z/a against Martin & Moyce (1952) for T = t sqrt(2g/a) <= 3, and the residual
    height at the back wall against time."""
    scene, out = run("dam_break", out_dir, ["output.snapshots=true", *overrides])
    a = scene.fluids[0]["max"][0] - scene.fluids[0]["min"][0]
    x0 = scene.fluids[0]["min"][0]
    g = -scene.gravity[1]
    l0 = scene.spacing
    times, body, tip = [], [], []
    for s in snapshots(out):
        times.append(float(s["time"]))
        body.append(body_front(s["position"], l0) - x0)
        tip.append(float(s["position"][:, 0].max()) + 0.5 * l0 - x0)
    T = np.array(times) * math.sqrt(2 * g / a)
    probes = read_probes(out)
    cmp_rows = compare_martin_moyce(T, np.array(body) / a, reference)
    H = scene.fluids[0]["max"][1] - scene.fluids[0]["min"][1]
    return {"T": T, "Z": np.array(body) / a, "Z_tip": np.array(tip) / a, "comparison": cmp_rows,
            "max_error": max(abs(r["error"]) for r in cmp_rows),
            "height_T": probes["time"] * math.sqrt(2 * g / a),
            "height": (probes["height_back_wall"] + 0.5 * l0) / H, "a": a, "H": H, "spacing": l0}


def compare_martin_moyce(T, Z, reference=None):
    """The surge front Z(T) against the experiment's points with T <= 3 that the run reaches: one row
    (series, T, Z_exp, Z_sim, error) each, Z_sim interpolated at the experiment's T."""
    rows = []
    for series, Tr, Zr in load_martin_moyce(reference):
        if Tr <= 3.0 and Tr <= T[-1]:
            Zs = float(np.interp(Tr, T, Z))
            rows.append({"series": series, "T": Tr, "Z_exp": Zr, "Z_sim": Zs, "error": Zs / Zr - 1.0})
    return rows


def load_martin_moyce(path=None):
    path = Path(path) if path else REFERENCE / "martin_moyce_1952.csv"
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or line.startswith("series"):
                continue
            s, t, z = line.strip().split(",")
            rows.append((s, float(t), float(z)))
    return rows


# ---------------------------------------------------------------- channel flows

def poiseuille(out_dir, overrides=(), scene_name="poiseuille"):
    """Steady plane Poiseuille profile against g y (L - y) / (2 nu): L2 error relative to the peak."""
    scene, out = run(scene_name, out_dir, overrides)
    z = np.load(out / "final.npz")
    names = list(z["material_names"])
    wall_y = sorted({p[1] for w in scene.walls for p in w["points"]})
    y0, L = wall_y[0], wall_y[-1] - wall_y[0]
    y = z["position"][:, 1] - y0
    u = z["velocity"][:, 0]
    g = scene.gravity[0]
    mus = np.array([scene.materials[m]["viscosity"] for m in names])[z["material"]]
    rhos = np.array([scene.materials[m]["density"] for m in names])[z["material"]]
    exact = layered_poiseuille(y, L, g, scene, names)
    peak = float(np.max(np.abs(exact)))
    err = float(np.sqrt(np.mean((u - exact) ** 2)) / peak)
    out_d = {"y": y, "u": u, "exact": exact, "L2_error": err, "peak": peak, "L": L,
             "mu": mus, "rho": rhos}
    if len(scene.fluids) > 1:
        h = interface_height(scene) - y0
        near = np.abs(y - h) < scene.spacing
        ui = float(np.mean(u[near]))
        ue = float(layered_poiseuille(np.array([h]), L, g, scene, names)[0])
        out_d.update({"interface": h, "u_interface": ui, "u_interface_exact": ue,
                      "interface_error": ui / ue - 1.0})
    return out_d


def interface_height(scene):
    tops = sorted(f["max"][1] for f in scene.fluids)
    return tops[0]


def layered_poiseuille(y, L, g, scene, names):
    """Steady velocity of layered fluids between no-slip plates at 0 and L, driven by body force g:
    mu(y) du/dy = tau(y) = rho g (c - y) for equal densities, with c fixed by u(L) = 0 (numerically,
    by quadrature on a fine grid)."""
    fl = sorted(scene.fluids, key=lambda f: f["min"][1])
    y0 = min(p[1] for w in scene.walls for p in w["points"])
    bounds = [f["max"][1] - y0 for f in fl]
    mus = [scene.materials[f["material"]]["viscosity"] for f in fl]
    rho = scene.materials[fl[0]["material"]]["density"]
    s = np.linspace(0.0, L, 20001)
    mu_s = np.array([mus[min(np.searchsorted(bounds, v, side="right"), len(mus) - 1)] for v in s])
    inv = 1.0 / mu_s
    # u(L) = rho g (c I0 - I1) = 0 with I0 = int 1/mu, I1 = int s/mu
    i0 = np.trapezoid(inv, s)
    i1 = np.trapezoid(s * inv, s)
    c = i1 / i0
    integrand = rho * g * (c - s) * inv
    u_s = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(s))])
    return np.interp(y, s, u_s)


# ---------------------------------------------------------------- rheology

def bingham_profile(s, y_p, u_p, rho_g, mu_b):
    """Bingham plane Poiseuille at distance s from the centre line: a plug of half-width y_p moving at
    u_p, parabolic shear layers outside it."""
    return u_p - rho_g / (2 * mu_b) * np.maximum(s - y_p, 0.0) ** 2


def fit_plug(s, u):
    """Plug half-width and speed fitted to a measured (s, u) profile: for each trial y_p, u_p and the
    curvature k of u = u_p - k max(s - y_p, 0)^2 by least squares; the y_p of least residual wins."""
    best = None
    for y_p in np.linspace(0.0, s.max(), 400):
        A = np.column_stack([np.ones_like(s), -np.maximum(s - y_p, 0.0) ** 2])
        coef, *_ = np.linalg.lstsq(A, u, rcond=None)
        res = float(np.sum((A @ coef - u) ** 2))
        if best is None or res < best[0]:
            best = (res, y_p, coef[0])
    return best[1], best[2]


def bingham_channel(out_dir, overrides=()):
    """Bingham plane Poiseuille (phi = 0, c = tau_y): plug half-width y_p = tau_y / (rho g) and plug
    speed rho g (h - y_p)^2 / (2 mu_B) against the fit of the measured profile (fit_plug)."""
    scene, out = run("bingham_channel", out_dir, overrides)
    z = np.load(out / "final.npz")
    m = scene.materials["paste"]
    rho, g, mu_b, tau = m["density"], scene.gravity[0], m["viscosity"], m["cohesion"]
    f = scene.fluids[0]
    h = 0.5 * (f["max"][1] - f["min"][1])
    centre = 0.5 * (f["max"][1] + f["min"][1])
    y_p = tau / (rho * g)
    u_plug = rho * g * (h - y_p) ** 2 / (2 * mu_b)
    y, u = z["position"][:, 1], z["velocity"][:, 0]
    s = np.abs(y - centre)
    fit_yp, fit_up = fit_plug(s, u)
    inside = s < 0.7 * y_p
    return {"h": h, "y_p": y_p, "u_plug": u_plug, "bingham_number": tau * h / (mu_b * u_plug),
            "fit_y_p": fit_yp, "fit_u_plug": fit_up, "plug_width_error": fit_yp / y_p - 1.0,
            "plug_speed_error": fit_up / u_plug - 1.0,
            "plug_rigidity": float(u[inside].std() / u_plug) if inside.any() else math.nan,
            "s": s, "u": u, "rho_g": rho * g, "mu_b": mu_b}


def bagnold_inertial_number(theta, m):
    """The one inertial number of steady uniform flow down an incline at theta: mu(I) = tan(theta),
    I = I0 (tan theta - tan phi) / (tan phi + delta_mu - tan theta). ``m``: the material's scene table."""
    if not m.get("grain_size"):
        raise ValueError("Bagnold's profile needs the mu(I) law: a grain_size > 0")
    t, mu_s, rise = math.tan(theta), math.tan(math.radians(m["friction_angle"])), m["friction_rise"]
    if not mu_s < t < mu_s + rise:
        raise ValueError("no steady flow: the incline must lie between the static and the largest friction")
    return m["inertial_number_scale"] * (t - mu_s) / (mu_s + rise - t)


def inertial_friction(inertial, m):
    """mu(I) = tan(phi) + delta_mu I / (I0 + I) of a material with a grain size (rheology.py)."""
    return (math.tan(math.radians(m["friction_angle"])) + m["friction_rise"] * inertial /
            (m["inertial_number_scale"] + inertial))


def bagnold_velocity(y, depth, theta, m, g):
    """Steady uniform flow of a mu(I) material (rheology.py, mu_B = c = 0) down a no-slip incline at
    theta, depth H: u(y) = (2/3) (I / d) sqrt(rho g cos(theta) / rho_g) (H^1.5 - (H - y)^1.5) with I
    from bagnold_inertial_number (Bagnold's profile; GDR MiDi 2004)."""
    scale = 2.0 / 3.0 * bagnold_inertial_number(theta, m) / m["grain_size"] * math.sqrt(
        m["density"] * g * math.cos(theta) / m["grain_density"])
    return scale * (depth ** 1.5 - np.clip(depth - np.asarray(y, float), 0.0, None) ** 1.5)


INCLINE_WINDOW = 0.4    # the last fraction of the run over which the incline's profile is averaged


def granular_incline(out_dir, overrides=(), angle=None, from_rest=False):
    """Bagnold flow down an incline (scenes/granular_incline.toml, tilted to ``angle`` degrees if
    given): the layer starts at the analytical profile (bagnold_velocity), or at rest, and must keep
    or reach it. A friction off by e changes the layer's mean speed by about e g cos(theta) per second
    until its profile has adjusted, so the drift over a short run measures the rheology: without the
    rise of friction with I the layer accelerates at g (sin theta - cos theta tan phi), 0.9 m/s^2 at
    25 deg. Measured by incline_profile."""
    if angle is not None:
        t = math.radians(angle)
        overrides = [*overrides, f"scene.gravity=[{9.81 * math.sin(t):.6f}, {-9.81 * math.cos(t):.6f}]"]

    def start(scene, particles):
        theta, g, f, m = _incline(scene)
        particles.velocity[:, 0] = bagnold_velocity(particles.position[:, 1] - f["min"][1],
                                                    f["max"][1] - f["min"][1], theta, m, g)
    scene, out = run("granular_incline", out_dir, overrides, prepare=None if from_rest else start)
    return incline_profile(scene, out)


def _incline(scene):
    """(theta, |g|, the layer's fluid region, its material) of an incline scene."""
    gx, gy = scene.gravity
    f = scene.fluids[0]
    return math.atan2(gx, -gy), math.hypot(gx, gy), f, scene.materials[f["material"]]


def incline_profile(scene, out):
    """A finished incline run's profile, averaged in ten depth bins over the last INCLINE_WINDOW of the
    run, against Bagnold's at the layer's depth after the hydrostatic start: the errors relative to
    Bagnold's surface speed (rms over depth, at the surface), the profile's exponent
    (profile_exponent), and the friction the profile implies.
    That last is tan(theta) - mu(s I), s the least-squares scale of the measured profile to Bagnold's
    (u is proportional to I): where the layer is steady, its friction is tan(theta) at the inertial
    number s I, so this is how much the model's friction exceeds mu(I) there; the same measure at every
    angle, where the speed moves 16 % per 0.01 of friction at 25 deg and 29 % at 22."""
    theta, g, f, m = _incline(scene)
    l0 = scene.spacing
    snaps = list(snapshots(out))
    t_end = float(snaps[-1]["time"])
    late = [z for z in snaps if float(z["time"]) >= (1.0 - INCLINE_WINDOW) * t_end]
    base = f["min"][1]
    depth = float(np.mean([z["position"][:, 1].max() for z in late])) - base + 0.5 * l0
    edges = base + np.linspace(0.0, depth, 11)
    y = 0.5 * (edges[:-1] + edges[1:])
    u = np.mean([[z["velocity"][(z["position"][:, 1] >= a) & (z["position"][:, 1] < b), 0].mean()
                  for a, b in zip(edges[:-1], edges[1:])] for z in late], axis=0)
    exact = bagnold_velocity(y - base, depth, theta, m, g)
    surface = float(bagnold_velocity(depth, depth, theta, m, g))
    scale = float(u @ exact / (exact @ exact))
    excess = math.tan(theta) - inertial_friction(scale * bagnold_inertial_number(theta, m), m)
    return {"y": y - base, "u": u, "exact": exact, "depth": depth, "surface_speed": surface, "material": m,
            "theta": theta, "g": g, "time": t_end,
            "rms_error": float(np.sqrt(np.mean((u - exact) ** 2)) / surface),
            "surface_error": float(u[-1] / exact[-1] - 1.0), "friction_error": float(excess), "exponent": profile_exponent(y - base, u, depth)}


def profile_exponent(y, u, depth):
    """The n of the best least-squares fit u = A (H^n - (H - y)^n), n in [1, 3]: 1.5 for Bagnold's
    profile, 2 for a Newtonian film's parabola."""
    best = None
    for n in np.linspace(1.0, 3.0, 401):
        b = depth ** n - (depth - np.asarray(y, float)) ** n
        res = float(np.sum((u - (u @ b / (b @ b)) * b) ** 2))
        if best is None or res < best[0]:
            best = (res, float(n))
    return best[1]


def lube_runout(a):
    """Runout (L - L0)/L0 of a 2-D granular column collapse of aspect ratio a = H/L0: 1.2 a below
    a = 2.3, 1.9 a^(2/3) above (Lube et al. 2005; Lajeunesse et al. 2005 in a quasi-2D channel)."""
    return 1.2 * a if a < 2.3 else 1.9 * a ** (2.0 / 3.0)


def settling_times(times, fronts, speeds, front_tolerance, rest_speed):
    """(when the front last came within ``front_tolerance`` of its final place and stayed, when the
    largest speed last fell below ``rest_speed`` and stayed) from a run's outputs in time order; the
    second is nan if the last output still moves."""
    times, fronts, speeds = (np.asarray(a, float) for a in (times, fronts, speeds))
    away = np.nonzero(np.abs(fronts - fronts[-1]) > front_tolerance)[0]
    front_stop = times[away[-1] + 1] if len(away) else times[0]
    moving = np.nonzero(speeds >= rest_speed)[0]
    if len(moving) and moving[-1] == len(times) - 1:
        return float(front_stop), math.nan
    return float(front_stop), float(times[moving[-1] + 1] if len(moving) else times[0])


COLLAPSE_END = 8.0      # of sqrt(H/g): when a collapse is judged (see granular_collapse)
# Particles across the smaller side of a collapsing column. COLLAPSE_COARSE: the default suite's run
# (a = 2). COLLAPSE_FINE: the slow set's and the documented cases (the tallest column, a = 8, is then
# 160 particles tall, 3200 in all, about 20 minutes on two cores). At 10 across a = 0.5, 1 and 4 ran out
# 15-18 % short, at 20 every case is within 13 % (docs/validation.md has both), and a = 1 at 40 ran out
# +18 %: the runouts grow with the resolution, not yet converged (docs/rheology.md).
COLLAPSE_COARSE = 10
COLLAPSE_FINE = 20


def granular_collapse(out_dir, aspect, overrides=(), width=0.1, across=COLLAPSE_COARSE, end=COLLAPSE_END,
                      reuse=False):
    """Collapse of a dry sand column of width L0 = ``width`` and height a L0 against the left wall of
    scenes/granular_collapse.toml, with ``across`` particles over the smaller of the two: measured
    runout (L - L0)/L0 (the edge of the contiguous deposit) against lube_runout, and the largest
    speed at the end against sqrt(g H).

    The run lasts max(0.5 s, ``end`` sqrt(H/g)), end = COLLAPSE_END by default: long enough for the
    deposit to come to rest. The fronts stop by 2.4-4.5 sqrt(H/g) (the experiments: about 3), but the
    last surface particles creep on for longer, and a surface avalanche may run down the upper flank
    after the front has stopped (at a = 4 one starts at about 3 sqrt(H/g)): at 20 particles across
    every speed is below 1 % of sqrt(gH) from 4.6-7.4 sqrt(H/g) on where a deposit comes to rest
    (docs/rheology.md). ``front_stop``
    and ``rest_time`` (in sqrt(H/g), from the snapshots) say when the front came within half a
    spacing of its final place and when every speed fell below 1 % of sqrt(gH) for good (nan if not
    by the end). With ``reuse``, a completed run already in out_dir (of the same case: the caller's
    responsibility) is measured again instead of being run."""
    height = aspect * width
    g = 9.81
    tau = math.sqrt(height / g)
    end = max(0.5, end * tau)
    ov = [f"scene.spacing={min(width, height) / across:.6g}", f"fluids.0.max=[{width}, {height}]", f"walls.0.max=[{max(1.2, width * (2.5 + lube_runout(aspect)))}, "
          f"{1.1 * height}]", f"scene.end_time={end:.4g}", f"output.every={end / 50:.4g}",
          "output.snapshots=true"] + list(overrides)
    if reuse and completed(out_dir):
        from .scene.load import load_scene
        scene, out = load_scene(SCENES / "granular_collapse.toml", ov), Path(out_dir)
    else:
        scene, out = run("granular_collapse", out_dir, ov)
    z = np.load(out / "final.npz")
    pos, vel = z["position"], z["velocity"]
    front = body_front(pos, scene.spacing)
    runout = (front - width) / width
    expected = lube_runout(aspect)
    speed = float(np.linalg.norm(vel, axis=1).max())
    info = json_load(out / "run.json")
    history = [(float(s["time"]), body_front(s["position"], scene.spacing),
                float(np.linalg.norm(s["velocity"], axis=1).max())) for s in snapshots(out)]
    front_stop, rest_time = settling_times(*zip(*history), 0.5 * scene.spacing,
                                           0.01 * math.sqrt(g * height))
    return {"aspect": aspect, "across": across, "runout": runout, "expected": expected, "error": runout / expected - 1.0,
            "max_speed": speed, "rest_ratio": speed / math.sqrt(g * height),
            "front_stop": front_stop / tau, "rest_time": rest_time / tau,
            "deposit_height": float(pos[:, 1].max() + 0.5 * scene.spacing) / width,
            "steps": info["steps"], "wall_seconds": info["wall_seconds"], "position": pos}


def contiguous_body(pos, l0, link=1.5):
    """The largest set of particles joined by chains of neighbours less than ``link`` spacings apart,
    as a boolean mask over ``pos``: the heap itself, without the single grains that came to rest apart
    from it or hang in the water above its toe (under water one such grain moved a flank's reading by
    10-25 deg, docs/rheology.md). Cell-binned union-find, no per-pair matrix."""
    pos = np.asarray(pos, float)
    n = len(pos)
    if n == 0:
        return np.zeros(0, bool)
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    reach = link * l0
    cells = {}
    for i, c in enumerate(map(tuple, np.floor(pos / reach).astype(int))):
        cells.setdefault(c, []).append(i)
    for (cx, cy), members in cells.items():
        near = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in cells.get((cx + dx, cy + dy), ())]
        near = np.array(near)
        for i in members:
            d2 = ((pos[near] - pos[i]) ** 2).sum(axis=1)
            for j in near[(d2 < reach * reach) & (near > i)]:
                a, b = find(i), find(int(j))
                if a != b:
                    parent[a] = b
    roots = np.array([find(i) for i in range(n)])
    labels, counts = np.unique(roots, return_counts=True)
    return roots == labels[np.argmax(counts)]


def flank_angles(pos, l0, low=0.1, stop=0.7):
    """Slopes of a heap's two flanks, in degrees: the surface height of each column one spacing wide
    (its highest particle plus half a spacing), and a straight line fitted to each flank
    (profile_flanks)."""
    x, y = pos[:, 0], pos[:, 1]
    edges = np.arange(x.min(), x.max() + l0, l0)
    k = np.digitize(x, edges) - 1
    cols = np.unique(k)
    xc = edges[cols] + 0.5 * l0
    h = np.array([y[k == c].max() for c in cols]) + 0.5 * l0
    return profile_flanks(xc, h, low, stop)


def profile_flanks(xc, h, low=0.1, stop=0.7):
    """The two flank slopes in degrees of a surface profile h(xc) (heights above the floor, columns in
    order of x): on each side, walking from the toe towards the summit, a straight line through the
    columns higher than ``low`` of the summit's height, up to the first column that reaches ``stop`` of
    it; nan for a side with fewer than three such columns.

    The flank ends where it first reaches 70 % of the summit, not at a fixed height band on either side
    of the highest column: a heap poured from an inlet has a summit plateau about twice the inlet wide
    whose columns dip by a row or two, and a band (20-80 %) took such a dip next to the summit into the
    fit (one flank moved by 8 deg when the column heights were rounded to 0.1 mm; docs/rheology.md).
    The lowest 10 % (the foot, a grain or two deep) is left out."""
    xc, h = np.asarray(xc, float), np.asarray(h, float)
    top = h.max()
    summit = int(np.argmax(h))
    angles = []
    for walk in (range(0, summit), range(len(h) - 1, summit, -1)):   # from each toe inwards
        sel = []
        for i in walk:
            if h[i] >= stop * top:
                break
            if h[i] > low * top:
                sel.append(i)
        if len(sel) < 3:
            angles.append(math.nan)
            continue
        slope = np.polyfit(xc[sel], h[sel], 1)[0]
        angles.append(math.degrees(math.atan(abs(slope))))
    return angles


def repose(out_dir, friction_angle, scene_name="sand_heap", overrides=()):
    """Sand poured onto a floor (scenes/sand_heap.toml, or under water: sand_pile_underwater): the
    mean flank angle of the heap at the end against the friction angle."""
    scene, out = run(scene_name, out_dir, [f"materials.sand.friction_angle={friction_angle}", *overrides])
    return heap_measure(out, scene.spacing, friction_angle)


def heap_measure(out, spacing, friction_angle):
    """The flanks of the sand heap in a finished run's final.npz (repose): of its contiguous body
    (contiguous_body), as the collapse's runout is the edge of the contiguous deposit."""
    z = np.load(Path(out) / "final.npz")
    sand = z["material"] == list(z["material_names"]).index("sand")
    heap = z["position"][sand]
    left, right = flank_angles(heap[contiguous_body(heap, spacing)], spacing)
    mean = float(np.nanmean([left, right]))
    speed = float(np.linalg.norm(z["velocity"][sand], axis=1).max())
    return {"friction_angle": friction_angle, "left": left, "right": right, "angle": mean,
            "error_deg": mean - friction_angle, "max_speed": speed, "position": z["position"][sand]}


REPOSE_SHIFTS = (0.0, 1.0e-6)   # m: inlet offsets of the runs of one repose measurement


def repose_runs(out_dir, friction_angle, scene_name="sand_heap", overrides=(), shifts=REPOSE_SHIFTS,
                reuse=False):
    """The angle of repose as the mean over several pours (repose) whose inlets differ by the given
    offsets along x, a micrometre or so: at 5 mm a heap is about 400 particles, and a change of the
    rounding moves a single flank by 2-3 deg (standard deviation over eleven runs, docs/rheology.md),
    so one pour is one sample of that scatter. Returns the runs and the mean of all their flanks.
    With ``reuse``, a pour whose folder (out_dir/run<k>) holds a completed run is measured again
    instead of being run."""
    from .scene.load import load_scene
    scene = load_scene(SCENES / f"{scene_name}.toml", list(overrides))
    x0, y0 = scene.emitters[0]["position"]
    runs = []
    for k, dx in enumerate(shifts):
        out = Path(out_dir) / f"run{k}"
        if reuse and completed(out):
            runs.append(heap_measure(out, scene.spacing, friction_angle))
        else:
            runs.append(repose(out, friction_angle, scene_name,
                               [*overrides, f"emitters.0.position=[{x0 + dx:.9g}, {y0:.9g}]"]))
    return repose_summary(runs, friction_angle)


def repose_summary(runs, friction_angle):
    """The mean of the flanks of several pours (repose results) against the friction angle."""
    flanks = [a for r in runs for a in (r["left"], r["right"])]
    return {"runs": runs, "flanks": flanks, "angle": float(np.nanmean(flanks)),
            "error_deg": float(np.nanmean(flanks)) - friction_angle,
            "max_speed": max(r["max_speed"] for r in runs)}


def slope_slump(out_dir, friction_angle, submerged=True, excess=5.0, scene_name="sand_slope_underwater",
                half_base=None, overrides=()):
    """A sand wedge with flanks ``excess`` degrees steeper than phi slumps (scenes/sand_slope_underwater):
    the flank angles it comes to rest at, under water or (``submerged=False``, the water region
    dropped) in air. Apart from the pour of repose, this measures the strength alone: the angle a slope
    fails back to is the friction angle in both, if the effective pressure is right. ``half_base``
    narrows the wedge about its apex (a steep wedge on the scene's 0.3 m base would rise out of the
    water); ``overrides`` are scene overrides (an end time, say)."""
    from .cli import init_taichi
    from .runner import run_scene
    from .scene.build import build_particles
    from .scene.load import load_scene
    (x0, _), (x1, _), (xm, _) = load_scene(SCENES / f"{scene_name}.toml").fluids[0]["points"]
    if half_base is not None:
        x0, x1 = xm - half_base, xm + half_base
    apex = 0.5 * (x1 - x0) * math.tan(math.radians(friction_angle + excess))
    points = f"fluids.0.points=[[{x0:.6g}, 0.0], [{x1:.6g}, 0.0], [{xm}, {apex:.6g}]]"
    scene = load_scene(SCENES / f"{scene_name}.toml",
                       [f"materials.sand.friction_angle={friction_angle}", points, *overrides])
    if not submerged:
        scene.fluids = [f for f in scene.fluids if f["material"] == "sand"]
    init_taichi("cpu", scene.solver["precision"])
    if run_scene(scene, build_particles(scene), out_dir, video=False, quiet=True) != 0:
        raise RuntimeError(f"{scene_name} did not complete")
    r = heap_measure(out_dir, scene.spacing, friction_angle)
    r.update(submerged=submerged, start_angle=friction_angle + excess)
    return r


def completed(out_dir):
    """Whether out_dir holds a run that completed (its run.json says so; missing or unreadable: no)."""
    try:
        return json_load(Path(out_dir) / "run.json").get("status") == "completed"
    except (OSError, ValueError):
        return False


def json_load(path):
    import json
    with open(path) as f:
        return json.load(f)


# ---- hopper discharge

HOPPER_LIQUID = ("materials.sand.rheology=\"newtonian\"", "materials.sand.viscosity=1.0e-3",
                 "materials.sand.density=1000.0")
# the liquid resolved as the Beverloo runs are (12 particles across the 3 cm slot, output every 0.01 s):
# at the scene's 6 across its rate's exponent scattered from h^0.23 to h^0.44 with the dissipation
# settings alone (alpha4 0.02, 0.05, 0.08), where at 12 across it was h^0.54-0.59 (2026-12-13)
HOPPER_LIQUID_RESOLVED = ("scene.spacing=0.0025", "output.every=0.01")
LIQUID_FIT_END = 0.8   # discharged fraction where the liquid's windows and fit end (the funnel runs dry)


def hopper_level(area, d, top, height):
    """Level h above the outlet of a flat fill of ``area`` (per unit depth) in a funnel of outlet width
    d, top width ``top`` and ``height``: the width is d + s h with s = (top - d)/height, so
    area = d h + s h^2 / 2."""
    s = (top - d) / height
    if s == 0:
        return area / d
    return (-d + np.sqrt(d * d + 2.0 * s * np.maximum(area, 0.0))) / s


def hopper_sound_speed(g, height, drop):
    """c0 by the documented rule, ten times the largest expected speed: the free-fall speed at the
    bottom of the domain, a distance ``drop`` below the outlet, from the top of the fill,
    10 sqrt(2 g (height + drop)) (a liquid leaves the outlet at the Torricelli speed of the full
    hopper, the sand slower; a sound speed of 10 sqrt(g D + 2 g drop) for the sand alone made its
    rate 6 % higher and drift upwards, so the one conservative rule serves both)."""
    return 10.0 * math.sqrt(2.0 * g * (height + drop))


def discharge_quarters(t, n, fractions=(0.25, 0.5, 0.75)):
    """Times at which the given fractions of the initial count n[0] have left (linear between rows)."""
    n0 = n[0]
    out = []
    for f in fractions:
        left = n0 * (1.0 - f)
        k = int(np.nonzero(n <= left)[0][0])
        out.append(float(t[k - 1] + (n[k - 1] - left) / (n[k - 1] - n[k]) * (t[k] - t[k - 1])))
    return out


def hopper_discharge(out_dir, overrides=(), outlet_width=None, height=None, liquid=False, lag=2,
                     windows=None):
    """Discharge of scenes/hopper_discharge.toml: the mass flow rate W (kg/s per metre of slot)
    against time and fill height, from the probe "sand_in_hopper" (the sand above the outlet).

    ``outlet_width`` and ``height`` change the funnel at the scene's wall angle (top width
    D + (top - D0) height / height0); ``liquid`` fills it with a water-like Newtonian liquid
    (HOPPER_LIQUID) instead of sand. The sound speed follows the documented rule, ten times the
    free-fall speed from the top of the fill to the bottom of the domain (hopper_sound_speed; the
    scene's 19.8 m/s).

    Measured: the rate over the second and third quarters of the discharge (by mass; ``windows``
    moves the three bounds, e.g. (0.125, 0.3125, 0.5) for a run to half discharged), their ratio,
    the mean rate W over the middle half with the Beverloo coefficient C = W / (rho g^(1/2) D^(3/2)),
    and the exponent n of W ~ h^n fitted between 10 % and 80 % discharged, h the level of a flat fill
    holding the mass left (Janssen / Beverloo: n = 0 for sand; Torricelli: n = 1/2 for a liquid, with
    the discharge coefficient Cd = W / (rho D sqrt(2 g h))).

    A liquid starting from rest accelerates until its rate peaks, which in the scene's funnel comes
    at 25-45 % discharged (the column's inertia: the outflow settles in a few 2 L / sqrt(2 g h),
    L = (D/s) ln(1 + s h/D) = 5 cm for this funnel, against a drain time of 0.5 s). Torricelli's
    law is quasi-steady, so for a liquid the windows and the fit run from that peak (the largest
    centred-difference rate) to 80 % discharged: the two windows halve that span."""
    from .scene.load import load_scene
    base = load_scene(SCENES / "hopper_discharge.toml", list(overrides))
    w = base.walls[0]
    d0, top0, h0 = w["outlet_width"], w["top_width"], w["height"]
    d = outlet_width or d0
    h = height or h0
    top = d + (top0 - d0) * h / h0
    ox, oy = w["outlet"]
    g = -base.gravity[1]
    bottom = base.domain["min"][1]
    ov = list(HOPPER_LIQUID) if liquid else []
    if outlet_width or height:
        ov += [f"walls.0.outlet_width={d:.6g}", f"walls.0.top_width={top:.6g}", f"walls.0.height={h:.6g}"]
    if height:
        ov.append(f"solver.sound_speed={hopper_sound_speed(g, h, oy - bottom):.3g}")
    ov += ["output.snapshots=true", *overrides]
    scene, out = run("hopper_discharge", out_dir, ov)
    l0 = scene.spacing
    rho = scene.materials["sand"]["density"]
    m_p = rho * l0 * l0
    pr = read_probes(out)
    t, n = pr["time"], pr["sand_in_hopper"]
    # rate against level: centred differences over 2 lag output intervals
    k = np.arange(lag, len(t) - lag)
    rate = -(n[k + lag] - n[k - lag]) * m_p / (t[k + lag] - t[k - lag])
    level = hopper_level(n[k] * l0 * l0, d, top, h)
    frac = 1.0 - n[k] / n[0]
    if windows is None:
        peak = float(frac[int(np.argmax(rate))])
        windows = (peak, 0.5 * (peak + LIQUID_FIT_END), LIQUID_FIT_END) if liquid else (0.25, 0.5, 0.75)
    f1, f2, f3 = windows
    t25, t50, t75 = discharge_quarters(t, n, windows)
    q2 = (f2 - f1) * n[0] * m_p / (t50 - t25)
    q3 = (f3 - f2) * n[0] * m_p / (t75 - t50)
    w_mid = (f3 - f1) * n[0] * m_p / (t75 - t25)
    start = f1 if liquid else min(0.10, f1)
    sel = (frac >= start) & (frac < max(0.80, f3)) & (rate > 0)
    slope = float(np.polyfit(np.log(level[sel]), np.log(rate[sel]), 1)[0])
    res = {"outlet_width": d, "top_width": top, "height": h, "spacing": l0, "across": d / l0,
           "liquid": liquid, "density": rho, "sound_speed": json_load(out / "run.json")["sound_speed"],
           "t": t, "count": n, "t_quarters": (t25, t50, t75), "rate_q2": q2, "rate_q3": q3,
           "quarter_ratio": q3 / q2, "rate": w_mid, "beverloo_C": w_mid / (rho * math.sqrt(g) * d ** 1.5),
           "rate_t": t[k], "rate_series": rate, "level": level, "level_exponent": slope,
           "discharged": 1.0 - n[-1] / n[0], "windows": tuple(windows), "run": json_load(out / "run.json"), "out": out, "scene": scene}
    hq = hopper_level(n[0] * l0 * l0 * (1.0 - 0.5 * np.array([f1 + f2, f2 + f3])), d, top, h)  # mid-window
    res["level_q2"], res["level_q3"] = float(hq[0]), float(hq[1])
    res["torricelli_ratio"] = float(np.sqrt(hq[1] / hq[0]))
    res["discharge_coefficient"] = float(np.median(rate[sel] / (rho * d * np.sqrt(2 * g * level[sel]))))
    return res


def beverloo_fit(results):
    """Exponent b and prefactor of W = A D^b fitted to (D, W) of hopper_discharge results (log-log
    least squares); Beverloo et al. (1961), 2-D form W = C rho g^(1/2) D^(3/2): b = 3/2."""
    D = np.array([r["outlet_width"] for r in results])
    W = np.array([r["rate"] for r in results])
    b, a = np.polyfit(np.log(D), np.log(W), 1)
    return {"exponent": float(b), "prefactor": float(math.exp(a)), "D": D, "W": W}
