"""VTK output for ParaView: each output interval as an unstructured grid of points (.vtu, via meshio,
the optional `vtk` extra) with its fields, and a .pvd time series that lists them."""
from pathlib import Path

import numpy as np


def available():
    try:
        import meshio  # noqa: F401
        return True
    except ImportError:
        return False


class VtkSeries:
    def __init__(self, out_dir, material_names):
        import meshio
        self.meshio = meshio
        self.dir = Path(out_dir) / "vtk"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.material_names = list(material_names)
        self.entries = []

    def append(self, time, arrays, index):
        pos = np.asarray(arrays["position"], float)
        pts = np.column_stack([pos, np.zeros(len(pos))])
        vel = np.column_stack([np.asarray(arrays["velocity"], float), np.zeros(len(pos))])
        name = f"{index:06d}.vtu"
        mesh = self.meshio.Mesh(pts, [("vertex", np.arange(len(pts)).reshape(-1, 1))],
                                point_data={"velocity": vel, "pressure": np.asarray(arrays["pressure"], float),
                                            "material": np.asarray(arrays["material"], np.int32),
                                            "speed": np.linalg.norm(vel, axis=1)})
        mesh.write(self.dir / name)
        self.entries.append((time, name))
        self._write_pvd()

    def restore(self, entries):
        """Continue a series (a resumed run): keep ``entries`` [(time, file name)], drop later files."""
        self.entries = [(float(t), str(n)) for t, n in entries]
        keep = {n for _, n in self.entries}
        for f in self.dir.glob("*.vtu"):
            if f.name not in keep:
                f.unlink()
        self._write_pvd()

    def _write_pvd(self):
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file="vtk/{n}"/>' for t, n in self.entries)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                f"{rows}\n  </Collection>\n</VTKFile>\n")
        tmp = self.dir.parent / "series.pvd.tmp"
        tmp.write_text(text)
        tmp.replace(self.dir.parent / "series.pvd")
