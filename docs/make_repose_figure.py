"""Angle of repose section of docs/validation.md ("## Angle of repose") and its figure: the pours of
taichi_mps.validation.repose_runs (scenes/sand_heap.toml, two inlets a micrometre apart) for phi = 25
and 35 deg at the scene's own 5 mm (the slow test's) and at FINER, half of it, measured as the slow
test measures them.

    python docs/make_repose_figure.py [--runs DIR]     (needs matplotlib; eight pours: 3-6 minutes a
                                                        pour at 5 mm, 12 at 2.5 mm, on two cores)

Pours already completed in DIR (DIR/5mm/phi25/run0, DIR/2.5mm/phi25/run0, ...) are measured again, not
re-run, so an interrupted study resumes. The section replaces the page's "## Angle of repose" section,
or is appended.
"""
import argparse
import datetime
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
FIG = ROOT / "docs" / "figures"
PAGE = ROOT / "docs" / "validation.md"
ANGLES = (25.0, 35.0)
TITLE = "## Angle of repose"


FINER = 0.0025          # m: the resolution check, half the scene's own spacing (about 1600 particles)


def spacings():
    """The scene's own spacing (the slow test's) first, then FINER."""
    from taichi_mps import validation as V
    from taichi_mps.scene.load import load_scene
    return load_scene(V.SCENES / "sand_heap.toml").spacing, FINER


def pours(runs_dir, phi, spacing):
    """The repose results of the pours for one friction angle at one spacing, running those not yet
    completed."""
    from taichi_mps import validation as V
    return V.repose_runs(Path(runs_dir) / f"{spacing * 1000:g}mm" / f"phi{phi:g}", phi,
                         overrides=[f"scene.spacing={spacing:g}"], reuse=True)


def plot(summaries, path, spacing):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(summaries), figsize=(4.6 * len(summaries), 3.0), sharey=True)
    for ax, (phi, s) in zip(np.atleast_1d(axes), summaries.items()):
        for k, r in enumerate(s["runs"]):
            p = r["position"]
            ax.scatter(p[:, 0] * 100, p[:, 1] * 100, s=3, alpha=0.6, label=f"pour {k + 1}")
        # lines at phi from the heap's toes, for the eye
        p = np.concatenate([r["position"] for r in s["runs"]])
        top = p[:, 1].max() * 100
        x_mid = np.median(p[:, 0]) * 100
        run = top / np.tan(np.radians(phi))
        ax.plot([x_mid - run, x_mid, x_mid + run], [0, top, 0], "k--", lw=1, label=f"{phi:g} deg")
        ax.set_title(f"phi = {phi:g} deg, l0 = {spacing * 1000:g} mm: flanks {s['angle']:.1f} deg on average",
                     fontsize=9)
        ax.set_xlabel("x [cm]")
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[0].set_ylabel("y [cm]")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(results):
    """``results``: {spacing: {phi: repose_runs summary}}, the slow test's spacing first."""
    rows = []
    for spacing, summaries in results.items():
        for phi, s in summaries.items():
            flanks = ", ".join(f"{r['left']:.1f} / {r['right']:.1f}" for r in s["runs"])
            speed = max(r["max_speed"] for r in s["runs"])
            rows.append(f"| {phi:g} | {spacing * 1000:g} | {len(s['runs'][0]['position'])} | {flanks} | "
                        f"{s['angle']:.1f} | {s['error_deg']:+.1f} | {speed * 100:.2f} |")
    own, finer = results
    return (f"{TITLE}\n\n`scenes/sand_heap.toml`: dry sand poured at 0.1 m/s from a 4 cm inlet 12 cm above the "
            f"floor, at the scene's own spacing l0 = {own * 1000:g} mm (the slow test's; the figure) and, as a "
            f"check of the resolution, at {finer * 1000:g} mm, the heap 5.5-7 cm "
            "high, run to 1 s after the pour stops. Reference: the angle of repose of this model's sand, its "
            "friction angle phi (docs/rheology.md). Measured as the slow test measures it "
            "(`validation.repose_runs`): two pours whose inlets differ by 1 um, each flank of the heap's "
            "contiguous body (grains resting apart from it left out) fitted from the toe (10 % of the "
            "summit's height) up to the first column that reaches 70 % of it, and the mean of the "
            "four flanks against phi. Target (issue 4): within 3 degrees. A single flank scatters by 2-3 deg "
            "from pour to pour; docs/rheology-investigations.md has more pours and the heap under water "
            "(at 5 mm not yet at its angle; at 2.5 mm one pour at phi = 25 within 3 degrees and one at 35 not, figures/"
            f"repose_underwater_resolution.png). Generated {datetime.date.today()}.\n\n![Angle of repose](figures/repose.png)\n\n"
            "| phi [deg] | l0 [mm] | particles | flanks of the pours [deg] | mean [deg] | against phi [deg] | "
            "largest final speed [cm/s] |\n"
            "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
            "Where a mean misses the target, docs/rheology-investigations.md says what is known of why (\"Angle "
            "of repose\" and \"The surface floor on a slope\").\n")


def write(text, title=TITLE):
    """Replace the page's section headed ``title`` (up to the next section or marker) by ``text``, or
    append it; docs/make_incline_figure.py writes its section with it too."""
    page = PAGE.read_text()
    if title in page:
        start = page.index(title)
        nxt = page.find("\n## ", start + len(title))
        end_marker = page.find("\n<!--", start + len(title))
        ends = [e for e in (nxt, end_marker) if e >= 0]
        end = min(ends) + 1 if ends else len(page)
        rest = page[end:].lstrip("\n")
        page = page[:start] + text + ("\n" + rest if rest else "")
    else:
        page = page.rstrip("\n") + "\n\n" + text
    PAGE.write_text(page)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=None, help="folder of the pours (kept; default: a new temporary one)")
    args = ap.parse_args()
    runs_dir = Path(args.runs) if args.runs else Path(tempfile.mkdtemp(prefix="repose-"))
    results = {spacing: {phi: pours(runs_dir, phi, spacing) for phi in ANGLES} for spacing in spacings()}
    own = next(iter(results))                                     # the scene's own spacing
    plot(results[own], FIG / "repose.png", own)
    write(section(results))
    print(json.dumps({f"{spacing * 1000:g} mm": {f"{phi:g}": {"flanks": s["flanks"], "angle": s["angle"]}
                                                for phi, s in summaries.items()}
                      for spacing, summaries in results.items()}))


if __name__ == "__main__":
    main()
