"""`taichi-mps render RUN_DIR`: re-rendering a run's snapshots. The run directory is written here in the
format CONTRACT.md gives (snapshots/NNNNNN.npz, run.json with scene_file and spacing), so the tests do
not step the solver."""
import json

import cv2
import numpy as np
import pytest

from conftest import TINY_TANK, run_cli

WATER = np.array([40, 110, 220])
FRAMES = 4


def write_run(directory, scene_file, frames=FRAMES):
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    p = build_particles(load_scene(scene_file))
    snaps = directory / "snapshots"
    snaps.mkdir(parents=True)
    for k in range(frames):
        pos = p.position + np.array([0.01 * k, 0.0])            # the block slides to the right
        vel = np.tile([0.1 * k, 0.0], (len(pos), 1))
        np.savez(snaps / f"{k:06d}.npz", position=pos, velocity=vel,
                 pressure=np.linspace(0.0, 100.0 * (k + 1), len(pos)),
                 material=p.material.astype(np.int32), material_names=np.array(p.material_names),
                 wall_position=p.wall_position, time=np.float64(0.01 * k))
    (directory / "run.json").write_text(json.dumps({"status": "completed", "scene": "tiny tank",
                                                    "scene_file": str(scene_file), "spacing": 0.01}))
    return directory


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    base = tmp_path_factory.mktemp("render")
    scene = base / "tiny_tank.toml"
    scene.write_text(TINY_TANK)
    return write_run(base / "run", scene)


def frames_of(path):
    cap = cv2.VideoCapture(str(path))
    fps = cap.get(cv2.CAP_PROP_FPS)
    out = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        out.append(bgr[:, :, ::-1])
    cap.release()
    return out, fps


def near(img, rgb, tol=30):
    return int((np.abs(img.astype(int) - rgb).max(axis=2) <= tol).sum())


def test_render_default_output_and_frames(run_dir):
    r = run_cli("render", run_dir, "--resolution", 160, "--fps", 10, timeout=120)
    assert r.returncode == 0, r.stderr
    out = run_dir / "render_material.mp4"
    frames, fps = frames_of(out)
    assert len(frames) == FRAMES and fps == pytest.approx(10.0)
    assert frames[0].shape[1] == 160
    assert near(frames[0], WATER) > 50                         # the water block in its colour
    assert not list(run_dir.glob("*.part.mp4"))


def test_render_speed_with_window_and_range(run_dir, tmp_path):
    out = tmp_path / "sub" / "speed.mp4"
    r = run_cli("render", run_dir, "--out", out, "--color-by", "speed", "--window", "0,0,0.2,0.1",
                "--resolution", 200, "--range", "0,1", "--no-overlays", timeout=120)
    assert r.returncode == 0, r.stderr
    frames, _ = frames_of(out)
    assert len(frames) == FRAMES
    assert frames[0].shape[:2] == (100, 200)                    # the window's aspect
    assert near(frames[0], WATER) == 0                          # coloured by speed, not material
    assert not np.array_equal(frames[0], frames[-1])


def test_render_without_the_scene_file(run_dir, tmp_path):
    other = tmp_path / "run"
    import shutil
    shutil.copytree(run_dir / "snapshots", other / "snapshots")
    (other / "run.json").write_text(json.dumps({"scene_file": str(tmp_path / "gone.toml"), "spacing": 0.01}))
    r = run_cli("render", other, "--resolution", 128, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "not found" in r.stderr
    frames, _ = frames_of(other / "render_material.mp4")
    assert len(frames) == FRAMES and near(frames[0], WATER) > 20


@pytest.mark.parametrize("make, args, word", [
    (lambda d: d.mkdir(), [], "no snapshots"),
    (lambda d: (d / "snapshots").mkdir(parents=True), [], "no snapshots"),
    (lambda d: None, [], "no such run directory"),
    (lambda d: d.mkdir(), ["--window", "1,2,3"], "--window"),
    (lambda d: d.mkdir(), ["--window", "0,0,-1,1"], "--window"),
])
def test_render_errors_are_one_line(tmp_path, make, args, word):
    d = tmp_path / "empty"
    make(d)
    r = run_cli("render", d, *args, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and word in lines[0], r.stderr


def test_help_lists_the_new_commands():
    r = run_cli("--help", timeout=60)
    for cmd in ("run", "check", "scenes", "render", "view", "compare"):
        assert cmd in r.stdout
