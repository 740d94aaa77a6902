"""The mu(I) incline section of docs/validation.md ("## Granular flow down an incline (mu(I))") and its
figure: taichi_mps.validation.granular_incline (scenes/granular_incline.toml, started at Bagnold's
profile) at 25 and 22 deg, at 1 mm (the default tests') and at the scene's own 0.5 mm (the slow
tests').

    python docs/make_incline_figure.py      (needs matplotlib; about 3 minutes on two cores)
"""
import datetime
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
FIG = ROOT / "docs" / "figures"
TITLE = "## Granular flow down an incline (mu(I))"
SPACINGS = (0.001, 0.0005)
ANGLES = (25.0, 22.0)


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from make_repose_figure import write
    from taichi_mps import validation as V
    out = Path(tempfile.mkdtemp(prefix="incline-"))
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for theta, colour in zip(ANGLES, ("C0", "C1")):
        for spacing, marker in zip(SPACINGS, ("s", "o")):
            t0 = time.perf_counter()
            r = V.granular_incline(out / f"{theta:g}deg-{spacing * 1e3:g}mm", [f"scene.spacing={spacing}"],
                                   angle=theta)
            wall = time.perf_counter() - t0
            ax.plot(r["u"] / r["surface_speed"], r["y"] / r["depth"], marker, color=colour, mfc="none",
                    label=f"{theta:g} deg, l0 = {spacing * 1e3:g} mm")
            rows.append(f"| {theta:g} | {spacing * 1e3:g} | {round(r['depth'] / spacing)} | "
                        f"{r['surface_speed']:.3f} | {r['u'][-1]:.3f} | {r['surface_error']:+.1%} | "
                        f"{r['friction_error']:+.4f} | {r['exponent']:.2f} | {wall:.0f} |")
    y = np.linspace(0.0, 1.0, 100)
    ax.plot(1.0 - (1.0 - y) ** 1.5, y, "k-", label="Bagnold, mu(I)")
    ax.set_xlabel("u / Bagnold's surface speed")
    ax.set_ylabel("height above the bed / depth")
    ax.legend(fontsize=7)
    fig.tight_layout()
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / "granular_incline.png", dpi=120)
    write(f"{TITLE}\n\n`scenes/granular_incline.toml`: a dry sand layer 1 cm deep on a no-slip bed "
          "tilted at theta (gravity rotated, periodic along the slope; the scene's 25 deg, and 22), with "
          "the optional mu(I) friction (docs/rheology.md): phi = 20 deg, friction_rise 0.26, I0 = 0.28, "
          "grain_size 1 mm, grain density 2650 kg/m^3, bulk density 1500 kg/m^3, mu_B = 0. Reference: "
          "steady uniform flow has mu(I) = tan(theta) at every depth, so one inertial number (0.18 at "
          "25 deg, 0.051 at 22) and Bagnold's profile u(y) = (2/3) (I / d) sqrt(rho g cos(theta) / "
          "rho_g) (H^1.5 - (H - y)^1.5) (GDR MiDi 2004). The layer starts at that profile (at its depth "
          "before the hydrostatic start) and runs 0.5 s; measured is the profile averaged in ten depth "
          "bins over the last 40 % of the run, against Bagnold's at the layer's depth after the start "
          "(`validation.incline_profile`). Its least-squares scale s to Bagnold's gives the friction "
          "excess tan(theta) - mu(s I), how much the model's friction exceeds mu(I) where the layer is "
          "steady: the same measure at both angles, where the surface speed moves 16 % (25 deg) and "
          "29 % (22 deg) per 0.01 of friction. Exponent: the n of the best fit u = A (H^n - (H - y)^n), "
          "1.5 for Bagnold's profile, 2 for a Newtonian film's parabola. Targets "
          "(tests/test_inertial_friction.py): friction excess within 0.004 (1 % of tan(theta)); at "
          "0.5 mm the exponent within 0.15 of 1.5 (at 1 mm, ten particles deep, the bed's row runs fast "
          "and the exponent is not resolved). Controls at 25 deg, 1 mm: with friction_rise 0.24 instead of 0.26 the excess "
          "reads -0.0071, with 0.28 +0.0029, without the rise of friction -0.066 (the layer at 2.8 times "
          f"its speed after 0.5 s). Generated {datetime.date.today()}.\n\n"
          "![Granular incline](figures/granular_incline.png)\n\n"
          "| theta [deg] | l0 [mm] | particles deep | Bagnold's surface speed [m/s] | measured [m/s] | "
          "error | friction excess | exponent | wall time [s] |\n|---|---|---|---|---|---|---|---|---|\n"
          + "\n".join(rows) + "\n\nStarted from rest the layer approaches Bagnold's speed within 3 % "
          "(1 mm) and 9 % (0.5 mm) by 1.2-1.4 s, and then slows as the pressure's scatter grows from the "
          "bed up. A Newtonian film (1 Pa s) on the same incline does the same from 0.6 s, so this is the "
          "particles' rows breaking up under sustained shear, not mu(I); at 28 deg (0.75 m/s) it comes "
          "within 0.3 s (docs/method.md, \"A layer under sustained shear\").\n", TITLE)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
