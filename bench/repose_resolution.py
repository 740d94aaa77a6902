"""The heap poured under water against the spacing (issue 4, docs/rheology-investigations.md, "The
poured heap under water at 2.5 mm"): scenes/sand_pile_underwater.toml (or sand_heap, dry) at each
friction angle, spacing and inlet offset asked for, with snapshots every 0.25 s, and for every
snapshot from --from on the measures of the heap's contiguous body:

- its flanks as the repose tests fit them (validation.flank_angles) and the angle of the line from
  each toe to the summit (a cone's flank; a dome's is gentler than its toe);
- the summit's height and the base's width;
- the shape exponent of each flank, h ~ s^n (validation.profile_shape_exponents: a cone 1, a dome of
  a strength that does not grow with depth 1/2);
- the largest and the 90th-percentile sand speed, the grains apart from the body, and the water
  particles lying more than a spacing under the heap's surface (pockets).

Each run writes a checkpoint every 0.25 s and an interrupted one is resumed, so a run too long for
one sitting goes on where it stopped; a completed one is measured again, not rerun, unless --end
asks for more of it (then it goes on from its last checkpoint). On two cores the 5 mm pour takes
15-40 minutes, the 2.5 mm one some three hours to 4 s and 14 minutes per 0.25 s after that; on a GPU
pass --arch gpu. --figure draws each run's last snapshot (the heap's body, the grains apart from it,
the water) with lines at phi from its toes.

Run on purpose:
python bench/repose_resolution.py [--phi 25 35] [--spacing 0.005 0.0025] [--shift 0 1e-6]
    [--scene sand_pile_underwater] [--end 4.0] [--from 2.5] [--arch cpu] [--root DIR]
    [--set KEY=VALUE ...]
python bench/repose_resolution.py --measure RUN_DIR [RUN_DIR ...]    # measure finished runs only
    [--figure PATH]
"""
import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

COLUMNS = ("t [s]", "flanks [deg]", "toe-summit [deg]", "summit [cm]", "base [cm]", "n", "v max [cm/s]",
           "v90 [mm/s]", "apart", "pockets")


def measure_snapshot(z, l0, after):
    """The measures of one snapshot (a dict of arrays, as np.load gives), or None before ``after`` or
    before any sand is in the tank."""
    from taichi_mps import validation as V
    t = float(z["time"])
    if t < after - 1e-9:
        return None
    names, mat = list(z["material_names"]), z["material"]
    sand = mat == names.index("sand")
    if not sand.any():
        return None                 # before the first grains are poured
    pos, vel = z["position"][sand], z["velocity"][sand]
    body = V.contiguous_body(pos, l0)
    left, right = V.flank_angles(pos[body], l0)
    xc, h = V.column_profile(pos[body], l0)
    summit = int(np.argmax(h))
    toe_l, toe_r = xc[0] - 0.5 * l0, xc[-1] + 0.5 * l0
    chord = [math.degrees(math.atan(h[summit] / max(xc[summit] - toe_l, l0))),
             math.degrees(math.atan(h[summit] / max(toe_r - xc[summit], l0)))]
    pockets = 0
    if "water" in names:
        w = z["position"][mat == names.index("water")]
        under = np.interp(w[:, 0], xc, h, left=0.0, right=0.0)
        pockets = int(((w[:, 1] < under - l0) & (w[:, 0] > toe_l) & (w[:, 0] < toe_r)).sum())
    speed = np.linalg.norm(vel, axis=1)
    return {"t": t, "flanks": (left, right), "chord": chord, "summit": float(h.max()),
            "base": float(toe_r - toe_l), "n": V.profile_shape_exponents(xc, h, l0),
            "vmax": float(speed.max()), "v90": float(np.percentile(speed, 90)),
            "apart": int((~body).sum()), "pockets": pockets,
            "sand": pos, "body": body, "profile": (xc, h)}


def measure_run(run_dir, after=2.5):
    """The measures of every snapshot of a run from ``after`` on (its spacing from run.json)."""
    from taichi_mps import validation as V
    l0 = V.json_load(Path(run_dir) / "run.json")["spacing"]
    rows = [measure_snapshot(z, l0, after) for z in V.snapshots(run_dir)]
    return l0, [r for r in rows if r is not None]


def table(run_dir, l0, rows):
    pair = lambda a: " / ".join("nan" if math.isnan(v) else f"{v:.1f}" for v in a)
    out = [f"{run_dir} (l0 = {l0 * 1000:g} mm)", "| " + " | ".join(COLUMNS) + " |",
           "|" + "---|" * len(COLUMNS)]
    for r in rows:
        n = " / ".join("nan" if math.isnan(v) else f"{v:.2f}" for v in r["n"])
        out.append(f"| {r['t']:.2f} | {pair(r['flanks'])} | {pair(r['chord'])} | {100 * r['summit']:.2f} | "
                   f"{100 * r['base']:.1f} | {n} | {100 * r['vmax']:.2f} | {1000 * r['v90']:.2f} | "
                   f"{r['apart']} | {r['pockets']} |")
    return "\n".join(out)


def pour(root, scene, phi, l0, shift, end, arch, extra):
    """Run (or resume, or leave as it is if completed) one pour; returns its run folder."""
    from taichi_mps import validation as V
    from taichi_mps.scene.load import load_scene
    out = Path(root) / f"{scene}_phi{phi:g}_l{l0 * 1000:g}mm_dx{shift:g}"
    if V.completed(out) and V.json_load(out / "run.json")["simulated_time"] >= end - 1e-9:
        return out
    base = load_scene(V.SCENES / f"{scene}.toml")
    x0, y0 = base.emitters[0]["position"]
    cli = [sys.executable, "-m", "taichi_mps", "run", "--arch", arch, "--no-video"]
    sets = [f"scene.spacing={l0!r}", f"scene.end_time={end!r}", f"materials.sand.friction_angle={phi!r}",
            "output.every=0.25", "output.snapshots=true",
            f"emitters.0.position=[{x0 + shift:.9g}, {y0:.9g}]", *extra]
    if (out / "checkpoint.npz").exists():     # the run's own overrides; only the end may change
        cmd = cli + ["--resume", str(out), "--end-time", repr(end)]
    else:
        cmd = cli + [str(V.SCENES / f"{scene}.toml"), "--out", str(out), "--checkpoint-every", "0.25"]
        for s in sets:
            cmd += ["--set", s]
    print(" ".join(cmd), flush=True)
    code = subprocess.call(cmd, cwd=ROOT)
    if code != 0:
        raise SystemExit(f"{out}: the run ended with exit code {code}")
    return out


def figure(dirs, path, phi=None, labels=None):
    """Each run's last snapshot, one panel a run: the heap's contiguous body, the grains apart from it
    (red), the water (pale), and lines at phi from the body's toes (``phi``, or each run's own); each
    panel titled by its label (default: the run folder's name)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from taichi_mps import validation as V
    fig, axes = plt.subplots(len(dirs), 1, figsize=(8.0, 2.3 * len(dirs)), squeeze=False)
    spans = []
    labels = list(labels or []) + [Path(d).name for d in dirs[len(labels or []):]]
    for ax, d, label in zip(axes[:, 0], dirs, labels):
        l0 = V.json_load(Path(d) / "run.json")["spacing"]
        z = list(V.snapshots(d))[-1]
        r = measure_snapshot(z, l0, 0.0)
        sand, body, (xc, h) = r["sand"], r["body"], r["profile"]
        names = list(z["material_names"])
        dot = 8.0 * (l0 / 0.005) ** 2
        if "water" in names:
            w = z["position"][z["material"] == names.index("water")]
            ax.scatter(w[:, 0] * 100, w[:, 1] * 100, s=dot, c="#cde7f7", lw=0)
        ax.scatter(sand[body, 0] * 100, sand[body, 1] * 100, s=dot, c="#a0652a", lw=0)
        ax.scatter(sand[~body, 0] * 100, sand[~body, 1] * 100, s=dot, c="r", lw=0)
        angle = phi or _phi_of(d)
        top = 100 * h.max()
        run = top / math.tan(math.radians(angle))
        for toe, sign in ((100 * (xc[0] - 0.5 * l0), 1.0), (100 * (xc[-1] + 0.5 * l0), -1.0)):
            ax.plot([toe, toe + sign * run], [0.0, top], "k--", lw=0.8)
        flanks = " / ".join(f"{a:.1f}" for a in r["flanks"])
        ax.set_title(f"{label}: l0 = {l0 * 1000:g} mm, t = {r['t']:.2f} s, flanks {flanks} deg "
                     f"(phi = {angle:g}, dashed)", fontsize=9)
        ax.set_aspect("equal")
        spans.append((100 * sand[body, 0].min() - 3, 100 * sand[body, 0].max() + 3, 1.6 * top))
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("y [cm]")
    for ax in axes[:, 0]:      # one scale for every panel
        ax.set_xlim(min(a for a, _, _ in spans), max(b for _, b, _ in spans))
        ax.set_ylim(0.0, max(c for _, _, c in spans))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f"figure: {path}")


def _phi_of(run_dir):
    """The sand's friction angle of a run: its scene file with the run's --set overrides (kept in its
    checkpoint)."""
    from taichi_mps import checkpoint
    from taichi_mps import validation as V
    from taichi_mps.scene.load import load_scene
    path = Path(V.json_load(Path(run_dir) / "run.json")["scene_file"])
    if not (Path(run_dir) / "checkpoint.npz").exists():
        raise SystemExit(f"{run_dir}: no checkpoint keeps the run's --set overrides, so its friction "
                         "angle is not known here: pass it with --phi")
    overrides = checkpoint.read(Path(run_dir)).meta["overrides"]
    return load_scene(path, overrides).materials["sand"]["friction_angle"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--phi", type=float, nargs="+", help="friction angles to pour (default 25); with "
                    "--measure --figure, the one angle of the runs for the figure's lines")
    ap.add_argument("--spacing", type=float, nargs="+", default=[0.005, 0.0025])
    ap.add_argument("--shift", type=float, nargs="+", default=[0.0])
    ap.add_argument("--scene", default="sand_pile_underwater")
    ap.add_argument("--end", type=float, default=4.0)
    ap.add_argument("--from", dest="after", type=float, default=2.5)
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--root", default="out/repose_resolution")
    ap.add_argument("--set", action="append", default=[], dest="extra", metavar="KEY=VALUE")
    ap.add_argument("--measure", nargs="+", metavar="RUN_DIR", help="only measure these runs")
    ap.add_argument("--figure", metavar="PATH", help="draw each run's last snapshot into PATH (a .png)")
    ap.add_argument("--label", nargs="+", help="the figure's panel titles, one a run, in order")
    args = ap.parse_args()
    dirs = args.measure or [pour(args.root, args.scene, phi, l0, dx, args.end, args.arch, args.extra)
                            for phi in args.phi or [25.0] for l0 in args.spacing for dx in args.shift]
    for d in dirs:
        print(table(d, *measure_run(d, args.after)), "\n", flush=True)
    if args.figure:
        figure(dirs, args.figure, args.phi[0] if args.measure and args.phi else None, args.label)


if __name__ == "__main__":
    main()
