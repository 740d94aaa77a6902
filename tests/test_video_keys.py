"""Scene keys of the video: colour by viscosity, background colour, PNG frames."""
import numpy as np

from conftest import TINY_TANK, run_cli


def test_viscosity_colouring_background_and_png_frames(tmp_path):
    imageio = __import__("pytest").importorskip("imageio")
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TANK.replace('video = "tiny.mp4"', 'video = "tiny.mp4"\ncolor_by = "viscosity"\n'
                                       'background = "#102030"\npng_frames = true\nresolution = 320\n'
                                       'snapshots = true'))
    out = tmp_path / "run"
    r = run_cli("run", scene, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    frames = sorted((out / "frames").glob("*.png"))
    assert len(frames) == 6
    img = imageio.imread(frames[0])
    assert img.shape[1] == 320
    # a corner far from particles and overlays shows the background colour
    assert np.abs(img[img.shape[0] // 2, 2, :3].astype(int) - [16, 32, 48]).max() <= 3
    z = np.load(out / "snapshots" / "000005.npz")
    assert np.allclose(z["viscosity"], 1.0e-3)
    r = run_cli("render", out, "--color-by", "viscosity", "--out", tmp_path / "v.mp4")
    assert r.returncode == 0, r.stderr
    assert sum(1 for _ in imageio.get_reader(tmp_path / "v.mp4")) == 6
