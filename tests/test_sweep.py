"""`taichi-mps sweep`: every combination of the varied keys, run into one folder and summarised;
bad keys refused before anything runs; the same summary from a Dask cluster on loopback."""
import csv
import json
import math
import os
import subprocess
import sys

import pytest

from conftest import TINY_TANK, run_cli

# the tiny tank for two output intervals, without a video: each run takes a few seconds
SCENE = TINY_TANK.replace("end_time = 0.05", "end_time = 0.01").replace("every = 0.01", "every = 0.005") \
    .replace('video = "tiny.mp4"\n', "")
VARY = ["--vary", "scene.gravity=[0.0,-9.81],[0.0,-4.905]", "--vary", "materials.water.density=1000,2000"]
NAMES = {"gravity=0.0,-9.81__density=1000", "gravity=0.0,-9.81__density=2000",
         "gravity=0.0,-4.905__density=1000", "gravity=0.0,-4.905__density=2000"}


def _summary(out):
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def _files(out):
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The 2 x 2 sweep run locally, two at a time: (scene path, sweep folder, completed process)."""
    base = tmp_path_factory.mktemp("sweep")
    scene = base / "tank.toml"
    scene.write_text(SCENE, encoding="utf-8")
    out = base / "local"
    return scene, out, run_cli("sweep", scene, *VARY, "--out", out, "--jobs", "2")


def test_a_sweep_runs_every_combination_and_summarises_the_final_probes(local_sweep):
    scene, out, r = local_sweep
    assert r.returncode == 0, r.stderr
    rows = _summary(out)
    assert list(rows[0])[:8] == ["run", "scene.gravity", "materials.water.density", "status", "exit_code",
                                 "steps", "simulated_time", "wall_seconds"]
    assert {row["run"] for row in rows} == NAMES and len(rows) == 4
    assert {(row["scene.gravity"], row["materials.water.density"]) for row in rows} == {
        (g, d) for g in ("[0.0,-9.81]", "[0.0,-4.905]") for d in ("1000", "2000")}
    for row in rows:
        assert row["status"] == "completed" and row["exit_code"] == "0" and int(row["steps"]) > 0
        assert float(row["simulated_time"]) == pytest.approx(0.01)
        info = json.loads((out / row["run"] / "run.json").read_text())
        assert info["status"] == "completed" and info["steps"] == int(row["steps"])
        assert info["scene_file"] == str(scene)
        assert (out / row["run"] / "probes.csv").exists() and (out / row["run"] / "final.npz").exists()
    # hydrostatic pressure near the floor, p = rho g h: doubles with the density, halves with gravity
    p = {(row["scene.gravity"], row["materials.water.density"]): float(row["p"]) for row in rows}
    for g in ("[0.0,-9.81]", "[0.0,-4.905]"):
        assert p[g, "2000"] / p[g, "1000"] == pytest.approx(2.0, rel=0.05)
    for d in ("1000", "2000"):
        assert p["[0.0,-4.905]", d] / p["[0.0,-9.81]", d] == pytest.approx(0.5, rel=0.1)
    assert all(row["n"] == "100" for row in rows)
    pytest.importorskip("matplotlib")
    assert (out / "gravity.png").stat().st_size > 0 and (out / "density.png").stat().st_size > 0


def test_a_bad_varied_key_or_value_fails_the_sweep_before_anything_runs(write_scene, tmp_path):
    path = write_scene(SCENE)
    for vary, key, reason in (("materials.water.bogus=1,2", "materials.water.bogus", "unknown key"),
                              ("materials.water.density=1000,-5", "materials.water.density",
                               "-5 is out of range"),
                              ("materials.water.density", "materials.water.density",
                               "--vary needs KEY=V1,V2,...")):
        r = run_cli("sweep", path, "--vary", "scene.end_time=0.01,0.02", "--vary", vary,
                    "--out", tmp_path / "out")
        assert r.returncode == 2
        line = r.stderr.strip()
        assert len(line.splitlines()) == 1 and "Traceback" not in line
        assert line.startswith(f"error: {path}: {key}: {reason}"), line
        assert not (tmp_path / "out").exists(), "nothing may run"


def test_a_diverged_run_is_recorded_and_the_others_still_run(write_scene, tmp_path):
    """A sound speed of 2 cm/s makes the slump diverge at once; the sweep exits 3."""
    path = write_scene(SCENE)
    out = tmp_path / "out"
    r = run_cli("sweep", path, "--vary", "solver.sound_speed=0.02,20", "--out", out, "--jobs", "2",
                "--quiet")
    assert r.returncode == 3, r.stderr
    rows = {row["solver.sound_speed"]: row for row in _summary(out)}
    assert rows["0.02"]["status"] == "diverged" and rows["0.02"]["exit_code"] == "3"
    assert rows["20"]["status"] == "completed" and rows["20"]["exit_code"] == "0"
    assert "diverged" in (out / "sound_speed=0.02" / "run.log").read_text()
    assert not math.isnan(float(rows["20"]["p"]))


def test_cluster_without_dask_is_a_one_line_error(write_scene, tmp_path):
    blocker = tmp_path / "no_dask" / "distributed"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ImportError('blocked for the test')\n")
    env = {**os.environ, "PYTHONPATH": str(blocker.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r = subprocess.run([sys.executable, "-m", "taichi_mps", "sweep", str(write_scene(SCENE)), "--vary",
                        "materials.water.density=1000,2000", "--cluster", "tcp://127.0.0.1:1", "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith("error: --cluster needs Dask distributed")
    assert "pip install 'taichi-mps[cluster]'" in line
    assert not (tmp_path / "out").exists()


def test_values_split_at_top_level_commas_only():
    from taichi_mps.sweep import parse_vary, split_values
    assert split_values("25,30,35") == ["25", "30", "35"]
    assert split_values("[0.0,-9.81], [0.0,-4.9]") == ["[0.0,-9.81]", "[0.0,-4.9]"]
    assert split_values('"a,b",c') == ['"a,b"', "c"]
    assert parse_vary(["emitters.0.speed=0.5,1", "scene.gravity=[0,-1]"], "s.toml") == {
        "emitters.0.speed": ["0.5", "1"], "scene.gravity": ["[0,-1]"]}


def test_a_cluster_sweep_gives_the_same_folder_and_summary(local_sweep):
    """A Dask LocalCluster on loopback (two worker processes, one thread each) gets the same runs."""
    distributed = pytest.importorskip("distributed")
    scene, local, r = local_sweep
    assert r.returncode == 0, r.stderr
    remote = local.parent / "cluster"
    with distributed.LocalCluster(processes=True, n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        rc = run_cli("sweep", scene, *VARY, "--out", remote, "--cluster", cluster.scheduler_address)
    assert rc.returncode == 0, rc.stderr
    assert _files(remote) == _files(local)
    timing = {"wall_seconds"}
    mine, theirs = _summary(remote), _summary(local)
    assert [{k: v for k, v in row.items() if k not in timing} for row in mine] == \
        [{k: v for k, v in row.items() if k not in timing} for row in theirs]
    for name in NAMES:
        a = json.loads((remote / name / "run.json").read_text())
        b = json.loads((local / name / "run.json").read_text())
        assert a["scene_file"] == b["scene_file"] == str(scene) and a["steps"] == b["steps"]
