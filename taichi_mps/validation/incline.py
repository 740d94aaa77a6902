"""Granular flow down an incline with the mu(I) friction, against Bagnold's profile (GDR MiDi 2004)."""
import math

import numpy as np

from .common import run, snapshots


def bagnold_inertial_number(theta, m):
    """The one inertial number of steady uniform flow down an incline at theta: mu(I) = tan(theta),
    I = I0 (tan theta - tan phi) / (tan phi + delta_mu - tan theta). ``m``: the material's scene table."""
    if not m.get("grain_size"):
        raise ValueError("Bagnold's profile needs the mu(I) law: a grain_size > 0")
    t, mu_s, rise = math.tan(theta), math.tan(math.radians(m["friction_angle"])), m["friction_rise"]
    if not mu_s < t < mu_s + rise:
        raise ValueError("no steady flow: the incline must lie between the static and the largest friction")
    return m["inertial_number_scale"] * (t - mu_s) / (mu_s + rise - t)


def inertial_friction(inertial, m):
    """mu(I) = tan(phi) + delta_mu I / (I0 + I) of a material with a grain size (rheology.py)."""
    return (math.tan(math.radians(m["friction_angle"])) + m["friction_rise"] * inertial /
            (m["inertial_number_scale"] + inertial))


def bagnold_velocity(y, depth, theta, m, g):
    """Steady uniform flow of a mu(I) material (rheology.py, mu_B = c = 0) down a no-slip incline at
    theta, depth H: u(y) = (2/3) (I / d) sqrt(rho g cos(theta) / rho_g) (H^1.5 - (H - y)^1.5) with I
    from bagnold_inertial_number (Bagnold's profile; GDR MiDi 2004)."""
    scale = 2.0 / 3.0 * bagnold_inertial_number(theta, m) / m["grain_size"] * math.sqrt(
        m["density"] * g * math.cos(theta) / m["grain_density"])
    return scale * (depth ** 1.5 - np.clip(depth - np.asarray(y, float), 0.0, None) ** 1.5)


INCLINE_WINDOW = 0.4    # the last fraction of the run over which the incline's profile is averaged


def granular_incline(out_dir, overrides=(), angle=None, from_rest=False):
    """Bagnold flow down an incline (scenes/granular_incline.toml, tilted to ``angle`` degrees if
    given): the layer starts at the analytical profile (bagnold_velocity), or at rest, and must keep
    or reach it. A friction off by e changes the layer's mean speed by about e g cos(theta) per second
    until its profile has adjusted, so the drift over a short run measures the rheology: without the
    rise of friction with I the layer accelerates at g (sin theta - cos theta tan phi), 0.9 m/s^2 at
    25 deg. Measured by incline_profile."""
    if angle is not None:
        t = math.radians(angle)
        overrides = [*overrides, f"scene.gravity=[{9.81 * math.sin(t):.6f}, {-9.81 * math.cos(t):.6f}]"]

    def start(scene, particles):
        theta, g, f, m = _incline(scene)
        particles.velocity[:, 0] = bagnold_velocity(particles.position[:, 1] - f["min"][1],
                                                    f["max"][1] - f["min"][1], theta, m, g)
    scene, out = run("granular_incline", out_dir, overrides, prepare=None if from_rest else start)
    return incline_profile(scene, out)


def _incline(scene):
    """(theta, |g|, the layer's fluid region, its material) of an incline scene."""
    gx, gy = scene.gravity
    f = scene.fluids[0]
    return math.atan2(gx, -gy), math.hypot(gx, gy), f, scene.materials[f["material"]]


def incline_profile(scene, out):
    """A finished incline run's profile, averaged in ten depth bins over the last INCLINE_WINDOW of the
    run, against Bagnold's at the layer's depth after the hydrostatic start: the errors relative to
    Bagnold's surface speed (rms over depth, at the surface), the profile's exponent
    (profile_exponent), and the friction the profile implies.
    That last is tan(theta) - mu(s I), s the least-squares scale of the measured profile to Bagnold's
    (u is proportional to I): where the layer is steady, its friction is tan(theta) at the inertial
    number s I, so this is how much the model's friction exceeds mu(I) there; the same measure at every
    angle, where the speed moves 16 % per 0.01 of friction at 25 deg and 29 % at 22."""
    theta, g, f, m = _incline(scene)
    l0 = scene.spacing
    snaps = list(snapshots(out))
    t_end = float(snaps[-1]["time"])
    late = [z for z in snaps if float(z["time"]) >= (1.0 - INCLINE_WINDOW) * t_end]
    base = f["min"][1]
    depth = float(np.mean([z["position"][:, 1].max() for z in late])) - base + 0.5 * l0
    edges = base + np.linspace(0.0, depth, 11)
    y = 0.5 * (edges[:-1] + edges[1:])
    u = np.mean([[z["velocity"][(z["position"][:, 1] >= a) & (z["position"][:, 1] < b), 0].mean()
                  for a, b in zip(edges[:-1], edges[1:])] for z in late], axis=0)
    exact = bagnold_velocity(y - base, depth, theta, m, g)
    surface = float(bagnold_velocity(depth, depth, theta, m, g))
    scale = float(u @ exact / (exact @ exact))
    excess = math.tan(theta) - inertial_friction(scale * bagnold_inertial_number(theta, m), m)
    return {"y": y - base, "u": u, "exact": exact, "depth": depth, "surface_speed": surface, "material": m,
            "theta": theta, "g": g, "time": t_end,
            "rms_error": float(np.sqrt(np.mean((u - exact) ** 2)) / surface),
            "surface_error": float(u[-1] / exact[-1] - 1.0), "friction_error": float(excess), "exponent": profile_exponent(y - base, u, depth)}


def profile_exponent(y, u, depth):
    """The n of the best least-squares fit u = A (H^n - (H - y)^n), n in [1, 3]: 1.5 for Bagnold's
    profile, 2 for a Newtonian film's parabola."""
    best = None
    for n in np.linspace(1.0, 3.0, 401):
        b = depth ** n - (depth - np.asarray(y, float)) ** n
        res = float(np.sum((u - (u @ b / (b @ b)) * b) ** 2))
        if best is None or res < best[0]:
            best = (res, float(n))
    return best[1]
