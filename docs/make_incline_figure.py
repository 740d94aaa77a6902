"""The mu(I) incline section of docs/validation.md ("## Granular flow down an incline (mu(I))") and its
figure: taichi_mps.validation.granular_incline (scenes/granular_incline.toml, started at Bagnold's
profile) at 1 mm (the default test's) and at the scene's own 0.5 mm (the slow test's).

    python docs/make_incline_figure.py      (needs matplotlib; about 1.5 minutes on two cores)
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


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from make_repose_figure import write
    from taichi_mps import validation as V
    out = Path(tempfile.mkdtemp(prefix="incline-"))
    fig, ax = plt.subplots(figsize=(5, 3.6))
    rows = []
    for spacing, marker in zip(SPACINGS, ("s", "o")):
        t0 = time.perf_counter()
        r = V.granular_incline(out / f"{spacing * 1e3:g}mm", [f"scene.spacing={spacing}"])
        wall = time.perf_counter() - t0
        ax.plot(r["u"], r["y"] * 1e3, marker, mfc="none", label=f"taichi-mps, l0 = {spacing * 1e3:g} mm")
        rows.append(f"| {spacing * 1e3:g} | {round(r['depth'] / spacing)} | {r['surface_speed']:.3f} | "
                    f"{r['u'][-1]:.3f} | {r['surface_error']:+.1%} | {r['rms_error']:.1%} | {wall:.0f} |")
    y = np.linspace(0.0, r["depth"], 100)
    ax.plot(V.bagnold_velocity(y, r["depth"], r["theta"], r["material"], r["g"]), y * 1e3,
            "k-", label="Bagnold, mu(I)")
    ax.set_xlabel("u [m/s]")
    ax.set_ylabel("height above the bed [mm]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    FIG.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG / "granular_incline.png", dpi=120)
    write(f"{TITLE}\n\n`scenes/granular_incline.toml`: a dry sand layer 1 cm deep on a no-slip bed "
          "tilted at 25 deg (gravity rotated, periodic along the slope), with the optional mu(I) friction "
          "(docs/rheology.md): phi = 20 deg, friction_rise 0.26, I0 = 0.28, grain_size 1 mm, grain density "
          "2650 kg/m^3, bulk density 1500 kg/m^3, mu_B = 0. Reference: steady uniform flow has mu(I) = "
          "tan(theta) at every depth, so one inertial number I = 0.18 and Bagnold's profile u(y) = (2/3) "
          "(I / d) sqrt(rho g cos(theta) / rho_g) (H^1.5 - (H - y)^1.5) (GDR MiDi 2004). The layer starts "
          "at that profile (at its depth before the hydrostatic start) and runs 0.5 s; measured is the "
          "profile averaged in ten depth bins over the last 40 % of the run, against Bagnold's at the layer's "
          "depth after the start. A stress off by a fraction e of the basal stress changes the mean speed "
          "by about e g sin(theta) per second, so the drift measures the rheology: without the rise of "
          "friction the layer accelerates to 2.8 times its surface speed in 0.5 s, with friction_rise 0.24 "
          "for 0.26 (a friction 1 % lower) by 6.7 %. Targets (tests/test_inertial_friction.py): the root-"
          "mean-square error within 5 % of the surface speed, the surface speed within 4 % (1 mm) and 5 % "
          f"(0.5 mm). Generated {datetime.date.today()}.\n\n![Granular incline](figures/granular_incline.png)"
          "\n\n| l0 [mm] | particles deep | Bagnold's surface speed [m/s] | measured [m/s] | error | "
          "rms error / surface speed | wall time [s] |\n|---|---|---|---|---|---|---|\n"
          + "\n".join(rows) + "\n\nStarted from rest the layer approaches Bagnold's speed within 3 % (1 mm) "
          "and 9 % (0.5 mm) by 1.2-1.4 s, and then slows as the pressure's scatter grows from the bed up. "
          "A Newtonian film (1 Pa s) on the same incline does the same from 0.6 s, so this is the sheared "
          "layer over a particle wall, not mu(I) (docs/rheology.md, Validation).\n", TITLE)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
