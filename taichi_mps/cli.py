"""The `taichi-mps` command: parses flags, calls the layers below, maps errors to exit codes.

Exit codes (CONTRACT.md): 0 completed, 2 bad usage or invalid scene, 3 diverged, 130 interrupted.
"""
import argparse
import os
import sys
from pathlib import Path

from .errors import SceneError, UsageError

EXIT_OK, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130
ARCHS = ("cpu", "gpu", "cuda", "vulkan")
SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser():
    p = _Parser(prog="taichi-mps", description="Weakly-compressible MPS simulation of sand, water and "
                "granular-fluid flows from a TOML scene file.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    run = sub.add_parser("run", help="run a scene and write probes.csv, run.json, final.npz, video",
                         description="Run a scene. Outputs go to --out (default out/<scene stem>).")
    run.add_argument("scene", nargs="?", help="scene file (.toml), or the name of a bundled scene "
                     "(with --resume: optional, the run's own)")
    run.add_argument("--out", metavar="DIR", help="run directory (created); default out/<scene stem>")
    run.add_argument("--arch", choices=ARCHS, default="cpu", help="Taichi backend (default cpu)")
    run.add_argument("--end-time", type=float, metavar="T", help="override scene.end_time [s]")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scene key by dotted path, the value read as TOML "
                          "(repeatable), e.g. --set scene.spacing=0.005")
    run.add_argument("--no-video", action="store_true", help="do not write the video")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    run.add_argument("--checkpoint-every", type=_float_in(1e-9, 1e12), metavar="T",
                     help="write RUN_DIR/checkpoint.npz every T seconds of simulated time (at output "
                          "times) and at the end; a Ctrl-C always leaves one")
    run.add_argument("--resume", metavar="RUN_DIR",
                     help="continue the run in RUN_DIR from its checkpoint.npz (the same scene and --set "
                          "overrides; --end-time may extend it)")
    chk = sub.add_parser("check", help="validate a scene and build its particles, without stepping",
                         description="Parse, validate and build a scene; print a summary.")
    chk.add_argument("scene", help="scene file (.toml), or the name of a bundled scene")
    chk.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scene key by dotted path (repeatable)")
    sub.add_parser("scenes", help="list the bundled scenes")
    swp = sub.add_parser("sweep", help="run a scene for every combination of varied keys, in parallel",
                         description="Run the scene once per combination of the --vary values (each "
                         "exactly `taichi-mps run` with those --set overrides, on one core), into "
                         "DIR/<key>=<value>__.../, then write DIR/summary.csv (the final probe values) "
                         "and, with matplotlib, DIR/<key>.png. Exit 0 all completed, 1 a run failed, "
                         "3 a run diverged (and none failed otherwise).")
    swp.add_argument("scene", help="scene file (.toml), or the name of a bundled scene")
    swp.add_argument("--vary", action="append", default=[], required=True, metavar="KEY=V1,V2,...",
                     help="a key by dotted path and its values, each read as TOML like --set (repeatable; "
                          "commas inside [...] do not split)")
    swp.add_argument("--out", metavar="DIR", help="sweep folder (created); default out/<scene stem>-sweep")
    swp.add_argument("--jobs", type=_int_in(1, 4096), metavar="N",
                     help="runs at a time, one core each (default: the number of cores)")
    swp.add_argument("--cluster", metavar="tcp://HOST:PORT",
                     help="submit the runs to this Dask distributed scheduler instead (needs the cluster "
                          "extra: pip install 'taichi-mps[cluster]')")
    swp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scene key in every run (repeatable)")
    swp.add_argument("--no-video", action="store_true", help="the runs write no video")
    swp.add_argument("--quiet", action="store_true", help="no progress lines")

    ren = sub.add_parser("render", help="re-render a run's snapshots into a new MP4, without rerunning",
                         description="Render RUN_DIR/snapshots/*.npz (a run with output.snapshots = true) "
                         "into a new MP4. Colours, title and defaults come from the run's scene file "
                         "(run.json scene_file); each flag overrides its [output] key.")
    ren.add_argument("run_dir", metavar="RUN_DIR", help="a run directory with snapshots/")
    ren.add_argument("--out", metavar="FILE.mp4",
                     help="video to write; default RUN_DIR/render_<color-by>.mp4")
    ren.add_argument("--color-by", choices=("material", "speed", "pressure", "viscosity"),
                     help="colouring (default output.color_by)")
    ren.add_argument("--window", metavar="XMIN,YMIN,XMAX,YMAX",
                     help="camera window in metres (default output.window, else the domain); write "
                          "--window=-0.1,0,1,1 when XMIN is negative")
    ren.add_argument("--resolution", type=_int_in(64, 7680), metavar="PX",
                     help="video width in pixels (default output.resolution)")
    ren.add_argument("--fps", type=_float_in(1.0, 120.0), metavar="F",
                     help="frames per second (default output.fps)")
    ren.add_argument("--range", metavar="LO,HI", dest="value_range",
                     help="colour range of speed or pressure (default: its range over all snapshots)")
    ren.add_argument("--no-overlays", action="store_true",
                     help="no time stamp, scale bar or title (for taichi-mps compare)")
    ren.add_argument("--arch", choices=ARCHS, default="cpu", help="Taichi backend (default cpu)")

    view = sub.add_parser("view", help="step a scene live in a window",
                          description="Open a window that steps the scene live. Keys: Space pauses and "
                          "resumes, s steps once, r resets, c cycles the colouring (material, speed, "
                          "pressure, viscosity), q or Esc quits. Needs a display.")
    view.add_argument("scene", help="scene file (.toml), or the name of a bundled scene")
    view.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                      help="override a scene key by dotted path (repeatable)")
    view.add_argument("--arch", choices=ARCHS, default="cpu", help="Taichi backend (default cpu)")
    view.add_argument("--resolution", type=_int_in(64, 7680), metavar="PX",
                      help="window width in pixels (default output.resolution, at most 1280)")
    view.add_argument("--steps-per-frame", type=_int_in(1, 100000), metavar="N",
                      help="simulation steps per frame (default: as many as fit in 1/30 s)")
    view.add_argument("--screenshot", metavar="FILE.png", help="save the last window image on quit")
    view.add_argument("--frames", type=_int_in(1, 10**9), help=argparse.SUPPRESS)

    cmp = sub.add_parser("compare", help="compare a simulated video with laboratory video",
                         description="Segment the plume in both videos (background subtraction against "
                         "the first frame, threshold, morphology, largest component) and write "
                         "side_by_side.mp4, overlay.mp4, metrics.csv and metrics.png into DIR. Depths "
                         "are measured down from the top of the region of interest, x from its left "
                         "edge.")
    cmp.add_argument("sim", metavar="SIM.mp4", help="simulated video (same view as the lab video)")
    cmp.add_argument("lab", metavar="LAB.mp4", help="laboratory video")
    cmp.add_argument("--out", metavar="DIR", required=True, help="output directory (created)")
    cmp.add_argument("--roi", metavar="X,Y,W,H", help="region of interest in lab-frame pixels "
                     "(default the whole frame)")
    scale = cmp.add_mutually_exclusive_group()
    scale.add_argument("--px-per-m", type=_float_in(1e-9, 1e12), metavar="S",
                       help="pixel scale; without a scale the metrics are in pixels")
    scale.add_argument("--ref-points", metavar="X1,Y1,X2,Y2,DIST_M",
                       help="pixel scale from two points DIST_M metres apart")
    cmp.add_argument("--time-offset", type=_float_in(-1e9, 1e9), default=0.0, metavar="S",
                     help="lab time at simulated time 0 [s] (default 0)")
    cmp.add_argument("--threshold", default="otsu", metavar="T|otsu",
                     help="grey-level threshold 0-255 of the difference image, or otsu (default)")
    cmp.add_argument("--depths", metavar="D1,D2,...",
                     help="depths below the ROI top for the widths, in m (px without a scale); "
                          "default 1/4, 1/2 and 3/4 of the ROI height")
    cmp.add_argument("--kernel", type=_int_in(1, 99), default=5, metavar="PX",
                     help="morphological open/close kernel diameter (default 5)")
    return p


def _in_range(convert, noun, lo, hi):
    """An argparse type: ``convert`` of the text, refused unless it is one and lies in lo..hi."""
    def parse(text):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {noun}") from None
        if not lo <= v <= hi:
            f = "d" if convert is int else "g"
            raise argparse.ArgumentTypeError(f"{v:{f}} is outside {lo:{f}}..{hi:{f}}")
        return v
    return parse


def _int_in(lo, hi):
    return _in_range(int, "an integer", lo, hi)


def _float_in(lo, hi):
    return _in_range(float, "a number", lo, hi)


def main(argv=None):
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_USAGE
    try:
        if args.command == "scenes":
            return list_scenes()
        if args.command == "render":
            return render(args)
        if args.command == "compare":
            return compare(args)
        if args.command == "sweep":
            return sweep(args)
        if args.command == "run" and args.resume:
            return resume(args)
        if args.scene is None:
            raise UsageError("run: a SCENE is required (or --resume RUN_DIR)")
        path = resolve_scene(args.scene)
        from .scene.load import load_scene
        scene = load_scene(path, args.overrides)
        if args.command == "check":
            return check(scene)
        if args.command == "view":
            return view(scene, args)
        return run(scene, args)
    except SceneError as e:
        print(e.line(), file=sys.stderr)
        return EXIT_USAGE
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:            # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


def resolve_scene(name):
    p = Path(name)
    if p.exists() or p.suffix == ".toml" or os.sep in name:
        return p
    bundled = SCENE_DIR / f"{name}.toml"
    if bundled.exists():
        return bundled
    return p


def list_scenes():
    for f in sorted(SCENE_DIR.glob("*.toml")):
        first = f.read_text().splitlines()[0].lstrip("# ").strip() if f.stat().st_size else ""
        print(f"{f.stem:24s} {first}")
    return EXIT_OK


def _prepare(scene):
    from .scene.build import build_particles
    limit = scene.solver["max_particles"]
    particles = build_particles(scene)
    emitted = emitted_estimate(scene)
    if len(particles.position) + emitted > limit:
        raise scene.error("emitters", f"{len(particles.position):,} particles plus about {emitted:,} "
                          f"emitted exceed solver.max_particles = {limit:,}",
                          "a shorter inflow, a coarser spacing or a larger limit")
    return particles


def emitted_estimate(scene):
    """Particles the emitters add over the run: the inflow's advance (the integral of the speed) in
    rows, plus two, times the particles of a row plus one (an upper bound)."""
    from .physics.inflow import distance
    total = 0
    for e in scene.emitters:
        stop = scene.end_time if e["stop"] is None else min(e["stop"], scene.end_time)
        rows = distance(e["speed"], e["start"], stop) / scene.spacing + 2
        total += int(rows * (round(e["width"] / scene.spacing) + 1))
    return total


def init_taichi(arch="cpu", precision="f32"):
    """One Taichi runtime per process, without Taichi's banner lines on stdout."""
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    os.environ.setdefault("TI_LOG_LEVEL", "error")    # compile-time notes are not for users
    import contextlib
    import io
    import taichi as ti
    if ti.lang.impl.get_runtime().prog is not None:
        return
    target = {"cpu": ti.cpu, "gpu": ti.gpu, "cuda": ti.cuda, "vulkan": ti.vulkan}[arch]
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(arch=target, default_fp=ti.f64 if precision == "f64" else ti.f32)
    if arch != "cpu" and ti.lang.impl.current_cfg().arch == ti.x64:
        raise UsageError(f"--arch {arch}: no such GPU backend found on this machine (try --arch cpu)")


def check(scene):
    from .physics.initial import default_sound_speed
    from .physics.kernel import lattice_constants
    particles = _prepare(scene)
    l0 = scene.spacing
    c0 = scene.solver["sound_speed"] or default_sound_speed(scene, particles)
    if c0 is None:
        raise scene.error("solver.sound_speed", "no height or inflow speed to derive it from",
                          "solver.sound_speed set in m/s")
    names = particles.material_names
    print(f"scene      {scene.name}  ({scene.path})")
    print(f"domain     [{particles.domain_min[0]:g}, {particles.domain_min[1]:g}] - "
          f"[{particles.domain_max[0]:g}, {particles.domain_max[1]:g}] m"
          + ("  periodic in x" if particles.periodic_x else ""))
    for i, m in enumerate(names):
        print(f"material   {m:12s} {int((particles.material == i).sum()):>9,d} particles")
    layer = particles.wall_layer
    print(f"walls      {len(layer):,} particles ({int((layer == 0).sum()):,} wall, "
          f"{int((layer > 0).sum()):,} dummy)")
    emitted = emitted_estimate(scene)
    if emitted:
        print(f"emitters   up to {emitted:,} particles over the run")
    dt = scene.solver["courant"] * l0 / c0
    mu = max(m["viscosity"] for m in scene.materials.values())
    rho = min(m["density"] for m in scene.materials.values())
    if mu > 0:
        dt = min(dt, scene.solver["viscous_number"] * rho * l0 * l0 / mu)
    total = len(particles.position) + len(layer) + emitted
    print(f"sound      c0 = {c0:.4g} m/s; n0 = {lattice_constants(scene.solver['support_radius'])[0]:.4f}")
    print(f"time step  about {dt:.3g} s, {scene.end_time / dt:,.0f} steps to t = {scene.end_time:g} s")
    print(f"memory     about {total * 110 / 2**20:.1f} MiB for {total:,} particles")
    return EXIT_OK


def _end_time(scene, value):
    """--end-time, validated like scene.end_time in the file (finite, within the schema's range)."""
    from .scene.load import _value
    from .scene.schema import SCENE
    return _value(SCENE.keys["end_time"], value, "--end-time", scene.path)


def run(scene, args):
    if args.end_time is not None:
        args.end_time = _end_time(scene, args.end_time)
        scene.scene["end_time"] = args.end_time
        scene.output["every"] = args.end_time / 100.0 if scene.every_derived else \
            min(scene.output["every"], args.end_time)
    out = Path(args.out) if args.out else Path("out") / scene.path.stem
    _writable(out)
    particles = _prepare(scene)
    _room_for_outputs(scene, particles, out)
    init_taichi(args.arch, scene.solver["precision"])
    from . import checkpoint
    from .runner import run_scene      # after init: the kernels' struct types take its precision
    return run_scene(scene, particles, out, args.arch, video=not args.no_video, quiet=args.quiet,
                     checkpoint_every=args.checkpoint_every,
                     origin=checkpoint.origin(scene.path, args.overrides))


def resume(args):
    """``run --resume RUN_DIR``: rebuild the run's scene, check it is the one the checkpoint was
    written with, restore the state and go on to the end time (the recorded one, or --end-time)."""
    from . import checkpoint
    from .scene.load import load_scene
    run_dir = Path(args.resume)
    ck = checkpoint.read(run_dir)
    if args.out and Path(args.out).resolve() != run_dir.resolve():
        raise UsageError(f"--out {args.out}: a resumed run continues in its own folder {run_dir}")
    meta = ck.meta
    path = resolve_scene(args.scene) if args.scene else Path(meta["scene_file"])
    overrides = args.overrides or meta["overrides"]
    checkpoint.check_scene(ck, path, overrides)
    scene = load_scene(path, overrides)
    end = meta["end_time"] if args.end_time is None else _end_time(scene, args.end_time)
    if end < meta["sim"]["time"] * (1 - 1e-12):
        raise UsageError(f"--end-time {end:g}: before the checkpoint at t = {meta['sim']['time']:g} s "
                         "(expected a later end time)")
    scene.scene["end_time"] = end
    scene.output["every"] = meta["every"]          # the run's output cadence, whatever the end
    _writable(run_dir)
    particles = _prepare(scene)
    init_taichi(args.arch, scene.solver["precision"])
    from .runner import run_scene
    return run_scene(scene, particles, run_dir, args.arch, video=meta["video"] and not args.no_video,
                     quiet=args.quiet, checkpoint_every=args.checkpoint_every or meta["checkpoint_every"],
                     origin={k: meta[k] for k in ("scene_file", "overrides", "scene_sha256")}, resume=ck)


def sweep(args):
    from .sweep import sweep as run_sweep
    return run_sweep(resolve_scene(args.scene), args.vary, args.overrides, out=args.out, jobs=args.jobs,
                     cluster=args.cluster, video=not args.no_video, quiet=args.quiet)


def render(args):
    from .render_run import parse_range, parse_window, render_run
    window = parse_window(args.window) if args.window else None
    value_range = parse_range(args.value_range) if args.value_range else None
    try:
        out, n = render_run(args.run_dir, args.out, args.color_by, window, args.resolution, args.fps,
                            args.arch, value_range, overlays=not args.no_overlays)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    print(f"rendered {n} frames to {out}", file=sys.stderr)
    return EXIT_OK


def view(scene, args):
    from .viewer import view as view_scene
    try:
        return view_scene(scene, args.arch, args.resolution, args.steps_per_frame, args.frames,
                          args.screenshot)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


def _numbers(text, count, flag, what):
    import math
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if (count and len(v) != count) or not v or not all(map(math.isfinite, v)):
        raise UsageError(f"{flag} {text}: expected {what}")
    return v


def compare(args):
    from render.compare import CompareError, Options, compare_videos, scale_from_points
    roi = None
    if args.roi:
        roi = _numbers(args.roi, 4, "--roi", "four pixel numbers X,Y,W,H")
        if any(v != int(v) for v in roi) or roi[2] <= 0 or roi[3] <= 0 or roi[0] < 0 or roi[1] < 0:
            raise UsageError(f"--roi {args.roi}: expected whole pixels X,Y >= 0 and W,H > 0")
    try:
        scale = args.px_per_m
        if args.ref_points:
            scale = scale_from_points(*_numbers(args.ref_points, 5, "--ref-points",
                                                "five numbers X1,Y1,X2,Y2,DIST_M"))
        threshold = args.threshold.strip().lower()
        if threshold != "otsu":
            threshold = _numbers(threshold, 1, "--threshold", "otsu or a grey level 0-255")[0]
            if not 0 <= threshold <= 255:
                raise UsageError(f"--threshold {args.threshold}: expected otsu or a grey level 0-255")
        depths = None
        if args.depths:
            depths = _numbers(args.depths, 0, "--depths", "comma-separated depths")
            if any(d < 0 for d in depths):
                raise UsageError(f"--depths {args.depths}: depths must not be negative")
        opts = Options(roi=roi, px_per_m=scale, time_offset=args.time_offset, threshold=threshold,
                       depths=depths, kernel=args.kernel)
        summary = compare_videos(args.sim, args.lab, args.out, opts,
                                 log=lambda msg: print(msg, file=sys.stderr))
    except CompareError as e:
        raise UsageError(str(e)) from None
    except OSError as e:
        raise UsageError(f"{e.filename or args.out}: {e.strerror or e}") from None
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    print(f"compared {summary['rows']} frames; wrote "
          f"{', '.join(p.name for p in summary['files'])} in {args.out}")
    for name, v in summary["rms"].items():
        print(f"  rms(sim - lab) {name:24s} {v:.4g}")
    return EXIT_OK


def output_bytes(scene, particles):
    """A generous estimate of what a run writes: snapshots and VTK files (about 40 bytes per particle
    each), video frames (about 50 kB each at the default size), probes and final.npz."""
    outputs = int(round(scene.end_time / scene.output["every"])) + 1
    n = len(particles.position) + emitted_estimate(scene)
    per_output = 0
    if scene.output["snapshots"]:
        per_output += 40 * n
    if scene.output["vtk"]:
        per_output += 40 * n
    if scene.output["video"]:
        w = scene.output["resolution"]
        per_output += w * w // 32           # an H.264 frame of a particle scene: well under 1/20 byte/px
    return outputs * per_output + 40 * n + 100 * outputs * max(1, len(scene.probes))


def _room_for_outputs(scene, particles, out):
    import shutil
    need = output_bytes(scene, particles)
    free = shutil.disk_usage(out).free
    if need > free:
        raise UsageError(f"{out}: the run would write about {need / 2**20:,.0f} MiB and only "
                         f"{free / 2**20:,.0f} MiB are free; free space, choose another --out, or write less "
                         "(a larger output.every, output.snapshots = false, output.vtk = false)")


def _writable(out):
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"{out}: cannot write the run directory ({e.strerror or e}); choose another "
                         "with --out")


def entry():
    sys.exit(main())


if __name__ == "__main__":
    entry()
