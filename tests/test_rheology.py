"""Viscous solvers and the Bingham plastic: implicit and explicit viscosity agree on Poiseuille flow,
a Bingham channel flows as a plug of the analytical half-width and speed, and a dry sand column
collapses to the runout of the experiments and comes to rest."""
import numpy as np
import pytest

from taichi_mps import validation as V


def test_implicit_viscosity_matches_poiseuille(ti_session, tmp_path):
    r = V.poiseuille(tmp_path, ["scene.spacing=0.002", 'solver.viscous_solver="implicit"'])
    assert r["L2_error"] < 0.02, f"L2 error {r['L2_error']:.2%} of the peak"


def _check_bingham(r, width_tolerance):
    assert abs(r["plug_speed_error"]) < 0.05, f"plug speed {r['plug_speed_error']:+.1%} from the analytical"
    assert abs(r["plug_width_error"]) < width_tolerance, f"plug half-width {r['plug_width_error']:+.1%}"
    assert r["plug_rigidity"] < 0.01, "the plug is not rigid"
    # outside the plug the profile is the parabola of a Newtonian fluid of viscosity mu_B
    from taichi_mps.validation import bingham_profile
    shear = r["s"] > r["y_p"] + 0.002
    exact = bingham_profile(r["s"][shear], r["y_p"], r["u_plug"], r["rho_g"], r["mu_b"])
    assert np.sqrt(np.mean((r["u"][shear] - exact) ** 2)) < 0.05 * r["u_plug"]


def test_bingham_channel_plug(ti_session, tmp_path):
    """Bingham plane Poiseuille (phi = 0, c = tau_y), Bn = 2.2: the plug half-width y_p = tau_y/(rho g)
    and speed rho g (h - y_p)^2 / (2 mu_B) from the fit of the measured profile. The speed holds the
    issue's 5 %; the half-width, four particles wide, comes out 10 % narrow: the shear rate taken at
    each particle from its neighbours on both sides smears the yield surface over about one spacing
    (docs/rheology.md), hence the 12 % bound here (issue 4 asks 5 %)."""
    r = V.bingham_channel(tmp_path, ["materials.paste.cohesion=0.2"])
    _check_bingham(r, 0.12)


@pytest.mark.slow
@pytest.mark.parametrize("cohesion", [0.2, 0.3])
def test_bingham_channel_plug_converged(ti_session, tmp_path, cohesion):
    """The same at 80 particles across (l0 = 0.25 mm, 10,000 steps, 10-20 minutes each), Bn = 2.2 and
    7.5 (y_p = 0.4 and 0.6 h), against the issue's 5 % on the half-width: measured 2026-12-13 at
    -0.4 % and -2.2 % (speed -1.8 % and -2.6 %); at 20 and 40 across -10 / -19 % and -3.5 / -7.6 %."""
    r = V.bingham_channel(tmp_path, [f"materials.paste.cohesion={cohesion}", "scene.spacing=0.00025"])
    _check_bingham(r, 0.05)


def test_granular_collapse_runout_and_rest(ti_session, tmp_path):
    """Dry column collapse, a = 2, 10 particles across: runout (L - L0)/L0 within 20 % of Lube et al.
    (2005), 1.2 a = 2.4, and the deposit at rest: no speed above 1 % of sqrt(g H) at the end
    (8 sqrt(H/g), validation.COLLAPSE_END). -10.8 %, at rest (0.46 %) since the yield pressure
    takes p + q (2026-12-25; +19.5 % before, with the yield on p alone)."""
    r = V.granular_collapse(tmp_path, 2.0)
    assert abs(r["error"]) < 0.20, f"runout {r['runout']:.2f} against {r['expected']:.2f}"
    assert r["rest_ratio"] < 0.01, f"still moving at {r['rest_ratio']:.1%} of sqrt(gH)"
    # the experiments leave about 1.1 L0 at the wall; a liquid would spread into a film
    assert r["deposit_height"] > 0.5, f"the column flattened to {r['deposit_height']:.2f} L0"


def test_settling_times_of_a_collapse_history():
    """validation.settling_times: the front's last arrival within the tolerance of its final place, and
    the last fall of the largest speed below the rest speed; nan while the last output still moves."""
    t = np.arange(8) * 0.1
    front = [0.10, 0.20, 0.30, 0.395, 0.41, 0.398, 0.40, 0.40]
    speed = [0.0, 1.0, 0.5, 0.005, 0.02, 0.004, 0.003, 0.002]     # a late avalanche at t = 0.4
    stop, rest = V.settling_times(t, front, speed, 0.005, 0.01)
    assert stop == pytest.approx(0.5) and rest == pytest.approx(0.5)
    _, rest = V.settling_times(t, front, speed[:-1] + [0.02], 0.005, 0.01)
    assert np.isnan(rest)


# Judged at 8 sqrt(H/g) (validation.COLLAPSE_END), by when every deposit has come to rest. Measured
# 2026-12-25 at 20 across (validation.COLLAPSE_FINE), since the yield pressure takes p + q, the
# walls mirroring the particle's own, and the slip response is taken along the faces: runouts -11.0,
# -3.6, +8.4, +1.5, -5.5 % for a = 0.5, 1, 2, 4, 8, every deposit at rest (0.39-0.70 % of sqrt(gH)
# at the end). Before, with the yield on p alone: -2.9, -7.8, +23.8, +2.9, +0.8 %, a = 2 past the
# bound in three runs. At 10 across the runouts are -13.8, -12.2, -10.8, -10.4, -16.4 % for a = 0.5
# to 8, at 0.46-0.98 % and a = 8 at 2.06 %, not at rest (docs/validation.md has both resolutions;
# docs/rheology-investigations.md, "The yield on p + q, adopted").
# Aspect ratios that do not yet hold, with the reason (strict xfail), and those within a few per cent
# of a bound, where a run may land on either side (not strict).
COLLAPSE_SHORTFALLS = {}
COLLAPSE_AT_TOLERANCE = set()


def with_shortfalls(values, shortfalls, at_tolerance=(), raises=None):
    """The values as test parameters, those in ``shortfalls`` marked xfail with their reason: strict,
    unless the value is ``at_tolerance`` (a run may land on either side of the bound)."""
    return [pytest.param(v, marks=pytest.mark.xfail(strict=v not in at_tolerance, raises=raises,
                                                    reason=shortfalls[v]))
            if v in shortfalls else v for v in values]


@pytest.mark.slow
@pytest.mark.parametrize("aspect", with_shortfalls((0.5, 1.0, 2.0, 4.0, 8.0), COLLAPSE_SHORTFALLS,
                                                   COLLAPSE_AT_TOLERANCE))
def test_granular_collapse_aspect_ratios(ti_session, tmp_path, aspect):
    """The aspect ratios of Lajeunesse et al. (2005) and Lube et al. (2005), at the documented
    resolution (validation.COLLAPSE_FINE, 20 across: 2, 1, 3, 7 and 20 minutes for a = 0.5 to 8 on two
    cores)."""
    r = V.granular_collapse(tmp_path, aspect, across=V.COLLAPSE_FINE)
    assert abs(r["error"]) < 0.20, f"runout {r['runout']:.2f} against {r['expected']:.2f}"
    assert r["rest_ratio"] < 0.01, f"still moving at {r['rest_ratio']:.1%} of sqrt(gH)"


# A bed of saturated sand under still water (scenes/sand_bed_underwater.toml, 10 particles deep at
# 5 mm). Its effective pressure, the total pressure less the pore water's, is what its yield stress
# rests on, and it must carry the bed's buoyant weight. Until the no-slip mirror reversed only the
# velocity along a wall's face, the mirror's normal part was a viscous dashpot at the floor that, at
# the sand's capped viscosity, carried 20-31 % of that weight at 5 mm (36-54 % at 1 cm): the bed's
# effective pressure read 0.69-0.80 of the buoyant weight at 5 mm, and 0.95-0.98 with the mirror along
# the face (docs/rheology-investigations.md, "A sand bed at rest"). The top probe lies two spacings
# under the bed's surface, where 0.4 % of the total pressure (the water tank's own error) is 5 % of
# the effective.
BED_PRESSURE_TOLERANCE = 0.10


def _assert_bed_carries_its_weight(r):
    assert len(r["effective_pressures"]) == 3
    for p in r["effective_pressures"]:
        assert abs(p["error"]) < BED_PRESSURE_TOLERANCE, \
            f"effective pressure {p['measured']:.1f} Pa against {p['expected']:.1f} at {p['depth']:.3f} m"


def test_nearest_start_distance_reads_a_shift_whatever_the_numbering():
    """A lattice renumbered and shifted by 0.1 l0 reads 0.1 everywhere; a particle moved 0.7 l0 along
    a row reads 0.3, its distance to the next lattice site."""
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(4.0)), -1).reshape(-1, 2)
    now = g[np.random.default_rng(1).permutation(len(g))] + [0.1, 0.0]
    assert np.allclose(V.nearest_start_distance(g, now), 0.1)
    moved = g.copy()
    moved[7, 0] += 0.7
    d = V.nearest_start_distance(g, moved)
    assert d[7] == pytest.approx(0.3) and np.allclose(np.delete(d, 7), 0.0)


def test_sand_bed_under_water_carries_its_buoyant_weight(ti_session, tmp_path):
    """The bed's effective pressure at three depths against (rho_s - rho_w) g (h - y), over 0.1-0.3 s
    (it settles within 0.02 s of the hydrostatic start): within BED_PRESSURE_TOLERANCE."""
    r = V.sand_bed_at_rest(tmp_path, ["scene.end_time=0.3"])
    _assert_bed_carries_its_weight(r)


@pytest.mark.slow
def test_sand_layer_under_water_stays_at_rest(ti_session, tmp_path):
    """Issue 4: the bed under 0.1 m of water for 2 s (34k steps, about four minutes): no sand particle
    ends more than half a spacing from a place a sand particle held at t = 0, at any snapshot
    (validation.nearest_start_distance: particles are renumbered as they are sorted), its largest
    speed below 1 % of sqrt(g H), and its effective pressure carrying its buoyant weight."""
    r = V.sand_bed_at_rest(tmp_path)
    assert r["time"][-1] == pytest.approx(2.0)
    assert r["max_moved"] < 0.5, f"a sand particle moved {r['max_moved']:.2f} l0"
    assert r["max_speed_ratio"] < 0.01, f"sand moved at {r['max_speed_ratio']:.2%} of sqrt(gH)"
    _assert_bed_carries_its_weight(r)


def _heap_profile(angle, plateau_dips=()):
    """Columns 5 mm wide of a heap 6 cm high with flanks at ``angle`` deg and a summit plateau eight
    columns wide; ``plateau_dips`` lowers plateau columns (index into the plateau, depth in m)."""
    l0, top = 0.005, 0.06
    run = top / np.tan(np.radians(angle))
    xc = np.arange(0.0, 2 * run + 8 * l0, l0) + 0.5 * l0
    centre = xc.mean()
    h = np.clip(top - (np.abs(xc - centre) - 4 * l0) * np.tan(np.radians(angle)), 0.0, top)
    plateau = np.nonzero(h >= top)[0]
    for k, depth in plateau_dips:
        h[plateau[k]] -= depth
    keep = h > 0.0
    return xc[keep], h[keep]


@pytest.mark.parametrize("angle", [25.0, 35.0])
def test_flank_measure_recovers_a_known_slope_past_a_dipping_plateau(angle):
    """The flank fit (validation.profile_flanks) on an exact heap profile: the slope to 0.5 deg, also
    when plateau columns next to the summit dip to 65 % of its height (a band fit of 20-80 % on either
    side of the highest column takes such a dip in and is off by degrees)."""
    xc, h = _heap_profile(angle)
    for side in V.profile_flanks(xc, h):
        assert side == pytest.approx(angle, abs=0.5)
    xc, h = _heap_profile(angle, plateau_dips=((1, 0.021), (6, 0.021)))
    for side in V.profile_flanks(xc, h):
        assert side == pytest.approx(angle, abs=0.5)
    assert np.isnan(V.profile_flanks(xc[:3], h[:3])[0])     # fewer than three columns: nan


@pytest.mark.parametrize("l0", [0.005, 0.0025])
def test_shape_exponent_tells_a_cone_from_a_yield_stress_dome(l0):
    """validation.profile_shape_exponents on lattice heaps 7 cm high on a 30 cm base (column heights in
    whole rows, as a run's are): a cone gives h ~ s^1 and Nye's dome of a constant yield stress, h^2
    proportional to s, gives s^0.5, each flank to 0.12 (the rows bias a cone low by up to 0.11 at
    5 mm), and every cone flank reads at least 0.3 above every dome flank."""
    half, top = 0.15, 0.07
    x, y = (a.ravel() for a in np.meshgrid(np.arange(0.5, 2 * half / l0) * l0, np.arange(0.5, 40) * l0))
    s = half - np.abs(x - half)
    read = {}
    for shape, exponent in (("cone", 1.0), ("dome", 0.5)):
        h = top * (s / half if shape == "cone" else np.sqrt(s / half))
        xc, hc = V.column_profile(np.column_stack([x, y])[y < h], l0)
        assert hc.max() == pytest.approx(top, abs=l0)
        read[shape] = V.profile_shape_exponents(xc, hc, l0)
        for n in read[shape]:
            assert n == pytest.approx(exponent, abs=0.12)
    assert min(read["cone"]) - max(read["dome"]) > 0.3
    assert all(np.isnan(V.profile_shape_exponents(xc[:3], hc[:3], l0)))


def test_the_heap_is_its_contiguous_body():
    """validation.contiguous_body keeps the heap and drops grains resting apart from it: a lattice
    heap at 30 deg with one grain hanging 6 spacings above the ground just beyond its toe (which alone
    spoils that flank's fit) and one lying 5 spacings beyond its foot."""
    l0, slope = 0.005, np.tan(np.radians(30.0))
    x, y = (a.ravel() for a in np.meshgrid(np.arange(0.5, 60) * l0, np.arange(0.5, 12) * l0))
    keep = y < slope * (0.150 - np.abs(x - 0.150)) + 0.5 * l0
    heap = np.column_stack([x[keep], y[keep]])
    toe = heap[heap[:, 0] == heap[:, 0].max()].max(axis=0)
    strays = np.array([[toe[0] + 2.5 * l0, toe[1] + 6.0 * l0], [heap[:, 0].max() + 5.0 * l0, 0.5 * l0]])
    pos = np.vstack([heap, strays])
    body = V.contiguous_body(pos, l0)
    assert body[:len(heap)].all() and not body[len(heap):].any()
    spoilt = V.flank_angles(pos, l0)[1]
    assert np.isnan(spoilt) or abs(spoilt - 30.0) > 5.0
    for side in V.flank_angles(pos[body], l0):
        assert side == pytest.approx(30.0, abs=3.0)
    assert V.contiguous_body(np.zeros((0, 2)), l0).size == 0


# 2026-12-14, with the surface floor normal to the slope: phi = 25 stands at 24.2 deg (flanks 22.7 / 26.3,
# 20.5 / 27.3), phi = 35 at 31.6 (31.0 / 32.2, 32.0 / 31.1), 0.4 deg outside the bound; two more pours
# (inlets 2 and 3 um off) gave 31.5 / 35.2 and 36.1 / 34.2, a mean of 34.2: the four pours average 32.9.
# With the vertical overburden as the floor 22.6 and 36.9 (docs/rheology.md). At 2.5 mm the same pours
# stand at 21.1 (phi = 25, outside the bound) and 33.4 (phi = 35): the finer spacing moves the shortfall
# from one angle to the other, so the test stays at the scene's 5 mm (docs/make_repose_figure.py).
# 2026-12-25, with the implicit solve started from the last step's acceleration (results move at the
# rounding level): phi = 35 stands at 34.6 (33.9 / 35.0, 33.0 / 36.4), phi = 25 at 22.8 (23.9 / 16.7,
# 23.7 / 26.9), one flank 8.3 deg low; two more pours 22.8 / 22.6 and 26.2 / 23.4, and the same two
# pours with the solve started from u^n 26.1 / 22.1 and 21.8 / 28.4: the means hold, a single flank
# sometimes misses the 6 deg, so both angles are on the bound.
# 2026-12-25, the walls' no-slip mirror along the face only (docs/method.md): phi = 35 at 35.1 (36.1 /
# 30.2, 35.2 / 38.7), within the bound; phi = 25 at 19.8 (22.7 / 16.6, 20.1 / 19.7), 5.2 deg low: its
# toes run out along the floor past the 25 deg lines, where before the floor's normal dashpot held
# them. phi = 25 now fails by more than its scatter (22.8-24.6 in four sets before), a strict xfail.
# Since the yield pressure takes p + q and the slip response is taken along the faces (2026-12-25):
# phi = 25 at 24.4 (26.2 / 27.5, 20.1 / 23.8), phi = 35 at 35.8 (38.0 / 36.7, 35.6 / 32.8), both
# within the bound (docs/rheology-investigations.md, "The yield on p + q, adopted").
REPOSE_SHORTFALLS = {}
REPOSE_AT_TOLERANCE = set()


@pytest.mark.slow
@pytest.mark.parametrize("phi", with_shortfalls((25.0, 35.0), REPOSE_SHORTFALLS, REPOSE_AT_TOLERANCE))
def test_poured_heap_stands_at_the_friction_angle(ti_session, tmp_path, phi):
    """Angle of repose (issue 4): sand poured slowly onto a floor (scenes/sand_heap.toml at its own 5 mm
    spacing, two pours whose inlets differ by a micrometre, 3-6 minutes each) builds heaps whose flanks
    lie on average within 3 degrees of phi; a single flank scatters by 2-3 deg from pour to pour
    (docs/rheology.md), so each is held to 6."""
    _heap_flanks_near_phi(V.repose_runs(tmp_path, phi)["flanks"], phi, "dry")


def _heap_flanks_near_phi(flanks, phi, where):
    """The repose criterion of issue 4: every flank measured, their mean within 3 degrees of phi and
    each flank within 6."""
    text = ", ".join(f"{a:.1f}" for a in flanks)
    assert all(np.isfinite(flanks)), f"a flank of the {where} heap could not be measured: {text}"
    mean = float(np.mean(flanks))
    assert abs(mean - phi) < 3.0, f"the {where} heap's flanks at {text} deg, mean {mean:.1f}, for phi = {phi:g}"
    for a in flanks:
        assert abs(a - phi) < 6.0, f"a flank of the {where} heap at {a:.1f} deg for phi = {phi:g} ({text})"


# The numbers in the reasons: one pour each (2026-12-24, since submerged sand pushing through the water
# sets no sand surface), the scene's run on to 6 s with snapshots every 0.25 s; the output times move the
# steps, so the test's own 4 s run is another sample (docs/rheology-investigations.md, "The plume's sand
# surface, and the bundled discharge re-measured"). Before that change: 33.8 / 38.7 and 29.7 / 37.2 at
# phi = 25, 52.3 / 46.2 and 39.6 / 34.8 at phi = 35 (4 s, 6 s). The scene's phi = 30 (2026-12-15):
# 14.0 / 30.3 and 24.9 / 36.5 at 4 s, 32.5 / 37.8 and 23.3 / 33.5 at 6 s.
# Not strict: the flank fit under water swings by 10-25 deg from pour to pour (a second phi = 25 pour, its
# inlet 1 um off, 2026-12-25: 34.5 / 37.4 at 4 s). At 2.5 mm one phi = 25 pour reads 20.6 / 27.7 at 4 s and
# 23.7 / 25.3 at 6 s, within the bound throughout; phi = 35 there reads 41.6 / 17.8 at 4 s (2026-12-25),
# not within it, so the finer spacing is not the cure and the test stays at 5 mm
# (docs/rheology-investigations.md, "The poured heap under water at 2.5 mm").
UNDERWATER_REPOSE_SHORTFALLS = {
    25.0: "issue 4: under water the phi = 25 heap stands at 30.1 / 39.4 deg at 4 s, its right flank still "
          "sliding at 3 cm/s (2026-12-25, the yield on p + q; before 25.5 / 36.6, and 15.8 / 34.4; "
          "docs/rheology.md)",
    35.0: "issue 4: under water the phi = 35 heap stands at 29.6 / 29.0 deg at 4 s, at rest, a peak with a "
          "clump at its left toe and a long right tail (2026-12-25, the yield on p + q; before 36.6 / 44.2, "
          "and 47.4 / 40.6; docs/rheology.md)"}
UNDERWATER_REPOSE_AT_TOLERANCE = {25.0, 35.0}


@pytest.mark.slow
@pytest.mark.parametrize("phi", with_shortfalls((25.0, 35.0), UNDERWATER_REPOSE_SHORTFALLS,
                                                UNDERWATER_REPOSE_AT_TOLERANCE, raises=AssertionError))
def test_poured_heap_under_water_stands_at_the_friction_angle(ti_session, tmp_path, phi):
    """The same under water (issue 4): scenes/sand_pile_underwater.toml at phi = 25 and 35, 5 mm, one
    pour each (20-40 minutes on two cores): the heap's mean flank within 3 degrees of phi and each
    flank within 6, as for the dry heap. The gentler guard of the submerged strength is the slope test
    below."""
    r = V.repose(tmp_path, phi, scene_name="sand_pile_underwater")
    _heap_flanks_near_phi([r["left"], r["right"]], phi, "submerged")


# 2026-12-15, with the corrected gradient of submerged sand: phi = 25 comes to rest at 25.9 / 24.3 deg,
# phi = 35 at 35.6 / 34.2 (with eq 5, 2026-12-14: 25.8 / 24.7 and 33.4 / 35.0; with the vertical overburden
# as the floor 26.6 / 26.0 and 37.3 / 38.1, outside the bound; docs/rheology.md). 2026-12-24, once sand
# pushing through the water sets no sand surface: 24.4 / 24.4 and 35.6 / 34.2. Since the yield pressure
# takes p + q and the slip response is taken along the faces (2026-12-25): 25.4 / 27.1 and 32.9 / 36.9.
SUBMERGED_SLOPE_SHORTFALLS = {}


@pytest.mark.slow
@pytest.mark.parametrize("phi", with_shortfalls((25.0, 35.0), SUBMERGED_SLOPE_SHORTFALLS))
def test_submerged_slope_slumps_to_the_friction_angle(ti_session, tmp_path, phi):
    """Under water the sand's strength is its buoyant weight's (issue 4): a submerged wedge 5 degrees
    steeper than phi (scenes/sand_slope_underwater.toml, 5 mm, 3 s) fails and comes to rest with both
    flanks within 3 degrees of phi (the dry one runs past phi: below). With the total pressure it
    stands (34.1 / 35.6 deg for phi = 30, 2026-12-13) and this fails."""
    _slope_at_rest_near_phi(V.slope_slump(tmp_path, phi), phi, "submerged")


# 2026-12-14, with the surface floor normal to the slope: the dry slump runs past phi, at 26 cm/s at
# 0.25 s from 40 deg, and stops at 22.3 / 21.9 deg for phi = 25 and 32.6 / 31.4 for phi = 35 (with the
# plastic viscosity at 1 Pa s instead of 0.1: 33.5 / 32.8). With the vertical overburden as the floor,
# 23.8 / 23.3 and 38.4 / 36.1 (docs/rheology.md).
# Measured 2026-12-25 since the walls' no-slip mirror reverses only the velocity along a face: 23.7 /
# 23.1 deg for phi = 25, 32.1 / 32.3 for phi = 35 (before, with the mirror's normal part a viscous
# dashpot at the floor: 22.3 / 21.9 and 32.6 / 31.4). Since the yield pressure takes p + q and the
# slip response is taken along the faces (2026-12-25): 23.7 / 24.5 and 34.1 / 34.0.
DRY_SLOPE_SHORTFALLS = {}
DRY_SLOPE_AT_TOLERANCE = set()


@pytest.mark.slow
@pytest.mark.parametrize("phi", with_shortfalls((25.0, 35.0), DRY_SLOPE_SHORTFALLS, DRY_SLOPE_AT_TOLERANCE,
                                                raises=AssertionError))
def test_dry_slope_slumps_to_the_friction_angle(ti_session, tmp_path, phi):
    """The same wedge in air (the scene's water left out): the sand's strength apart from the pour of
    the repose test and apart from the water, so that a shortfall of the submerged test can be told
    from one of the slump itself."""
    _slope_at_rest_near_phi(V.slope_slump(tmp_path, phi, submerged=False), phi, "dry")


def _slope_at_rest_near_phi(r, phi, where):
    flanks = f"{r['left']:.1f} and {r['right']:.1f}"
    for a in (r["left"], r["right"]):
        assert abs(a - phi) < 3.0, f"the {where} slope's flanks came to rest at {flanks} deg for phi = {phi:g}"
    assert r["max_speed"] < 0.02, f"the {where} slope still moves at {r['max_speed']:.3f} m/s ({flanks} deg)"


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="issue 4: under water a 55 deg wedge (phi = 30) is still slumping at 1.5 s, "
                   "with flanks at 39.8 / 27.9 deg at 2.6 cm/s (2026-12-25, the yield on p + q; 41.5 / "
                   "39.6 on 12-15, 32.8 / 32.4 deg by 3 s), where the same wedge in air is down to 3.3 cm "
                   "and 21-25 deg by 1 s (with eq 5 it stopped at 5.9 cm by 0.5 s; docs/rheology.md)")
def test_steep_submerged_wedge_slumps_below_phi_plus_three(ti_session, tmp_path):
    """A submerged wedge far steeper than phi (55 deg on a 12 cm base, phi = 30, 1.5 s at 5 mm) must
    fail and come down to phi or below: a collapse may run out past the angle of repose (in air this
    one ends at 21-25 deg), but no flank may stay more than 3 degrees steeper than phi. The gentle
    wedge of the test above, 5 degrees over phi, does not tell a slope that slumps from one that
    barely moves."""
    r = V.slope_slump(tmp_path, 30.0, excess=25.0, half_base=0.06, overrides=["scene.end_time=1.5"])
    for a in (r["left"], r["right"]):
        assert a < 33.0, f"the steep submerged wedge stopped at {r['left']:.1f} and {r['right']:.1f} deg"
