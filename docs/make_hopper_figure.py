"""Hopper discharge figure and numbers for docs/validation.md ("## Hopper discharge"): runs
taichi_mps.validation.hopper_discharge for sand at D = 3, 4, 5 cm and for the water-like liquid at
D = 3 cm (12 particles across, validation.HOPPER_LIQUID_RESOLVED), writes docs/figures/hopper_discharge.png and prints the table rows.

    python docs/make_hopper_figure.py        (about 20 minutes on two cores; needs matplotlib)
"""
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
FIG = ROOT / "docs" / "figures"

WIDTHS = ((0.03, 1.4), (0.04, 1.0), (0.05, 0.8))     # outlet width [m], end time [s]


def plot(sand, liquid, path):
    """sand: hopper_discharge results at several widths; liquid: one at the scene's width."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from taichi_mps import validation as V
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.5, 3.7))
    ref = sand[0]
    for r, lab, c in ((ref, f"sand, D = {ref['outlet_width'] * 100:.0f} cm", "#b5651d"),
                      (liquid, f"water-like liquid, D = {liquid['outlet_width'] * 100:.0f} cm", "#2a6fdb")):
        a1.plot(r["rate_t"], r["rate_series"], "-", color=c, label=lab)
        t25, _, t75 = r["t_quarters"]
        a1.plot([t25, t75], [r["rate"]] * 2, "--", color=c, lw=1)
    # Torricelli fit to the liquid: W = Cd rho D sqrt(2 g h(t)), Cd the measured median
    g = 9.81
    cd = liquid["discharge_coefficient"]
    a1.plot(liquid["rate_t"], cd * liquid["density"] * liquid["outlet_width"] * np.sqrt(2 * g * liquid["level"]),
            ":", color="k", lw=1, label=f"Cd rho D sqrt(2 g h), Cd = {cd:.2f}")
    a1.set_xlabel("t [s]")
    a1.set_ylabel("mass flow rate W [kg/s per m]")
    a1.set_ylim(bottom=0)
    a1.legend(fontsize=7)
    fit = V.beverloo_fit(sand)
    D, W = fit["D"], fit["W"]
    a2.loglog(D, W, "o", color="#b5651d", label="taichi-mps (middle half of the discharge)")
    dd = np.linspace(D.min() * 0.9, D.max() * 1.1, 20)
    a2.loglog(dd, fit["prefactor"] * dd ** fit["exponent"], "-", color="#b5651d", lw=1,
              label=f"fit: W ~ D^{fit['exponent']:.2f}")
    a2.loglog(dd, W[0] * (dd / D[0]) ** 1.5, "k:", lw=1, label="Beverloo: W ~ D^1.5")
    a2.set_xlabel("outlet width D [m]")
    a2.set_ylabel("W [kg/s per m]")
    a2.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rows(sand, liquid):
    from taichi_mps import validation as V
    out = ["| case | D [m] | across | W2 [kg/s/m] | W3 [kg/s/m] | W3/W2 | n in W ~ h^n | W mid [kg/s/m] | C |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in [*sand, liquid]:
        name = "liquid" if r["liquid"] else "sand"
        out.append(f"| {name} | {r['outlet_width']:.2f} | {r['across']:.0f} | {r['rate_q2']:.2f} | "
                   f"{r['rate_q3']:.2f} | {r['quarter_ratio']:.3f} | {r['level_exponent']:+.3f} | "
                   f"{r['rate']:.2f} | {r['beverloo_C']:.3f} |")
    fit = V.beverloo_fit(sand)
    out.append(f"\nBeverloo exponent {fit['exponent']:.3f}; liquid sqrt(h3/h2) = {liquid['torricelli_ratio']:.3f}, "
               f"Cd = {liquid['discharge_coefficient']:.3f}")
    return "\n".join(out)


def main():
    from taichi_mps import validation as V
    out = Path(tempfile.mkdtemp(prefix="hopper-"))
    sand = [V.hopper_discharge(out / f"sand{d}", [f"scene.end_time={end}"], outlet_width=d)
            for d, end in WIDTHS]
    liquid = V.hopper_discharge(out / "liquid", list(V.HOPPER_LIQUID_RESOLVED), liquid=True)
    plot(sand, liquid, FIG / "hopper_discharge.png")
    print(rows(sand, liquid))


if __name__ == "__main__":
    main()
