"""Shared fixtures: one Taichi runtime per test process, and small scenes written into tmp_path.

Taichi may be initialised once per process (a second ``ti.init`` resets every field and kernel), so
tests that need it request ``ti_session``; nothing initialises Taichi implicitly.
"""
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

# The cheapest scene that exercises every output (a copy of ../shared/checks/tiny_tank.toml, so the
# tests do not depend on shared/): a 0.1 m water block slumping in a 0.2 m tank.
TINY_TANK = """\
# A small water block slumping in a tank: the cheapest scene that exercises every output.
[scene]
name = "tiny tank"
dim = 2
spacing = 0.01
end_time = 0.05
gravity = [0.0, -9.81]

[materials.water]
density = 1000.0
viscosity = 1.0e-3

[[walls]]
shape = "tank"
min = [0.0, 0.0]
max = [0.2, 0.2]

[[fluids]]
material = "water"
shape = "box"
min = [0.0, 0.0]
max = [0.1, 0.1]

[[probes]]
name = "front"
kind = "front"
material = "water"
axis = "x"

[[probes]]
name = "p"
kind = "pressure"
position = [0.05, 0.02]

[[probes]]
name = "n"
kind = "count"
material = "water"

[output]
every = 0.01
video = "tiny.mp4"
"""

# The head of a scene: spacing 0.01 m, water; tests append walls, regions, probes.
BASE = """\
[scene]
spacing = 0.01
end_time = 0.05

[materials.water]
density = 1000.0
viscosity = 1.0e-3
"""


@pytest.fixture(scope="session")
def ti_session():
    """Taichi initialised once for the whole test session (cpu, f32), as the CLI does it."""
    from taichi_mps.cli import init_taichi
    init_taichi("cpu", "f32")
    import taichi as ti
    return ti


def _write(directory, text, name="scene.toml"):
    path = Path(directory) / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.fixture
def write_scene(tmp_path):
    """``write_scene(text, name="scene.toml") -> Path``: a scene file in this test's tmp_path."""
    def write(text, name="scene.toml"):
        return _write(tmp_path, text, name)
    return write


@pytest.fixture
def load(write_scene):
    """``load(text, overrides=()) -> Scene``: write a scene into tmp_path and load it."""
    from taichi_mps.scene.load import load_scene

    def _load(text, overrides=(), name="scene.toml"):
        return load_scene(write_scene(text, name), overrides=list(overrides))
    return _load


@pytest.fixture
def build(load):
    """``build(text, overrides=()) -> (Scene, Particles)``: load a scene and build its particles."""
    from taichi_mps.scene.build import build_particles

    def _build(text, overrides=()):
        scene = load(text, overrides)
        return scene, build_particles(scene)
    return _build


def run_cli(*args, cwd=None, timeout=300):
    """``taichi-mps ARGS`` in a subprocess (``python -m taichi_mps``), as a user runs it."""
    return subprocess.run([sys.executable, "-m", "taichi_mps", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def tiny_tank_text():
    """The text of the tiny tank scene (TINY_TANK above)."""
    return TINY_TANK


@pytest.fixture
def base_text():
    """The head of a scene (spacing 0.01 m, end time 0.05 s, water) to append tables to."""
    return BASE
