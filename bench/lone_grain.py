"""Whether a sand parcel sinks through still water (issue 4, docs/rheology-investigations.md, "What
holds sand against water at the particle scale"): one sand particle and a 2 x 2 block of them (density
1990 kg/m^3, phi = 30) released at rest 4 cm under the surface of a 20 cm tank of water at 5 mm, run
for 0.6 s, with the defaults, without the settling of suspended sand (`settling_velocity = 0`), and
without it and the hyperviscosity (water only, then sand too), and what each parcel's depth does.

A parcel of the saturated mixture d wide carries a buoyant weight (rho - rho_w) g per unit volume and
nothing else holds it, so in the continuum it sinks at some sqrt(g d (rho - rho_w) / rho_w), 0.22 m/s
for d = l0, and the grains it stands for (0.2-1 mm of quartz) settle at 0.02-0.13 m/s. By itself the
flow lets it sink only as fast as the particle-scale damping allows (2026-12-15: 0.16 and 0.60 cm/s
without the settling exchange, 0.93 and 4.8 with the water's hyperviscosity off as well, 5.4 and 13.4
with none); the settling exchange (physics/settling.py) takes both down at the settling velocity
(5.0 cm/s for the default 0.05 m/s).

Run on purpose (about a minute a case on two cores):
python bench/lone_grain.py [--cases default no_settling water_off all_off] [--end 0.6]
"""
import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SCENE = """
[scene]
name = "Sand parcels in still water"
spacing = 0.005
end_time = {end}

[materials.water]
density = 1000.0
viscosity = 1.0e-3

[materials.sand]
density = 1990.0
rheology = "bingham"
viscosity = 0.1
friction_angle = 30.0
pore_fluid = "water"

[[walls]]
shape = "tank"
min = [0.0, 0.0]
max = [0.2, 0.2]

[[fluids]]           # one particle (the region listed first keeps its lattice point)
material = "sand"
min = [0.05, 0.12]
max = [0.055, 0.125]

[[fluids]]           # a 2 x 2 block
material = "sand"
min = [0.14, 0.12]
max = [0.15, 0.13]

[[fluids]]
material = "water"
min = [0.0, 0.0]
max = [0.2, 0.16]

[output]
every = 0.1
snapshots = true
"""

NO_SETTLING = "materials.sand.settling_velocity=0.0"
CASES = {"default": [], "no_settling": [NO_SETTLING],
         "water_off": [NO_SETTLING, "solver.hyperviscosity=0.0"],
         "all_off": [NO_SETTLING, "solver.hyperviscosity=0.0", "solver.granular_hyperviscosity=0.0"]}


def run(case, end):
    from taichi_mps.cli import init_taichi
    from taichi_mps.runner import run_scene
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    tmp = Path(tempfile.mkdtemp(prefix=f"grain-{case}-"))
    path = tmp / "grain.toml"
    path.write_text(SCENE.format(end=end))
    scene = load_scene(path, CASES[case])
    init_taichi("cpu", scene.solver["precision"])
    if run_scene(scene, build_particles(scene), tmp / "out", video=False, quiet=True) != 0:
        raise RuntimeError(f"{case} did not complete")
    rows = []
    for f in sorted((tmp / "out" / "snapshots").glob("*.npz")):
        z = np.load(f)
        sand = z["material"] == list(z["material_names"]).index("sand")
        pos = z["position"][sand]
        one = pos[:, 0] < 0.1
        rows.append((float(z["time"]), pos[one, 1].mean(), pos[~one, 1].mean()))
    return np.array(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--end", type=float, default=0.6)
    args = ap.parse_args()
    for case in args.cases:
        r = run(case, args.end)
        late = r[:, 0] >= 0.1
        speed = [-(np.polyfit(r[late, 0], r[late, k], 1)[0]) for k in (1, 2)]
        depth = ", ".join(f"{t:.1f} s: {100 * a:.2f} / {100 * b:.2f}" for t, a, b in r)
        print(f"{case} ({' '.join(CASES[case]) or 'the defaults'}): sinking speed after 0.1 s "
              f"{100 * speed[0]:.2f} cm/s (one particle), {100 * speed[1]:.2f} cm/s (2 x 2)")
        print(f"    height [cm] one / 2 x 2 at {depth}")


if __name__ == "__main__":
    main()
