"""`taichi-mps sweep`: run a scene once for every combination of varied keys, into one folder.

    taichi-mps sweep SCENE.toml --vary materials.sand.friction_angle=25,30,35 --vary emitters.0.speed=0.5,1

Each run is exactly ``taichi-mps run SCENE --set KEY=VALUE ...`` in a process of its own, on one core
(Taichi's ``cpu_max_num_threads`` = 1), ``--jobs`` at a time; with ``--cluster tcp://HOST:PORT`` the same
runs go to a Dask distributed scheduler instead, and their files come back into the same layout:

    DIR/<key>=<value>__<key>=<value>/   one run folder each (probes.csv, run.json, ...; run.log: its
                                        console output)
    DIR/summary.csv                     one row per run: the varied values, status, exit code, steps,
                                        simulated time, wall seconds and every probe's final value
    DIR/<key>.png                       with matplotlib: each probe's final value against that key, one
                                        line per combination of the other keys

Every combination is loaded and built before anything runs, so a bad key or value fails the whole
sweep with the usual one-line scene error (exit 2). A failed run does not stop the others. Exit code:
0 every run completed; 1 a run failed for another reason than diverging (its status says why);
otherwise 3 when a run diverged; 130 interrupted.
"""
import csv
import itertools
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from .errors import SceneError, UsageError

EXIT_OK, EXIT_FAILED, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 3, 130
STATUS_BY_CODE = {0: "completed", 2: "invalid", 3: "diverged", 130: "interrupted"}
FIXED_COLUMNS = ["run", "status", "exit_code", "steps", "simulated_time", "wall_seconds"]
ONE_CORE = {"TI_CPU_MAX_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
            "MKL_NUM_THREADS": "1"}


@dataclass
class Run:
    """One combination: its folder name, the varied values (as written) and all its --set items."""
    name: str
    values: dict
    overrides: list


# ---------------------------------------------------------------- planning

def split_values(text):
    """``25,30,35`` -> ['25', '30', '35']; commas inside [...] or quotes do not split
    (``[0.0,-9.81],[0.0,-4.9]`` is two values)."""
    values, depth, quote, start = [], 0, None, 0
    for i, c in enumerate(text):
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            values.append(text[start:i].strip())
            start = i + 1
    values.append(text[start:].strip())
    return values


def parse_vary(items, path):
    """The --vary items as {key: [value texts]}, in order."""
    varied = {}
    for item in items:
        key, sep, rest = item.partition("=")
        key = key.strip()
        values = split_values(rest) if sep else []
        if not key or not values or not all(values):
            raise SceneError(path, item, "--vary needs KEY=V1,V2,...", "e.g. --vary emitters.0.speed=0.5,1")
        if key in varied:
            raise SceneError(path, key, "varied twice (from --vary)", "one --vary per key")
        if len(set(values)) != len(values):
            raise SceneError(path, key, "a value is listed twice (from --vary)", "distinct values")
        varied[key] = values
    if not varied:
        raise SceneError(path, "--vary", "nothing to vary", "at least one --vary KEY=V1,V2,...")
    return varied


def plan(path, varied, overrides):
    """Every combination of the varied values as a Run, each loaded and built (validated) first."""
    from .cli import _prepare
    from .scene.load import load_scene
    labels = _labels(list(varied))
    runs, names = [], set()
    for combo in itertools.product(*varied.values()):
        values = dict(zip(varied, combo))
        items = list(overrides) + [f"{k}={v}" for k, v in values.items()]
        _prepare(load_scene(path, items))        # raises the one-line SceneError of a bad key or value
        name = "__".join(f"{labels[k]}={_safe(v)}" for k, v in values.items())
        if name in names:                        # values that differ only in unsafe characters
            name = f"{name}__{len(runs)}"
        names.add(name)
        runs.append(Run(name, values, items))
    return runs


def _labels(keys):
    """Short names for the folder names and figures: the last part of each dotted key, or the whole
    key where two keys end alike (materials.sand.density, materials.water.density)."""
    last = [k.split(".")[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last)}


def _safe(value):
    """A value as a folder-name part: brackets, quotes and spaces dropped, other odd characters _."""
    return re.sub(r"[^\w.,+-]", "_", re.sub(r"[\[\]{}\"' ]", "", value)) or "_"


# ---------------------------------------------------------------- running

def run_command(scene_path, run, out_dir, video):
    """The `taichi-mps run` command line of one run."""
    cmd = [sys.executable, "-m", "taichi_mps", "run", str(scene_path), "--out", str(out_dir), "--quiet"]
    for item in run.overrides:
        cmd += ["--set", item]
    return cmd + ([] if video else ["--no-video"])


def execute(cmd, log_path):
    """Run one command on one core, its console output into log_path; returns the exit code."""
    env = {**os.environ, **ONE_CORE}
    Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "w") as log:
        return subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env).returncode


def run_local(scene_path, runs, out, video, jobs, report):
    """Run every Run as a local process, `jobs` at a time; returns {name: exit code}."""
    codes = {}
    pool = ThreadPoolExecutor(max_workers=jobs)
    futures = {pool.submit(execute, run_command(scene_path, r, out / r.name, video),
                           out / r.name / "run.log"): r for r in runs}
    try:
        for f in as_completed(futures):
            codes[futures[f].name] = f.result()
            report(futures[f], codes[futures[f].name])
    except KeyboardInterrupt:            # the runs got the Ctrl-C too, and end with valid files
        pool.shutdown(wait=True, cancel_futures=True)
        for f, r in futures.items():
            if f.done() and not f.cancelled():
                codes[r.name] = f.result()
        raise _Interrupted(codes) from None
    pool.shutdown()
    return codes


class _Interrupted(Exception):
    def __init__(self, codes):
        self.codes = codes


def remote_run(scene_name, scene_text, run, video):
    """A Dask task: one run in a scratch folder on the worker; returns (exit code, {file: bytes})."""
    with tempfile.TemporaryDirectory(prefix="taichi-mps-sweep-") as tmp:
        scene = Path(tmp) / scene_name
        scene.write_text(scene_text, encoding="utf-8")
        out = Path(tmp) / "run"
        code = execute(run_command(scene, run, out, video), out / "run.log")
        files = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    return code, files


def connect(address):
    """A Dask client of the scheduler at `address`, or a one-line UsageError."""
    distributed = _distributed()
    try:
        return distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise UsageError(f"--cluster {address}: cannot reach the Dask scheduler "
                         f"({e.__class__.__name__}: {e}); start one with `dask scheduler`") from None


def run_cluster(client, scene_path, runs, out, video, report):
    """Submit every Run through the Dask `client` and write back each run's files, with run.json
    naming the scene file here; returns {name: exit code}."""
    from distributed import as_completed as dask_completed
    codes, text = {}, scene_path.read_text(encoding="utf-8")
    try:
        futures = {client.submit(remote_run, scene_path.name, text, r, video, pure=False): r for r in runs}
        for f in dask_completed(futures):
            r = futures[f]
            try:
                code, files = f.result()
            except Exception as e:       # the worker died, or the task could not run there
                code, files = None, {"run.log": f"sweep: the task failed on the cluster: {e!r}\n".encode()}
            _write_back(out / r.name, files, scene_path)
            codes[r.name] = code
            report(r, code)
    except KeyboardInterrupt:
        raise _Interrupted(codes) from None
    finally:
        client.close()
    return codes


def _distributed():
    try:
        import distributed
    except ImportError:
        raise UsageError("--cluster needs Dask distributed, which is not installed: "
                         "pip install 'taichi-mps[cluster]'") from None
    return distributed


def _write_back(run_dir, files, scene_path):
    run_dir.mkdir(parents=True, exist_ok=True)
    for rel, data in files.items():
        if rel == "run.json":
            info = json.loads(data)
            info["scene_file"] = str(scene_path)
            data = (json.dumps(info, indent=2) + "\n").encode()
        target = run_dir / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


# ---------------------------------------------------------------- summary and figures

def summarize(out, runs, codes, keys):
    """Write out/summary.csv; returns its rows (dicts) and probe names."""
    rows, probes = [], []
    for r in runs:
        row = {"run": r.name, **r.values, **_result(out / r.name, codes.get(r.name))}
        final = _final_probes(out / r.name / "probes.csv")
        for p in final:
            if p not in probes:
                probes.append(p)
        row.update({_probe_column(p, keys): v for p, v in final.items()})
        rows.append(row)
    columns = ["run", *keys, *FIXED_COLUMNS[1:], *(_probe_column(p, keys) for p in probes)]
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, columns, restval="nan")
        writer.writeheader()
        writer.writerows(rows)
    return rows, probes


def _result(run_dir, code):
    info = {}
    try:
        info = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        pass
    status = info.get("status")
    if status in (None, "running"):
        status = "not run" if code is None and not run_dir.exists() else STATUS_BY_CODE.get(code, "error")
    return {"status": status, "exit_code": "" if code is None else code,
            "steps": info.get("steps", ""), "simulated_time": info.get("simulated_time", ""),
            "wall_seconds": info.get("wall_seconds", "")}


def _final_probes(path):
    """{probe: its value in the last row of probes.csv}; {} without a file."""
    try:
        with open(path, newline="") as f:
            table = list(csv.reader(f))
    except OSError:
        return {}
    if not table:
        return {}
    header, last = table[0][1:], (table[-1][1:] if len(table) > 1 else [])
    return {p: (last[i] if i < len(last) else "nan") for i, p in enumerate(header)}


def _probe_column(probe, keys):
    return f"probe:{probe}" if probe in FIXED_COLUMNS or probe in keys else probe


def figures(out, rows, probes, varied):
    """One PNG per varied key: each probe's final value against it, a line per combination of the
    other keys. Returns the files written, or None without matplotlib."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        return None
    labels, written = _labels(list(varied)), []
    for key, values in varied.items():
        numeric = all(_is_number(v) for v in values)
        xs = [float(v) for v in values] if numeric else list(range(len(values)))
        others = [k for k in varied if k != key]
        ncol = min(3, max(1, len(probes)))
        nrow = max(1, math.ceil(len(probes) / ncol))
        fig = Figure(figsize=(4.2 * ncol, 3.2 * nrow), layout="constrained")
        axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
        for ax, probe in zip(axes, probes):
            column = _probe_column(probe, list(varied))
            for combo in itertools.product(*(varied[k] for k in others)):
                fixed = dict(zip(others, combo))
                line = {r[key]: _float(r.get(column)) for r in rows
                        if all(r[k] == v for k, v in fixed.items())}
                label = ", ".join(f"{labels[k]}={v}" for k, v in fixed.items()) or None
                ax.plot(xs, [line.get(v, math.nan) for v in values], "o-", label=label)
            ax.set_xlabel(f"{key}")
            ax.set_ylabel(f"{probe} (final)")
            if not numeric:
                ax.set_xticks(xs, values)
            if others:
                ax.legend(fontsize="small")
        for ax in axes[len(probes):]:
            ax.set_visible(False)
        fig.suptitle(f"final probe values against {key}")
        path = out / f"{labels[key]}.png"
        fig.savefig(path, dpi=100)
        written.append(path)
    return written


def _cores():
    """The cores this process may use (the default of --jobs)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _is_number(text):
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _float(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


# ---------------------------------------------------------------- the command

def sweep(scene_path, vary, overrides, out=None, jobs=None, cluster=None, video=True, quiet=False):
    """Plan, run, summarise and plot a sweep; returns the exit code."""
    scene_path = Path(scene_path).resolve() if Path(scene_path).exists() else Path(scene_path)
    if cluster:
        _distributed()
    varied = parse_vary(vary, scene_path)
    runs = plan(scene_path, varied, overrides)
    client = connect(cluster) if cluster else None
    out = Path(out) if out else Path("out") / f"{scene_path.stem}-sweep"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{out}: cannot create the sweep folder ({e.strerror or e}); choose another "
                         "with --out") from None
    jobs = jobs or _cores()
    log = (lambda msg: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    where = f"on the Dask cluster at {cluster}" if cluster else f"{min(jobs, len(runs))} at a time"
    log(f"sweep: {len(runs)} runs of {scene_path.name} into {out}, {where}")
    started, done = time.perf_counter(), []

    def report(run, code):
        done.append(run)
        log(f"[{len(done)}/{len(runs)}] {run.name}: {STATUS_BY_CODE.get(code, 'error')} "
            f"(exit {code}) after {time.perf_counter() - started:.0f} s")

    interrupted = False
    try:
        codes = (run_cluster(client, scene_path, runs, out, video, report) if client else
                 run_local(scene_path, runs, out, video, jobs, report))
    except _Interrupted as e:
        codes, interrupted = e.codes, True
    rows, probes = summarize(out, runs, codes, list(varied))
    plots = figures(out, rows, probes, varied)
    log(f"sweep: wrote {out / 'summary.csv'}" + (f" and {len(plots)} figures" if plots else
        " (figures need matplotlib: pip install 'taichi-mps[report]')"))
    if interrupted:
        return EXIT_INTERRUPTED
    statuses = [r["status"] for r in rows]
    if any(s not in ("completed", "diverged") for s in statuses):
        return EXIT_FAILED
    return EXIT_DIVERGED if "diverged" in statuses else EXIT_OK
