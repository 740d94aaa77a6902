"""Apparent viscosity of the materials: Newtonian, or a Bingham plastic with a Mohr-Coulomb yield stress.

Bingham (Shakibaeinia & Jin 2012, eqs 9-12): tau = tau_y + mu_B gamma_dot once yielded, so the
apparent viscosity is mu = mu_B + tau_y / gamma_dot, regularised by a cap: mu <= max_viscosity.
Yield stress (Mohr-Coulomb): tau_y = c + p_s tan(phi), with p_s the particle's (non-negative)
effective pressure: the kernel-averaged total pressure less the pore-water pressure of
pore_pressure.py. gamma_dot = sqrt(2 D':D') from the deviatoric strain rate D' = D - tr(D) I / 2,
D = (grad u + grad u^T)/2 (the acoustic compression of weakly compressible particles is not shear);
grad u is the MPS gradient (eq 5) over the sand and wall neighbours, taken in the pressure-gradient
pass (pressure.py). A large cap makes the viscous term stiff; implicit_viscosity.py then integrates
it. docs/rheology.md has the exact criterion and how to choose the parameters.

Optionally (a `grain_size` d > 0) the friction grows with the inertial number I = gamma_dot d /
sqrt(p_s / rho_g), as in the mu(I) rheology of Jop, Forterre & Pouliquen (2006): the stress gains
delta_mu p_s I / (I0 + I) on top of c + p_s tan(phi) + mu_B gamma_dot: a flowing layer is the
stronger the faster it shears, the static limit unchanged. At d = 0 (the default) this term is absent
and the model is the paper's Bingham plastic.
"""
import math

import numpy as np
import taichi as ti

NEWTONIAN, BINGHAM = 0, 1
MIN_SHEAR_RATE = 1e-9       # [1/s] below which the yield term is taken at its cap


@ti.func
def inertial_viscosity(inertial, p, rate):
    """The mu(I) part of the apparent viscosity, delta_mu p I / ((I0 + I) gamma_dot) with I = gamma_dot
    d sqrt(rho_g / p): written delta_mu B p / (I0 sqrt(p) + gamma_dot B), B = d sqrt(rho_g), so that it
    is finite at p = 0. ``inertial`` = (delta_mu, B, I0) of the material (material_tables); 0 for B = 0.
    At small I it is the plastic viscosity delta_mu B sqrt(p) / I0 of the linearised law."""
    extra = 0.0
    if inertial[0] > 0.0 and inertial[1] > 0.0:
        ps = ti.max(p, 0.0)
        extra = inertial[0] * inertial[1] * ps / (inertial[2] * ti.sqrt(ps) + rate * inertial[1])
    return extra


@ti.func
def apparent_viscosity(kind, mu_b, cohesion, tan_phi, mu_max, p, grad_u, inertial):
    mu = mu_b
    if kind == BINGHAM:
        d = 0.5 * (grad_u + grad_u.transpose())
        d -= 0.5 * d.trace() * ti.Matrix.identity(float, 2)     # deviatoric: shear, not compression
        rate = ti.sqrt(2.0 * (d * d).sum())
        tau_y = cohesion + ti.max(p, 0.0) * tan_phi
        mu = mu_max
        if rate > MIN_SHEAR_RATE:
            mu = ti.min(mu_b + tau_y / rate + inertial_viscosity(inertial, p, rate), mu_max)
    return mu


def material_tables(materials):
    """Per-material arrays (kind, mu_B, c, tan phi, cap, mu(I)) in the order of the scene's materials;
    mu(I) rows are (delta_mu, d sqrt(rho_g), I0), zero where the material has no grain size."""
    kind = np.array([BINGHAM if m["rheology"] == "bingham" else NEWTONIAN for m in materials], np.int32)
    mu = np.array([m["viscosity"] for m in materials], float)
    coh = np.array([m["cohesion"] for m in materials], float)
    tan_phi = np.array([math.tan(math.radians(m["friction_angle"])) for m in materials], float)
    cap = np.array([m["max_viscosity"] if m["rheology"] == "bingham" else m["viscosity"]
                    for m in materials], float)
    inertial = np.array([inertial_row(m) for m in materials], float).reshape(len(materials), 3)
    return kind, mu, coh, tan_phi, cap, inertial


def inertial_row(m):
    """(delta_mu, d sqrt(rho_g), I0) of a Bingham material with a grain size d > 0, else zeros."""
    d = m.get("grain_size", 0.0) if m["rheology"] == "bingham" else 0.0
    if not d:
        return (0.0, 0.0, 0.0)
    return (m["friction_rise"], d * math.sqrt(m["grain_density"]), m["inertial_number_scale"])




def pore_fluid_index(names, materials):
    """Index in ``names`` of the pore fluid of the Bingham materials, -1 for dry sand; the loader has resolved each Bingham material's `pore_fluid` to one name or
    "none" (scene/load.py)."""
    for m in (materials[n] for n in names):
        if m["rheology"] == "bingham" and m.get("pore_fluid", "none") in names:
            return names.index(m["pore_fluid"])
    return -1
