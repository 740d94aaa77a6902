"""Comparison of a simulated video with laboratory footage: plume outlines and metrics per frame.

NumPy and OpenCV only (matplotlib, when installed, for the plot); nothing here knows the solver. Both
videos must show the same view (the same region, the same aspect ratio): render the simulation with a
camera window that matches the lab camera (``taichi-mps render RUN --window ... --no-overlays``). A
simulated video of another size is resized to the lab frame size, so that one region of interest and
one pixel scale serve both.

Method, per video:

1. background subtraction against the video's first frame: the largest absolute difference over the
   three colour channels, inside the region of interest (ROI);
2. a threshold: Otsu's on that difference image, at least ``MIN_OTSU`` (so that encoding noise in a
   frame without a plume is not split into two classes), or a fixed grey level 0-255;
3. morphological opening, then closing, with an elliptical kernel ``kernel`` px across;
4. the largest 8-connected component (at least ``min_area`` px) is the plume.

Metrics of the plume, per frame, with the origin at the top-left corner of the ROI, depth measured
downwards and x to the right, in metres with a pixel scale (pixels without one):

- ``front_depth``: the lowest point of the plume, i.e. the bottom edge of its lowest pixel row (max row
  + 1) below the ROI top; this is the front of a plume falling or sinking through water;
- ``front_x``: the rightmost extent, the right edge of its rightmost pixel column (max column + 1)
  from the ROI's left edge; the front of a surge running to the right;
- ``width_at_D``: at depth D below the ROI top, the extent (rightmost - leftmost + 1 pixels) of the
  plume in the pixel row holding D; 0 where the plume does not reach that row;
- ``area``: the number of plume pixels.

Without a plume in a frame the fronts are NaN, the widths and the area 0.

The timeline is the simulated video's: row k is at ``time = k / fps_sim``; the lab frame shown beside
it is the one nearest to ``time + time_offset`` (the lab time at which the simulation starts), NaN
metrics where the lab video has no such frame.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

MIN_OTSU = 15          # least Otsu threshold (grey levels of difference)
SIM_OUTLINE = (230, 30, 30)     # RGB: the simulated outline in overlay.mp4
LAB_OUTLINE = (250, 210, 0)     # RGB: the lab outline, thinner
ROI_COLOR = (0, 170, 0)


class CompareError(Exception):
    """A video that cannot be read or options that do not fit it (one line for the user)."""


# ------------------------------------------------------------------ geometry, scale

def scale_from_points(x1, y1, x2, y2, dist_m):
    """Pixels per metre from two reference points (pixel coordinates) a known distance apart."""
    d = math.hypot(x2 - x1, y2 - y1)
    if not dist_m > 0 or d == 0:
        raise CompareError("--ref-points: the two points must differ and the distance be positive")
    return d / dist_m


@dataclass
class Options:
    roi: tuple | None = None          # (x, y, w, h) px in lab frame coordinates; None: whole frame
    px_per_m: float | None = None     # None: metrics in pixels
    time_offset: float = 0.0          # lab time at sim time 0 [s]
    threshold: str | float = "otsu"   # "otsu" or a grey level 0-255
    depths: list | None = None        # in metres (pixels without a scale); None: 1/4, 1/2, 3/4 of the ROI
    kernel: int = 5                   # morphology kernel diameter [px]
    min_area: int = 20                # least component area [px]


# ------------------------------------------------------------------ segmentation and metrics

def plume_mask(frame, background, threshold="otsu", kernel=5, min_area=20):
    """Binary mask (uint8 0/1, frame size) of the largest changed region of ``frame``.

    ``frame`` and ``background`` are (H, W, 3) uint8 images of equal size (cropped to the ROI).
    """
    diff = cv2.absdiff(frame, background).max(axis=2)
    if threshold == "otsu":
        t, _ = cv2.threshold(diff, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        t = max(float(t), MIN_OTSU)
    else:
        t = float(threshold)
    binary = (diff > t).astype(np.uint8)
    if kernel and kernel > 1:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (int(kernel), int(kernel)))
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, k)
        binary = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, k)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n <= 1:
        return np.zeros_like(binary)
    areas = stats[1:, cv2.CC_STAT_AREA]
    best = int(np.argmax(areas)) + 1
    if areas[best - 1] < min_area:
        return np.zeros_like(binary)
    return (labels == best).astype(np.uint8)


def plume_metrics(mask, depths_px):
    """Metrics of a plume mask in pixels: dict front_depth, front_x, area, widths (list per depth)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return {"front_depth": math.nan, "front_x": math.nan, "area": 0.0,
                "widths": [0.0] * len(depths_px)}
    cols = np.flatnonzero(mask.any(axis=0))
    widths = []
    for d in depths_px:
        r = int(math.floor(d))
        if r < 0 or r >= mask.shape[0]:
            widths.append(math.nan)
            continue
        c = np.flatnonzero(mask[r])
        widths.append(float(c[-1] - c[0] + 1) if c.size else 0.0)
    return {"front_depth": float(rows[-1] + 1), "front_x": float(cols[-1] + 1),
            "area": float(mask.sum()), "widths": widths}


# ------------------------------------------------------------------ video input

class _Video:
    """Sequential reader of an MP4 (OpenCV), frames as RGB uint8."""

    def __init__(self, path, what):
        self.path = Path(path)
        if not self.path.is_file():
            raise CompareError(f"{path}: no such {what} video")
        self.cap = cv2.VideoCapture(str(self.path))
        if not self.cap.isOpened():
            raise CompareError(f"{path}: cannot open the {what} video")
        self.fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.index = -1
        self.frame = None
        first = self.next()
        if first is None:
            raise CompareError(f"{path}: the {what} video has no frames")
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise CompareError(f"{path}: cannot read the frame rate of the {what} video")
        self.first = first
        self.size = (first.shape[1], first.shape[0])   # (w, h)

    def next(self):
        ok, bgr = self.cap.read()
        if not ok:
            return None
        self.index += 1
        self.frame = bgr[:, :, ::-1].copy()
        return self.frame

    def at(self, index):
        """The frame ``index`` (reading forward only), or None before the start or past the end."""
        if index < 0:
            return None
        while self.index < index:
            if self.next() is None:
                return None
        return self.frame if self.index == index else None

    def close(self):
        self.cap.release()


def _resize(img, size):
    if (img.shape[1], img.shape[0]) == size:
        return img
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def _even(img):
    h, w = img.shape[:2]
    if h % 2 or w % 2:
        img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
    return img


def _crop(img, roi):
    x, y, w, h = roi
    return img[y:y + h, x:x + w]


# ------------------------------------------------------------------ drawing

def _outline(img, mask, roi, color, thickness):
    x, y, _, _ = roi
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if contours:
        cv2.drawContours(img, contours, -1, color, thickness, cv2.LINE_AA, offset=(x, y))


def _label(img, text, row=0):
    from .overlay import put_text, text_color
    h = img.shape[0]
    scale = max(14, h // 24)
    patch = img[: scale * (row + 1) + 6].reshape(-1, 3).mean(axis=0)
    put_text(img, text, (6, scale * (row + 1)), text_color(tuple(int(v) for v in patch)))


# ------------------------------------------------------------------ the comparison

def _columns(depths, unit):
    area_unit = "m2" if unit == "m" else "px2"
    names = [f"front_depth_{unit}", f"front_x_{unit}", f"area_{area_unit}"]
    names += [f"width_at_{d:g}_{unit}" for d in depths]
    return names


def _values(metrics, scale):
    s = scale or 1.0
    return [metrics["front_depth"] / s, metrics["front_x"] / s, metrics["area"] / (s * s)] + \
        [w / s for w in metrics["widths"]]


def _fmt(v):
    return "nan" if not math.isfinite(v) else f"{v:.6g}"


def compare_videos(sim_path, lab_path, out_dir, options=None, log=print):
    """Compare ``sim_path`` with ``lab_path``; write side_by_side.mp4, overlay.mp4, metrics.csv and
    metrics.png (with matplotlib) into ``out_dir``. Returns a summary dict (rows, columns, rms, files).
    """
    from .video import VideoWriter

    o = options or Options()
    unit = "m" if o.px_per_m else "px"
    sim = _Video(sim_path, "simulated")
    lab = _Video(lab_path, "laboratory")
    try:
        w, h = lab.size
        sw, sh = sim.size
        if abs(sw / sh - w / h) > 0.02 * (w / h):
            raise CompareError(f"the videos have different aspect ratios ({sw}x{sh} and {w}x{h}); render "
                               "the simulation with a window matching the lab view (taichi-mps render "
                               "RUN --window XMIN,YMIN,XMAX,YMAX)")
        roi = tuple(int(v) for v in o.roi) if o.roi else (0, 0, w, h)
        rx, ry, rw, rh = roi
        if rw <= 0 or rh <= 0 or rx < 0 or ry < 0 or rx + rw > w or ry + rh > h:
            raise CompareError(f"--roi {rx},{ry},{rw},{rh} is not inside the {w}x{h} lab frame")
        if o.depths is None:
            depths = [round(f * rh / (o.px_per_m or 1.0), 6 if o.px_per_m else 0) for f in (0.25, 0.5, 0.75)]
        else:
            depths = list(o.depths)
        depths_px = [d * (o.px_per_m or 1.0) for d in depths]
        names = _columns(depths, unit)
        header = ["time", "lab_time"] + [f"sim_{n}" for n in names] + [f"lab_{n}" for n in names]

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        sim_bg = _crop(_resize(sim.first, (w, h)), roi)
        lab_bg = _crop(lab.first, roi)
        kw = dict(threshold=o.threshold, kernel=o.kernel, min_area=o.min_area)
        rows = []
        side = VideoWriter(out / "side_by_side.mp4", fps=sim.fps)
        over = VideoWriter(out / "overlay.mp4", fps=sim.fps)
        blank = np.full((h, w, 3), 96, np.uint8)
        try:
            frame = sim.first
            k = 0
            while frame is not None:
                t = k / sim.fps
                t_lab = t + o.time_offset
                simf = _resize(frame, (w, h))
                sim_mask = plume_mask(_crop(simf, roi), sim_bg, **kw)
                sim_m = plume_metrics(sim_mask, depths_px)
                labf = lab.at(int(round(t_lab * lab.fps)))
                if labf is not None:
                    lab_mask = plume_mask(_crop(labf, roi), lab_bg, **kw)
                    lab_vals = _values(plume_metrics(lab_mask, depths_px), o.px_per_m)
                else:
                    lab_mask = None
                    lab_vals = [math.nan] * len(names)
                rows.append([t, t_lab] + _values(sim_m, o.px_per_m) + lab_vals)

                left = simf.copy()
                right = labf.copy() if labf is not None else blank.copy()
                for img in (left, right):
                    if o.roi:
                        cv2.rectangle(img, (rx, ry), (rx + rw - 1, ry + rh - 1), ROI_COLOR, 1)
                _outline(left, sim_mask, roi, SIM_OUTLINE, 1)
                if lab_mask is not None:
                    _outline(right, lab_mask, roi, LAB_OUTLINE, 1)
                _label(left, f"simulation  t = {t:.3f} s")
                _label(right, f"laboratory  t = {t_lab:.3f} s" if labf is not None
                       else "laboratory: no frame")
                side.append(_even(np.concatenate([left, right], axis=1)))

                ov = labf.copy() if labf is not None else blank.copy()
                if lab_mask is not None:
                    _outline(ov, lab_mask, roi, LAB_OUTLINE, 1)
                _outline(ov, sim_mask, roi, SIM_OUTLINE, 2)
                _label(ov, f"t = {t:.3f} s   red: simulation, yellow: lab")
                over.append(_even(ov))
                frame = sim.next()
                k += 1
        finally:
            side.close()
            over.close()
    finally:
        sim.close()
        lab.close()

    with open(out / "metrics.csv", "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(header)
        for r in rows:
            wr.writerow([_fmt(v) for v in r])
    files = [out / "side_by_side.mp4", out / "overlay.mp4", out / "metrics.csv"]

    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    n = len(names)
    rms = {}
    for j, name in enumerate(names):
        a, b = data[:, 2 + j], data[:, 2 + n + j]
        ok = np.isfinite(a) & np.isfinite(b)
        rms[name] = float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else math.nan
    png = _plot(out / "metrics.png", data, names, log)
    if png:
        files.append(png)
    return {"rows": len(rows), "columns": header, "rms": rms, "files": files, "roi": roi,
            "depths": depths, "unit": unit}


def _plot(path, data, names, log):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("note: matplotlib is not installed, metrics.png skipped (pip install matplotlib)")
        return None
    n = len(names)
    groups = [[0], [1], [2], list(range(3, n))]
    titles = ["front depth", "front x (rightmost)", "area", "width at depth"]
    if n == 3:
        groups, titles = groups[:3], titles[:3]
    fig, axes = plt.subplots(len(groups), 1, figsize=(7, 2.2 * len(groups)), sharex=True)
    t = data[:, 0]
    for ax, group, title in zip(axes, groups, titles):
        for i, j in enumerate(group):
            color = f"C{i}"
            label = names[j].rsplit("_", 1)[0].replace("_", " ")
            ax.plot(t, data[:, 2 + j], "-", color=color, label=f"sim {label}")
            ax.plot(t, data[:, 2 + n + j], "--", color=color, label=f"lab {label}")
        unit_j = names[group[0]].rsplit("_", 1)[1]
        ax.set_ylabel(f"{title} [{unit_j}]")
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
