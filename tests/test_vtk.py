"""output.vtk: every interval as a .vtu point cloud with its fields, listed in series.pvd."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import TINY_TANK, run_cli


def test_vtk_series(tmp_path):
    meshio = pytest.importorskip("meshio")
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TANK)
    out = tmp_path / "run"
    r = run_cli("run", scene, "--out", out, "--quiet", "--no-video", "--set", "output.vtk=true")
    assert r.returncode == 0, r.stderr
    sets = ET.parse(out / "series.pvd").getroot().findall(".//DataSet")
    assert [float(d.get("timestep")) for d in sets] == pytest.approx([0, 0.01, 0.02, 0.03, 0.04, 0.05])
    last = meshio.read(out / sets[-1].get("file"))
    z = np.load(out / "final.npz")
    assert last.points.shape == (100, 3)
    assert np.allclose(last.points[:, :2], z["position"], atol=1e-6)
    assert set(last.point_data) >= {"velocity", "pressure", "material"}
