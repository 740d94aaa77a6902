"""Dry granular column collapse: the runout against Lube et al. (2005) and the deposit's rest."""
import math
from pathlib import Path

import numpy as np

from .common import SCENES, body_front, completed, json_load, run, snapshots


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
        from ..scene.load import load_scene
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
