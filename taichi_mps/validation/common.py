"""What every validation case shares: running a bundled scene in-process and reading its outputs."""
import csv
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parents[2] / "scenes"
REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"


def run(scene_name, out_dir, overrides=(), prepare=None):
    """Run a bundled scene (no video) into out_dir; returns (scene, out_dir). ``prepare(scene,
    particles)``, if given, may set the built particles' initial state (an analytical velocity field)."""
    from ..cli import init_taichi
    from ..scene.build import build_particles
    from ..scene.load import load_scene
    scene = load_scene(SCENES / f"{scene_name}.toml", list(overrides))
    init_taichi("cpu", scene.solver["precision"])
    from ..runner import run_scene
    particles = build_particles(scene)
    if prepare is not None:
        prepare(scene, particles)
    code = run_scene(scene, particles, out_dir, video=False, quiet=True)
    if code != 0:
        raise RuntimeError(f"{scene_name} ended with exit code {code}")
    return scene, Path(out_dir)


def read_probes(out_dir):
    with open(Path(out_dir) / "probes.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def snapshots(out_dir):
    for f in sorted((Path(out_dir) / "snapshots").glob("*.npz")):
        yield np.load(f)


def completed(out_dir):
    """Whether out_dir holds a run that completed (its run.json says so; missing or unreadable: no)."""
    try:
        return json_load(Path(out_dir) / "run.json").get("status") == "completed"
    except (OSError, ValueError):
        return False


def json_load(path):
    import json
    with open(path) as f:
        return json.load(f)


def body_front(pos, l0, gap=2.0):
    """Leading edge of the contiguous water body: walking along x from the back, the first gap wider
    than ``gap`` spacings ends it (single particles sliding ahead, an unresolved film, are left out)."""
    x = np.sort(pos[:, 0])
    jumps = np.nonzero(np.diff(x) > gap * l0)[0]
    return float(x[jumps[0]] if len(jumps) else x[-1]) + 0.5 * l0
