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

    def close(self):
        self.writer.close()
