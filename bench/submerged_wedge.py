"""Why a steep sand wedge stands under water (issue 4, docs/rheology-investigations.md, "What holds it"):
the 55 deg wedge of the slow test test_steep_submerged_wedge_slumps_below_phi_plus_three (phi = 30, a 12 cm base,
scenes/sand_slope_underwater.toml at 5 mm), run to 1 s under water, with a light ambient fluid and in
air, and what its final state says:

- the height of the sand at the apex (the measure: the flank fit of so small a heap swings by up to
  20 deg between runs of one shape), its base, its flanks and its largest speed;
- the effective pressure p - p_w of the sand against its buoyant overburden, at the faces (a fifth
  or more of the neighbours are fluid) and inside (none are), p_w hydrostatic below the median
  column top of the ambient fluid;
- the vertical support and the sideways drive that eqs 5-6 give the sand above the floor's reach,
  split into the part from p_j - p_i and the part from p_i - p_hat;
- the diagonal of the neighbourhood's moment matrix (2/n0) sum r r^T w / r^2 (1 on a lattice).

Run on purpose (3-5 minutes a case on two cores):
python bench/submerged_wedge.py [--cases water light air] [--end 1.0] [--set KEY=VALUE ...]
"""
import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CASES = {"water": [], "light": ["materials.water.density=100.0"], "air": None}


def final_state(case, end, extra):
    """(final.npz, slope_slump's result, sand density, ambient density or 0 in air, spacing, re/l0)."""
    from taichi_mps import validation as V
    from taichi_mps.scene.load import load_scene
    out = Path(tempfile.mkdtemp(prefix=f"wedge-{case}-"))
    overrides = [f"scene.end_time={end}"] + (CASES[case] or []) + list(extra)
    submerged = CASES[case] is not None
    r = V.slope_slump(out, 30.0, submerged=submerged, excess=25.0, half_base=0.06, overrides=overrides)
    scene = load_scene(V.SCENES / "sand_slope_underwater.toml", overrides)
    rho_f = scene.materials["water"]["density"] if submerged else 0.0
    return (np.load(out / "final.npz"), r, scene.materials["sand"]["density"], rho_f, scene.spacing,
            scene.solver["support_radius"])


def analyse(z, rho_s, rho_f, l0, re_ratio):
    from taichi_mps.physics.kernel import lattice_constants
    re = re_ratio * l0
    n0 = lattice_constants(re_ratio)[0]
    names, mat = list(z["material_names"]), z["material"]
    pos, p = z["position"].astype(float), z["pressure"].astype(float)
    sand = mat == names.index("sand")
    fluid = ~sand
    top = 0.0
    if fluid.any():
        col = np.floor(pos[fluid, 0] / l0)
        top = float(np.median([pos[fluid][col == c, 1].max() for c in np.unique(col)])) + 0.5 * l0
    ps = pos[sand]
    col = np.floor(ps[:, 0] / l0)
    surface = {c: ps[col == c, 1].max() + 0.5 * l0 for c in np.unique(col)}
    depth = np.array([surface[c] for c in col]) - ps[:, 1]
    eff = p[sand] - rho_f * 9.81 * np.maximum(top - ps[:, 1], 0.0)
    over = (rho_s - rho_f) * 9.81 * depth
    d = pos[None, :, :] - ps[:, None, :]
    r2 = (d ** 2).sum(-1)
    near = (r2 < re * re) & (r2 > 0)
    frac = (near & fluid[None, :]).sum(1) / np.maximum(near.sum(1), 1)
    rows = []
    for label, where in (("faces", frac > 0.2), ("inside", frac == 0)):
        for lo, hi in ((0.0, 0.01), (0.01, 0.02), (0.02, 0.04), (0.04, 0.08)):
            k = where & (depth >= lo) & (depth < hi)
            if k.sum() >= 3:
                rows.append(f"    {label:6s} {100 * lo:.0f}-{100 * hi:.0f} cm deep: {k.sum():3d} particles, "
                            f"p - p_w {eff[k].mean():6.0f} Pa = {eff[k].mean() / over[k].mean():5.2f} of the overburden")
    # eqs 5-6 on the sand whose support does not reach the floor (the walls' pressure is not saved)
    high = np.nonzero(ps[:, 1] > re + l0)[0]
    consistent, phat_part, moment = [], [], []
    w = np.where(near, (1.0 - np.sqrt(np.where(near, r2, 0.0)) / re) ** 3, 0.0)
    pi = p[sand]
    for i in high:
        m = near[i]
        e = d[i, m] / r2[i, m, None] * w[i, m, None]
        p_hat = min(pi[i], p[m].min())
        consistent.append(-2.0 / n0 * ((p[m] - pi[i])[:, None] * e).sum(0) / rho_s)
        phat_part.append(-2.0 / n0 * (pi[i] - p_hat) * e.sum(0) / rho_s)
        moment.append(2.0 / n0 * np.diag((e[:, :, None] * d[i, m][:, None, :]).sum(0)))
    consistent, phat_part = np.array(consistent), np.array(phat_part)
    apex = ps[np.abs(ps[:, 0] - np.median(ps[:, 0])) < 1.5 * l0, 1].max() + 0.5 * l0
    outward = np.where(ps[high, 0] < np.median(ps[:, 0]), -1.0, 1.0)
    total = consistent + phat_part
    return {
        "apex": apex, "base": float(np.ptp(ps[:, 0]) + l0), "rows": rows,
        "support": (total[:, 1].mean(), consistent[:, 1].mean(), phat_part[:, 1].mean()),
        "drive": float((outward * total[:, 0]).mean()), "moment": np.mean(moment, axis=0),
        "ambient": rho_f, "n_high": len(high),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--end", type=float, default=1.0)
    ap.add_argument("--set", nargs="*", default=[], help="extra scene overrides, KEY=VALUE")
    args = ap.parse_args()
    for case in args.cases:
        z, r, rho_s, rho_f, l0, re_ratio = final_state(case, args.end, args.set)
        a = analyse(z, rho_s, rho_f, l0, re_ratio)
        print(f"{case} (ambient {a['ambient']:.0f} kg/m^3) at {args.end:g} s: apex {100 * a['apex']:.2f} cm, "
              f"base {100 * a['base']:.1f} cm, flanks {r['left']:.1f} / {r['right']:.1f} deg, "
              f"largest speed {100 * r['max_speed']:.2f} cm/s")
        print("\n".join(a["rows"]))
        s = a["support"]
        print(f"    eqs 5-6 on {a['n_high']} particles above the floor's reach: support {s[0]:.2f} m/s^2 "
              f"(p_j - p_i {s[1]:.2f}, p_i - p_hat {s[2]:.2f}; g = 9.81), outward drive {a['drive']:.2f} "
              f"m/s^2; moment matrix diagonal {a['moment'][0]:.3f} / {a['moment'][1]:.3f}")


if __name__ == "__main__":
    main()
