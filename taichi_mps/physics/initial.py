"""Starting state: the default sound speed and the hydrostatic start.

A WC-MPS fluid at rest on an uncompressed lattice has zero pressure and falls until the equation of
state pushes back: a pressure shock that rings. The hydrostatic start instead compresses each lattice
column so that eq 3 gives the weight of the fluid above every particle, p = sum rho_k g l0, and the
tank starts in equilibrium.
"""
import math

import numpy as np

from . import inflow
from .eos import GAMMA, compression_for_pressure


def default_sound_speed(scene, particles):
    """c0 = 10 max(sqrt(2 g H), U) (CONTRACT.md), or None where that is zero."""
    g = math.hypot(*scene.gravity)
    tops = [particles.position[:, 1].max() + 0.5 * scene.spacing] if len(particles.position) else []
    tops += [e["position"][1] for e in scene.emitters]
    if particles.faces:
        bottom = min(min(a[1], b[1]) for a, b in particles.faces)
    elif len(particles.position):
        bottom = particles.position[:, 1].min() - 0.5 * scene.spacing
    else:
        bottom = min(tops) if tops else 0.0
    height = max(0.0, max(tops) - bottom) if tops else 0.0
    speeds = [inflow.peak(e["speed"]) for e in scene.emitters]
    if len(particles.velocity):
        speeds.append(float(np.linalg.norm(particles.velocity, axis=1).max()))
    c0 = 10.0 * max(math.sqrt(2.0 * g * height), max(speeds, default=0.0))
    return c0 if c0 > 0 else None


def hydrostatic_positions(pos, density, l0, gravity_y, c0, gain=1.0, gamma=GAMMA):
    """Compress each lattice column (contiguous runs of particles) so that eq 3 gives p = weight
    above; the bottom of each run stays put. ``gain`` is d(n/n0)/d(strain) of the lattice
    (kernel.vertical_compression_gain). Only for gravity along -y; otherwise a copy of pos."""
    pos = np.array(pos, float)
    if gravity_y >= 0 or len(pos) == 0:
        return pos
    g = -gravity_y
    col = np.rint(pos[:, 0] / l0 - 0.5).astype(np.int64)
    order = np.lexsort((-pos[:, 1], col))          # by column, top first
    out = pos.copy()
    start = 0
    while start < len(order):
        end = start
        while end + 1 < len(order) and col[order[end + 1]] == col[order[start]]:
            end += 1
        _compress_column(order[start:end + 1], pos, out, density, l0, g, c0, gain, gamma)
        start = end + 1
    return out


def _compress_column(idx, pos, out, density, l0, g, c0, gain, gamma):
    y = pos[idx, 1]
    runs = np.split(np.arange(len(idx)), np.nonzero(np.diff(-y) > 1.5 * l0)[0] + 1)
    for run in runs:
        ids = idx[run]                                # top first
        weight = density[ids] * g * l0
        p = np.cumsum(weight) - 0.5 * weight           # pressure at each particle centre
        ratio = compression_for_pressure(p, density[ids], c0, gamma)
        dy = l0 / (1.0 + (ratio - 1.0) / gain)
        bottom = pos[ids[-1], 1] - 0.5 * l0
        # from the bottom up: each particle sits at the middle of its compressed layer
        up = dy[::-1]
        centres = bottom + np.cumsum(up) - 0.5 * up
        out[ids[::-1], 1] = centres
