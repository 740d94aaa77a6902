"""Starting state: the default sound speed and the hydrostatic start.

A WC-MPS fluid at rest on an uncompressed lattice has zero pressure and falls until the equation of
state pushes back: a pressure shock that rings. The hydrostatic start instead compresses each lattice
column so that eq 3 gives the weight of the fluid above every particle, p = sum rho_k g l0, and the
tank starts in equilibrium. The wall and dummy particles beside and below the fluid are compressed
with it (`hydrostatic_walls`): a fluid particle counts its wall neighbours in its number density, and
with the walls left at the lattice spacing the row on a floor started at 69 % of its pressure and the
column beside a side wall at 73 % (a tank at 10 mm), a pressure shock at every wall.
"""
import math

import numpy as np

from . import inflow
from .eos import GAMMA, compression_for_pressure

REACH = 4               # of l0, across and along: a wall particle farther from every compressed run
#                         than this (beyond the support and the wall layers) stays put


def lattice_column(x, l0):
    """The index of the lattice column (one spacing wide, centres at (k + 1/2) l0) holding each x."""
    return np.rint(np.asarray(x) / l0 - 0.5).astype(np.int64)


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


def hydrostatic_start(pos, density, l0, gravity_y, c0, gain=1.0, gamma=GAMMA):
    """Compress each lattice column (contiguous runs of particles) so that eq 3 gives p = weight
    above; the bottom of each run stays put. ``gain`` is d(n/n0)/d(strain) of the lattice
    (kernel.vertical_compression_gain). Only for gravity along -y; otherwise a copy of pos. Returns
    the positions and the runs compressed, (column, bottom face, original centres, compressed
    centres, bottom layer thickness) each, centres from the bottom up, for hydrostatic_walls."""
    pos = np.array(pos, float)
    runs = []
    if gravity_y >= 0 or len(pos) == 0:
        return pos, runs
    g = -gravity_y
    col = lattice_column(pos[:, 0], l0)
    order = np.lexsort((-pos[:, 1], col))          # by column, top first
    out = pos.copy()
    start = 0
    while start < len(order):
        end = start
        while end + 1 < len(order) and col[order[end + 1]] == col[order[start]]:
            end += 1
        runs += _compress_column(int(col[order[start]]), order[start:end + 1], pos, out, density, l0, g, c0,
                                 gain, gamma)
        start = end + 1
    return out, runs


def hydrostatic_walls(runs, l0, wall_pos, wall_normal, wall_depth):
    """The wall and dummy particles moved with the compressed fluid beside or above them: each takes
    the vertical displacement of the nearest compressed run in its own column or the nearest column
    that has one: inside the run's height the run's own displacement, interpolated between its
    centres; below its bottom face, which stays put, a compression toward the face at the bottom
    layer's ratio; above its top, the top's displacement. A floor's particles thus close up under the
    fluid as its layers do, a side wall's follow the rows beside it. Wall particles more than REACH
    spacings from every run, across or along, stay put (a wall far from the fluid keeps its place
    whatever the fluid's compression). Returns new positions and depths behind the face (less the
    normal part of the move)."""
    wall_pos = np.array(wall_pos, float)
    depth = np.array(wall_depth, float)
    if not runs or not len(wall_pos):
        return wall_pos, depth
    by_col = {}
    for run in runs:
        by_col.setdefault(run[0], []).append(run)
    cols = np.array(sorted(by_col))
    wcol = lattice_column(wall_pos[:, 0], l0)
    for k in range(len(wall_pos)):
        near = cols[np.argmin(np.abs(cols - wcol[k]))]
        if abs(near - wcol[k]) > REACH:
            continue
        y = wall_pos[k, 1]
        run = min(by_col[near], key=lambda r: _distance_to_run(r, y))
        if _distance_to_run(run, y) > REACH * l0:
            continue
        _, face, orig, new, dy0 = run
        if y < face:
            shift = (face - y) * (1.0 - dy0 / l0)
        else:
            shift = np.interp(y, np.concatenate([[face], orig]), np.concatenate([[0.0], new - orig]))
        wall_pos[k, 1] += shift
        depth[k] -= shift * wall_normal[k][1]
    return wall_pos, depth


def _distance_to_run(run, y):
    _, face, orig, _, _ = run
    return max(face - y, y - orig[-1], 0.0)


def _compress_column(column, idx, pos, out, density, l0, g, c0, gain, gamma):
    y = pos[idx, 1]
    runs = np.split(np.arange(len(idx)), np.nonzero(np.diff(-y) > 1.5 * l0)[0] + 1)
    done = []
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
        done.append((column, bottom, pos[ids[::-1], 1], centres, up[0]))
    return done
