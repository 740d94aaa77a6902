"""One run from a built scene to its files: the time loop, output cadence, progress and exit status."""
import math
import sys
import time

from .errors import Diverged, SceneError
from .output import RunOutput
from .probes import Probes
from .simulation import Simulation

EXIT_OK, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 3, 130


def run_scene(scene, particles, out_dir, arch="cpu", video=True, quiet=False):
    from .cli import emitted_estimate
    if scene.solver["sound_speed"] is None:
        from .physics.initial import default_sound_speed
        if default_sound_speed(scene, particles) is None:
            raise SceneError(scene.path, "solver.sound_speed", "no height or inflow speed to derive it from",
                             "solver.sound_speed set in m/s")
    wall_clock = time.perf_counter()
    sim = Simulation(scene, particles, extra_capacity=emitted_estimate(scene))
    probes = Probes(scene, particles.material_names, sim.re_n)
    window = scene.output["window"]
    window = (window[0][0], window[0][1], window[1][0], window[1][1]) if window else \
        (*particles.domain_min, *particles.domain_max)
    out = RunOutput(out_dir, scene, probes.names, particles.material_names, particles.wall_position,
                    video=video, window=window, arch=arch)
    info = {"status": "running", "simulated_time": 0.0, "steps": 0, "wall_seconds": 0.0,
            "sound_speed": sim.c0}
    end, every = scene.end_time, scene.output["every"]
    n_out = max(1, int(round(end / every)))
    targets = [min(k * every, end) for k in range(1, n_out + 1)]
    if targets[-1] < end * (1 - 1e-12):
        targets.append(end)
    status, code, message = "completed", EXIT_OK, None
    bar = _progress(end, quiet)
    fluid_steps = 0
    try:
        out.run_json(_info(info, sim, wall_clock, fluid_steps))
        _output(out, probes, sim)
        for target in targets:
            while sim.time < target * (1 - 1e-12):
                n_fluid = sim.state.n_moving
                before = sim.time
                dt = sim.step(dt_cap=target - sim.time)
                if target - sim.time < 1e-9 * dt:
                    sim.time = target
                if sim.steps > 1:
                    fluid_steps += n_fluid
                if bar is not None:
                    bar.update(sim.time - before)
                    if sim.steps % 20 == 0:
                        rate = sim.steps / max(time.perf_counter() - wall_clock, 1e-9)
                        bar.set_postfix_str(f"{rate:.0f} steps/s, {sim.state.n_moving:,} particles",
                                            refresh=False)
            sim.time = target
            if sim.removed:
                sim.reorder()
            _output(out, probes, sim)
            out.run_json(_info(info, sim, wall_clock, fluid_steps))
    except Diverged as e:
        status, code, message = "diverged", EXIT_DIVERGED, e.diagnosis
    except KeyboardInterrupt:
        status, code, message = "interrupted", EXIT_INTERRUPTED, "interrupted: files written so far are valid"
    except BaseException as e:     # a defect: record it in run.json, then let it surface
        status, message = "error", f"internal error: {e.__class__.__name__}: {e}"
        raise
    finally:
        if bar is not None:
            bar.close()
        try:
            out.final(sim.state.moving_arrays())
            info["status"] = status
            if message:
                info["message"] = message
            out.run_json(_info(info, sim, wall_clock, fluid_steps))
        finally:
            out.close()
    if message:
        print(("error: " if code == EXIT_DIVERGED else "") + message, file=sys.stderr)
    elif not quiet:
        print(f"completed {scene.name}: {sim.steps} steps to t = {sim.time:g} s in "
              f"{time.perf_counter() - wall_clock:.1f} s; outputs in {out_dir}", file=sys.stderr)
    return code


def _output(out, probes, sim):
    out.probe_row(sim.time, probes.sample(sim.state))
    if out.video is not None or out.vtk is not None or sim.scene.output["snapshots"]:
        out.frame(sim.time, sim.state.moving_arrays())


def _info(info, sim, wall_clock, fluid_steps):
    stepping = max(sim.step_seconds - sim.first_step_seconds, 1e-12)
    info.update({
        "simulated_time": sim.time, "steps": sim.steps,
        "wall_seconds": round(time.perf_counter() - wall_clock, 3),
        "particles": {"fluid": sim.fluid_count, "wall": sim.state.n_wall},
        "particles_removed": sim.removed,
        "particles_emitted": sim.emitters.emitted,
        "particle_steps_per_second": (fluid_steps / stepping) if sim.steps > 1 else 0.0,
        "compile_seconds": round(sim.first_step_seconds, 3),
        "time_step": {"limiting": max(sim.limit_steps, key=sim.limit_steps.get) if sim.limit_steps else None,
                      "steps_by_limit": dict(sim.limit_steps), "sound_speed": sim.c0,
                      "max_mach": sim.max_mach},
    })
    return info


def _progress(end, quiet):
    if quiet:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=end, unit="s", unit_scale=False, bar_format="{l_bar}{bar}| t={n:.4g}/{total:g} s "
                "[{elapsed}<{remaining}] {postfix}", disable=None, file=sys.stderr, leave=False)


__all__ = ["run_scene", "math"]
