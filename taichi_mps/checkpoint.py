"""Checkpoint and restart: the whole state of a run in one file, ``RUN_DIR/checkpoint.npz``.

A checkpoint holds, at a step boundary,
- every per-particle array of the simulation (fields.PER_PARTICLE, in its own precision, the live
  slots [0, n)) and the per-step reductions (``stats``, which carry the removed count),
- the scalars the next steps depend on (time, steps, the step of the last sort by cell, the last speed
  and acceleration that set the next time step, steps by time-step limit, the emitters' carried-over
  row fractions, the settling clocks) and those run.json reports (wall time, compile time, fluid particle-steps, CG iterations),
- where each output file stood (bytes of probes.csv, snapshot and frame counts, VTK entries), so a
  resumed run cuts off what an interrupted run wrote after the checkpoint and carries on from there,
- where the run came from: the scene file, the --set overrides and a SHA-256 of the two, the end time,
  output interval, backend and video setting.
Restoring it into a Simulation built from the same scene continues bit for bit: nothing the step
computes is left out, and the solver uses no random numbers. The file is written to a temporary name
and moved over the old one (os.replace), so a checkpoint on disk is always whole.
"""
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .errors import SceneError, UsageError

NAME = "checkpoint.npz"
FORMAT = 1


def scene_digest(path, overrides):
    """SHA-256 of the scene file's bytes and the --set overrides, in order."""
    h = hashlib.sha256(Path(path).read_bytes())
    h.update(b"\0" + json.dumps(list(overrides)).encode())
    return h.hexdigest()


def origin(path, overrides):
    """The provenance a checkpoint records (and a resume checks)."""
    path = Path(path).resolve()
    return {"scene_file": str(path), "overrides": list(overrides),
            "scene_sha256": scene_digest(path, overrides)}


def capture(sim):
    """(arrays, meta) of the simulation's state; host copies, at checkpoint times only."""
    s = sim.state
    arrays = {f"state_{name}": getattr(s, name).to_numpy()[:s.n] for name in s.per_particle()}
    arrays["stats"] = s.stats.copy()
    arrays["lists_first"], arrays["lists_nbr"], arrays["lists_cnt"] = sim.lists.capture(s.n)
    emitters = {"emitted": sim.emitters.emitted, "refused": sim.emitters.refused,
                "items": [{k: v for k, v in e.items() if _scalar(v)} for e in sim.emitters.items]}
    meta = {"time": sim.time, "steps": sim.steps, "removed": sim.removed, "n": s.n, "n_wall": s.n_wall,
            "limit_steps": dict(sim.limit_steps), "umax": sim.umax, "amax": sim.amax,
            "max_mach": sim.max_mach, "step_seconds": sim.step_seconds,
            "lists": {"moved": sim._moved, "builds": sim.lists.builds, "reordered_at": sim.reordered_at},
            "first_step_seconds": sim.first_step_seconds, "emitters": emitters,
            "settling": None if sim.settling is None else
            {"clock": {str(k): v for k, v in sim.settling.clock.items()}, "exchanges": sim.settling.exchanges},
            "implicit": None if sim.implicit is None else
            {"iterations": sim.implicit.iterations, "solves": sim.implicit.solves,
             "guessed": sim.implicit.guessed}}
    return arrays, meta


def restore(sim, arrays, meta):
    """Put a captured state into a Simulation freshly built from the same scene."""
    s = sim.state
    n = int(meta["n"])
    if int(meta["n_wall"]) != s.n_wall or n > s.capacity:
        raise UsageError(f"the checkpoint holds {n - int(meta['n_wall'])} moving and {meta['n_wall']} wall "
                         f"particles, which do not fit this scene's {s.capacity - s.n_wall} and {s.n_wall}")
    for name in s.per_particle():
        if f"state_{name}" not in arrays:
            continue    # an earlier version's checkpoint: the slip response comes from the next density
            # pass, and the implicit solve's first guess is u^n (pred_acc zero)
        field = getattr(s, name)
        full = field.to_numpy()
        full[:n] = arrays[f"state_{name}"]
        if name == "mat":
            full[n:] = -1
        field.from_numpy(full)
    s.stats[:] = arrays["stats"]
    s.n = n
    sim.time, sim.steps, sim.removed = float(meta["time"]), int(meta["steps"]), int(meta["removed"])
    sim.limit_steps = dict(meta["limit_steps"])
    sim.umax, sim.amax, sim.max_mach = float(meta["umax"]), float(meta["amax"]), float(meta["max_mach"])
    sim.step_seconds = float(meta["step_seconds"])
    sim.first_step_seconds = float(meta["first_step_seconds"])
    em = meta["emitters"]
    sim.emitters.emitted, sim.emitters.refused = em["emitted"], em["refused"]
    for item, saved in zip(sim.emitters.items, em["items"]):
        item.update(saved)
    if sim.implicit is not None and meta["implicit"]:
        sim.implicit.iterations = meta["implicit"]["iterations"]
        sim.implicit.solves = meta["implicit"]["solves"]
        sim.implicit.guessed = meta["implicit"].get("guessed", 0)
    if sim.settling is not None and meta.get("settling"):
        sim.settling.clock = {int(k): float(v) for k, v in meta["settling"]["clock"].items()}
        sim.settling.exchanges = int(meta["settling"]["exchanges"])
    if "lists_first" in arrays and "lists" in meta:
        # the very lists the run had, and the motion since they were built (so it rebuilds them
        # when the uninterrupted run does); a checkpoint of an earlier version, whose lists were laid
        # out otherwise, gets them rebuilt
        sim.lists.restore(arrays["lists_first"], arrays["lists_nbr"], arrays["lists_cnt"])
        sim.lists.builds = int(meta["lists"]["builds"])
        sim.set_list_motion(float(meta["lists"]["moved"]))
    else:
        sim.positions_changed()
    # a checkpoint of an earlier version sorted every 16 steps
    sim.reordered_at = int(meta.get("lists", {}).get("reordered_at", sim.steps - sim.steps % 16))


def write(run_dir, sim, run_meta):
    """Write RUN_DIR/checkpoint.npz atomically; ``run_meta`` is the runner's part of the metadata."""
    arrays, meta = capture(sim)
    meta = {"format": FORMAT, "sim": meta, **run_meta}
    path = Path(run_dir) / NAME
    tmp = path.with_name(NAME + ".tmp.npz")
    np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)
    return path


class Checkpoint:
    """A checkpoint read back: ``arrays`` (name -> ndarray), ``meta`` (dict) and its ``path``."""

    def __init__(self, path, arrays, meta):
        self.path, self.arrays, self.meta = path, arrays, meta

    def restore(self, sim):
        restore(sim, self.arrays, self.meta["sim"])


def read(run_dir):
    """The checkpoint of a run folder; a one-line UsageError when there is none or it is unreadable."""
    run_dir = Path(run_dir)
    path = run_dir / NAME
    if not run_dir.is_dir():
        raise UsageError(f"{run_dir}: --resume: no such run folder (expected a folder written by "
                         "taichi-mps run)")
    if not path.is_file():
        raise UsageError(f"{run_dir}: --resume: no {NAME} in it (expected a run written with "
                         "--checkpoint-every, or an interrupted run)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "meta"}
            meta = json.loads(str(z["meta"]))
    except Exception as e:         # a truncated or foreign file: say so in one line
        raise UsageError(f"{path}: --resume: unreadable checkpoint ({e.__class__.__name__}: {e})") from None
    if meta.get("format") != FORMAT:
        raise UsageError(f"{path}: --resume: checkpoint format {meta.get('format')!r} (expected {FORMAT})")
    return Checkpoint(path, arrays, meta)


def check_scene(ck, path, overrides):
    """Refuse (one line, exit 2) a resume whose scene file or overrides differ from the run's."""
    path = Path(path)
    try:
        digest = scene_digest(path, overrides)
    except OSError as e:
        raise SceneError(path, "file", f"cannot read it ({e.strerror or e})", "the run's scene file")
    if digest != ck.meta["scene_sha256"]:
        if list(overrides) != ck.meta["overrides"]:
            what = f"the --set overrides {list(overrides)} differ from the run's {ck.meta['overrides']}"
        else:
            what = (f"the scene differs from the one {ck.path} was written with (sha256 "
                    f"{ck.meta['scene_sha256'][:12]}, now {digest[:12]})")
        raise SceneError(path, "--resume", what, "the scene file and --set overrides the run was started with")


def _scalar(v):
    return isinstance(v, (bool, int, float, str)) or v is None
