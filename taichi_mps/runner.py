"""One run from a built scene to its files: the time loop, output cadence, checkpoints, progress and exit
status."""
import math
import signal
import sys
import threading
import time
from pathlib import Path

from . import checkpoint
from .errors import Diverged, SceneError
from .output import RunOutput
from .probes import Probes
from .simulation import Simulation

EXIT_OK, EXIT_DIVERGED, EXIT_OUTPUT, EXIT_INTERRUPTED = 0, 3, 4, 130


def run_scene(scene, particles, out_dir, arch="cpu", video=True, quiet=False, checkpoint_every=None,
              origin=None, resume=None):
    """Step ``scene`` to its end time, writing the run's files into ``out_dir``; returns the exit code.

    ``checkpoint_every`` [s of simulated time]: write checkpoint.npz at the first output time at least
    that long after the last one, and at the end. Whatever the setting, a Ctrl-C stops the run at the
    end of the current step and leaves a checkpoint there (a second Ctrl-C stops at once, without one).
    ``origin`` (checkpoint.origin) is what a checkpoint records of the scene; ``resume`` a
    checkpoint.Checkpoint to continue from, its run folder being ``out_dir``.
    """
    from .cli import emitted_estimate
    if scene.solver["sound_speed"] is None:
        from .physics.initial import default_sound_speed
        if default_sound_speed(scene, particles) is None:
            raise SceneError(scene.path, "solver.sound_speed", "no height or inflow speed to derive it from",
                             "solver.sound_speed set in m/s")
    wall_clock = time.perf_counter()
    sim = Simulation(scene, particles, extra_capacity=emitted_estimate(scene))
    saved = resume.meta if resume is not None else {}
    if resume is not None:
        resume.restore(sim)
    else:                              # a new run: a checkpoint left by an earlier one is not its own
        (Path(out_dir) / checkpoint.NAME).unlink(missing_ok=True)
    probes = Probes(scene, particles.material_names, sim.re_n)
    window = scene.output["window"]
    window = (window[0][0], window[0][1], window[1][0], window[1][1]) if window else \
        (*particles.domain_min, *particles.domain_max)
    out = RunOutput(out_dir, scene, probes.names, particles.material_names, particles.wall_position,
                    video=video, window=window, arch=arch, resume=saved.get("output"))
    info = {"status": "running", "simulated_time": 0.0, "steps": 0, "wall_seconds": 0.0,
            "sound_speed": sim.c0}
    if resume is not None:
        info["resumed_from"] = saved.get("resumed_from", []) + [sim.time]
    earlier = saved.get("wall_seconds", 0.0)          # wall time of the sessions before this one
    end, every = scene.end_time, scene.output["every"]
    targets = output_times(end, every)
    status, code, message = "completed", EXIT_OK, None
    bar = _progress(end, quiet)
    if bar is not None and sim.time:
        bar.update(sim.time)
    fluid_steps = saved.get("fluid_steps", 0)
    timed = sim.steps + 1 if resume is not None else 1    # steps that include compiling: not counted
    last_checkpoint = saved.get("last_checkpoint", sim.time)
    stop = _StopAtStep()

    def save_checkpoint():
        meta = {**(origin or {}), "end_time": end, "every": every, "arch": arch, "video": bool(video),
                "checkpoint_every": checkpoint_every, "fluid_steps": fluid_steps,
                "last_checkpoint": last_checkpoint, "resumed_from": info.get("resumed_from", []),
                "wall_seconds": earlier + time.perf_counter() - wall_clock, "output": out.position()}
        checkpoint.write(out_dir, sim, meta)

    try:
        out.run_json(_info(info, sim, wall_clock, fluid_steps, earlier))
        if resume is None:
            _output(out, probes, sim)
        # a resumed run goes on towards the first output time it had not reached
        first = next((k for k, tg in enumerate(targets) if sim.time < tg * (1 - 1e-12)), len(targets))
        with stop:
            for target in targets[first:]:
                while sim.time < target * (1 - 1e-12):
                    if stop.requested:
                        raise stop
                    n_fluid = sim.state.n_moving
                    before = sim.time
                    dt = sim.step(dt_cap=target - sim.time)
                    if target - sim.time < 1e-9 * dt:
                        sim.time = target
                    if sim.steps > timed:
                        fluid_steps += n_fluid
                    elif resume is not None:         # this session's compile: excluded from the rate
                        sim.first_step_seconds += sim.step_seconds - saved["sim"]["step_seconds"]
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
                out.run_json(_info(info, sim, wall_clock, fluid_steps, earlier))
                if checkpoint_every and (sim.time >= last_checkpoint + checkpoint_every * (1 - 1e-9)
                                         or target == targets[-1]):
                    last_checkpoint = sim.time
                    save_checkpoint()
        if resume is not None and not checkpoint_every:
            save_checkpoint()          # the run's checkpoint is its latest state, never an older one
    except Diverged as e:
        status, code, message = "diverged", EXIT_DIVERGED, e.diagnosis
    except KeyboardInterrupt as e:
        status, code, message = "interrupted", EXIT_INTERRUPTED, "interrupted: files written so far are valid"
        if e is stop:                  # at a step boundary: the state can be continued exactly
            save_checkpoint()
            message += f"; continue with: taichi-mps run --resume {out_dir}"
    except OSError as e:           # the disk filled up or the folder went away: stop, keep what is written
        status, code = "error", EXIT_OUTPUT
        message = (f"error: {out_dir}: cannot write the outputs ({e.strerror or e}) at t = {sim.time:.6g} s; "
                   "the files written before stay valid: free space (or lower output.every, output.snapshots, "
                   "output.vtk) and continue with --resume if a checkpoint was written")
    except BaseException as e:     # a defect: record it in run.json, then let it surface
        status, message = "error", f"internal error: {e.__class__.__name__}: {e}"
        raise
    finally:
        if bar is not None:
            bar.close()
        try:
            if code != EXIT_OUTPUT:
                out.final(sim.state.moving_arrays())
            info["status"] = status
            if message:
                info["message"] = message
            out.run_json(_info(info, sim, wall_clock, fluid_steps, earlier))
        except OSError:
            if code != EXIT_OUTPUT:
                raise
        finally:
            try:
                out.close()
            except OSError:
                if code != EXIT_OUTPUT:
                    raise
    if message:
        print(("error: " if code == EXIT_DIVERGED else "") + message, file=sys.stderr)
    elif not quiet:
        print(f"completed {scene.name}: {sim.steps} steps to t = {sim.time:g} s in "
              f"{time.perf_counter() - wall_clock:.1f} s; outputs in {out_dir}", file=sys.stderr)
    return code


def output_times(end, every):
    """The times of the probe rows and frames after t = 0: every ``every``, the last at ``end``."""
    n_out = max(1, int(round(end / every)))
    targets = [min(k * every, end) for k in range(1, n_out + 1)]
    if targets[-1] < end * (1 - 1e-12):
        targets.append(end)
    return targets


class _StopAtStep(KeyboardInterrupt):
    """Ctrl-C, held to the end of the current step so the run stops where it can be resumed.

    Used as ``with stop:`` around the time loop (main thread only): the first SIGINT sets
    ``requested``, which the loop checks before each step (then raises this object); a second one
    raises KeyboardInterrupt at once."""

    def __init__(self):
        super().__init__()
        self.requested = False
        self._previous = None

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
        return False


def _output(out, probes, sim):
    out.probe_row(sim.time, probes.sample(sim.state))
    if out.video is not None or out.vtk is not None or sim.scene.output["snapshots"]:
        out.frame(sim.time, sim.state.moving_arrays())


def _info(info, sim, wall_clock, fluid_steps, earlier=0.0):
    stepping = max(sim.step_seconds - sim.first_step_seconds, 1e-12)
    info.update({
        "simulated_time": sim.time, "steps": sim.steps,
        "wall_seconds": round(earlier + time.perf_counter() - wall_clock, 3),
        "particles": {"fluid": sim.fluid_count, "wall": sim.state.n_wall},
        "particles_removed": sim.removed,
        "particles_emitted": sim.emitters.emitted,
        "particle_steps_per_second": (fluid_steps / stepping) if sim.steps > 1 else 0.0,
        "compile_seconds": round(sim.first_step_seconds, 3),
        "time_step": {"limiting": max(sim.limit_steps, key=sim.limit_steps.get) if sim.limit_steps else None,
                      "steps_by_limit": dict(sim.limit_steps), "sound_speed": sim.c0,
                      "max_mach": sim.max_mach},
        "viscous_solver": _viscous_solver(sim),
        "settling_exchanges": 0 if sim.settling is None else sim.settling.exchanges,
        "neighbour_lists": {"builds": sim.lists.builds, "fills": sim.lists.fills,
                            "reallocations": sim.lists.reallocations,
                            "slots_per_particle": round(sim.lists.slots_per_particle(), 2)},
    })
    return info


def _viscous_solver(sim):
    """How the viscous term was integrated, with the CG work when implicit (issue 7: what the implicit
    solve costs per step)."""
    imp = sim.implicit
    if imp is None:
        return {"kind": "explicit"}
    return {"kind": "implicit", "solves": imp.solves, "cg_iterations": imp.iterations,
            "cg_iterations_per_step": imp.iterations / imp.solves if imp.solves else 0.0,
            "started_from_last_acceleration": imp.guessed}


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
