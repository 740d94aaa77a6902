"""The files a run writes (CONTRACT.md): probes.csv, run.json, final.npz, snapshots, the video.

Every file is valid at every moment: probe rows are flushed as they are written, run.json is
replaced atomically (status "running" until the end), and the video is finalised whatever ends the
run.

A resumed run (``resume=`` the ``output`` part of a checkpoint, see checkpoint.py) continues the files
of its run folder: probes.csv is cut back to its length at the checkpoint and appended to, snapshots and
VTK files after it are dropped, and the video is rewritten with its frames up to the checkpoint (decoded
and encoded once more: an MP4 cannot be appended to) before the new frames follow.
"""
import contextlib
import csv
import json
import os
import signal
import threading
from pathlib import Path

import numpy as np

from . import __version__
from .probes import format_value


class RunOutput:
    def __init__(self, out_dir, scene, probe_names, material_names, wall_position, video=True,
                 window=None, arch="cpu", resume=None):
        self.dir = Path(out_dir)
        self.scene = scene
        self.material_names = list(material_names)
        self.wall_position = np.asarray(wall_position)
        self.arch = arch
        self.dir.mkdir(parents=True, exist_ok=True)
        csv_path = self.dir / "probes.csv"
        if resume is None:
            self._csv_file = open(csv_path, "w", newline="")
            self._csv = csv.writer(self._csv_file)
            self._csv.writerow(["time"] + list(probe_names))
            self._csv_file.flush()
        else:
            _cut(csv_path, resume["probes_bytes"])
            self._csv_file = open(csv_path, "a", newline="")
            self._csv = csv.writer(self._csv_file)
        self.snapshot_index = resume["snapshot_index"] if resume else 0
        if scene.output["snapshots"]:
            (self.dir / "snapshots").mkdir(exist_ok=True)
            if resume:
                for f in (self.dir / "snapshots").glob("*.npz"):
                    if f.stem.isdigit() and int(f.stem) >= self.snapshot_index:
                        f.unlink()
        self.vtk = None
        if scene.output["vtk"]:
            from .vtk import VtkSeries
            self.vtk = VtkSeries(self.dir, self.material_names)
            if resume:
                self.vtk.restore(resume["vtk_entries"])
        self.frame_index = resume["frame_index"] if resume else 0
        self.video = None
        if video and scene.output["video"]:
            from .video import RunVideo
            path = self.dir / scene.output["video"]
            previous = None
            if resume:
                previous = _set_aside(path)
            self.video = RunVideo(path, scene, self.material_names, self.wall_position, window, arch)
            if previous is not None:
                self.video.copy_frames(previous, resume["video_frames"])
                previous.unlink()

    def position(self):
        """Where each file stands, for a checkpoint (the ``resume`` argument of a later run)."""
        self._csv_file.flush()
        return {"probes_bytes": os.path.getsize(self.dir / "probes.csv"),
                "snapshot_index": self.snapshot_index, "frame_index": self.frame_index,
                "video_frames": self.video.writer.n_frames if self.video is not None else 0,
                "vtk_entries": list(self.vtk.entries) if self.vtk is not None else []}

    def probe_row(self, time, values):
        self._csv.writerow([format_value(time)] + [format_value(v) for v in values])
        self._csv_file.flush()

    def frame(self, time, arrays):
        if self.scene.output["snapshots"]:
            self._npz(self.dir / "snapshots" / f"{self.snapshot_index:06d}.npz", arrays, time=time)
            self.snapshot_index += 1
        if self.vtk is not None:
            self.vtk.append(time, arrays, self.frame_index)
        self.frame_index += 1
        if self.video is not None:
            with _ctrl_c_deferred():
                self.video.append(time, arrays)

    def final(self, arrays):
        self._npz(self.dir / "final.npz", arrays)

    def _npz(self, path, arrays, time=None):
        data = {"position": arrays["position"], "velocity": arrays["velocity"],
                "pressure": arrays["pressure"], "material": arrays["material"].astype(np.int32),
                "material_names": np.array(self.material_names, dtype=str),
                "wall_position": self.wall_position}
        if "viscosity" in arrays:
            data["viscosity"] = arrays["viscosity"]
        if time is not None:
            data["time"] = np.float64(time)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **data)
        os.replace(tmp, path)

    def run_json(self, info):
        doc = {"version": __version__, "arch": self.arch, "scene": self.scene.name,
               "scene_file": str(self.scene.path), "dim": self.scene.scene["dim"],
               "spacing": self.scene.spacing}
        doc.update(info)
        tmp = self.dir / "run.json.tmp"
        tmp.write_text(json.dumps(doc, indent=2, default=_plain) + "\n")
        os.replace(tmp, self.dir / "run.json")

    def close(self):
        if not self._csv_file.closed:
            self._csv_file.close()
        if self.video is not None:
            self.video.close()


def _cut(path, size):
    """Truncate a file to its length at a checkpoint (rows written after it are dropped)."""
    from .errors import UsageError
    if not path.is_file() or path.stat().st_size < size:
        raise UsageError(f"{path}: --resume: shorter than at the checkpoint (expected the run's own "
                         "files, unmodified)")
    os.truncate(path, size)


def _set_aside(path):
    """Rename the video of the interrupted run to <name>.resume.mp4, the source of its first frames.
    One left by a resume that itself stopped during the copy is the source again."""
    aside = path.with_name(path.stem + ".resume" + path.suffix)
    if aside.exists():
        return aside
    if path.exists():
        os.replace(path, aside)
        return aside
    return None


@contextlib.contextmanager
def _ctrl_c_deferred():
    """Hold a Ctrl-C until the block is done, then raise it. A KeyboardInterrupt raised inside
    imageio-ffmpeg's frame write makes it kill ffmpeg, which leaves an MP4 without its index
    (unplayable); raised after the write, the video is closed normally."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    if previous is None:                 # a handler not set from Python: restore the default
        previous = signal.SIG_DFL
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught and previous is not signal.SIG_IGN:
            if callable(previous):
                previous(signal.SIGINT, None)
            else:
                raise KeyboardInterrupt


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v))
