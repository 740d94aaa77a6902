"""Tests of the render package (palette, rasteriser, overlays, frames, video).

The reference image tests/data/render_reference.png is made by the renderer
itself; regenerate it after an intended change with

    RENDER_REGENERATE=1 pytest tests/test_render.py -k reference
"""
import os
from pathlib import Path

import numpy as np
import pytest

from render import (WALL_COLOR, FrameRenderer, Rasterizer, VideoWriter, colormap,
                    ensure_taichi, material_colors)
from render.overlay import colorbar_rect, format_length, nice_length
from render.palette import parse_color

REFERENCE = Path(__file__).parent / "data" / "render_reference.png"
WINDOW = (0.0, 0.0, 0.8, 0.45)   # 160 px wide -> 200 px/m, 90 px high
SPACING = 0.02                    # 4 px disks
BG = (255, 255, 255)


@pytest.fixture(scope="module", autouse=True)
def taichi_cpu():
    ensure_taichi("cpu")


@pytest.fixture(scope="module")
def scene():
    """10 x 6 lattice (left half sand, right half water) above a row of wall particles,
    plus a few loose water particles at sub-pixel positions (anti-aliasing).

    Lattice centres sit on pixel centres: x = 0.1025 + 0.02 i -> column 20.5 + 4 i.
    """
    ix, iy = np.meshgrid(np.arange(10), np.arange(6))
    pos = np.stack([0.1025 + SPACING * ix.ravel(), 0.0625 + SPACING * iy.ravel()], axis=1)
    loose = np.array([[0.4 + 0.0137 * k, 0.3 - 0.0191 * k] for k in range(6)])
    pos = np.concatenate([pos, loose])
    mat = np.concatenate([(ix.ravel() >= 5), np.ones(6, bool)]).astype(np.int32)  # 1 = water
    wx = np.arange(0.0025, 0.8, SPACING)
    walls = np.stack([wx, np.full_like(wx, 0.0425)], axis=1)
    return pos, mat, walls


@pytest.fixture(scope="module")
def palette():
    return material_colors(["sand", "water"])


def pixel(rast, img, xy):
    col, row = rast.world_to_pixel(xy)[0]
    return tuple(int(v) for v in img[int(row), int(col)])


# ---------------------------------------------------------------- palette ---

def test_default_material_colours():
    water, sand, mud, air = material_colors(["water", "sand", "mud", "air"]).astype(int)
    assert water[2] > water[1] > water[0]             # blue dominant
    assert sand[0] > sand[1] > sand[2]                # ochre: r > g > b
    assert mud.max() < sand.max() and mud[0] > mud[2]  # darker brown
    assert air.min() > 200                            # light


def test_unknown_materials_get_distinct_colours():
    cols = material_colors(["a", "b", "c", "saturated_sand"])
    assert len({tuple(c) for c in cols}) == 4
    assert tuple(cols[3]) == tuple(material_colors(["sand"])[0])
    assert all(tuple(c) != WALL_COLOR for c in cols)


def test_overrides_and_hex_parsing():
    cols = material_colors(["water", "sand", "gravel"],
                           {"water": "#102030", "gravel": (1, 2, 3)})
    assert cols.dtype == np.uint8 and cols.shape == (3, 3)
    assert tuple(cols[0]) == (16, 32, 48)
    assert tuple(cols[1]) == (204, 153, 51)
    assert tuple(cols[2]) == (1, 2, 3)
    assert parse_color("ff8000") == (255, 128, 0)
    assert parse_color("#fff") == (255, 255, 255)
    for bad in ("#12345", "#gggggg", (1, 2), (0, 0, 300)):
        with pytest.raises(ValueError):
            parse_color(bad)


def test_colormap_endpoints_and_viridis_luminance():
    v = colormap([0.0, 1.0], 0.0, 1.0)
    assert tuple(v[0]) == (68, 1, 84) and tuple(v[1]) == (253, 231, 37)
    ramp = colormap(np.linspace(-1, 2, 301), 0.0, 1.0).astype(float)
    lum = ramp @ [0.2126, 0.7152, 0.0722]
    assert np.all(np.diff(lum) >= -0.5)               # monotone (up to rounding)
    assert tuple(ramp[0]) == (68, 1, 84) and tuple(ramp[-1]) == (253, 231, 37)  # clipped
    cw = colormap([0.0, 0.5, 1.0], 0.0, 1.0, "coolwarm").astype(int)
    assert cw[0, 2] > cw[0, 0] and cw[2, 0] > cw[2, 2]  # blue ... red
    assert np.ptp(cw[1]) < 10                          # neutral middle
    assert colormap([3.0, 3.0], 3.0, 3.0).shape == (2, 3)
    with pytest.raises(ValueError):
        colormap([0.0], 0, 1, "nope")


# ----------------------------------------------------------------- raster ---

def test_image_size_from_window_aspect():
    empty = Rasterizer(WINDOW, width=160).render(np.zeros((0, 2)), np.zeros((0, 3), np.uint8))
    assert empty.shape == (90, 160, 3) and (empty == 255).all()
    r = Rasterizer((0.0, 0.0, 1.0, 0.33), width=160)
    assert (r.width, r.height) == (160, 52)           # 52.8 -> even
    r = Rasterizer((-1.0, 0.0, 1.0, 0.5), width=161)
    assert r.width % 2 == 0 and r.height % 2 == 0


def test_disk_centres_background_and_walls(scene, palette):
    pos, mat, walls = scene
    rast = Rasterizer(WINDOW, width=160, spacing=SPACING, background=BG)
    img = rast.render(pos, palette[mat], walls)
    assert img.shape == (90, 160, 3) and img.dtype == np.uint8
    for k in (0, 7, 33, 59):
        assert pixel(rast, img, pos[k]) == tuple(palette[mat[k]])
    assert pixel(rast, img, walls[3]) == WALL_COLOR
    assert tuple(img[5, 150]) == BG
    # y up: the top lattice row is higher in the image (smaller row index)
    assert rast.world_to_pixel(pos[-1])[0, 1] < rast.world_to_pixel(pos[0])[0, 1]


def test_fluid_drawn_over_walls(palette):
    rast = Rasterizer(WINDOW, width=160, spacing=SPACING)
    p = np.array([[0.4025, 0.2025]])
    img = rast.render(p, palette[[1]], wall_positions=p)
    assert pixel(rast, img, p[0]) == tuple(palette[1])
    img = rast.render(np.zeros((0, 2)), np.zeros((0, 3), np.uint8), wall_positions=p)
    assert pixel(rast, img, p[0]) == WALL_COLOR


def test_moving_walls_are_redrawn():
    rast = Rasterizer(WINDOW, width=160, spacing=SPACING)
    none = (np.zeros((0, 2)), np.zeros((0, 3), np.uint8))
    a, b = np.array([[0.1025, 0.2025]]), np.array([[0.5025, 0.2025]])
    img = rast.render(*none, wall_positions=a)
    assert pixel(rast, img, a[0]) == WALL_COLOR and pixel(rast, img, b[0]) == BG
    img = rast.render(*none, wall_positions=b)
    assert pixel(rast, img, a[0]) == BG and pixel(rast, img, b[0]) == WALL_COLOR


def test_kernels_compile_once_for_many_renderers():
    from render import raster
    rng = np.random.default_rng(0)
    for w in (64, 96, 128):
        Rasterizer((0.0, 0.0, 1.0, 1.0), width=w, spacing=0.05).render(
            rng.random((20, 2)), np.zeros((20, 3), np.uint8), rng.random((5, 2)))
    compiled = getattr(raster._splat._primal, "compiled_kernels", None)
    if compiled is None:
        pytest.skip("Taichi internals changed")
    assert len(compiled) == 1 and len(raster._composite._primal.compiled_kernels) == 1


def test_minimum_disk_size_and_nan_skipped():
    rast = Rasterizer(WINDOW, width=160, spacing=1e-6)
    assert rast.radius_px == pytest.approx(0.75)
    img = rast.render(np.array([[0.4025, 0.2025], [np.nan, 0.1], [50.0, -50.0]]),
                      np.array([[0, 0, 0]] * 3, np.uint8))
    assert pixel(rast, img, (0.4025, 0.2025)) == (0, 0, 0)
    assert (img < 255).any(axis=2).sum() <= 9


def test_reference_image(scene, palette):
    import cv2
    pos, mat, walls = scene
    img = Rasterizer(WINDOW, width=160, spacing=SPACING).render(pos, palette[mat], walls)
    if os.environ.get("RENDER_REGENERATE") == "1" or not REFERENCE.exists():
        REFERENCE.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(REFERENCE), img[:, :, ::-1])
        if os.environ.get("RENDER_REGENERATE") != "1":
            pytest.fail(f"reference image was missing; wrote {REFERENCE}")
    ref = cv2.imread(str(REFERENCE), cv2.IMREAD_COLOR)[:, :, ::-1]
    assert ref.shape == img.shape
    assert np.abs(ref.astype(int) - img.astype(int)).mean() < 2


# ---------------------------------------------------------------- overlays ---

def test_scale_bar_length():
    assert nice_length(0.8) == pytest.approx(0.1)
    assert nice_length(2.0) == pytest.approx(0.2)
    assert nice_length(3.0) == pytest.approx(0.5)
    assert nice_length(5.0) == pytest.approx(1.0)
    assert format_length(0.1) == "0.1 m" and format_length(0.005) == "5 mm"


def test_frame_overlays_and_colour_bar(scene):
    pos, mat, walls = scene
    fr = FrameRenderer(WINDOW, SPACING, ["sand", "water"], width=160, title="test")
    plain = FrameRenderer(WINDOW, SPACING, ["sand", "water"], width=160,
                          show_time=False, show_scale_bar=False).frame(pos, mat, walls)
    img = fr.frame(pos, mat, walls, time=0.25)
    assert img.shape == plain.shape == (90, 160, 3)
    assert (img[:15, :60] != plain[:15, :60]).any()    # time stamp drawn
    x0, y0, x1, y1 = colorbar_rect(img)
    assert (img[y0:y1, x0:x1] == 255).all()            # no colour bar without scalar
    sc = fr.frame(pos, mat, walls, time=0.25, scalar=pos[:, 1], scalar_name="y",
                  vmin=0.0, vmax=1.0)
    strip = sc[y0:y1, (x0 + x1) // 2].astype(int)
    assert np.abs(strip[0] - (253, 231, 37)).max() <= 3     # vmax colour on top
    assert np.abs(strip[-1] - (68, 1, 84)).max() <= 3       # vmin colour at the bottom
    assert len(np.unique(strip, axis=0)) > 10                # a gradient


def test_frame_scalar_colours_particles(scene):
    pos, mat, walls = scene
    fr = FrameRenderer(WINDOW, SPACING, ["sand", "water"], width=160,
                       show_time=False, show_scale_bar=False)
    img = fr.frame(pos, mat, walls, scalar=np.zeros(len(pos)), vmin=0.0, vmax=1.0)
    assert pixel(fr.raster, img, pos[0]) == (68, 1, 84)
    with pytest.raises(ValueError):
        fr.frame(pos, np.full(len(pos), 5), walls)


# ------------------------------------------------------------------- video ---

def test_video_six_frames(tmp_path, scene):
    import imageio.v2 as imageio
    pos, mat, walls = scene
    fr = FrameRenderer(WINDOW, SPACING, ["sand", "water"], width=160)
    path = tmp_path / "sub" / "out.mp4"
    with VideoWriter(path, fps=25, png_dir=tmp_path / "png") as video:
        for k in range(6):                                # 0.05 s at every 0.01 s
            video.append(fr.frame(pos + [0.01 * k, 0.0], mat, walls, time=0.01 * k))
    video.close()                                         # second close is fine
    reader = imageio.get_reader(str(path))
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == 6
    assert frames[0].shape == (90, 160, 3)
    assert len(list((tmp_path / "png").glob("frame_*.png"))) == 6
    with pytest.raises(RuntimeError):
        video.append(frames[0])


def test_video_single_frame_and_errors(tmp_path):
    import imageio.v2 as imageio
    path = tmp_path / "one.mp4"
    v = VideoWriter(path)
    with pytest.raises(ValueError):
        v.append(np.zeros((9, 16, 3), np.uint8))          # odd height
    v.append(np.full((90, 160, 3), 200, np.uint8))
    with pytest.raises(ValueError):
        v.append(np.zeros((92, 160, 3), np.uint8))        # size change
    v.close()
    v.close()
    reader = imageio.get_reader(str(path))
    assert sum(1 for _ in reader) == 1
    reader.close()
    VideoWriter(tmp_path / "none.mp4").close()            # no frames: nothing written
    assert not (tmp_path / "none.mp4").exists()


def test_video_duration_follows_fps(tmp_path):
    """10 frames at 5 frames per second play for 2 s."""
    import imageio.v2 as iio
    path = tmp_path / "d.mp4"
    with VideoWriter(path, fps=5) as video:
        for k in range(10):
            video.append(np.full((64, 96, 3), 20 * k, np.uint8))
    reader = iio.get_reader(path)
    meta = reader.get_meta_data()
    assert meta["fps"] == pytest.approx(5.0)
    assert sum(1 for _ in reader) == 10
    assert meta["duration"] == pytest.approx(2.0, abs=0.21)
