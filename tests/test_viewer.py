"""`taichi-mps view`: the key handling (in-process, a window that is not shown), the one-line error
without a display, and a few frames in a real window under Xvfb (skipped where Xvfb is not installed:
`apt-get install xvfb`), whose screenshot must show the water."""
import os
import select
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from conftest import TINY_TANK

WATER = np.array([40, 110, 220])


def view_cli(*args, env=None, timeout=180):
    return subprocess.run([sys.executable, "-m", "taichi_mps", "view", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=timeout)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny_tank.toml"
    path.write_text(TINY_TANK)
    return path


def test_no_display_is_one_line_exit_2(tiny):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = view_cli(tiny, env=env, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "display" in lines[0], r.stderr


def test_bad_scene_is_reported_before_the_display(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY_TANK.replace("spacing = 0.01", "spacing = -1.0"))
    r = view_cli(bad, timeout=60)
    assert r.returncode == 2 and "scene.spacing" in r.stderr and "Traceback" not in r.stderr


def test_keys_step_pause_cycle_reset_quit(ti_session, tiny):
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.viewer import Viewer
    ti = ti_session
    scene = load_scene(tiny, ["output.resolution=128"])
    v = Viewer(scene, build_particles(scene), show_gui=False, steps_per_frame=2)
    assert v.color_by == "material" and not v.paused
    v.advance()
    assert v.sim.steps == 2
    v.key(ti.GUI.SPACE)
    assert v.paused
    v.key("s")
    assert v.sim.steps == 3 and v.paused
    for expect in ("speed", "pressure", "viscosity", "material"):
        v.key("c")
        assert v.color_by == expect
        v.show()
        assert v.image.shape[1] == 128
    v.key("r")
    assert v.sim.steps == 0 and v.sim.time == 0.0
    v.key(ti.GUI.SPACE)
    assert not v.paused
    v.sim.time = scene.end_time                          # at the end time the viewer pauses
    v.advance()
    assert v.paused and v.at_end
    v.key(ti.GUI.SPACE)                                  # and Space runs on past it
    v.advance()
    assert v.sim.time > scene.end_time
    v.key("q")
    assert not v.running


@pytest.fixture
def xvfb():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    try:
        number = b""
        while not number.endswith(b"\n") and select.select([r], [], [], 15.0)[0]:
            chunk = os.read(r, 16)
            if not chunk:
                break
            number += chunk
        os.close(r)
        if not number.strip():
            pytest.skip("Xvfb did not start")
        yield f":{number.decode().strip()}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_view_under_xvfb_shows_the_water(tiny, tmp_path, xvfb):
    shot = tmp_path / "shot.png"
    env = dict(os.environ, DISPLAY=xvfb)
    r = view_cli(tiny, "--set", "output.resolution=320", "--frames", 4, "--screenshot", shot, env=env)
    assert r.returncode == 0, r.stderr
    img = cv2.imread(str(shot))[:, :, ::-1]
    assert img.shape[1] == 320
    assert img.std() > 10                                  # not blank
    assert (np.abs(img.astype(int) - WATER).max(axis=2) <= 30).sum() > 500     # the water block
