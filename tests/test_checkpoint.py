"""Checkpoint and restart (run --checkpoint-every, --resume) and the deterministic mode
(solver.deterministic): a resumed run ends bit for bit where an uninterrupted one does."""
import json
import shutil

import numpy as np
import pytest

from conftest import SAND, TINY_TANK, emitter, interrupt_run, one_line_error, run_cli

DET = ("--set", "solver.deterministic=true")
END = "0.06"          # == repr(6 * 0.01): the same last output time as a run to 10 s stopped after it


def _run(*args):
    r = run_cli("run", *args, "--quiet")
    assert r.returncode == 0, r.stderr
    return r


def _frames(path):
    imageio = pytest.importorskip("imageio")
    with imageio.get_reader(path) as reader:
        return sum(1 for _ in reader)


def _same_run(a, b):
    """final.npz byte for byte, probes.csv text, and the step count in run.json."""
    assert (a / "final.npz").read_bytes() == (b / "final.npz").read_bytes()
    assert (a / "probes.csv").read_text() == (b / "probes.csv").read_text()
    ja, jb = (json.loads((d / "run.json").read_text()) for d in (a, b))
    assert jb["status"] == "completed"
    for key in ("steps", "simulated_time", "particles", "particles_removed", "time_step"):
        assert ja[key] == jb[key], key


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tiny.toml"
    path.write_text(TINY_TANK)
    return path


@pytest.fixture(scope="module")
def straight(scene, tmp_path_factory):
    """A deterministic run of the tiny tank to END, with its video, never checkpointed."""
    out = tmp_path_factory.mktemp("straight") / "run"
    _run(scene, "--out", out, "--end-time", END, *DET)
    return out


@pytest.fixture(scope="module")
def checkpointed(scene, tmp_path_factory):
    """The same run stopped at t = 0.03 with checkpoints every 0.01 s (the last at its end)."""
    out = tmp_path_factory.mktemp("checkpointed") / "run"
    _run(scene, "--out", out, "--end-time", "0.03", "--checkpoint-every", "0.01", *DET)
    return out


def test_two_deterministic_runs_give_identical_files(scene, straight, tmp_path):
    again = tmp_path / "again"
    _run(scene, "--out", again, "--end-time", END, *DET)
    _same_run(straight, again)
    assert not (straight / "checkpoint.npz").exists()


def test_resume_continues_bit_for_bit(straight, checkpointed, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(checkpointed, run)
    z = np.load(run / "checkpoint.npz")
    meta = json.loads(str(z["meta"]))
    assert meta["sim"]["time"] == pytest.approx(0.03) and meta["output"]["video_frames"] == 4
    _run("--resume", run, "--end-time", END)
    _same_run(straight, run)
    assert _frames(run / "tiny.mp4") == _frames(straight / "tiny.mp4") == 7
    info = json.loads((run / "run.json").read_text())
    assert info["resumed_from"] == [pytest.approx(0.03)]
    # the end of the resumed run is its checkpoint now: resuming again has nothing left to do
    again = run_cli("run", "--resume", run, "--quiet")
    assert again.returncode == 0 and (run / "final.npz").read_bytes() == (straight / "final.npz").read_bytes()
    assert len((run / "probes.csv").read_text().splitlines()) == 8


def test_ctrl_c_leaves_a_checkpoint_that_resumes_exactly(scene, straight, tmp_path):
    """SIGINT stops at the end of a step with exit 130 and a checkpoint there (mid-interval); the
    resumed run drops what was written after it and ends as the uninterrupted run."""
    out = tmp_path / "run"
    code, err = interrupt_run(scene, out, *DET, rows=4)          # rows to t = 0.02
    assert code == 130, err[-1000:]
    assert "Traceback" not in err and f"taichi-mps run --resume {out}" in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    t = json.loads(str(np.load(out / "checkpoint.npz")["meta"]))["sim"]["time"]
    assert 0.02 <= t < float(END), "interrupted too late to compare with the run to END"
    _run("--resume", out, "--end-time", END)
    _same_run(straight, out)
    assert _frames(out / "tiny.mp4") == 7


def test_resume_refuses_a_changed_scene(scene, checkpointed, tmp_path):
    changed = tmp_path / "tiny.toml"
    changed.write_text(TINY_TANK.replace("viscosity = 1.0e-3", "viscosity = 2.0e-3"))
    for args in ([changed, "--resume", checkpointed], ["--resume", checkpointed, "--set", "solver.courant=0.1"]):
        line = one_line_error(run_cli("run", *args, "--quiet"), "--resume")
    assert "overrides" in line
    # nothing was touched: the checkpointed run is still whole
    assert len((checkpointed / "probes.csv").read_text().splitlines()) == 5


def test_resume_without_a_checkpoint_is_refused(straight, tmp_path):
    for folder in (straight, tmp_path / "missing"):
        r = run_cli("run", "--resume", folder)
        assert one_line_error(r).startswith(f"error: {folder}: --resume: "), r.stderr
    r = run_cli("run", "--quiet")
    assert r.returncode == 2 and "SCENE is required" in r.stderr


# a Bingham sand jet into the tank: the rheology's state goes through the checkpoint too
EMITTING = (TINY_TANK.replace("\n[[walls]]", SAND + "\n[[walls]]", 1)
            .replace("\n[output]", emitter("sand", (0.15, 0.15), 0.03, speed=2.0) + "\n[output]"))
# (and the settling clocks: at 5 m/s a pass every 2 ms, many in the 100 steps)
EMITTING_SET = ["solver.deterministic=true", 'solver.viscous_solver="implicit"', "materials.sand.settling_velocity=5.0"]


def test_restore_in_process_with_emitters_and_implicit_viscosity(ti_session, simulation):
    """A Bingham jet with the implicit viscous solve: capture after 60 steps, restore into a fresh simulation, step both 40 more: identical arrays;
    and two deterministic simulations agree (the CG sums are fixed-order)."""
    from taichi_mps import checkpoint
    a = simulation(EMITTING, EMITTING_SET)
    for _ in range(60):
        a.step()
    arrays, meta = checkpoint.capture(a)
    b = simulation(EMITTING, EMITTING_SET)
    checkpoint.restore(b, arrays, json.loads(json.dumps(meta)))
    c = simulation(EMITTING, EMITTING_SET)
    for _ in range(60):
        c.step()
    for _ in range(40):
        a.step()
        b.step()
        c.step()
    assert a.emitters.emitted > 0 and a.implicit.solves == 100
    from taichi_mps.runner import _viscous_solver        # what run.json reports of the solve
    report = _viscous_solver(a)
    assert report["kind"] == "implicit" and report["solves"] == 100 and report["cg_iterations"] > 0
    assert report["cg_iterations_per_step"] == pytest.approx(a.implicit.iterations / 100)
    ra, rb, rc = (s.state.moving_arrays() for s in (a, b, c))
    for key in ra:
        assert np.array_equal(ra[key], rb[key]) and np.array_equal(ra[key], rc[key]), key
    assert (a.time, a.steps, a.limit_steps) == (b.time, b.steps, b.limit_steps)
    assert a.settling.clock == b.settling.clock and a.settling.exchanges == b.settling.exchanges
