"""Inflow emitters: the emitted count and mass conservation (emitted - removed = present)."""
import json

import numpy as np

SCENE = """\
[scene]
spacing = 0.01
end_time = 0.3

[materials.water]
density = 1000.0
viscosity = 1.0e-3

[materials.sand]
density = 1990.0
viscosity = 0.1

[domain]
min = [-0.05, -0.05]
max = [0.25, 0.2]

[[walls]]
shape = "polyline"
points = [[0.0, 0.0], [0.24, 0.0]]

[[emitters]]
material = "sand"
position = [0.15, 0.1]
width = 0.04
direction = [1.0, 0.0]
speed = 0.5
start = 0.02
stop = 0.22

[[probes]]
name = "sand"
kind = "count"
material = "sand"

[output]
every = 0.02
"""


def test_emitted_count_and_mass_conservation(ti_session, write_scene, tmp_path):
    from taichi_mps.runner import run_scene
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    scene = load_scene(write_scene(SCENE))
    code = run_scene(scene, build_particles(scene), tmp_path / "run", video=False, quiet=True)
    assert code == 0
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    l0, width, speed, duration = 0.01, 0.04, 0.5, 0.2
    expected = speed * duration * width / l0 ** 2          # 40 particles
    row = round(width / l0)
    assert abs(info["particles_emitted"] - expected) <= row
    # the jet leaves through the domain's right side: what left is counted, the rest is present
    z = np.load(tmp_path / "run" / "final.npz")
    assert info["particles_emitted"] - info["particles_removed"] == len(z["position"])
    assert info["particles_removed"] > 0
    rows = np.loadtxt(tmp_path / "run" / "probes.csv", delimiter=",", skiprows=1)
    assert rows[0, 1] == 0                                 # nothing before start
    early = rows[rows[:, 0] <= 0.16]                       # before any particle can leave
    due = np.clip(early[:, 0] - 0.02, 0, None) * speed * width / l0 ** 2
    assert np.all(np.abs(early[:, 1] - due) <= row + 0.5), "a row every l0 / speed, to within one row"


def test_inflow_beyond_the_particle_limit_is_refused_at_check(write_scene):
    from conftest import run_cli
    no_walls = SCENE.replace('[[walls]]\nshape = "polyline"\npoints = [[0.0, 0.0], [0.24, 0.0]]\n', "")
    assert "[[walls]]" not in no_walls
    path = write_scene(no_walls.replace("[materials.water]", "[solver]\nmax_particles = 30\n\n[materials.water]"))
    r = run_cli("check", path)
    assert r.returncode == 2
    line = r.stderr.strip()
    assert line.startswith("error: ") and "emitters" in line and "max_particles = 30" in line
    assert len(line.splitlines()) == 1
