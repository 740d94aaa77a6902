"""The MPS weight function and its lattice constants n0 and lambda (Shakibaeinia & Jin, eq 4).

w(r) = (1 - r/re)^3 for r < re, else 0: the third-order polynomial ("spiky") kernel of the paper,
finite at r = 0. n0 (the number density of a full lattice) and lambda (the variance correction of the
Laplacian, eq 7) are computed on the square lattice of spacing l0, so a full interior particle has
n = n0 exactly at t = 0.
"""
import math

import taichi as ti

DIM = 2


@ti.func
def weight(r, re):
    """Eq 4: w = (1 - r/re)^3 inside the support."""
    w = 0.0
    if r < re:
        s = 1.0 - r / re
        w = s * s * s
    return w


def weight_np(r, re):
    r = float(r)
    return (1.0 - r / re) ** 3 if r < re else 0.0


def lattice_constants(ratio):
    """n0 and lambda/l0^2 of the square lattice for the support re = ratio * l0 (l0 = 1)."""
    reach = int(math.ceil(ratio)) + 1
    n0 = 0.0
    r2w = 0.0
    for i in range(-reach, reach + 1):
        for j in range(-reach, reach + 1):
            if i == 0 and j == 0:
                continue
            r = math.hypot(i, j)
            w = weight_np(r, ratio)
            n0 += w
            r2w += r * r * w
    return n0, r2w / n0


def vertical_compression_gain(ratio, eps=1e-5):
    """d(n/n0)/d(eps) when the lattice is compressed along y by 1 + eps: with a compact kernel on a
    lattice this differs from the continuum value 1, so the hydrostatic start uses it."""
    reach = int(math.ceil(ratio)) + 2
    n0, _ = lattice_constants(ratio)
    n = 0.0
    for i in range(-reach, reach + 1):
        for j in range(-reach, reach + 1):
            if i or j:
                n += weight_np(math.hypot(i, j / (1.0 + eps)), ratio)
    return (n / n0 - 1.0) / eps
