"""Inflow emitters: the emitted count and mass conservation (emitted - removed = present)."""
import json

import numpy as np
import pytest

from conftest import WATER, emitter, material, one_line_error, run_cli, table

# a sand jet along a floor, out through the domain's right side (the sand Newtonian: no rheology)
FLOOR = table("[[walls]]", shape="polyline", points=[[0.0, 0.0], [0.24, 0.0]])
SCENE = ("[scene]\nspacing = 0.01\nend_time = 0.3\n\n" + WATER + material("sand", density=1990.0, viscosity=0.1)
         + table("[domain]", min=[-0.05, -0.05], max=[0.25, 0.2]) + FLOOR
         + emitter("sand", (0.15, 0.1), 0.04, (1.0, 0.0), speed=0.5, start=0.02, stop=0.22)
         + table("[[probes]]", name="sand", kind="count", material="sand") + table("[output]", every=0.02))
NO_WALLS = SCENE.replace(FLOOR, "")


def limited(text, max_particles):
    """``text`` with ``solver.max_particles`` set."""
    return text.replace("[materials.water]", f"[solver]\nmax_particles = {max_particles}\n\n[materials.water]")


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
    assert "[[walls]]" not in NO_WALLS
    path = write_scene(limited(NO_WALLS, 30))
    line = one_line_error(run_cli("check", path))
    assert line.startswith(f"error: {path}: emitters: ")
    # the numbers: nothing built, (0.2 s x 0.5 m/s / l0 + 2 rows) x (4 + 1) particles, and the key
    assert "0 particles plus about 60 emitted exceed solver.max_particles = 30" in line, line


def test_the_inflow_limit_counts_the_integral_of_a_speed_table(write_scene):
    """The same inlet at 0.5 m/s for only the first 0.1 s of its 0.2 s: about 35 particles, not 60,
    so a limit of 45 passes `check`, while the constant speed is refused."""
    text = limited(NO_WALLS, 45)
    r = run_cli("check", write_scene(text))
    assert r.returncode == 2 and "about 60 emitted" in r.stderr
    table = text.replace("speed = 0.5", "speed = [[0.02, 0.5], [0.12, 0.5], [0.1201, 0.0]]")
    r = run_cli("check", write_scene(table, "table.toml"))
    assert r.returncode == 0, r.stderr
    assert "emitters   up to 35 particles over the run" in r.stdout


RAMP = [[0.02, 0.0], [0.12, 1.0], [0.17, 1.0], [0.18, 0.0]]     # up, hold, down, then zero


def _ramp_advance(t):
    """The integral of RAMP from 0 to t [m], by the trapezoid rule on a fine grid (independent of
    taichi_mps.physics.inflow)."""
    ts = np.linspace(0.0, t, 20001)
    u = np.interp(ts, *np.array(RAMP).T)
    return float(np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(ts)))


def test_inflow_helpers_interpolate_and_integrate_a_table():
    from taichi_mps.physics import inflow
    assert inflow.speed_at(RAMP, 0.0) == 0.0 and inflow.speed_at(RAMP, 0.07) == pytest.approx(0.5)
    assert inflow.speed_at(RAMP, 0.175) == pytest.approx(0.5) and inflow.speed_at(RAMP, 9.0) == 0.0
    for a, b in ((0.0, 0.3), (0.05, 0.13), (0.121, 0.1705)):
        assert inflow.distance(RAMP, a, b) == pytest.approx(_ramp_advance(b) - _ramp_advance(a), abs=1e-8)
    assert inflow.distance(0.5, 0.1, 0.3) == pytest.approx(0.1) and inflow.peak(RAMP) == 1.0


def test_emitted_count_follows_the_integral_of_a_speed_table(ti_session, write_scene, tmp_path):
    """A ramp up, a hold, a ramp down and zero speed: the count follows the advance (integral of the
    speed) to within one row at every output, and nothing enters once the speed is zero."""
    from taichi_mps.runner import run_scene
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    text = (SCENE.replace("position = [0.15, 0.1]", "position = [0.05, 0.15]")
            .replace("max = [0.25, 0.2]", "max = [0.45, 0.2]").replace("[0.24, 0.0]", "[0.44, 0.0]")
            .replace("speed = 0.5\nstart = 0.02\nstop = 0.22", f"speed = {RAMP}")
            .replace("end_time = 0.3", "end_time = 0.26"))
    assert f"speed = {RAMP}" in text
    scene = load_scene(write_scene(text))
    assert scene.emitters[0]["speed"] == RAMP
    code = run_scene(scene, build_particles(scene), tmp_path / "run", video=False, quiet=True)
    assert code == 0
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["particles_removed"] == 0
    l0, width = 0.01, 0.04
    row = round(width / l0)
    assert abs(info["particles_emitted"] - _ramp_advance(0.26) * width / l0 ** 2) <= row   # 42
    rows = np.loadtxt(tmp_path / "run" / "probes.csv", delimiter=",", skiprows=1)
    due = np.array([_ramp_advance(t) for t in rows[:, 0]]) * width / l0 ** 2
    assert np.all(np.abs(rows[:, 1] - due) <= row), np.c_[rows[:, :2], due]
    assert np.all(rows[rows[:, 0] >= 0.19, 1] == info["particles_emitted"]), "no rows at zero speed"


@pytest.mark.parametrize("table, reason", [
    ("[]", "the speed table is empty"),
    ("[[0.0, 1.0], [0.1]]", "row 1 is not a [time, speed] pair"),
    ("[[0.1, 1.0], [0.1, 2.0]]", "row 1: time 0.1 s does not increase"),
    ("[[-0.1, 1.0]]", "row 0: time -0.1 s is negative"),
    ("[[0.0, 1.0], [0.1, -0.5]]", "row 1: speed -0.5 m/s is out of range"),
    ("[[0.0, 0.0], [0.1, 0.0]]", "every speed in the table is zero"),
    ('"fast"', "wrong type string"),
])
def test_bad_speed_tables_are_one_line_errors(write_scene, table, reason):
    path = write_scene(SCENE.replace("speed = 0.5", f"speed = {table}"))
    line = one_line_error(run_cli("check", path))
    assert line.startswith(f"error: {path}: emitters.0.speed: {reason}"), line


def test_the_bundled_underwater_pile_pours_sand(simulation):
    """scenes/sand_pile_underwater.toml: its inlet lies above the water (an inlet under the surface
    waits for the water to clear its strip, and never emits): rows arrive from the first instants."""
    from taichi_mps.validation import SCENES
    sim = simulation((SCENES / "sand_pile_underwater.toml").read_text(), ["scene.spacing=0.01"])
    sim.refresh()
    while sim.time < 0.15:
        sim.step()
    assert sim.emitters.emitted >= 2 * round(0.04 / 0.01)      # a row every l0 / speed = 0.1 s
