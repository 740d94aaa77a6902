"""Viscous solvers and the Bingham plastic: implicit and explicit viscosity agree on Poiseuille flow,
and a Bingham channel flows as a plug of the analytical half-width and speed."""
import numpy as np

from taichi_mps import validation as V


def test_implicit_viscosity_matches_poiseuille(ti_session, tmp_path):
    r = V.poiseuille(tmp_path, ["scene.spacing=0.002", 'solver.viscous_solver="implicit"'])
    assert r["L2_error"] < 0.02, f"L2 error {r['L2_error']:.2%} of the peak"


def test_bingham_channel_plug(ti_session, tmp_path):
    """Bingham plane Poiseuille (phi = 0, c = tau_y): plug half-width y_p = tau_y/(rho g), plug speed
    rho g (h - y_p)^2 / (2 mu_B); max_viscosity = 10 mu_B regularises the plug."""
    scene, out = V.run("bingham_channel", tmp_path)
    z = np.load(out / "final.npz")
    m = scene.materials["paste"]
    rho, g, mu_b, tau = m["density"], scene.gravity[0], m["viscosity"], m["cohesion"]
    h = 0.01
    y_p = tau / (rho * g)
    plug = rho * g * (h - y_p) ** 2 / (2 * mu_b)
    y, u = z["position"][:, 1], z["velocity"][:, 0]
    inside = np.abs(y - h) < 0.7 * y_p
    assert abs(u[inside].mean() / plug - 1) < 0.06
    assert u[inside].std() < 0.02 * plug, "the plug is not rigid"
    # outside the plug the profile is the parabola of a Newtonian fluid of viscosity mu_B
    s = np.abs(y - h)
    shear = s > y_p + 2 * scene.spacing
    exact = rho * g / (2 * mu_b) * ((h - y_p) ** 2 - (s[shear] - y_p) ** 2)
    assert np.sqrt(np.mean((u[shear] - exact) ** 2)) < 0.08 * plug
