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


def run(scene_name, out_dir, overrides=()):
    """Run a bundled scene (no video) into out_dir; returns (scene, out_dir)."""
    from .cli import init_taichi
    from .scene.build import build_particles
    from .scene.load import load_scene
    scene = load_scene(SCENES / f"{scene_name}.toml", list(overrides))
    init_taichi("cpu", scene.solver["precision"])
    from .runner import run_scene
    particles = build_particles(scene)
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

def hydrostatic(out_dir, overrides=()):
    """Tank at rest: pressure at depth against rho g h, and the largest speed against sqrt(g H)."""
    scene, out = run("hydrostatic", out_dir, overrides)
    z = np.load(out / "final.npz")
    g = -scene.gravity[1]
    rho = scene.materials["water"]["density"]
    y = z["position"][:, 1]
    surface = y.max() + 0.5 * scene.spacing
    depth0 = scene.fluids[0]["max"][1] - scene.fluids[0]["min"][1]
    probes = read_probes(out)
    rows = []
    for p in scene.probes:
        if p["kind"] == "pressure":
            expected = rho * g * (surface - p["position"][1])
            measured = float(probes[p["name"]][-1])
            rows.append({"depth": surface - p["position"][1], "measured": measured, "expected": expected,
                         "error": measured / expected - 1.0})
    speed = float(np.linalg.norm(z["velocity"], axis=1).max())
    return {"pressures": rows, "max_speed": speed, "speed_scale": math.sqrt(g * depth0),
            "speed_ratio": speed / math.sqrt(g * depth0), "time": float(probes["time"][-1])}


def stratified(out_dir, overrides=()):
    """Light over heavy at rest: pressure against g sum rho_k h_k, and a flat interface."""
    scene, out = run("stratified", out_dir, overrides)
    z = np.load(out / "final.npz")
    names = list(z["material_names"])
    g = -scene.gravity[1]
    layers = sorted(scene.fluids, key=lambda f: -f["max"][1])     # top first
    pos, mat = z["position"], z["material"]
    surface = pos[:, 1].max() + 0.5 * scene.spacing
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
            measured = float(probes[p["name"]][-1])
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
    ref = load_martin_moyce(reference)
    cmp_rows = []
    for series, Tr, Zr in ref:
        if Tr <= 3.0 and Tr <= T[-1]:
            Zs = float(np.interp(Tr, T, np.array(body) / a))
            Zt = float(np.interp(Tr, T, np.array(tip) / a))
            cmp_rows.append({"series": series, "T": Tr, "Z_exp": Zr, "Z_sim": Zs, "Z_tip": Zt,
                             "error": Zs / Zr - 1.0})
    H = scene.fluids[0]["max"][1] - scene.fluids[0]["min"][1]
    return {"T": T, "Z": np.array(body) / a, "Z_tip": np.array(tip) / a, "comparison": cmp_rows,
            "max_error": max(abs(r["error"]) for r in cmp_rows),
            "height_T": probes["time"] * math.sqrt(2 * g / a),
            "height": (probes["height_back_wall"] + 0.5 * l0) / H, "a": a, "H": H, "spacing": l0}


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


def lube_runout(a):
    """Runout (L - L0)/L0 of a 2-D granular column collapse of aspect ratio a = H/L0: 1.2 a below
    a = 2.3, 1.9 a^(2/3) above (Lube et al. 2005; Lajeunesse et al. 2005 in a quasi-2D channel)."""
    return 1.2 * a if a < 2.3 else 1.9 * a ** (2.0 / 3.0)


def granular_collapse(out_dir, aspect, overrides=(), width=0.1, across=10):
    """Collapse of a dry sand column of width L0 = ``width`` and height a L0 against the left wall of
    scenes/granular_collapse.toml, with ``across`` particles over the smaller of the two: measured
    runout (L - L0)/L0 (the edge of the contiguous deposit) against lube_runout, and the largest
    speed at the end against sqrt(g H)."""
    height = aspect * width
    g = 9.81
    end = max(0.5, 5.0 * math.sqrt(height / g))     # the collapse ends by about 3 sqrt(H/g)
    ov = [f"scene.spacing={min(width, height) / across:.6g}", f"fluids.0.max=[{width}, {height}]", f"walls.0.max=[{max(1.2, width * (2.5 + lube_runout(aspect)))}, "
          f"{1.1 * height}]", f"scene.end_time={end:.4g}", f"output.every={end / 50:.4g}"] + list(overrides)
    scene, out = run("granular_collapse", out_dir, ov)
    z = np.load(out / "final.npz")
    pos, vel = z["position"], z["velocity"]
    front = body_front(pos, scene.spacing)
    runout = (front - width) / width
    expected = lube_runout(aspect)
    speed = float(np.linalg.norm(vel, axis=1).max())
    info = json_load(out / "run.json")
    return {"aspect": aspect, "across": across, "runout": runout, "expected": expected, "error": runout / expected - 1.0,
            "max_speed": speed, "rest_ratio": speed / math.sqrt(g * height),
            "deposit_height": float(pos[:, 1].max() + 0.5 * scene.spacing) / width,
            "steps": info["steps"], "wall_seconds": info["wall_seconds"], "position": pos}


def collapse_resolution(aspect):
    """Particles across the smaller side in the documented collapse cases: 20 for a <= 2 (at 10 the
    runout of a = 1 is 30 % long, at 20 it is 8 %), 10 for the taller columns (40 and 80 tall)."""
    return 20 if aspect <= 2 else 10


def json_load(path):
    import json
    with open(path) as f:
        return json.load(f)
