"""A run that blows up stops with exit code 3 and a diagnosis, and its files stay valid; f64 runs."""
import json

import numpy as np

from conftest import TINY_TANK, run_cli


def test_divergence_exits_3_with_diagnosis(tmp_path):
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TANK)
    out = tmp_path / "run"
    # a sound speed far below the flow speed: the weakly-compressible fluid cannot hold together
    r = run_cli("run", scene, "--out", out, "--quiet", "--no-video", "--end-time", "0.5",
                "--set", "solver.sound_speed=0.3")
    assert r.returncode == 3, r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: diverged at t = ")
    assert "water particle at (" in err[0] and "raise solver.sound_speed" in err[0]
    assert "Traceback" not in r.stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "diverged" and "message" in info
    rows = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(rows) >= 1 and rows[0, 0] == 0.0
    z = np.load(out / "final.npz")
    assert z["position"].shape[1] == 2


def test_double_precision_run(tmp_path):
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TANK)
    out = tmp_path / "run"
    r = run_cli("run", scene, "--out", out, "--quiet", "--no-video", "--set", 'solver.precision="f64"')
    assert r.returncode == 0, r.stderr
    z = np.load(out / "final.npz")
    assert z["position"].dtype == np.float64 and z["position"].shape == (100, 2)
    assert r.stderr.strip() == ""
