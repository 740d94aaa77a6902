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


def test_bagnold_reference_and_profile_exponent():
    """validation's Bagnold reference: mu(I) of its inertial number is tan(theta); no steady flow
    outside (tan phi, tan phi + delta_mu); the fitted exponent reads 1.5 on Bagnold's profile and 2 on
    a Newtonian film's parabola."""
    m = {"friction_angle": 20.0, "friction_rise": 0.26, "inertial_number_scale": 0.28, "grain_size": 1e-3,
         "grain_density": 2650.0, "density": 1500.0}
    theta = math.radians(25.0)
    inertial = V.bagnold_inertial_number(theta, m)
    assert V.inertial_friction(inertial, m) == pytest.approx(math.tan(theta), rel=1e-12)
    for steep in (15.0, 35.0):
        with pytest.raises(ValueError):
            V.bagnold_inertial_number(math.radians(steep), m)
    with pytest.raises(ValueError):
        V.bagnold_inertial_number(theta, dict(m, grain_size=0.0))
    y = (np.arange(10) + 0.5) / 1000.0
    u = V.bagnold_velocity(y, 0.01, theta, m, 9.81)
    assert u[-1] == pytest.approx(2 / 3 * inertial / 1e-3 * math.sqrt(1500 * 9.81 * math.cos(theta) / 2650)
                                  * (0.01 ** 1.5 - 0.0005 ** 1.5), rel=1e-9)
    assert V.profile_exponent(y, u, 0.01) == pytest.approx(1.5, abs=0.01)
    assert V.profile_exponent(y, 3.0 * (2 * 0.01 * y - y ** 2), 0.01) == pytest.approx(2.0, abs=0.01)


def _incline(tmp_path, theta, spacing):
    return V.granular_incline(tmp_path, [f"scene.spacing={spacing}"], angle=theta)


def _check_friction(r, theta):
    """The friction the kept profile implies within 0.004 of mu(I), 1 % of tan(theta)."""
    profile = ", ".join(f"{u:.3f}" for u in r["u"])
    exact = ", ".join(f"{u:.3f}" for u in r["exact"])
    assert abs(r["friction_error"]) < 0.004, \
        (f"at {theta:g} deg the profile ({profile} m/s against Bagnold's {exact}) implies a friction "
         f"{r['friction_error']:+.4f} off mu(I)")


# Measured 2026-12-14 (friction excess, profile exponent; surface speed against Bagnold's): at 1 mm
# 25 deg -0.0021, 1.71 (-1.0 %; 0.266 m/s), 22 deg -0.0002, 1.93 (-6.5 %; 0.076 m/s); at 0.5 mm
# 25 deg +0.0022, 1.47 (-3.6 %), 22 deg +0.0027, 1.54 (-9.3 %). A Newtonian film's parabola: 2.0.
# At 1 mm, ten particles deep, the bed's row runs 15 % fast and the exponent is not resolved; at
# 0.5 mm it is Bagnold's 3/2. Controls at 25 deg and 1 mm, started at the profile of friction_rise
# 0.26 and measured against it: run with 0.24 (a friction 1.7 % lower) the profile implies -0.0071,
# caught; with 0.28 +0.0029, within the bound (the model's own error is +-0.003, so the test resolves
# a friction error of about 2 %); without a grain size (the paper's Bingham, mu_B = 0) -0.066, the
# surface at 2.8 times its speed after 0.5 s. At 28 deg (0.75 m/s) the rows break up within 0.3 s
# and the layer runs slow (docs/method.md, "A layer under sustained shear"): the cases stay below.
@pytest.mark.parametrize("theta", [22.0, 25.0])
def test_incline_keeps_the_friction_of_mu_of_i(ti_session, tmp_path, theta):
    """scenes/granular_incline.toml at 1 mm (10 particles deep, 0.5 s, 20 s a case): started at
    Bagnold's profile, the layer keeps the friction of mu(I)."""
    _check_friction(_incline(tmp_path, theta, 0.001), theta)


@pytest.mark.slow
@pytest.mark.parametrize("theta", [22.0, 25.0])
def test_incline_keeps_bagnolds_profile(ti_session, tmp_path, theta):
    """The same at the scene's 0.5 mm (20 particles deep, 1 minute a case), and the profile's shape is
    Bagnold's: u = A (H^n - (H - y)^n) with n within 0.15 of 3/2 (a parabola has 2)."""
    r = _incline(tmp_path, theta, 0.0005)
    _check_friction(r, theta)
    assert abs(r["exponent"] - 1.5) < 0.15, f"at {theta:g} deg the profile's exponent is {r['exponent']:.2f}"
