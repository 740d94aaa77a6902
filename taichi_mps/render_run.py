"""`taichi-mps render RUN_DIR`: re-render a run's snapshots into a new MP4, without rerunning.

Reads RUN_DIR/snapshots/*.npz (written with ``output.snapshots = true``) and RUN_DIR/run.json. The
scene named by run.json's ``scene_file`` supplies the material colours, the title and the defaults of
the window, resolution, frame rate and colouring (``[output]``); each flag overrides its key. Without
the scene file, the default palette is used and the window is the walls' bounding box (padded as the
default domain is). Scalar colourings use one colour range for the whole video (the range of the
field over every snapshot, or ``--range``), so that colours mean the same in every frame.
"""
import json
import math
import sys
from pathlib import Path

import numpy as np

from .errors import SceneError, UsageError

KEYS = ("position", "velocity", "pressure", "material", "material_names", "wall_position")
COLOR_BY = ("material", "speed", "pressure", "viscosity")
DOMAIN_PAD = 4          # spacings around the walls, as scene/build.py pads the default domain


def snapshot_files(run_dir):
    d = Path(run_dir) / "snapshots"
    return sorted(p for p in d.glob("*.npz") if not p.name.endswith(".tmp.npz")) if d.is_dir() else []


def _load(path):
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in KEYS if k not in z.files]
            if missing:
                raise UsageError(f"{path}: not a taichi-mps snapshot (no {', '.join(missing)})")
            data = {k: z[k] for k in z.files}
    except UsageError:
        raise
    except Exception as e:          # truncated or not an npz at all
        raise UsageError(f"{path}: cannot read the snapshot ({e})") from None
    return data


def _run_info(run_dir):
    path = Path(run_dir) / "run.json"
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _scene(info, run_dir, log):
    name = info.get("scene_file")
    if not name:
        return None
    from .cli import resolve_scene
    from .scene.load import load_scene
    candidates = [Path(name), Path(run_dir) / Path(name).name, resolve_scene(Path(name).stem)]
    for path in candidates:
        if path.is_file():
            try:
                return load_scene(path)
            except SceneError as e:
                log(f"note: {path}: the scene no longer loads ({e.reason}); default colours and window")
                return None
    log(f"note: scene file {name} not found; default colours and window")
    return None


def _scene_window(scene):
    w = scene.output["window"]
    if w:
        return (w[0][0], w[0][1], w[1][0], w[1][1])
    try:
        from .scene.build import build_particles
        p = build_particles(scene)
    except SceneError:
        return None
    return (*map(float, p.domain_min), *map(float, p.domain_max))


def _fallback_window(first, spacing):
    pts = first["wall_position"] if len(first["wall_position"]) else first["position"]
    if not len(pts):
        raise UsageError("the snapshots hold no particles and no walls; give --window")
    lo = pts.min(axis=0) - DOMAIN_PAD * spacing
    hi = pts.max(axis=0) + DOMAIN_PAD * spacing
    hi[1] += 0.25 * (hi[1] - lo[1])
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def scalar_of(color_by, data):
    from .video import SCALARS
    if color_by == "viscosity" and "viscosity" not in data:
        raise UsageError("these snapshots carry no viscosity (written by an older version); "
                         "choose --color-by speed or pressure")
    label, fn = SCALARS[color_by]
    return label, np.asarray(fn(data), dtype=np.float64)


def render_run(run_dir, out=None, color_by=None, window=None, resolution=None, fps=None, arch="cpu",
               value_range=None, overlays=True, log=None):
    """Render RUN_DIR's snapshots to ``out`` (default RUN_DIR/render_<color_by>.mp4); returns
    (path, frame count)."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UsageError(f"{run_dir}: no such run directory")
    files = snapshot_files(run_dir)
    if not files:
        raise UsageError(f"{run_dir}: no snapshots to render (snapshots/*.npz); run the scene with "
                         "--set output.snapshots=true")
    info = _run_info(run_dir)
    scene = _scene(info, run_dir, log)
    first = _load(files[0])
    names = [str(n) for n in first["material_names"]]
    spacing = info.get("spacing") or (scene.spacing if scene else None)
    if not spacing or not math.isfinite(float(spacing)) or float(spacing) <= 0:
        raise UsageError(f"{run_dir}: run.json gives no particle spacing, and no scene file does")
    spacing = float(spacing)
    o = scene.output if scene else {}
    color_by = color_by or o.get("color_by") or "material"
    resolution = int(resolution or o.get("resolution") or 1280)
    fps = float(fps or o.get("fps") or 25.0)
    if window is None and scene is not None:
        window = _scene_window(scene)
    if window is None:
        window = _fallback_window(first, spacing)
    colors = None
    if scene is not None:
        colors = {m: scene.materials[m]["color"] for m in names
                  if m in scene.materials and scene.materials[m]["color"] is not None} or None
    title = (scene.name if scene else info.get("scene")) if overlays else None

    vmin = vmax = None
    label = None
    if color_by != "material":
        if value_range is not None:
            vmin, vmax = value_range
        else:
            lo, hi = math.inf, -math.inf
            for f in files:
                label, s = scalar_of(color_by, _load(f))
                s = s[np.isfinite(s)]
                if s.size:
                    lo, hi = min(lo, float(s.min())), max(hi, float(s.max()))
            vmin, vmax = (lo, hi) if lo <= hi else (0.0, 1.0)

    out = Path(out) if out else run_dir / f"render_{color_by}.mp4"
    if out.suffix.lower() != ".mp4":
        raise UsageError(f"--out {out}: the video must be an .mp4 file")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{out.parent}: cannot create the folder ({e.strerror or e})") from None

    from render import FrameRenderer, VideoWriter
    from .cli import init_taichi
    init_taichi(arch, "f32")
    renderer = FrameRenderer(window, spacing, names, colors=colors, width=resolution, title=title,
                             show_time=overlays, show_scale_bar=overlays,
                             arch="gpu" if arch != "cpu" else "cpu")
    n = 0
    tmp = out.with_name(out.stem + ".part.mp4")
    try:
        with VideoWriter(tmp, fps=fps) as writer:
            for i, f in enumerate(files):
                data = first if i == 0 else _load(f)
                if [str(m) for m in data["material_names"]] != names:
                    raise UsageError(f"{f}: its materials differ from those of {files[0].name}")
                scalar = None
                if color_by != "material":
                    label, scalar = scalar_of(color_by, data)
                t = float(data["time"]) if "time" in data else None
                img = renderer.frame(data["position"], data["material"], data["wall_position"], time=t,
                                     scalar=scalar, scalar_name=label, vmin=vmin, vmax=vmax)
                writer.append(img)
                n += 1
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"{out}: cannot write the video ({e.strerror or e})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    return out, n


def parse_window(text):
    """'XMIN,YMIN,XMAX,YMAX' -> tuple of floats, or UsageError."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 4 or not all(map(math.isfinite, v)):
        raise UsageError(f"--window {text}: expected four numbers XMIN,YMIN,XMAX,YMAX in metres")
    if not (v[2] > v[0] and v[3] > v[1]):
        raise UsageError(f"--window {text}: XMAX must exceed XMIN and YMAX exceed YMIN")
    return v


def parse_range(text):
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 2 or not all(map(math.isfinite, v)) or not v[1] > v[0]:
        raise UsageError(f"--range {text}: expected two numbers LO,HI with HI > LO")
    return v
