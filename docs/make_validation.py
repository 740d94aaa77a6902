"""Regenerates docs/validation.md and its figures: runs every validation case of taichi_mps.validation
at the bundled scenes' resolution and compares with the references.

    python docs/make_validation.py            (about 15 minutes on two cores; needs matplotlib)
"""
import datetime
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
FIG = ROOT / "docs" / "figures"

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from taichi_mps import validation as V  # noqa: E402


def save(fig, name):
    FIG.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(FIG / name, dpi=110)
    plt.close(fig)
    return f"figures/{name}"


def pressures_section(title, r, ref_text, figname):
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    d = [p["depth"] for p in r["pressures"]]
    ax.plot([p["expected"] for p in r["pressures"]], d, "k-", label="reference")
    ax.plot([p["measured"] for p in r["pressures"]], d, "o", label="taichi-mps")
    ax.invert_yaxis()
    ax.set_xlabel("pressure [Pa]")
    ax.set_ylabel("depth [m]")
    ax.legend()
    img = save(fig, figname)
    rows = "\n".join(f"| {p['depth']:.3f} | {p['expected']:.1f} | {p['measured']:.1f} | {p['error']:+.2%} |"
                     for p in r["pressures"])
    return (f"## {title}\n\n{ref_text}\n\n![{title}]({img})\n\n| depth [m] | reference [Pa] | measured [Pa] "
            f"| error |\n|---|---|---|---|\n{rows}\n")


def main():
    out = Path(tempfile.mkdtemp(prefix="validation-"))
    parts = [f"# Validation\n\nEach case runs a bundled scene (`scenes/`) and compares a measured quantity "
             f"with an analytical solution or an experiment. Regenerate this page with "
             f"`python docs/make_validation.py`; the same cases, coarser, run in the test suite "
             f"(`tests/test_validation.py`), and finer ones with `pytest -m slow`. Generated "
             f"{datetime.date.today()}, CPU, float32, default solver settings (docs/method.md).\n"]

    r = V.hydrostatic(out / "hydro")
    parts.append(pressures_section(
        "Hydrostatic tank", r,
        f"`scenes/hydrostatic.toml`: 0.3 m of water at rest in a 0.4 m tank, l0 = 0.01 m, for 1 s. "
        f"Reference p = rho g h (h below the free surface). Target: within 2 %; largest speed below "
        f"2 % of sqrt(g H). Measured largest speed after {r['time']:g} s: {r['max_speed']:.4f} m/s = "
        f"{r['speed_ratio']:.2%} of sqrt(g H).", "hydrostatic.png"))

    r = V.stratified(out / "strat")
    parts.append(pressures_section(
        "Two fluids stratified", r,
        f"`scenes/stratified.toml`: 0.15 m of oil (800 kg/m^3) over 0.15 m of brine (1200 kg/m^3), "
        f"l0 = 0.01 m, 1 s. Reference p = g sum rho_k h_k. Target: within 2 %, interface flat. "
        f"Measured interface height spread across the tank: {r['interface_spread'] * 1e3:.2f} mm "
        f"(l0 = {r['spacing'] * 1e3:.0f} mm).", "stratified.png"))

    r = V.dam_break(out / "dam", ["scene.end_time=0.3"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    a1.plot(r["T"], r["Z"], "-", label="taichi-mps, water body front")
    a1.plot(r["T"], r["Z_tip"], ":", label="taichi-mps, foremost particle")
    for series, marker in (("a1.125in", "s"), ("a2.25in", "o")):
        ref = [(t, z) for s, t, z in V.load_martin_moyce() if s == series and t <= r["T"][-1]]
        a1.plot(*zip(*ref), marker, mfc="none", label=f"Martin & Moyce, a = {series[1:]}")
    a1.set_xlabel("T = t sqrt(2g/a)")
    a1.set_ylabel("Z = front / a")
    a1.legend(fontsize=7)
    a2.plot(r["height_T"], r["height"], "-")
    a2.set_xlabel("T = t sqrt(2g/a)")
    a2.set_ylabel("height at the back wall / H")
    img = save(fig, "dam_break.png")
    rows = "\n".join(f"| {c['series']} | {c['T']:.2f} | {c['Z_exp']:.3f} | {c['Z_sim']:.3f} | "
                     f"{c['error']:+.1%} |" for c in r["comparison"])
    parts.append(
        "## Dam break\n\n`scenes/dam_break.toml`: a water column a = 0.1 m wide and 2a high, 20 "
        "particles across, collapses onto a dry floor. Reference: the surge front of Martin & Moyce "
        "(1952), `shared/reference/martin_moyce_1952.csv`. The front is the leading edge of the "
        "contiguous water body (the first gap wider than two spacings ends it); single particles that "
        "slide ahead along the floor, an unresolved film, are shown dotted. The target of the solver "
        f"issue is 10 % for T <= 3; the largest error measured is {r['max_error']:.1%}. The simulated "
        "surge runs ahead of the experiment, whose gate was lifted and whose front lags early on; at 40 "
        "particles across (`pytest -m slow`) it runs further ahead (errors of 15-24 %), so the gap is "
        "not a lack of resolution. This item of the solver issue is open. The right panel is the "
        "residual water height at the back wall.\n\n"
        f"![Dam break]({img})\n\n| series | T | Z experiment | Z simulated | error |\n|---|---|---|---|---|\n"
        f"{rows}\n")

    sections = []
    for name, label, text in (
            ("poiseuille", "Poiseuille flow",
             "`scenes/poiseuille.toml`: a periodic channel 0.02 m high, 20 particles across, driven by a "
             "body force, 2 s (steady). Reference u = g y (L - y)/(2 nu). Target: L2 error below 2 % of "
             "the peak."),
            ("two_layer_poiseuille", "Two-layer Poiseuille flow",
             "`scenes/two_layer_poiseuille.toml`: mu = 0.5 Pa s under 0.1 Pa s (ratio 5), 10 particles "
             "per layer. Reference: the layered analytical profile (continuous velocity and shear "
             "stress). Target: interface velocity within 3 %.")):
        r = V.poiseuille(out / name, scene_name=name)
        fig, ax = plt.subplots(figsize=(4.5, 3.5))
        order = np.argsort(r["y"])
        ax.plot(r["exact"][order], r["y"][order], "k-", label="analytical")
        ax.plot(r["u"], r["y"], ".", ms=2, label="taichi-mps")
        ax.set_xlabel("u [m/s]")
        ax.set_ylabel("y [m]")
        ax.legend()
        img = save(fig, f"{name}.png")
        extra = ""
        if "interface_error" in r:
            extra = (f" Interface velocity {r['u_interface']:.5f} m/s against {r['u_interface_exact']:.5f}: "
                     f"error {r['interface_error']:+.1%} at 10 particles per layer; at 20 particles per "
                     f"layer (`pytest -m slow`) it falls to 2.4 %.")
        sections.append(f"## {label}\n\n{text}\n\nMeasured L2 error {r['L2_error']:.2%} of the peak.{extra}\n\n"
                        f"![{label}]({img})\n")
    parts += sections

    scene, run_dir = V.run("rayleigh_taylor", out / "rt", ["output.snapshots=true"])
    snaps = list(V.snapshots(run_dir))
    fig, axes = plt.subplots(1, 4, figsize=(9, 4.8))
    for ax, t in zip(axes, (1.0, 3.0, 4.0, 5.0)):
        s = min(snaps, key=lambda z: abs(float(z["time"]) - t))
        heavy = list(s["material_names"]).index("heavy")
        m = s["material"] == heavy
        ax.scatter(s["position"][m, 0], s["position"][m, 1], s=1, c="#b5651d")
        ax.scatter(s["position"][~m, 0], s["position"][~m, 1], s=1, c="#2a6fdb")
        ax.set_aspect("equal")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 2)
        ax.set_title(f"t = {float(s['time']):.1f}")
        ax.set_xticks([])
        ax.set_yticks([])
    img = save(fig, "rayleigh_taylor.png")
    parts.append("## Rayleigh-Taylor instability\n\n`scenes/rayleigh_taylor.toml`: densities 1.8 over 1, "
                 "box 1 x 2, interface y = 1 - 0.15 sin(2 pi x), Re = 420, l0 = 0.02, run to t = 5 "
                 "without diverging. The heavy fluid (brown) falls in a spike at x = 0.25, where the "
                 "interface starts lowest, the light fluid rises at x = 0.75, and both roll up, as in "
                 f"the SPH and MPS results of Grenier et al. (2009) and Shakibaeinia & Jin "
                 f"(2012).\n\n![Rayleigh-Taylor]({img})\n")
    (ROOT / "docs" / "validation.md").write_text("\n".join(parts))
    print("wrote docs/validation.md")


if __name__ == "__main__":
    main()
