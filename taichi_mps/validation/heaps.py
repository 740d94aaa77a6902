"""Heaps and slopes: the deposit's contiguous body, its flank angles, the poured heap (angle of
repose) and the slumping wedge, in air and under water."""
import math
from pathlib import Path

import numpy as np

from .common import SCENES, completed, run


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
    return profile_flanks(*column_profile(pos, l0), low, stop)


def column_profile(pos, l0):
    """A heap's surface profile: the centres xc of the occupied columns one spacing wide, in order of
    x, and each column's height h (its highest particle plus half a spacing)."""
    x, y = pos[:, 0], pos[:, 1]
    edges = np.arange(x.min(), x.max() + l0, l0)
    k = np.digitize(x, edges) - 1
    cols = np.unique(k)
    xc = edges[cols] + 0.5 * l0
    h = np.array([y[k == c].max() for c in cols]) + 0.5 * l0
    return xc, h


def profile_shape_exponents(xc, h, l0, low=0.3, high=0.9):
    """How each flank of a profile h(xc) curves: the exponent n of h ~ s^n fitted (in logs) over the
    columns between ``low`` and ``high`` of the summit's height, s the distance from the toe (the
    outer edge of the outermost column). A cone has n = 1; a heap of a strength that does not grow with
    depth (a constant yield stress c) spreads to Nye's dome h^2 = 2 c s / (rho' g), n = 1/2
    (docs/rheology-investigations.md, "Its shape is a dome"). The column heights come in whole rows,
    and near the toe a row is a large part of the height: a lattice cone 7 cm high reads 0.89-0.95 at
    5 mm and 0.93-0.97 at 2.5 mm over the default band (0.78-0.86 and 0.89-0.97 from 10 % up), a dome
    0.50 at both. nan for a side with fewer than three such columns."""
    xc, h = np.asarray(xc, float), np.asarray(h, float)
    top, summit = h.max(), int(np.argmax(h))
    out = []
    for walk, toe in ((range(0, summit), xc[0] - 0.5 * l0), (range(len(h) - 1, summit, -1),
                                                              xc[-1] + 0.5 * l0)):
        sel = [i for i in walk if low * top < h[i] < high * top]
        if len(sel) < 3:
            out.append(math.nan)
            continue
        out.append(float(np.polyfit(np.log(np.abs(xc[sel] - toe)), np.log(h[sel]), 1)[0]))
    return out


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
    from ..scene.load import load_scene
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
    from ..cli import init_taichi
    from ..runner import run_scene
    from ..scene.build import build_particles
    from ..scene.load import load_scene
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
