"""What the implicit viscous solve buys for yield-stress sand: the granular collapse (a = 2, 10
particles across, scenes/granular_collapse.toml) with the viscous term implicit, run to its end, and
explicit (dt <= viscous_number rho l0^2 / max_viscosity), run for a short window and extrapolated at its
measured cost per step. Prints steps, steps per simulated second, limiting rule and wall time both
ways. Run on purpose: python bench/implicit_viscosity.py [--window 0.002]
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def run(mode, end, overrides):
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    from taichi_mps.simulation import Simulation
    scene = load_scene(ROOT / "scenes" / "granular_collapse.toml",
                       ["scene.spacing=0.01", f'solver.viscous_solver="{mode}"', *overrides])
    sim = Simulation(scene, build_particles(scene))
    sim.step()                                   # compile outside the timing
    t0, s0, w0 = sim.time, sim.steps, time.perf_counter()
    while sim.time < end:
        sim.step()
    wall = time.perf_counter() - w0
    steps = sim.steps - s0
    per_second = steps / (sim.time - t0)
    limit = max(sim.limit_steps, key=sim.limit_steps.get)
    return {"mode": mode, "steps_per_simulated_s": per_second, "limit": limit,
            "ms_per_step": 1e3 * wall / steps,
            "cg_iterations": sim.implicit.iterations / max(sim.implicit.solves, 1) if sim.implicit else 0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=0.002, help="simulated seconds of the explicit run")
    ap.add_argument("--end", type=float, default=1.0, help="simulated seconds of the collapse")
    args = ap.parse_args()
    from taichi_mps.cli import init_taichi
    init_taichi("cpu", "f32")
    rows = [run("implicit", args.end, []), run("explicit", args.window, [])]
    print(f"granular collapse a = 2, 10 particles across, {args.end:g} s simulated "
          f"(explicit measured over {args.window:g} s and extrapolated)")
    print("| viscous term | limiting rule | steps per simulated second | ms per step | CG iterations "
          "| steps to the end | wall time to the end |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        steps = r["steps_per_simulated_s"] * args.end
        wall = steps * r["ms_per_step"] / 1e3
        print(f"| {r['mode']} | {r['limit']} | {r['steps_per_simulated_s']:,.0f} | {r['ms_per_step']:.2f} | "
              f"{r['cg_iterations']:.1f} | {steps:,.0f} | {wall / 60:,.1f} min |")
    gain = (rows[1]["steps_per_simulated_s"] * rows[1]["ms_per_step"]) / \
           (rows[0]["steps_per_simulated_s"] * rows[0]["ms_per_step"])
    print(f"implicit is {gain:,.0f} times faster to the end")


if __name__ == "__main__":
    main()
