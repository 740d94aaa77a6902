"""bench/repose_resolution.py, the study of the heap poured under water against the spacing: which
command it gives a pour (fresh, resumed, carried on to a later end, or none), and its measures and
figure on synthetic snapshots (a lattice cone under water), without running the solver."""
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("repose_resolution", ROOT / "bench" / "repose_resolution.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _commands(bench, monkeypatch, root, end):
    """The commands pour() would run for phi = 25 at 1 cm, recorded instead of run."""
    calls = []
    monkeypatch.setattr(bench.subprocess, "call", lambda cmd, cwd=None: calls.append(cmd) or 0)
    out = bench.pour(root, "sand_pile_underwater", 25.0, 0.01, 0.0, end, "cpu", [])
    return out, calls


def _finished(out, simulated_time):
    out.mkdir(parents=True)
    (out / "run.json").write_text(json.dumps({"status": "completed", "simulated_time": simulated_time,
                                              "spacing": 0.01}))
    (out / "checkpoint.npz").write_bytes(b"")


def test_a_new_pour_runs_the_scene_with_its_overrides(bench, monkeypatch, tmp_path):
    out, calls = _commands(bench, monkeypatch, tmp_path, 0.5)
    [cmd] = calls
    assert "--resume" not in cmd and "--out" in cmd and str(out) in cmd
    sets = [cmd[k + 1] for k, a in enumerate(cmd) if a == "--set"]
    assert "scene.end_time=0.5" in sets and "materials.sand.friction_angle=25.0" in sets


def test_a_finished_pour_is_left_alone_or_carried_on_with_its_own_overrides(bench, monkeypatch, tmp_path):
    out = tmp_path / "sand_pile_underwater_phi25_l10mm_dx0"
    _finished(out, 0.5)
    assert _commands(bench, monkeypatch, tmp_path, 0.5) == (out, [])
    _, [cmd] = _commands(bench, monkeypatch, tmp_path, 1.0)
    assert cmd[cmd.index("--resume") + 1] == str(out)
    assert cmd[cmd.index("--end-time") + 1] == "1.0"
    assert "--set" not in cmd          # a changed end time would fail the resume's scene check


def _cone_snapshot(path, l0, phi, with_sand=True):
    """A lattice cone of sand at phi, 12 spacings high, in a tank of water 0.3 m wide."""
    xs = (np.arange(60) + 0.5) * l0
    ys = (np.arange(30) + 0.5) * l0
    X, Y = (a.ravel() for a in np.meshgrid(xs, ys))
    height = np.maximum(12 * l0 - np.abs(X - 0.15) * math.tan(math.radians(phi)), 0.0)
    sand = (Y < height) & with_sand
    np.savez(path, time=np.float64(2.0), material_names=np.array(["water", "sand"]),
             material=sand.astype(np.int32), position=np.stack([X, Y], 1),
             velocity=np.zeros((X.size, 2)))


def test_measures_of_a_cone_and_of_a_tank_before_the_pour(bench, tmp_path):
    l0 = 0.005
    _cone_snapshot(tmp_path / "empty.npz", l0, 30.0, with_sand=False)
    assert bench.measure_snapshot(np.load(tmp_path / "empty.npz"), l0, 0.0) is None
    _cone_snapshot(tmp_path / "cone.npz", l0, 30.0)
    r = bench.measure_snapshot(np.load(tmp_path / "cone.npz"), l0, 0.0)
    assert r["apart"] == 0 and r["pockets"] == 0
    for a in r["flanks"]:
        assert abs(a - 30.0) < 3.0
    assert bench.measure_snapshot(np.load(tmp_path / "cone.npz"), l0, 2.5) is None   # before --from


def test_the_figure_needs_the_angle_where_no_checkpoint_records_it(bench, tmp_path):
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"spacing": 0.005, "scene_file": "none.toml"}))
    _cone_snapshot(run / "snapshots" / "000000.npz", 0.005, 30.0)
    with pytest.raises(SystemExit, match="--phi"):
        bench.figure([run], tmp_path / "a.png")
    bench.figure([run], tmp_path / "b.png", phi=30.0, labels=["cone"])
    assert (tmp_path / "b.png").stat().st_size > 1000
