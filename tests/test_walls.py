"""No particle ever crosses a wall face: at every output of a dam break at three resolutions, no
particle lies inside a wall or behind its face."""
import numpy as np
import pytest

from taichi_mps import validation as V


def _crossed(scene, out):
    from taichi_mps.scene.build import build_particles
    parts = build_particles(scene)
    bad = 0
    for s in V.snapshots(out):
        pos = s["position"]
        bad += int(parts.inside_walls(pos).sum())
    return bad


@pytest.mark.parametrize("spacing", [0.01, 0.0075, 0.005])
def test_dam_break_never_crosses_a_wall(ti_session, tmp_path, spacing):
    scene, out = V.run("dam_break", tmp_path, [f"scene.spacing={spacing}", "scene.end_time=0.35",
                                               "output.snapshots=true", "output.every=0.02"])
    # by t = 0.35 s the surge has hit the far wall and run up it
    assert _crossed(scene, out) == 0


@pytest.mark.slow
@pytest.mark.parametrize("spacing", [0.01, 0.008, 0.006])
def test_sand_discharge_never_crosses_a_wall(ti_session, tmp_path, spacing):
    scene, out = V.run("sand_discharge", tmp_path, [f"scene.spacing={spacing}", "output.snapshots=true"])
    assert _crossed(scene, out) == 0
