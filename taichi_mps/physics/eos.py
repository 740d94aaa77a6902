"""Tait equation of state on the particle number density (Shakibaeinia & Jin, eq 3).

p = (rho0 c0^2 / gamma) ((n / n0)^gamma - 1), gamma = 7, with rho0 the particle's own density.
Negative pressures are clipped to zero: the free-surface treatment of this solver (surface particles,
whose number density falls below n0, carry no pressure and no tension).
"""
import numpy as np
import taichi as ti

GAMMA = 7.0


@ti.func
def tait_pressure(n, n0, rho0, c0, gamma):
    ratio = n / n0
    p = rho0 * c0 * c0 / gamma * (ti.pow(ratio, gamma) - 1.0)
    return ti.max(p, 0.0)


def compression_for_pressure(p, rho0, c0, gamma=GAMMA):
    """Inverse of eq 3: n/n0 that gives pressure p (used for the hydrostatic start)."""
    return (1.0 + gamma * np.asarray(p) / (rho0 * c0 * c0)) ** (1.0 / gamma)
