"""Hopper discharge through a 2-D slot: Janssen's constant rate, Beverloo's D^(3/2), Torricelli's
liquid."""
import math

import numpy as np

from .common import SCENES, json_load, read_probes, run


HOPPER_LIQUID = ("materials.sand.rheology=\"newtonian\"", "materials.sand.viscosity=1.0e-3",
                 "materials.sand.density=1000.0")
# the liquid resolved as the Beverloo runs are (12 particles across the 3 cm slot, output every 0.01 s):
# at the scene's 6 across its rate's exponent scattered from h^0.23 to h^0.44 with the dissipation
# settings alone (alpha4 0.02, 0.05, 0.08), where at 12 across it was h^0.54-0.59 (2026-12-13)
HOPPER_LIQUID_RESOLVED = ("scene.spacing=0.0025", "output.every=0.01")
LIQUID_FIT_END = 0.8   # discharged fraction where the liquid's windows and fit end (the funnel runs dry)


def hopper_level(area, d, top, height):
    """Level h above the outlet of a flat fill of ``area`` (per unit depth) in a funnel of outlet width
    d, top width ``top`` and ``height``: the width is d + s h with s = (top - d)/height, so
    area = d h + s h^2 / 2."""
    s = (top - d) / height
    if s == 0:
        return area / d
    return (-d + np.sqrt(d * d + 2.0 * s * np.maximum(area, 0.0))) / s


def hopper_sound_speed(g, height, drop):
    """c0 by the documented rule, ten times the largest expected speed: the free-fall speed at the
    bottom of the domain, a distance ``drop`` below the outlet, from the top of the fill,
    10 sqrt(2 g (height + drop)) (a liquid leaves the outlet at the Torricelli speed of the full
    hopper, the sand slower; a sound speed of 10 sqrt(g D + 2 g drop) for the sand alone made its
    rate 6 % higher and drift upwards, so the one conservative rule serves both)."""
    return 10.0 * math.sqrt(2.0 * g * (height + drop))


def discharge_quarters(t, n, fractions=(0.25, 0.5, 0.75)):
    """Times at which the given fractions of the initial count n[0] have left (linear between rows)."""
    n0 = n[0]
    out = []
    for f in fractions:
        left = n0 * (1.0 - f)
        k = int(np.nonzero(n <= left)[0][0])
        out.append(float(t[k - 1] + (n[k - 1] - left) / (n[k - 1] - n[k]) * (t[k] - t[k - 1])))
    return out


def hopper_discharge(out_dir, overrides=(), outlet_width=None, height=None, liquid=False, lag=2,
                     windows=None):
    """Discharge of scenes/hopper_discharge.toml: the mass flow rate W (kg/s per metre of slot)
    against time and fill height, from the probe "sand_in_hopper" (the sand above the outlet).

    ``outlet_width`` and ``height`` change the funnel at the scene's wall angle (top width
    D + (top - D0) height / height0); ``liquid`` fills it with a water-like Newtonian liquid
    (HOPPER_LIQUID) instead of sand. The sound speed follows the documented rule, ten times the
    free-fall speed from the top of the fill to the bottom of the domain (hopper_sound_speed; the
    scene's 19.8 m/s).

    Measured: the rate over the second and third quarters of the discharge (by mass; ``windows``
    moves the three bounds, e.g. (0.125, 0.3125, 0.5) for a run to half discharged), their ratio,
    the mean rate W over the middle half with the Beverloo coefficient C = W / (rho g^(1/2) D^(3/2)),
    and the exponent n of W ~ h^n fitted between 10 % and 80 % discharged, h the level of a flat fill
    holding the mass left (Janssen / Beverloo: n = 0 for sand; Torricelli: n = 1/2 for a liquid, with
    the discharge coefficient Cd = W / (rho D sqrt(2 g h))).

    A liquid starting from rest accelerates until its rate peaks, which in the scene's funnel comes
    at 25-45 % discharged (the column's inertia: the outflow settles in a few 2 L / sqrt(2 g h),
    L = (D/s) ln(1 + s h/D) = 5 cm for this funnel, against a drain time of 0.5 s). Torricelli's
    law is quasi-steady, so for a liquid the windows and the fit run from that peak (the largest
    centred-difference rate) to 80 % discharged: the two windows halve that span."""
    from ..scene.load import load_scene
    base = load_scene(SCENES / "hopper_discharge.toml", list(overrides))
    w = base.walls[0]
    d0, top0, h0 = w["outlet_width"], w["top_width"], w["height"]
    d = outlet_width or d0
    h = height or h0
    top = d + (top0 - d0) * h / h0
    ox, oy = w["outlet"]
    g = -base.gravity[1]
    bottom = base.domain["min"][1]
    ov = list(HOPPER_LIQUID) if liquid else []
    if outlet_width or height:
        ov += [f"walls.0.outlet_width={d:.6g}", f"walls.0.top_width={top:.6g}", f"walls.0.height={h:.6g}"]
    if height:
        ov.append(f"solver.sound_speed={hopper_sound_speed(g, h, oy - bottom):.3g}")
    ov += ["output.snapshots=true", *overrides]
    scene, out = run("hopper_discharge", out_dir, ov)
    l0 = scene.spacing
    rho = scene.materials["sand"]["density"]
    m_p = rho * l0 * l0
    pr = read_probes(out)
    t, n = pr["time"], pr["sand_in_hopper"]
    # rate against level: centred differences over 2 lag output intervals
    k = np.arange(lag, len(t) - lag)
    rate = -(n[k + lag] - n[k - lag]) * m_p / (t[k + lag] - t[k - lag])
    level = hopper_level(n[k] * l0 * l0, d, top, h)
    frac = 1.0 - n[k] / n[0]
    if windows is None:
        peak = float(frac[int(np.argmax(rate))])
        windows = (peak, 0.5 * (peak + LIQUID_FIT_END), LIQUID_FIT_END) if liquid else (0.25, 0.5, 0.75)
    f1, f2, f3 = windows
    t25, t50, t75 = discharge_quarters(t, n, windows)
    q2 = (f2 - f1) * n[0] * m_p / (t50 - t25)
    q3 = (f3 - f2) * n[0] * m_p / (t75 - t50)
    w_mid = (f3 - f1) * n[0] * m_p / (t75 - t25)
    start = f1 if liquid else min(0.10, f1)
    sel = (frac >= start) & (frac < max(0.80, f3)) & (rate > 0)
    slope = float(np.polyfit(np.log(level[sel]), np.log(rate[sel]), 1)[0])
    res = {"outlet_width": d, "top_width": top, "height": h, "spacing": l0, "across": d / l0,
           "liquid": liquid, "density": rho, "sound_speed": json_load(out / "run.json")["sound_speed"],
           "t": t, "count": n, "t_quarters": (t25, t50, t75), "rate_q2": q2, "rate_q3": q3,
           "quarter_ratio": q3 / q2, "rate": w_mid, "beverloo_C": w_mid / (rho * math.sqrt(g) * d ** 1.5),
           "rate_t": t[k], "rate_series": rate, "level": level, "level_exponent": slope,
           "discharged": 1.0 - n[-1] / n[0], "windows": tuple(windows), "run": json_load(out / "run.json"), "out": out, "scene": scene}
    hq = hopper_level(n[0] * l0 * l0 * (1.0 - 0.5 * np.array([f1 + f2, f2 + f3])), d, top, h)  # mid-window
    res["level_q2"], res["level_q3"] = float(hq[0]), float(hq[1])
    res["torricelli_ratio"] = float(np.sqrt(hq[1] / hq[0]))
    res["discharge_coefficient"] = float(np.median(rate[sel] / (rho * d * np.sqrt(2 * g * level[sel]))))
    return res


def beverloo_fit(results):
    """Exponent b and prefactor of W = A D^b fitted to (D, W) of hopper_discharge results (log-log
    least squares); Beverloo et al. (1961), 2-D form W = C rho g^(1/2) D^(3/2): b = 3/2."""
    D = np.array([r["outlet_width"] for r in results])
    W = np.array([r["rate"] for r in results])
    b, a = np.polyfit(np.log(D), np.log(W), 1)
    return {"exponent": float(b), "prefactor": float(math.exp(a)), "D": D, "W": W}
