"""The mu(I) option of the sand (a `grain_size`, rheology.py): its apparent viscosity is the law of Jop,
Forterre & Pouliquen (2006), and a layer flowing down an incline keeps Bagnold's profile."""
import math

import numpy as np
import pytest
import taichi as ti

from taichi_mps import validation as V
from taichi_mps.physics.rheology import BINGHAM, apparent_viscosity, material_tables


@ti.kernel
def _stress(p: float, rate: float, mu_b: float, c: float, tan_phi: float, cap: float, rise: float,
            b: float, i0: float) -> float:
    """mu gamma_dot of the apparent viscosity in simple shear du/dy = rate (so gamma_dot = rate)."""
    grad_u = ti.math.mat2([[0.0, rate], [0.0, 0.0]])
    return apparent_viscosity(BINGHAM, mu_b, c, tan_phi, cap, p, grad_u, ti.math.vec3(rise, b, i0)) * rate


def test_apparent_viscosity_is_the_mu_of_i_law(ti_session):
    """tau = c + p (tan phi + delta_mu I / (I0 + I)) + mu_B gamma_dot with I = gamma_dot d sqrt(rho_g
    / p), from the quasi-static limit (I << I0: the linearised plastic viscosity delta_mu d
    sqrt(rho_g p) / I0) to the rapid one (I >> I0: the friction tends to tan phi + delta_mu); the
    paper's Bingham plastic without a grain size; finite at zero pressure; the cap still rules."""
    d, rho_g, rise, i0, tan_phi, mu_b, c = 1e-3, 2650.0, 0.26, 0.28, math.tan(math.radians(30.0)), 0.1, 2.0
    b = d * math.sqrt(rho_g)
    for p, rate in ((200.0, 5.0), (200.0, 0.05), (50.0, 2000.0), (1000.0, 30.0)):
        inertial = rate * d / math.sqrt(p / rho_g)
        exact = c + p * (tan_phi + rise * inertial / (i0 + inertial)) + mu_b * rate
        assert _stress(p, rate, mu_b, c, tan_phi, 1e9, rise, b, i0) == pytest.approx(exact, rel=1e-5)
        bingham = c + p * tan_phi + mu_b * rate
        assert _stress(p, rate, mu_b, c, tan_phi, 1e9, 0.0, 0.0, i0) == pytest.approx(bingham, rel=1e-5)
    slow = _stress(200.0, 1e-3, 0.0, 0.0, 0.0, 1e9, rise, b, i0)      # the rate-dependent part alone
    assert slow / 1e-3 == pytest.approx(rise * b * math.sqrt(200.0) / i0, rel=1e-3)
    assert _stress(0.0, 5.0, mu_b, c, tan_phi, 1e9, rise, b, i0) == pytest.approx(c + mu_b * 5.0, rel=1e-5)
    assert _stress(200.0, 5.0, mu_b, c, tan_phi, 10.0, rise, b, i0) == pytest.approx(50.0, rel=1e-5)


def test_material_tables_carry_the_grain_parameters():
    """(delta_mu, d sqrt(rho_g), I0) for a Bingham material with a grain size; zeros without one and
    for a Newtonian material (a grain size there is ignored)."""
    base = {"rheology": "bingham", "viscosity": 0.1, "cohesion": 0.0, "friction_angle": 30.0,
            "max_viscosity": 1e4, "grain_size": 0.0, "grain_density": 2650.0, "friction_rise": 0.26,
            "inertial_number_scale": 0.28}
    sand = dict(base, grain_size=5e-4)
    water = dict(base, rheology="newtonian", grain_size=5e-4)
    rows = material_tables([base, sand, water])[5]
    assert np.allclose(rows[0], 0.0) and np.allclose(rows[2], 0.0)
    assert rows[1] == pytest.approx([0.26, 5e-4 * math.sqrt(2650.0), 0.28])


def _check_incline(r, rms, surface):
    profile = ", ".join(f"{u:.3f}" for u in r["u"])
    exact = ", ".join(f"{u:.3f}" for u in r["exact"])
    assert r["rms_error"] < rms, f"profile {profile} m/s against Bagnold's {exact}"
    assert abs(r["surface_error"]) < surface, f"surface speed {r['surface_error']:+.1%} from Bagnold's"


def test_incline_keeps_bagnolds_profile(ti_session, tmp_path):
    """scenes/granular_incline.toml at 1 mm (10 particles deep, 0.5 s, 20 s): started at Bagnold's
    profile, the layer keeps it, within 5 % of the surface speed in the mean square over depth and 4 %
    at the surface. Measured 2026-12-14: 3.1 % and -1.0 % (the bed's row 15 % fast, the rest within
    7 %; steady from 0.1 s to 1 s). Controls, started at the same profile: with friction_rise 0.24 instead of 0.26 (a friction
    1 % lower at this I) the surface speeds up by 6.7 % in 0.5 s, with 0.28 it slows by 12 %, and without a
    grain size (the paper's Bingham, mu_B = 0) the layer accelerates to 2.8 times its speed."""
    _check_incline(V.granular_incline(tmp_path, ["scene.spacing=0.001"]), 0.05, 0.04)


@pytest.mark.slow
def test_incline_keeps_bagnolds_profile_at_half_a_millimetre(ti_session, tmp_path):
    """The same at the scene's 0.5 mm (20 particles deep, 1 minute): measured 2026-12-14 at 2.4 %
    and -3.6 %; here the whole layer slows by about 4 % in 0.5 s, a friction about 0.002 too high
    (docs/rheology.md, Validation)."""
    _check_incline(V.granular_incline(tmp_path, []), 0.05, 0.05)
