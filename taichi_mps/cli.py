"""The `taichi-mps` command: parses flags, calls the layers below, maps errors to exit codes.

Exit codes (CONTRACT.md): 0 completed, 2 bad usage or invalid scene, 3 diverged, 130 interrupted.
"""
import argparse
import os
import sys
from pathlib import Path

from .errors import Diverged, SceneError, UsageError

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
    run.add_argument("scene", help="scene file (.toml), or the name of a bundled scene")
    run.add_argument("--out", metavar="DIR", help="run directory (created); default out/<scene stem>")
    run.add_argument("--arch", choices=ARCHS, default="cpu", help="Taichi backend (default cpu)")
    run.add_argument("--end-time", type=float, metavar="T", help="override scene.end_time [s]")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scene key by dotted path, the value read as TOML "
                          "(repeatable), e.g. --set scene.spacing=0.005")
    run.add_argument("--no-video", action="store_true", help="do not write the video")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    chk = sub.add_parser("check", help="validate a scene and build its particles, without stepping",
                         description="Parse, validate and build a scene; print a summary.")
    chk.add_argument("scene", help="scene file (.toml), or the name of a bundled scene")
    chk.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                     help="override a scene key by dotted path (repeatable)")
    sub.add_parser("scenes", help="list the bundled scenes")
    return p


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
        path = resolve_scene(args.scene)
        from .scene.load import load_scene
        scene = load_scene(path, args.overrides)
        if args.command == "check":
            return check(scene)
        return run(scene, args)
    except SceneError as e:
        print(e.line(), file=sys.stderr)
        return EXIT_USAGE
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE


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
    from .scene.build import build_particles, estimate_region_particles
    estimate = estimate_region_particles(scene)
    limit = scene.solver["max_particles"]
    if estimate > limit:
        raise scene.error("scene.spacing", f"the regions would hold about {estimate:,.0f} particles, more "
                          f"than solver.max_particles = {limit:,}, needing about "
                          f"{estimate * 250 / 2**30:.1f} GiB", "a coarser spacing or a larger limit")
    particles = build_particles(scene)
    emitted = emitted_estimate(scene)
    if len(particles.position) + emitted > limit:
        raise scene.error("emitters", f"{len(particles.position):,} particles plus about {emitted:,} "
                          f"emitted exceed solver.max_particles = {limit:,}",
                          "a shorter inflow, a coarser spacing or a larger limit")
    return particles


def emitted_estimate(scene):
    total = 0
    for e in scene.emitters:
        stop = scene.end_time if e["stop"] is None else min(e["stop"], scene.end_time)
        duration = max(0.0, stop - e["start"])
        rows = duration * e["speed"] / scene.spacing + 2
        total += int(rows * (round(e["width"] / scene.spacing) + 1))
    return total


def init_taichi(arch="cpu", precision="f32"):
    """One Taichi runtime per process, without Taichi's banner lines on stdout."""
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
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


def run(scene, args):
    from .runner import run_scene
    if args.end_time is not None:
        from .scene.load import _value
        from .scene.schema import SCENE
        # validated like scene.end_time in the file (finite, within the schema's range)
        args.end_time = _value(SCENE.keys["end_time"], args.end_time, "--end-time", scene.path)
        scene.scene["end_time"] = args.end_time
        scene.output["every"] = args.end_time / 100.0 if scene.every_derived else \
            min(scene.output["every"], args.end_time)
    out = Path(args.out) if args.out else Path("out") / scene.path.stem
    _writable(out)
    particles = _prepare(scene)
    init_taichi(args.arch, scene.solver["precision"])
    return run_scene(scene, particles, out, args.arch, video=not args.no_video, quiet=args.quiet)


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
