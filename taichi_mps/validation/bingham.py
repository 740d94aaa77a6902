"""The Bingham plastic in plane Poiseuille flow: the plug's half-width and speed against the
analytical solution."""
import math

import numpy as np

from .common import run


def bingham_profile(s, y_p, u_p, rho_g, mu_b):
    """Bingham plane Poiseuille at distance s from the centre line: a plug of half-width y_p moving at
    u_p, parabolic shear layers outside it."""
    return u_p - rho_g / (2 * mu_b) * np.maximum(s - y_p, 0.0) ** 2


def fit_plug(s, u):
    """Plug half-width and speed fitted to a measured (s, u) profile: for each trial y_p, u_p and the
    curvature k of u = u_p - k max(s - y_p, 0)^2 by least squares; the y_p of least residual wins."""
    best = None
    for y_p in np.linspace(0.0, s.max(), 400):
        A = np.column_stack([np.ones_like(s), -np.maximum(s - y_p, 0.0) ** 2])
        coef, *_ = np.linalg.lstsq(A, u, rcond=None)
        res = float(np.sum((A @ coef - u) ** 2))
        if best is None or res < best[0]:
            best = (res, y_p, coef[0])
    return best[1], best[2]


def bingham_channel(out_dir, overrides=()):
    """Bingham plane Poiseuille (phi = 0, c = tau_y): plug half-width y_p = tau_y / (rho g) and plug
    speed rho g (h - y_p)^2 / (2 mu_B) against the fit of the measured profile (fit_plug)."""
    scene, out = run("bingham_channel", out_dir, overrides)
    z = np.load(out / "final.npz")
    m = scene.materials["paste"]
    rho, g, mu_b, tau = m["density"], scene.gravity[0], m["viscosity"], m["cohesion"]
    f = scene.fluids[0]
    h = 0.5 * (f["max"][1] - f["min"][1])
    centre = 0.5 * (f["max"][1] + f["min"][1])
    y_p = tau / (rho * g)
    u_plug = rho * g * (h - y_p) ** 2 / (2 * mu_b)
    y, u = z["position"][:, 1], z["velocity"][:, 0]
    s = np.abs(y - centre)
    fit_yp, fit_up = fit_plug(s, u)
    inside = s < 0.7 * y_p
    return {"h": h, "y_p": y_p, "u_plug": u_plug, "bingham_number": tau * h / (mu_b * u_plug),
            "fit_y_p": fit_yp, "fit_u_plug": fit_up, "plug_width_error": fit_yp / y_p - 1.0,
            "plug_speed_error": fit_up / u_plug - 1.0,
            "plug_rigidity": float(u[inside].std() / u_plug) if inside.any() else math.nan,
            "s": s, "u": u, "rho_g": rho * g, "mu_b": mu_b}
