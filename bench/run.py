"""Benchmark: the 2-D dam break (1 x 2 m column in a 4 m tank, c0 = 62.6 m/s) at several particle
counts. Prints fluid particle-steps per second (compile excluded), the time per step split by phase,
bytes per particle and the first step's compile time; `--write` puts the table into
docs/performance.md. Run on purpose: python bench/run.py [--sizes 10k,40k,160k] [--steps 50]
[--set KEY=VALUE]... (scene overrides, e.g. --set solver.deterministic=true)
"""
import argparse
import datetime
import math
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


PHASES = ("neighbour search", "viscosity and rheology", "number density and pressure",
          "pressure gradient", "integration")


def spacing_for(n):
    return math.sqrt(2.0 / n)          # a 1 x 2 m column holds 2 / l0^2 particles


def measure(n_target, steps, arch, overrides=()):
    import taichi as ti
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    l0 = spacing_for(n_target)
    scene = load_scene(ROOT / "bench" / "dam_break_bench.toml", [f"scene.spacing={l0:.6g}", *overrides])
    sim = Simulation(scene, build_particles(scene))
    t0 = time.perf_counter()
    sim.step()
    compile_s = time.perf_counter() - t0
    for _ in range(5):
        sim.step()
    s, g = sim.state, sim.grid
    sim.profile = True
    sim.phase_seconds = {}
    for _ in range(steps):
        sim.step()
    phases = dict(sim.phase_seconds)
    sim.profile = False
    # whole steps as the run loop takes them (reordering included)
    t = time.perf_counter()
    for _ in range(steps):
        sim.step()
    ti.sync()
    wall = time.perf_counter() - t
    nf = s.n_moving
    return {"particles": nf, "spacing": l0, "steps": steps, "rate": nf * steps / wall,
            "ms_per_step": 1e3 * wall / steps, "compile_s": compile_s,
            "phases_ms": {k: 1e3 * v / steps for k, v in phases.items()},
            "bytes_per_particle": s.bytes_per_particle() + g.bytes_per_particle()}


def table(results, arch):
    lines = [f"Measured {datetime.date.today()} on {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores, arch {arch}, float32; `python bench/run.py`. Phase columns in ms per "
             "step.", "",
             "| fluid particles | M particle-steps/s | ms/step | " + " | ".join(PHASES) +
             " | bytes/particle | first step (compile) s |",
             "|---|---|---|" + "---|" * len(PHASES) + "---|---|"]
    for r in results:
        ph = r["phases_ms"]
        lines.append(f"| {r['particles']:,} | {r['rate'] / 1e6:.2f} | {r['ms_per_step']:.1f} | "
                     + " | ".join(f"{ph.get(k, 0.0):.2f}" for k in PHASES)
                     + f" | {r['bytes_per_particle']} | {r['compile_s']:.1f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10k,40k,160k")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--write", action="store_true", help="write the table into docs/performance.md")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                    help="override a key of the bench scene (repeatable)")
    a = ap.parse_args()
    from taichi_mps.cli import init_taichi
    init_taichi(a.arch, "f32")
    sizes = [int(float(s.lower().replace("k", "e3").replace("m", "e6"))) for s in a.sizes.split(",")]
    results = []
    for n in sizes:
        r = measure(n, a.steps, a.arch, a.overrides)
        results.append(r)
        print(f"{r['particles']:>9,d} particles  {r['rate'] / 1e6:6.2f} M particle-steps/s  "
              f"{r['ms_per_step']:7.1f} ms/step  compile {r['compile_s']:.1f} s  "
              + "  ".join(f"{k} {v:.1f} ms" for k, v in r["phases_ms"].items()), flush=True)
    text = table(results, a.arch)
    print(text)
    if a.write:
        doc = ROOT / "docs" / "performance.md"
        head = doc.read_text().split("<!-- bench -->")[0] if doc.exists() else "# Performance\n\n"
        doc.write_text(head.rstrip() + "\n\n<!-- bench -->\n" + text + "\n")


if __name__ == "__main__":
    main()
