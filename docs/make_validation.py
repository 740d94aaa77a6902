"""Regenerates docs/validation.md and its figures: runs every validation case of taichi_mps.validation
at the bundled scenes' resolution and compares with the references.

    python docs/make_validation.py                  (about 15 minutes on two cores; needs matplotlib)
    python docs/make_validation.py --only rheology  (the sand cases alone, about 45 minutes)
    python docs/make_validation.py --only rheology --runs DIR   (keeps the runs in DIR; completed
                                                     collapse runs there are measured, not run, again)

The sand cases sit between the RHEOLOGY markers of the page, so either part is regenerated without
the other.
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


BEGIN, END = "<!-- RHEOLOGY: docs/make_validation.py --only rheology -->", "<!-- END RHEOLOGY -->"


def rheology_sections(out):
    """Bingham channel at two Bingham numbers, the granular collapse at five aspect ratios and the sand
    bed at rest under water."""
    parts = []
    rows, fig, ax = [], *plt.subplots(figsize=(5, 3.6))
    for cohesion, colour in ((0.2, "C0"), (0.3, "C1")):
        r = V.bingham_channel(out / f"bingham{cohesion}", [f"materials.paste.cohesion={cohesion}"])
        ax.plot(r["u"] * 1e3, r["s"] * 1e3, ".", ms=2, color=colour)
        s = np.linspace(0, r["h"], 200)
        ax.plot(V.bingham_profile(s, r["y_p"], r["u_plug"], r["rho_g"], r["mu_b"]) * 1e3, s * 1e3, "-",
                color=colour, label=f"Bn = {r['bingham_number']:.1f}")
        rows.append(f"| {r['bingham_number']:.2f} | {r['y_p'] * 1e3:.2f} | {r['fit_y_p'] * 1e3:.2f} | "
                    f"{r['plug_width_error']:+.1%} | {r['u_plug'] * 1e3:.3f} | {r['fit_u_plug'] * 1e3:.3f} | "
                    f"{r['plug_speed_error']:+.1%} |")
    ax.set_xlabel("u [mm/s]")
    ax.set_ylabel("distance from the centre line [mm]")
    ax.legend()
    img = save(fig, "bingham_channel.png")
    parts.append(
        "## Bingham plane Poiseuille flow\n\n`scenes/bingham_channel.toml`: a Bingham plastic (phi = 0, "
        "c = tau_y, mu_B = 0.1 Pa s, cap 100 Pa s, implicit viscous solve) driven by a body force through a "
        "periodic channel of half-height h = 10 mm at 20 particles across, to t = 2 s. Analytical: a rigid "
        "plug of half-width y_p = tau_y / (rho g) moving at rho g (h - y_p)^2 / (2 mu_B), parabolic shear "
        "layers beside it. Measured: the plug half-width and speed of the best fit of that profile to the "
        "particles (`validation.fit_plug`). Bn = tau_y h / (mu_B u_plug).\n\n"
        f"![Bingham channel]({img})\n\n| Bn | y_p exact [mm] | y_p measured [mm] | error | plug speed "
        "exact [mm/s] | measured [mm/s] | error |\n|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
        "The half-width error falls as the spacing does: at 40 and 80 particles across (l0 = 0.5 and 0.25 mm; 2026-12-13, the slow set runs 80) it is -3.5 / -7.6 % and -0.4 / -2.2 %, the plug speed -1.3 / -1.3 % and -1.8 / -2.6 %, the shear layers within 1.1 / 1.7 % of the parabola: within the issue's 5 % at both Bingham numbers at 80 across.\n")

    aspects = (0.5, 1.0, 2.0, 4.0, 8.0)
    runs = {n: [V.granular_collapse(out / f"collapse{a:g}-{n}", a, across=n, reuse=True) for a in aspects]
            for n in (V.COLLAPSE_COARSE, V.COLLAPSE_FINE)}
    fine = runs[V.COLLAPSE_FINE]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    aa = np.geomspace(0.4, 10, 100)
    ax1.loglog(aa, [V.lube_runout(x) for x in aa], "k-", label="Lube et al. 2005")
    ax1.fill_between(aa, [0.8 * V.lube_runout(x) for x in aa], [1.2 * V.lube_runout(x) for x in aa],
                     color="0.85", label="+-20 %")
    for (n, results), marker in zip(runs.items(), ("s", "o")):
        ax1.loglog([r["aspect"] for r in results], [r["runout"] for r in results], marker,
                   mfc="none" if marker == "s" else None, label=f"taichi-mps, {n} across")
    ax1.set_xlabel("a = H / L0")
    ax1.set_ylabel("(L - L0) / L0")
    ax1.legend(fontsize=7)
    for r in reversed(fine):            # the tallest first, so the smaller deposits lie on top
        p = r["position"] / 0.1
        ax2.scatter(p[:, 0], p[:, 1], s=0.1, label=f"a = {r['aspect']:g}")
    ax2.set_xlabel("x / L0")
    ax2.set_ylabel("y / L0")
    ax2.set_aspect("equal")
    ax2.set_title(f"deposits at {V.COLLAPSE_FINE} across", fontsize=8)
    ax2.legend(markerscale=10, fontsize=7)
    img = save(fig, "granular_collapse.png")
    rows = "\n".join(f"| {r['aspect']:g} | {r['across']} | {r['expected']:.2f} | {r['runout']:.2f} | {r['error']:+.0%} | "
                     f"{r['rest_ratio']:.2%} | {r['front_stop']:.1f} | "
                     f"{'not by the end' if np.isnan(r['rest_time']) else format(r['rest_time'], '.1f')} | "
                     f"{r['steps']:,} | {r['wall_seconds']:.0f} s |"
                     for r in sorted((r for rs in runs.values() for r in rs), key=lambda r: (r["aspect"], r["across"])))
    moving = [r for rs in runs.values() for r in rs if r["rest_ratio"] >= 0.01]
    stops = [r["front_stop"] for rs in runs.values() for r in rs]
    parts.append(
        "## Granular column collapse\n\n`scenes/granular_collapse.toml`: a dry sand column (phi = 30 deg, "
        "mu_B = 0.1 Pa s, cap 10^4 Pa s, implicit viscous solve) of width L0 = 0.1 m and height a L0 against "
        f"the left wall of a no-slip floor, {V.COLLAPSE_FINE} particles across its smaller side "
        f"(the slow set; the default suite runs a = 2 at {V.COLLAPSE_COARSE}, and the table has every case "
        "at both), released at t = 0 and run "
        "to max(0.5 s, 8 sqrt(H/g)). Reference: the runout law of 2-D collapses, (L - L0)/L0 = 1.2 a for "
        "a < 2.3 and 1.9 a^(2/3) above (Lube et al. 2005; the same law in the quasi-2D channel of Lajeunesse "
        "et al. 2005). L is the edge of the contiguous deposit. The deposit must come to rest: the largest "
        "speed at the end is given against sqrt(g H), and, in units of sqrt(H/g) from the snapshots, when the "
        "front came within half a spacing of its final place and when every speed fell below 1 % of "
        "sqrt(gH) for good.\n\n"
        f"![Granular collapse]({img})\n\n| a | particles across | (L - L0)/L0 law | measured | error | "
        "final speed / sqrt(gH) | front stops | at rest | steps | wall time |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n" + rows + "\n\n"
        + runout_summary(fine) + f" At {V.COLLAPSE_COARSE} across the columns run out shorter; "
        "docs/rheology-investigations.md has runs at 40 across (\"Granular column collapse\"). "
        + ("Not at rest at the end: "
           + ", ".join(f"a = {r['aspect']:g} at {r['across']} across ({r['rest_ratio']:.2%} of sqrt(gH))"
                       for r in moving)
           + " (bound 1 %), a shortfall of issue 4 (docs/rheology.md, \"Known shortfalls\"). " if moving
           else "Every deposit is at rest at the end. ")
        + "Wall times are as run on two cores, most of them beside another run. "
        + "One run is one sample: runs that differ only at round-off (other output times) move a runout "
        "by up to a few per cent (docs/rheology-investigations.md). The fronts stop "
        f"at {min(stops):.1f}-{max(stops):.1f} sqrt(H/g), about the 3 of the experiments (Lajeunesse et al. "
        "2005), and the deposits take longer to come to rest; docs/rheology-investigations.md has the "
        "history (\"The yield on p + q, adopted\").\n")
    parts.append(sand_bed_section(out))
    return "\n".join(parts)


def runout_summary(fine):
    """One sentence on the fine collapses' runouts against issue 4's 20 %."""
    past = [r for r in fine if abs(r["error"]) >= 0.20]
    within = [r for r in fine if abs(r["error"]) < 0.20]
    text = (f"At {V.COLLAPSE_FINE} across " + ("every runout" if not past else "every other runout")
            + f" is within {max(abs(r['error']) for r in within):.1%} of the law")
    if past:
        text += ("; " + ", ".join(f"a = {r['aspect']:g} runs out {r['error']:+.1%}" for r in past)
                 + ", past issue 4's 20 % (docs/rheology.md, \"Known shortfalls\")")
    return text + "."


def sand_bed_section(out):
    """The flat sand bed at rest under water: how far it moves, how fast, and whether its effective
    pressure carries its buoyant weight."""
    r = V.sand_bed_at_rest(out / "sand_bed")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.4))
    ax1.plot(r["time"], r["moved"], "C0-", label="largest distance from a start position [l0]")
    ax1.axhline(0.5, color="C0", ls=":", lw=0.8)
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("distance [l0]")
    ax1.set_ylim(0, 0.55)
    tw = ax1.twinx()
    tw.plot(r["time"], 100 * r["speed"] / r["speed_scale"], "C1-", lw=0.8)
    tw.set_ylabel("largest sand speed [% of sqrt(gH)]", color="C1")
    ax1.legend(fontsize=7, loc="upper left")
    rows = r["effective_pressures"]
    depth = np.array([p["depth"] for p in rows])
    dd = np.linspace(0, r["bed"], 50)
    rho_g = rows[0]["expected"] / rows[0]["depth"]
    ax2.plot(rho_g * dd, dd * 100, "k-", label="(rho_s - rho_w) g (h - y)")
    ax2.plot([p["measured"] for p in rows], depth * 100, "o", label="taichi-mps")
    ax2.invert_yaxis()
    ax2.set_xlabel("effective pressure [Pa]")
    ax2.set_ylabel("depth under the bed's surface [cm]")
    ax2.legend(fontsize=7)
    img = save(fig, "sand_bed_at_rest.png")
    table = "\n".join(f"| {p['depth'] * 100:.2f} | {p['total']:.1f} | {p['expected']:.1f} | {p['measured']:.1f} | "
                      f"{p['error']:+.1%} |" for p in rows)
    return (
        "## A sand bed at rest under water\n\n`scenes/sand_bed_underwater.toml`: a flat bed of saturated sand "
        f"(1990 kg/m^3, phi = 30 deg, mu_B = 0.1 Pa s, cap 10^4 Pa s) {r['bed'] * 100:.1f} cm deep under "
        f"{(r['surface'] - r['bed']) * 100:.1f} cm of water, l0 = {r['spacing'] * 1e3:g} mm "
        f"({r['sand_particles']} sand and {r['water_particles']} water particles), for {r['time'][-1]:g} s. "
        "Targets (issue 4): no sand particle moves more than half a spacing in 2 s (read at every 10 ms "
        "snapshot as the distance to the nearest place sand held at t = 0, since particles are renumbered "
        "as they are sorted); and the effective pressure, the total pressure less the pore water's "
        "rho_w g (H - y), carries the bed's buoyant weight (rho_s - rho_w) g (h - y) within 10 % "
        "(each probe's mean over the last 0.2 s, as in the tanks above): it is what the yield stress "
        "rests on (docs/rheology.md).\n\n"
        f"![A sand bed at rest under water]({img})\n\n"
        f"Measured: the largest distance {r['max_moved']:.3f} l0, the largest sand speed "
        f"{r['max_speed_ratio']:.3%} of sqrt(gH) ({r['end_speed_ratio']:.3%} at the end), "
        f"{r['unyielded']:.0%} of the sand at the viscosity cap (unyielded) at the end.\n\n"
        "| depth [cm] | total pressure [Pa] | buoyant weight [Pa] | effective pressure [Pa] | error |\n"
        "|---|---|---|---|---|\n" + table + "\n\n"
        "The top probe lies two spacings under the bed's surface, where the water tank's own error of "
        "0.4 % of the total pressure is 5 % of the effective. Until 2026-12-25 the walls' no-slip mirror "
        "also reversed the velocity normal to a wall, a viscous dashpot at the floor that, at the sand's "
        "capped viscosity, carried 20-31 % of the bed's buoyant weight (effective pressure 0.69-0.80 of it; "
        "docs/rheology-investigations.md, \"A sand bed at rest\").\n")


def write_rheology(out):
    """Replace the part of validation.md between the RHEOLOGY markers (appended if absent)."""
    dated = (f"*The sand cases below: generated {datetime.date.today()} (`python docs/make_validation.py "
             "--only rheology`), CPU, float32.*")
    block = f"{BEGIN}\n{dated}\n\n{rheology_sections(out)}\n{END}"
    page = (ROOT / "docs" / "validation.md").read_text()      # after the runs: others may have edited it
    if BEGIN in page and END in page:
        page = page[:page.index(BEGIN)] + block + page[page.index(END) + len(END):]
    else:
        page = page.rstrip("\n") + "\n\n" + block + "\n"
    (ROOT / "docs" / "validation.md").write_text(page)
    print("wrote the rheology part of docs/validation.md")


def main():
    # --runs DIR keeps the sand runs in DIR, and a later call measures completed collapse runs there
    # again instead of running them (the 20-across ones take half an hour on two cores)
    out = (Path(sys.argv[sys.argv.index("--runs") + 1]) if "--runs" in sys.argv
           else Path(tempfile.mkdtemp(prefix="validation-")))
    if "--only" in sys.argv and sys.argv[sys.argv.index("--only") + 1] == "rheology":
        return write_rheology(out)
    old = (ROOT / "docs" / "validation.md").read_text() if (ROOT / "docs" / "validation.md").exists() else ""
    # the sand cases (--only rheology) and the hopper section (docs/make_hopper_figure.py) are
    # generated separately: keep them
    starts = [old.index(m) for m in (BEGIN, "## Hopper discharge") if m in old]
    kept = old[min(starts):].rstrip("\n") if starts else ""
    parts = [f"# Validation\n\nEach case runs a bundled scene (`scenes/`) and compares a measured quantity "
             f"with an analytical solution or an experiment. Regenerate this page with "
             f"`python docs/make_validation.py`; the same cases, coarser, run in the test suite "
             f"(`tests/test_validation.py`), and finer ones with `pytest -m slow`. Generated "
             f"{datetime.date.today()}, CPU, float32, default solver settings (docs/method.md).\n"]

    r = V.hydrostatic(out / "hydro")
    parts.append(pressures_section(
        "Hydrostatic tank", r,
        f"`scenes/hydrostatic.toml`: 0.3 m of water at rest in a 0.4 m tank, l0 = 0.01 m, for 1 s. "
        f"Reference p = rho g h (h below the free surface, the mean top of the lattice columns plus half "
        f"a spacing). The measured pressure is each probe's mean over the last "
        f"{V.HYDROSTATIC_WINDOW:g} s, read every {V.HYDROSTATIC_SAMPLING * 1e3:g} ms: the weakly "
        f"compressible tank rings about its rest state, and one sample reads the ringing's phase. "
        f"Target: within 2 %; largest speed below "
        f"2 % of sqrt(g H). Measured largest speed after {r['time']:g} s: {r['max_speed']:.4f} m/s = "
        f"{r['speed_ratio']:.2%} of sqrt(g H).", "hydrostatic.png"))

    r = V.stratified(out / "strat")
    parts.append(pressures_section(
        "Two fluids stratified", r,
        f"`scenes/stratified.toml`: 0.15 m of oil (800 kg/m^3) over 0.15 m of brine (1200 kg/m^3), "
        f"l0 = 0.01 m, 1 s. Reference p = g sum rho_k h_k, pressure and surface read as in the tank "
        f"above. Target: within 2 %, interface flat. "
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
        f"issue is 10 % for T <= 3; the largest error measured is {r['max_error']:.1%}, at T = "
        f"{max(r['comparison'], key=lambda c: abs(c['error']))['T']:.2f}. "
        "The simulated surge runs ahead of the experiment, whose gate was lifted and whose front lags "
        "early on; at 40 particles across (`pytest -m slow`) it runs a little further ahead (errors of "
        "2.7-14.2 %), so the gap is not a lack of resolution. The right panel is the residual water "
        "height at the back wall.\n\n"
        "**An independent code on the same case** (2026-12-14; `python bench/pysph_martin_moyce.py "
        "--spacing 0.05 --scheme wcsph`, PySPH 1.0b2's `dam_break_2d` on a column of exactly 20 x 40 "
        "particles, its front measured as ours). Each of the four PySPH schemes run on it goes further ahead of "
        "the experiment's early front than taichi-mps does, and further still when refined. The largest "
        "error, at T = 1.21 in every run:\n\n"
        "| solver | 20 across | 40 across |\n|---|---|---|\n"
        f"| taichi-mps (WC-MPS, no-slip walls) | {100 * r['max_error']:+.1f} % | +14.2 % |\n"
        "| PySPH WCSPH (artificial viscosity 0.1) | +13.8 % | +17.1 % |\n"
        "| PySPH transport-velocity SPH (Adami, Hu & Adams) | +13.0 % | +17.4 % |\n"
        "| PySPH EDAC | +17.2 % | +20.7 % |\n"
        "| PySPH SISPH (incompressible) | +18.6 % | +20.2 % |\n\n"
        "Later they close in on the experiment, as taichi-mps does: at T = 2.55 they lead by 4-14 %, "
        "at T = 2.95 by -3 to +7 %. So a solver of these equations that converges leads the "
        "experiment by 17-21 % at T = 1.2 (40 across). We read that as the experiment's early lag: its "
        "gate was lifted, and the release was not instantaneous. In these runs only a numerical drag "
        "brings a solver under 10 % there (the hyperviscosity at 4 times its default, below: 7.6 %). "
        "This is why the 10 % target for T <= 1.2 is not met. The item of the solver issue stays open "
        "until the target is restated for the early points.\n\n"
        "What was measured in taichi-mps. The step at courant 0.1 (0.2), the support at 2.1 l0 (3.1) or "
        "the restitution at 0.5 (0.2) move the front little (15 to 18 % ahead at T = 1.2 with the "
        "dissipation defaults before issue 8's change). The thin film at the tip ran at 1.4 times "
        "Ritter's bound 2 sqrt(g 2a) until the hyperviscosity's no-slip term was taken pairwise "
        "(docs/method.md, 'The wall terms fed a thin film'). Now the foremost particles move together, "
        "below it (test `test_dam_break_surge_runs_no_faster_than_ritter`), and the largest error came "
        "down from 15.0 %. What keeps the front back from the converged codes' lead is the wall drag of "
        "that term, not the weak compressibility (2026-12-13). At 4 times the default sound speed c0 = "
        "10 sqrt(2 g H), with the bulk viscosity and the hyperviscosity divided by 4 so that the "
        "dissipation (proportional to c0) stays the same, the front is the same to 0.3 % (largest error "
        "11.2 %), though the default run reaches Mach 0.11. Without the term (hyperviscosity 0, or its "
        "no-slip share 0) the front is 18.5-18.7 % ahead at T = 1.2. With the share 0 at 40 particles "
        "across it is 20.4 % ahead, where the default's drag, over a spacing half as thick, leaves "
        "14.2 %. Without the numerical drag, then, the front runs about a fifth ahead of the experiment "
        "at both resolutions, as the converged codes above do. With the hyperviscosity at 4 times its "
        "default the error is 7.6 %, which is also what 4 times the sound speed gives at the default "
        "coefficients (10.3, 9.6 and 7.6 % at 1.5, 2 and 4 times c0: this stronger drag). Free-slip walls "
        "give 14.6 %; the bulk viscosity at 4 times its default, 12.1 %. The term holds the first "
        "particle row to no-slip, a boundary layer a spacing thick, where the physical one here is about "
        "sqrt(nu t) = 0.3 mm. It is numerical, and its coefficient is set by the tank at rest, so it is "
        "not raised to bring the front closer. Nor is the lead the floor's friction or the scale "
        "(2026-12-14). At the experiment's own scale (a = 1.125 in, l0 = 1.43 mm) the front is the same "
        "to 0.1 % (11.1 %). A smooth-wall log-law friction on the first particle row (u/u* = "
        "ln(9.8 y u*/nu)/0.41 where y u*/nu > 11; about 200 at the tip), measured and not adopted, "
        "moved it by 0.1-0.6 % (11.0 % at that scale). The lead is early: the simulated front delayed "
        "by 0.05 in T (2 ms at the experiment's scale) is within 8.1 % at every point, and delayed by 0.1 "
        "within 5.7 %, as a release that is not instantaneous would be. No such delay is applied.\n\n"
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
                     f"layer (`pytest -m slow`) it falls to 2.5 %.")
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
    (ROOT / "docs" / "validation.md").write_text("\n".join(parts) + ("\n" + kept + "\n" if kept else ""))
    print("wrote docs/validation.md")


if __name__ == "__main__":
    main()
