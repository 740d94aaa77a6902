"""The sand-discharge study (docs/sand-discharge.md): the effect of discharge speed, nozzle width,
friction angle and plastic viscosity (and a Newtonian sand for contrast) on a sand jet plunging into
still water, measured with taichi_mps.sand_jet and set beside the published laws of line plumes.

    python docs/make_sand_discharge.py [--runs DIR] [--jobs 2]

Each case is ``taichi-mps run scenes/sand_discharge.toml`` (the base case, as bundled) with
snapshots on and the case's own --set items, one core per run, ``--jobs`` at a time (about 45 minutes on two cores
for the ten cases). Runs already completed in DIR are kept, so an interrupted study resumes. Then the
page and its figures are written from the runs.
"""
import argparse
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from taichi_mps.validation import completed  # noqa: E402  (a run folder whose run.json says completed)

SCENE = ROOT / "scenes" / "sand_discharge.toml"
SPACING = 0.01          # the scene's own spacing: the study runs the bundled scene as it is
STUDY = ["output.snapshots=true"]
BASE = {"speed": 0.5, "width": 0.032, "phi": 30.0, "mu": 0.1}
# (case, group, --set items); the base case serves every group
CASES = [
    ("base", "base", []),
    ("speed_0.3", "speed", ["emitters.0.speed=0.3"]),
    ("speed_1.0", "speed", ["emitters.0.speed=1.0"]),
    ("width_0.05", "width", ["emitters.0.width=0.05"]),
    ("width_0.07", "width", ["emitters.0.width=0.07"]),
    ("phi_25", "phi", ["materials.sand.friction_angle=25"]),
    ("phi_35", "phi", ["materials.sand.friction_angle=35"]),
    ("mu_0.01", "mu", ["materials.sand.viscosity=0.01"]),
    ("mu_1.0", "mu", ["materials.sand.viscosity=1.0"]),
    ("newtonian", "newtonian", ['materials.sand.rheology="newtonian"']),
]
ONE_CORE = {"TI_CPU_MAX_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def run_case(runs, case, items):
    out = runs / case
    if completed(out):
        return case, 0
    cmd = [sys.executable, "-m", "taichi_mps", "run", str(SCENE), "--out", str(out), "--no-video", "--quiet"]
    for item in STUDY + items:
        cmd += ["--set", item]
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "run.log", "w") as log:
        code = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, **ONE_CORE})
    return case, code


def run_all(runs, jobs):
    with ThreadPoolExecutor(jobs) as pool:
        for case, code in pool.map(lambda c: run_case(runs, c[0], c[2]), CASES):
            print(f"{case}: exit {code}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=ROOT / "out" / "sand_discharge_study")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--page-only", action="store_true", help="write the page from existing runs")
    a = ap.parse_args()
    if not a.page_only:
        run_all(a.runs, a.jobs)
    from sand_discharge_page import write_page   # docs/sand_discharge_page.py
    write_page(a.runs)


if __name__ == "__main__":
    main()
