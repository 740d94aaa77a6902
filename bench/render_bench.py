"""Time the renderer: 100k particles at 1280x720 on the CPU (first compile excluded).

    python bench/render_bench.py [--n 100000] [--frames 20] [--threads 0]

Prints median/mean/min ms per frame for ``Rasterizer.render`` and for ``FrameRenderer.frame``
(which adds colour lookup and overlays).
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from render import FrameRenderer, ensure_taichi  # noqa: E402


def scene(n, window=(0.0, 0.0, 1.6, 0.9)):
    """A lattice block of n particles (two materials) filling ~40 % of the window."""
    xmin, ymin, xmax, ymax = window
    area = 0.4 * (xmax - xmin) * (ymax - ymin)
    spacing = (area / n) ** 0.5
    nx = int(round(0.6 * (xmax - xmin) / spacing))
    ny = int(np.ceil(n / nx))
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    pos = np.stack([xmin + 0.05 + (ix.ravel() + 0.5) * spacing,
                    ymin + 0.05 + (iy.ravel() + 0.5) * spacing], axis=1)[:n]
    pos += np.random.default_rng(0).normal(0, 0.1 * spacing, pos.shape)
    mat = (pos[:, 1] > ymin + 0.05 + 0.5 * ny * spacing).astype(np.int32)
    wx = np.arange(xmin, xmax, spacing)
    walls = np.concatenate([np.stack([wx, np.full_like(wx, ymin + 0.05 - k * spacing)], 1)
                            for k in range(1, 4)])
    return spacing, pos, mat, walls


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0, help="CPU threads (0 = Taichi default)")
    a = ap.parse_args()
    ensure_taichi("cpu", **({"cpu_max_num_threads": a.threads} if a.threads else {}))
    window = (0.0, 0.0, 1.6, 0.9)
    spacing, pos, mat, walls = scene(a.n, window)
    fr = FrameRenderer(window, spacing, ["sand", "water"], width=1280, title="bench")
    w, h = fr.size
    colors = fr.palette[mat]
    print(f"{len(pos)} particles + {len(walls)} wall particles, {w}x{h}, "
          f"disk diameter {2 * fr.raster.radius_px:.2f} px")
    fr.frame(pos, mat, walls, 0.0)  # compile
    for label, fn in (("Rasterizer.render", lambda: fr.raster.render(pos, colors, walls)),
                      ("FrameRenderer.frame", lambda: fr.frame(pos, mat, walls, 0.1))):
        fn()
        ts = []
        for _ in range(a.frames):
            t0 = time.perf_counter()
            fn()
            ts.append((time.perf_counter() - t0) * 1e3)
        print(f"{label:22s} median {np.median(ts):6.2f}  mean {np.mean(ts):6.2f}  "
              f"min {np.min(ts):6.2f} ms/frame")

if __name__ == "__main__":
    main()
