"""A flat sand bed resting under still water: it stays where it was built, held by the effective
pressure (docs/rheology.md, "Which pressure"; issue 4's criterion: no particle moves more than half a
spacing in 2 s)."""
import math

import numpy as np

from .common import read_probes, run, snapshots
from .fluids import HYDROSTATIC_SAMPLING, column_surface, settled_pressure


def nearest_start_distance(start, now):
    """For each position in ``now``, its distance to the nearest position in ``start``. Particles are
    renumbered as they are sorted by cell, so a particle's own start is not known; a bed at rest
    leaves every particle on (or next to) a place some particle of its material held at t = 0."""
    d2 = ((now[:, None, :] - start[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min(axis=1))


def sand_bed_at_rest(out_dir, overrides=()):
    """`scenes/sand_bed_underwater.toml`: a bed of saturated sand under still water. Measured, from
    every snapshot: the largest distance of a sand particle from the nearest start position of sand
    (in spacings) and the largest sand speed (against sqrt(g H), H the water's depth). From the
    pressure probes in the bed, their means over the run's last HYDROSTATIC_WINDOW: the effective
    pressure p - rho_w g (H - y) against the buoyant weight of the sand above, (rho_s - rho_w) g
    (h - y), with H the water's surface and h the bed's (both column_surface at the end). Also the
    share of the sand whose apparent viscosity is at the cap (unyielded) at the end."""
    scene, out = run("sand_bed_underwater", out_dir,
                     [f"output.every={HYDROSTATIC_SAMPLING}"] + list(overrides))
    l0, g = scene.spacing, -scene.gravity[1]
    snaps = list(snapshots(out))
    names = list(snaps[0]["material_names"])
    sand_name = next(n for n, m in scene.materials.items() if m.get("rheology") == "bingham")
    water_name = scene.materials[sand_name]["pore_fluid"]
    sand, water = names.index(sand_name), names.index(water_name)
    start = snaps[0]["position"][snaps[0]["material"] == sand]
    times, moved, speed = [], [], []
    for z in snaps:
        m = z["material"] == sand
        times.append(float(z["time"]))
        moved.append(float(nearest_start_distance(start, z["position"][m]).max()) / l0)
        speed.append(float(np.linalg.norm(z["velocity"][m], axis=1).max()))
    end = snaps[-1]
    pos, mat = end["position"], end["material"]
    surface = column_surface(pos, l0)
    bed = column_surface(pos[mat == sand], l0)
    rho_s = scene.materials[sand_name]["density"]
    rho_w = scene.materials[water_name]["density"]
    probes = read_probes(out)
    rows = []
    for p in scene.probes:
        if p["kind"] != "pressure":
            continue
        y = p["position"][1]
        measured = settled_pressure(probes, p["name"])
        if y < bed:
            effective = measured - rho_w * g * (surface - y)
            expected = (rho_s - rho_w) * g * (bed - y)
            rows.append({"depth": bed - y, "measured": effective, "expected": expected,
                         "error": effective / expected - 1.0, "total": measured})
    cap = scene.materials[sand_name]["max_viscosity"]
    unyielded = float(np.mean(end["viscosity"][mat == sand] >= 0.999 * cap))
    scale = math.sqrt(g * surface)
    return {"spacing": l0, "time": np.array(times), "moved": np.array(moved), "speed": np.array(speed),
            "max_moved": float(max(moved)), "end_speed_ratio": speed[-1] / scale,
            "max_speed_ratio": max(speed) / scale, "speed_scale": scale, "surface": surface,
            "bed": bed, "effective_pressures": rows, "unyielded": unyielded,
            "sand_particles": int(len(start)),
            "water_particles": int(np.count_nonzero(snaps[0]["material"] == water))}
