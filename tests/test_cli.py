"""The `taichi-mps` command end to end, as CONTRACT.md states it: exit codes, one-line errors, and the
files a run writes (probes.csv, run.json, final.npz, the MP4). Two real runs of a tiny scene (each
compiles the kernels once, a few seconds); everything else stops before stepping."""
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import taichi_mps
from conftest import TINY_TANK, interrupt_run, one_line_error, run_cli

RUN_JSON_KEYS = ["status", "scene", "dim", "spacing", "simulated_time", "steps", "wall_seconds",
                 "particles", "particles_removed", "particle_steps_per_second", "arch", "version"]
NPZ_KEYS = ["position", "velocity", "pressure", "material", "material_names", "wall_position"]
TINY_WALLS = 3 * (20 + 2 * 20) + 2 * 9     # 3 layers: floor, two side walls, two corner blocks


def read_probes(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """The tiny tank run once with its video: (completed process, run directory)."""
    base = tmp_path_factory.mktemp("tiny")
    scene = base / "tiny_tank.toml"
    scene.write_text(TINY_TANK)
    out = base / "run"
    r = run_cli("run", scene, "--out", out, "--quiet", timeout=600)
    return r, out


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The tiny tank without video, shortened to 0.025 s (not a whole number of intervals), with snapshots and its default --out:
    (process, run directory)."""
    base = tmp_path_factory.mktemp("short")
    scene = base / "tiny.toml"
    scene.write_text(TINY_TANK)
    r = run_cli("run", scene.name, "--no-video", "--end-time", "0.025", "--set", 'scene.name="short one"',
                "--set", "output.snapshots=true", cwd=base, timeout=600)
    return r, base / "out" / "tiny"


def test_run_exits_0(tiny_run):
    r, out = tiny_run
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr


def test_probes_csv(tiny_run):
    _, out = tiny_run
    header, rows = read_probes(out / "probes.csv")
    assert header == ["time", "front", "p", "n"]
    times = [row[0] for row in rows]
    assert times == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05], abs=1e-9)
    assert times[-1] == 0.05
    assert all(len(row) == 4 for row in rows)
    assert rows[0][3] == 100, "a 0.1 x 0.1 block at spacing 0.01 holds 100 particles"
    assert all(row[3] == 100 for row in rows), "nothing leaves a tank in 0.05 s"
    assert rows[0][1] == pytest.approx(0.095, abs=1e-6), "front: the largest centre x"
    assert all(math.isfinite(v) for row in rows for v in row)


def test_run_json(tiny_run):
    _, out = tiny_run
    info = json.loads((out / "run.json").read_text())
    missing = [k for k in RUN_JSON_KEYS if k not in info]
    assert not missing
    assert info["status"] == "completed"
    assert info["scene"] == "tiny tank"
    assert info["dim"] == 2 and info["spacing"] == 0.01
    assert info["simulated_time"] == pytest.approx(0.05)
    assert info["steps"] > 0 and info["wall_seconds"] > 0
    assert info["particles"] == {"fluid": 100, "wall": TINY_WALLS}
    assert info["particles_removed"] == 0
    assert info["particle_steps_per_second"] > 0
    assert info["arch"] == "cpu"
    assert info["version"] == taichi_mps.__version__
    # water at 1e-3 Pa s is not stiff: the explicit viscous term; the lists are rebuilt at least with
    # every reordering (at the latest every REORDER_MAX steps); their storage holds the fluid's lists
    # (the 36 lattice sites within re + 0.5 l0 each, less at the free surface) and the walls' shorter ones
    from taichi_mps.simulation import REORDER_MAX
    assert info["viscous_solver"] == {"kind": "explicit"}
    assert info["steps"] / REORDER_MAX <= info["neighbour_lists"]["builds"] <= info["steps"] + 1
    assert 10 <= info["neighbour_lists"]["slots_per_particle"] <= 40
    assert info["neighbour_lists"]["fills"] >= info["neighbour_lists"]["builds"]
    assert info["neighbour_lists"]["reallocations"] >= 0


def test_final_npz(tiny_run):
    _, out = tiny_run
    z = np.load(out / "final.npz", allow_pickle=False)
    assert set(NPZ_KEYS) <= set(z.files)
    assert z["position"].shape == (100, 2) and z["velocity"].shape == (100, 2)
    assert z["pressure"].shape == (100,) and z["material"].shape == (100,)
    assert np.issubdtype(z["material"].dtype, np.integer) and set(z["material"].tolist()) == {0}
    assert z["material_names"].tolist() == ["water"]
    assert z["wall_position"].shape == (TINY_WALLS, 2)
    assert np.isfinite(z["position"]).all() and np.isfinite(z["velocity"]).all()
    assert np.isfinite(z["pressure"]).all()


def test_video_frame_count(tiny_run):
    imageio = pytest.importorskip("imageio")
    _, out = tiny_run
    reader = imageio.get_reader(out / "tiny.mp4")
    shapes = [frame.shape for frame in reader]       # (not list(reader): its len() is inf)
    reader.close()
    assert len(shapes) == 6, "one frame at t = 0 and one every output.every"
    assert len(shapes[0]) == 3 and shapes[0][2] == 3


def test_no_video_default_out_and_end_time(short_run):
    r, out = short_run
    assert r.returncode == 0, r.stderr[-2000:]
    assert out.is_dir(), "--out defaults to out/<scene file stem>"
    assert not list(out.glob("*.mp4")), "--no-video writes no video"
    header, rows = read_probes(out / "probes.csv")
    assert [row[0] for row in rows] == pytest.approx([0.0, 0.01, 0.02, 0.025], abs=1e-9), \
        "a row every output.every, the last at the end time"
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed" and info["scene"] == "short one"
    assert info["simulated_time"] == pytest.approx(0.025)
    assert (out / "final.npz").exists()
    assert "Traceback" not in r.stderr


def test_snapshots(short_run):
    _, out = short_run
    snaps = sorted((out / "snapshots").glob("*.npz"))
    assert [p.name for p in snaps] == [f"{k:06d}.npz" for k in range(4)]
    for p, t in zip(snaps, [0.0, 0.01, 0.02, 0.025]):
        z = np.load(p, allow_pickle=False)
        assert set(NPZ_KEYS + ["time"]) <= set(z.files)
        assert float(z["time"]) == pytest.approx(t, abs=1e-9)
        assert z["position"].shape == (100, 2)


# ---------------------------------------------------------------- errors (no stepping)

def test_set_unknown_path_exits_2(cli, write_scene, tmp_path):
    scene = write_scene(TINY_TANK, "tiny.toml")
    r = cli("run", scene, "--out", tmp_path / "x", "--set", "scene.nope=1")
    one_line_error(r, "scene.nope")
    assert not (tmp_path / "x" / "run.json").exists()


def test_unwritable_out_exits_2(cli, write_scene, tmp_path):
    scene = write_scene(TINY_TANK, "tiny.toml")
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    r = cli("run", scene, "--out", blocker / "run", "--quiet")
    one_line_error(r, str(blocker / "run"))


@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf", "1e9"])
def test_bad_end_time_exits_2(cli, write_scene, tmp_path, value):
    """--end-time is validated like scene.end_time (before anything is compiled or written)."""
    r = cli("run", write_scene(TINY_TANK, "tiny.toml"), "--out", tmp_path / "x", "--end-time", value)
    one_line_error(r, "--end-time")
    assert not (tmp_path / "x" / "run.json").exists()


def test_bad_usage_exits_2(cli, tmp_path):
    r = cli("run")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = cli("run", tmp_path / "x.toml", "--arch", "tpu")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_run_missing_scene_exits_2(cli, tmp_path):
    one_line_error(cli("run", tmp_path / "missing.toml", "--out", tmp_path / "o"), "missing.toml")


def test_check_prints_summary(cli, write_scene):
    text = TINY_TANK + ('\n[materials.sand]\ndensity = 1990.0\nviscosity = 0.1\nrheology = "bingham"\n'
                        '\n[[fluids]]\nmaterial = "sand"\nmin = [0.1, 0.0]\nmax = [0.15, 0.04]\n')
    r = cli("check", write_scene(text, "two.toml"))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stdout.splitlines()
    water = [ln for ln in lines if ln.startswith("material") and "water" in ln]
    sand = [ln for ln in lines if ln.startswith("material") and "sand" in ln]
    assert water and water[0].split()[2] == "100"
    assert sand and sand[0].split()[2] == "20"
    assert any(ln.startswith("walls") and f"{TINY_WALLS:,}" in ln for ln in lines)
    assert "tiny tank" in r.stdout


def test_check_with_set(cli, write_scene):
    r = cli("check", write_scene(TINY_TANK, "tiny.toml"), "--set", "fluids.0.max=[0.1, 0.05]")
    assert r.returncode == 0, r.stderr
    assert [ln for ln in r.stdout.splitlines() if "water" in ln][0].split()[2] == "50"


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["check", "--help"]])
def test_help_exits_0(cli, args):
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    assert "usage" in r.stdout.lower()
    if args[0] == "run":
        for flag in ("--out", "--arch", "--end-time", "--set", "--no-video", "--quiet"):
            assert flag in r.stdout


def test_console_script_help():
    import subprocess
    exe = Path(sys.executable).parent / "taichi-mps"
    if not exe.exists():
        pytest.skip("no taichi-mps console script beside this python")
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "run" in r.stdout and "check" in r.stdout


def test_no_command_exits_2(cli):
    r = cli()
    assert r.returncode == 2 and "Traceback" not in r.stderr


# ---------------------------------------------------------------- in process

def test_main_check_in_process(write_scene, capsys):
    from taichi_mps.cli import main
    assert main(["check", str(write_scene(TINY_TANK, "tiny.toml"))]) == 0
    assert "100 particles" in capsys.readouterr().out


def test_main_scene_error_in_process(write_scene, capsys):
    from taichi_mps.cli import main
    path = write_scene(TINY_TANK.replace("spacing = 0.01", "spacing = -0.01"), "bad.toml")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {path}: scene.spacing: -0.01 is out of range (expected >= 1e-06, <= 1 m)"


def test_init_taichi_once(ti_session):
    from taichi_mps.cli import init_taichi
    prog = ti_session.lang.impl.get_runtime().prog
    assert prog is not None
    init_taichi("cpu", "f32")                    # a second call keeps the runtime
    assert ti_session.lang.impl.get_runtime().prog is prog


BUNDLED = sorted((Path(__file__).resolve().parents[1] / "scenes").glob("*.toml"))


def test_scenes_lists_bundled_scenes(cli):
    r = cli("scenes")
    assert r.returncode == 0, r.stderr
    assert [ln.split()[0] for ln in r.stdout.splitlines()] == [p.stem for p in BUNDLED]


@pytest.mark.skipif(not BUNDLED, reason="no bundled scenes")
def test_check_a_bundled_scene_by_name(cli, tmp_path):
    r = cli("check", BUNDLED[0].stem, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("scene ")


def test_ctrl_c_exits_130_with_valid_files(tmp_path):
    """SIGINT mid-run: exit 130, run.json says interrupted, probes.csv, final.npz and video valid."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TANK)
    out = tmp_path / "run"
    code, err = interrupt_run(scene, out, rows=4, poll=0.05)     # 3 rows: 2 frames done
    assert code == 130, err[-1000:]
    assert "Traceback" not in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted"
    assert set(RUN_JSON_KEYS) <= set(info)
    header, rows = read_probes(out / "probes.csv")
    assert header == ["time", "front", "p", "n"] and len(rows) >= 2
    assert info["simulated_time"] >= rows[-1][0]
    z = np.load(out / "final.npz", allow_pickle=False)
    assert z["position"].shape == (100, 2)
    imageio = pytest.importorskip("imageio")
    reader = imageio.get_reader(out / "tiny.mp4")
    assert sum(1 for _ in reader) >= 2
    reader.close()


def test_ctrl_c_during_a_frame_waits_for_the_frame(ti_session, tmp_path, write_scene):
    """A Ctrl-C that arrives while a frame goes to the encoder is held until the frame is written
    (raised inside imageio-ffmpeg's write, it kills ffmpeg and the MP4 loses its index)."""
    import os
    import signal
    from taichi_mps.output import RunOutput
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    scene = load_scene(write_scene(TINY_TANK))
    parts = build_particles(scene)
    arrays = {"position": parts.position, "velocity": parts.velocity,
              "pressure": np.zeros(len(parts.position)), "material": parts.material}
    out = RunOutput(tmp_path / "run", scene, ["n"], parts.material_names, parts.wall_position, video=True,
                    window=(*parts.domain_min, *parts.domain_max))
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        out.frame(0.0, arrays)
        real = out.video.append

        def interrupted(time, arrays):
            os.kill(os.getpid(), signal.SIGINT)       # Ctrl-C now, before the frame is written
            real(time, arrays)
        out.video.append = interrupted
        with pytest.raises(KeyboardInterrupt):
            out.frame(0.01, arrays)
        assert out.video.writer.n_frames == 2, "the frame was written before the interrupt was raised"
    finally:
        signal.signal(signal.SIGINT, previous)
        out.close()
    imageio = pytest.importorskip("imageio")
    reader = imageio.get_reader(tmp_path / "run" / "tiny.mp4")
    assert sum(1 for _ in reader) == 2
    reader.close()
