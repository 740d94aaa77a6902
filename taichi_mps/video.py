"""Hands a run's frames to the renderer (render/), which knows nothing of the solver."""
import numpy as np

from render import FrameRenderer, VideoWriter

SCALARS = {"speed": ("speed [m/s]", lambda a: np.linalg.norm(a["velocity"], axis=1)),
           "pressure": ("pressure [Pa]", lambda a: a["pressure"]),
           "viscosity": ("log10 viscosity [Pa s]",
                         lambda a: np.log10(np.maximum(np.asarray(a["viscosity"], float), 1e-12)))}


class RunVideo:
    def __init__(self, path, scene, material_names, wall_position, window, arch="cpu"):
        o = scene.output
        colors = {m: scene.materials[m]["color"] for m in material_names
                  if scene.materials[m]["color"] is not None}
        self.color_by = o["color_by"]
        self.wall_position = wall_position
        self.renderer = FrameRenderer(window, scene.spacing, material_names, colors=colors or None,
                                      width=o["resolution"], title=scene.name,
                                      background=tuple(o["background"]),
                                      arch="gpu" if arch != "cpu" else "cpu")
        frames = path.parent / "frames" if o["png_frames"] else None
        self.writer = VideoWriter(path, fps=o["fps"], png_dir=frames)

    def append(self, time, arrays):
        scalar = name = None
        if self.color_by in SCALARS:
            name, fn = SCALARS[self.color_by]
            scalar = fn(arrays)
        img = self.renderer.frame(arrays["position"], arrays["material"], self.wall_position, time=time,
                                  scalar=scalar, scalar_name=name)
        self.writer.append(img)

    def copy_frames(self, source, count):
        """Re-encode the first ``count`` frames of the video ``source`` (a resumed run's frames up to
        its checkpoint) as this video's first frames, without writing them as PNGs again. A source
        that cannot be decoded (a run killed outright) is reported and skipped."""
        import sys
        import imageio.v2 as imageio
        png_dir, self.writer.png_dir = self.writer.png_dir, None
        copied = 0
        try:
            with imageio.get_reader(str(source), format="FFMPEG") as reader:
                for frame in reader:
                    if copied >= count:
                        break
                    self.writer.append(np.ascontiguousarray(frame[:, :, :3]))
                    copied += 1
        except Exception as e:      # noqa: BLE001 - any decoder failure means the same thing here
            print(f"warning: {source}: cannot read the video before the checkpoint ({e.__class__.__name__});"
                  " the continued video starts at the checkpoint", file=sys.stderr)
        finally:
            self.writer.png_dir = png_dir
        if 0 < copied < count:
            print(f"warning: {source}: {copied} of the {count} frames before the checkpoint could be read",
                  file=sys.stderr)
        self.writer.n_frames = max(self.writer.n_frames, count)   # PNG numbering continues
        return copied

    def close(self):
        self.writer.close()
