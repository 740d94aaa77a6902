"""`taichi-mps compare` and render/compare.py on synthetic videos of a known moving shape: a trapezoidal
plume growing downward from near the top of the frame, one per video (different colours, speeds and
camera noise), encoded as H.264 like real footage. The truth is the mask each frame was drawn from."""
import csv
import math

import cv2
import numpy as np
import pytest

from conftest import run_cli
from render import VideoWriter
from render.compare import (CompareError, Options, compare_videos, plume_mask, plume_metrics,
                            scale_from_points)

W, H, N, FPS = 240, 160, 10, 10.0
ROI = (20, 4, 200, 150)            # x, y, w, h
PX_PER_M = 1000.0                  # 1 px = 1 mm
DEPTHS_M = (0.03, 0.06, 0.1)


def plume(k, rate, half, spread, delay=0):
    """Mask of frame k: nothing until frame delay, then a trapezoid from row 8 down by rate px a frame."""
    m = np.zeros((H, W), np.uint8)
    k -= delay
    if k <= 0:
        return m
    top, bottom = 8, 8 + rate * k
    grow = spread * (bottom - top)
    pts = np.array([[120 - half, top], [120 + half, top], [120 + half + grow, bottom],
                    [120 - half - grow, bottom]], np.int32)
    cv2.fillPoly(m, [pts], 1)
    return m


def write_video(path, masks, fg, bg, noise=0.0, seed=0, size=None):
    rng = np.random.default_rng(seed)
    with VideoWriter(path, fps=FPS) as v:
        for m in masks:
            f = np.empty((H, W, 3), np.uint8)
            f[:] = bg
            f[m > 0] = fg
            if noise:
                f = np.clip(f + rng.normal(0.0, noise, f.shape), 0, 255).astype(np.uint8)
            if size is not None:
                f = cv2.resize(f, size, interpolation=cv2.INTER_NEAREST)
            v.append(f)


def truth(mask, roi=ROI, depths_px=(30, 60, 100)):
    x, y, w, h = roi
    c = mask[y:y + h, x:x + w]
    rows = np.flatnonzero(c.any(axis=1))
    if not rows.size:
        return None
    widths = []
    for d in depths_px:
        cols = np.flatnonzero(c[d])
        widths.append(cols[-1] - cols[0] + 1 if cols.size else 0)
    return {"front_depth": rows[-1] + 1, "front_x": np.flatnonzero(c.any(axis=0))[-1] + 1,
            "area": int(c.sum()), "widths": widths}


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("videos")
    sim = [plume(k, 10, 6, 0.3) for k in range(N)]
    lab = [plume(k, 11, 5, 0.25) for k in range(N)]
    write_video(d / "sim.mp4", sim, (204, 153, 51), (40, 110, 220))              # sand in water
    write_video(d / "lab.mp4", lab, (70, 60, 50), (225, 228, 230), noise=4.0, seed=1)
    return d, sim, lab


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def check_against_truth(rows, masks, who, offset_frames=0):
    checked = 0
    for k, row in enumerate(rows):
        j = k + offset_frames
        t = truth(masks[j]) if j < len(masks) else None
        front = float(row[f"{who}_front_depth_m"])
        if t is None:
            assert math.isnan(front), (who, k)
            continue
        assert abs(front * PX_PER_M - t["front_depth"]) <= 1, (who, k, front, t)
        assert abs(float(row[f"{who}_front_x_m"]) * PX_PER_M - t["front_x"]) <= 1, (who, k)
        for d, wt in zip(DEPTHS_M, t["widths"]):
            assert abs(float(row[f"{who}_width_at_{d:g}_m"]) * PX_PER_M - wt) <= 2, (who, k, d)
        area = float(row[f"{who}_area_m2"]) * PX_PER_M ** 2
        assert abs(area - t["area"]) <= 0.05 * t["area"] + 20, (who, k)
        checked += 1
    assert checked >= len(rows) - 2 - offset_frames


def test_cli_compare_writes_files_and_metrics_within_a_pixel(videos, tmp_path):
    d, sim, lab = videos
    out = tmp_path / "cmp"
    r = run_cli("compare", d / "sim.mp4", d / "lab.mp4", "--out", out, "--roi", ",".join(map(str, ROI)),
                "--px-per-m", PX_PER_M, "--depths", ",".join(map(str, DEPTHS_M)), timeout=120)
    assert r.returncode == 0, r.stderr
    for name in ("side_by_side.mp4", "overlay.mp4", "metrics.csv"):
        assert (out / name).stat().st_size > 0, name
    try:
        import matplotlib  # noqa: F401
        assert (out / "metrics.png").stat().st_size > 0
    except ImportError:
        assert "matplotlib" in r.stderr
    rows = read_csv(out / "metrics.csv")
    assert len(rows) == N                                  # one row per frame of the simulated video
    assert list(rows[0])[:2] == ["time", "lab_time"]
    assert [float(r["time"]) for r in rows] == pytest.approx([k / FPS for k in range(N)])
    check_against_truth(rows, sim, "sim")
    check_against_truth(rows, lab, "lab")
    for name in ("side_by_side.mp4", "overlay.mp4"):
        cap = cv2.VideoCapture(str(out / name))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == N
        assert int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == (2 * W if name.startswith("side") else W)
        cap.release()


def test_time_offset_pairs_the_later_lab_frames(tmp_path):
    sim = [plume(k, 10, 6, 0.3) for k in range(6)]
    lab = [plume(k, 10, 6, 0.3, delay=2) for k in range(8)]      # the lab release 0.2 s later
    write_video(tmp_path / "sim.mp4", sim, (204, 153, 51), (40, 110, 220))
    write_video(tmp_path / "lab.mp4", lab, (70, 60, 50), (225, 228, 230))
    summary = compare_videos(tmp_path / "sim.mp4", tmp_path / "lab.mp4", tmp_path / "out",
                             Options(roi=ROI, px_per_m=PX_PER_M, time_offset=0.2, depths=list(DEPTHS_M)),
                             log=lambda m: None)
    rows = read_csv(tmp_path / "out" / "metrics.csv")
    assert summary["rows"] == len(rows) == 6
    assert float(rows[1]["lab_time"]) == pytest.approx(0.3)
    check_against_truth(rows, lab, "lab", offset_frames=2)
    # same shape, same timing once offset: the sim and lab fronts agree to a pixel
    assert summary["rms"]["front_depth_m"] * PX_PER_M <= 1.0


def test_resized_sim_and_pixel_units(videos, tmp_path):
    """A sim video at twice the size is brought to the lab size; without a scale, metrics are in px."""
    d, sim, lab = videos
    write_video(tmp_path / "big.mp4", sim, (204, 153, 51), (40, 110, 220), size=(2 * W, 2 * H))
    summary = compare_videos(tmp_path / "big.mp4", d / "lab.mp4", tmp_path / "out", Options(roi=ROI),
                             log=lambda m: None)
    rows = read_csv(tmp_path / "out" / "metrics.csv")
    assert summary["unit"] == "px" and "sim_front_depth_px" in rows[0] and "sim_area_px2" in rows[0]
    assert summary["depths"] == [38.0, 75.0, 112.0]         # 1/4, 1/2, 3/4 of the 150 px ROI
    for k in range(2, N):
        assert abs(float(rows[k]["sim_front_depth_px"]) - truth(sim[k])["front_depth"]) <= 1


def test_plume_metrics_of_an_exact_mask():
    m = np.zeros((50, 60), np.uint8)
    m[5:30, 10:21] = 1                    # rows 5..29, columns 10..20
    got = plume_metrics(m, [4, 5, 29.5, 30, 80])
    assert got["front_depth"] == 30 and got["front_x"] == 21 and got["area"] == 25 * 11
    assert got["widths"][:4] == [0.0, 11.0, 11.0, 0.0] and math.isnan(got["widths"][4])
    empty = plume_metrics(np.zeros((5, 5), np.uint8), [1])
    assert math.isnan(empty["front_depth"]) and empty["area"] == 0 and empty["widths"] == [0.0]


def test_plume_mask_keeps_the_largest_component_and_ignores_noise():
    rng = np.random.default_rng(3)
    bg = np.full((80, 100, 3), 200, np.uint8)
    f = np.clip(bg + rng.normal(0, 3, bg.shape), 0, 255).astype(np.uint8)
    assert plume_mask(f, bg).sum() == 0                          # encoding-like noise: no plume
    f[10:40, 10:30] = 40                                         # the plume
    f[60:70, 70:80] = 40                                         # a smaller blob
    m = plume_mask(f, bg)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    assert (rows[0], rows[-1], cols[0], cols[-1]) == (10, 39, 10, 29)   # the corners are rounded off
    assert m[10:40, 10:30].sum() >= 0.97 * 600 and m[60:70, 70:80].sum() == 0
    assert plume_mask(f, bg, threshold=250).sum() == 0           # a fixed threshold above the contrast


def test_scale_from_reference_points():
    assert scale_from_points(10, 10, 310, 410, 0.5) == pytest.approx(1000.0)
    with pytest.raises(CompareError):
        scale_from_points(1, 1, 1, 1, 0.1)


def test_cli_errors_are_one_line(videos, tmp_path):
    d, _, _ = videos
    tall = tmp_path / "tall.mp4"
    with VideoWriter(tall, fps=FPS) as v:
        v.append(np.zeros((200, 100, 3), np.uint8))
    cases = [
        (["compare", d / "missing.mp4", d / "lab.mp4", "--out", tmp_path / "o"], "no such"),
        (["compare", tall, d / "lab.mp4", "--out", tmp_path / "o"], "aspect"),
        (["compare", d / "sim.mp4", d / "lab.mp4", "--out", tmp_path / "o", "--roi", "0,0,500,10"], "--roi"),
        (["compare", d / "sim.mp4", d / "lab.mp4", "--out", tmp_path / "o", "--threshold", "abc"],
         "--threshold"),
        (["compare", d / "sim.mp4", d / "lab.mp4", "--out", tmp_path / "o", "--ref-points", "1,2,3"],
         "--ref-points"),
    ]
    for args, word in cases:
        r = run_cli(*args, timeout=60)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:") and word in lines[0], r.stderr
        assert "Traceback" not in r.stderr
