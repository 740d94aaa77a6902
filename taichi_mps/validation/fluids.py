"""Liquid cases: hydrostatic and stratified tanks, the dam break against Martin & Moyce (1952), and
Newtonian channel flows (single and layered Poiseuille)."""
import math
from pathlib import Path

import numpy as np

from .common import REFERENCE, body_front, read_probes, run, snapshots


HYDROSTATIC_WINDOW = 0.2     # [s] the end of the run over which a probe's pressure is averaged
HYDROSTATIC_SAMPLING = 0.01  # [s] the probes' output interval there (the tank rings at about 0.05 s)


def column_surface(position, l0):
    """The free surface of fluid at rest: the mean over the lattice columns of the top particle's
    centre plus half a spacing (one particle lifted off the surface does not move it)."""
    from ..physics.initial import lattice_column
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
