"""Probes: the measurements written to probes.csv (CONTRACT.md defines each exactly).

- front:    the largest (or smallest) centre coordinate of a material's particles along an axis
- pressure: the kernel-weighted mean pressure of the moving particles within re of a point
- height:   the largest centre y of a material's particles with |x_i - x| < l0
- count:    the number of a material's particle centres with min <= x < max
Each is a Taichi reduction over the moving particles, run at output times only.
"""
import math

import numpy as np
import taichi as ti

from .physics.grid import Arr, VecArr
from .physics.kernel import weight

BIG = 1e30


@ti.kernel
def _extreme(pos: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, m: ti.i32, axis: ti.i32, sign: float,
             xwin: float, halfwidth: float, out: Arr):
    out[0] = -BIG
    for i in range(nw, n):
        if mat[i] == m:
            x = pos[i]
            if halfwidth <= 0.0 or ti.abs(x.x - xwin) < halfwidth:
                ti.atomic_max(out[0], sign * x[axis])


@ti.kernel
def _pressure(pos: VecArr, mat: Arr, p: Arr, nw: ti.i32, n: ti.i32, at: ti.math.vec2, re: float,
              out: Arr):
    out[0] = 0.0
    out[1] = 0.0
    # one thread, in index order: a float sum by atomics would change in its last bits from run to
    # run (solver.deterministic); this runs at output times only
    ti.loop_config(serialize=True)
    for i in range(nw, n):
        if mat[i] >= 0:
            r = (pos[i] - at).norm()
            if r < re:
                w = weight(r, re)
                ti.atomic_add(out[0], w * p[i])
                ti.atomic_add(out[1], w)


@ti.kernel
def _count(pos: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, m: ti.i32, lo: ti.math.vec2, hi: ti.math.vec2,
           out: Arr):
    out[0] = 0.0
    for i in range(nw, n):
        if mat[i] == m:
            x = pos[i]
            if lo.x <= x.x < hi.x and lo.y <= x.y < hi.y:
                ti.atomic_add(out[0], 1.0)


class Probes:
    """Evaluates the scene's probes on a Simulation's state."""

    def __init__(self, scene, material_names, support_radius):
        self.defs = scene.probes
        self.names = [p["name"] for p in self.defs]
        self.material_index = {m: i for i, m in enumerate(material_names)}
        self.l0 = scene.spacing
        self.re = support_radius
        self.out = ti.ndarray(ti.f64, 2)

    def sample(self, state):
        values = []
        nw, n = state.n_wall, state.n
        for d in self.defs:
            kind = d["kind"]
            if kind == "front":
                sign = 1.0 if d["side"] == "max" else -1.0
                _extreme(state.pos, state.mat, nw, n, self.material_index[d["material"]],
                         0 if d["axis"] == "x" else 1, sign, 0.0, 0.0, self.out)
                v = float(self.out[0])
                values.append(sign * v if v > -BIG / 2 else math.nan)
            elif kind == "height":
                _extreme(state.pos, state.mat, nw, n, self.material_index[d["material"]], 1, 1.0,
                         d["x"], self.l0, self.out)
                v = float(self.out[0])
                values.append(v if v > -BIG / 2 else math.nan)
            elif kind == "pressure":
                _pressure(state.pos, state.mat, state.p, nw, n, ti.math.vec2(*d["position"]), self.re,
                          self.out)
                sw = float(self.out[1])
                values.append(float(self.out[0]) / sw if sw > 0 else math.nan)
            else:
                lo = d["min"] if d["min"] is not None else [-BIG, -BIG]
                hi = d["max"] if d["max"] is not None else [BIG, BIG]
                _count(state.pos, state.mat, nw, n, self.material_index[d["material"]],
                       ti.math.vec2(*lo), ti.math.vec2(*hi), self.out)
                values.append(float(self.out[0]))
        return values


def format_value(v):
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    return repr(float(v)) if not float(v).is_integer() else str(int(v)) if abs(v) < 2**53 else repr(v)


__all__ = ["Probes", "format_value", "np"]
