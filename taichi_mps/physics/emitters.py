"""Inflow emitters: rows of particles enter through an inlet segment with a set velocity.

A row of round(width / l0) particles, spaced evenly across the inlet, is injected each time the
inflow has advanced one spacing (every l0 / speed seconds; the fraction of a spacing left over is
carried to the next row, and a row is placed as far downstream as the inflow has moved since it was
due). The first row enters once the inflow has advanced half a spacing, so each row stands for the
spacing of inflow around it and the count after an advance D is round(D / l0) rows. The speed may
follow a time table (physics/inflow.py): the advance is its integral, a row takes the speed of its
time, and no row enters while the speed is zero. The inlet is a piston: while the inflow
runs, every particle within one spacing downstream of the inlet (or up to half a spacing behind it)
moves at the inflow velocity, so a jet compressed by a rising speed expands forward, not back into the
inlet, and water filling a submerged nozzle is pushed out ahead of the sand. A row is held back while particles from upstream still sit within half a
spacing of it, so emitted particles never overlap. Capacity is preallocated from the scene (the volume
emitted over the run), so emission never allocates.
"""
import math

import numpy as np
import taichi as ti

from . import inflow
from .grid import Arr, VecArr
from .params import real_type, serial_light


# the strip of an inlet, packed into a small host array (vector arguments cost a launch far more):
# origin, tangent, normal, velocity (two slots each), half width, behind, ahead
STRIP = 11


def _strip(out, origin, tangent, normal, velocity, half_width, behind, ahead):
    """Fill the preallocated host array ``out`` (STRIP slots) with a strip; returns it."""
    out[0:2], out[2:4], out[4:6], out[6:8] = origin, tangent, normal, velocity
    out[8:11] = half_width, behind, ahead
    return out


@ti.func
def _in_strip(s: ti.template(), x):
    d = x - ti.math.vec2(s[0], s[1])
    along = d.dot(ti.math.vec2(s[4], s[5]))
    return ti.abs(d.dot(ti.math.vec2(s[2], s[3]))) < s[8] and -s[9] < along < s[10]


@ti.kernel
def _crowded(pos: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, strip: Arr, out: Arr):
    """Number of moving particles within the strip the next row will occupy, into out[0]."""
    out[0] = 0
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] >= 0 and _in_strip(strip, pos[i]):
            ti.atomic_add(out[0], 1)


@ti.kernel
def _drive(pos: VecArr, vel: VecArr, mat: Arr, nw: ti.i32, n: ti.i32, strip: Arr):
    """Set the inflow velocity on every particle in the strip in front of the inlet: the inflow is a
    piston, and pushes out what stands in front of it (the water filling a submerged nozzle) as well
    as its own material."""
    ti.loop_config(serialize=ti.static(serial_light()))
    for i in range(nw, n):
        if mat[i] >= 0 and _in_strip(strip, pos[i]):
            vel[i] = ti.math.vec2(strip[6], strip[7])


@ti.kernel
def _emit(pos: VecArr, vel: VecArr, mat: Arr, mu: Arr, acc: VecArr, pred_acc: VecArr, dvel: VecArr,
          lap: VecArr, lap_next: VecArr, p: Arr, wnear: Arr, first: ti.i32, m: ti.i32, origin: ti.math.vec2,
          step: ti.math.vec2, velocity: ti.math.vec2, material: ti.i32, viscosity: float):
    ti.loop_config(serialize=ti.static(serial_light()))
    for k in range(m):
        i = first + k
        pos[i] = origin + (k + 0.5) * step
        vel[i] = velocity
        mat[i] = material
        mu[i] = viscosity
        acc[i] = ti.math.vec2(0.0, 0.0)
        pred_acc[i] = ti.math.vec2(0.0, 0.0)
        dvel[i] = ti.math.vec2(0.0, 0.0)
        lap[i] = ti.math.vec2(0.0, 0.0)
        lap_next[i] = ti.math.vec2(0.0, 0.0)
        p[i] = 0.0
        wnear[i] = -1


class Emitters:
    """The scene's emitters and their carried-over fraction of a row."""

    def __init__(self, scene, material_names):
        self.l0 = scene.spacing
        self.items = []
        for e in scene.emitters:
            d = np.array(e["direction"], float)
            d /= np.linalg.norm(d)
            t = np.array([-d[1], d[0]])
            m = max(1, round(e["width"] / self.l0))
            mat = scene.materials[e["material"]]
            self.items.append({
                "direction": d, "tangent": t, "count": m, "width": e["width"],
                "position": np.array(e["position"], float), "speed": e["speed"], "start": e["start"],
                "stop": math.inf if e["stop"] is None else e["stop"],
                "material": material_names.index(e["material"]),
                "viscosity": mat["viscosity"], "advance": 0.5 * self.l0})   # first row after l0 / 2
        self.emitted = 0
        self.refused = 0
        self._out = np.zeros(1, np.int32)     # written by _crowded straight into host memory
        self._strip_buf = np.zeros(STRIP, np.float64 if real_type() == ti.f64 else np.float32)

    def __bool__(self):
        return bool(self.items)

    def emit(self, state, t0, dt):
        """Inject the rows due during [t0, t0 + dt]; returns the particles added."""
        added = 0
        for e in self.items:
            begin, end = max(t0, e["start"]), min(t0 + dt, e["stop"])
            if end <= begin:
                continue
            e["advance"] += inflow.distance(e["speed"], begin, end)
            speed = inflow.speed_at(e["speed"], end)
            u = speed * e["direction"]
            if speed > 0:
                _drive(state.pos, state.vel, state.mat, state.n_wall, state.n,
                       _strip(self._strip_buf, e["position"], e["tangent"], e["direction"], u,
                              0.5 * e["width"], 0.5 * self.l0, self.l0))
            while speed > 0 and e["advance"] >= self.l0:
                downstream = e["advance"] - self.l0
                origin = e["position"] + downstream * e["direction"]
                corner = origin - 0.5 * e["width"] * e["tangent"]
                _crowded(state.pos, state.mat, state.n_wall, state.n,
                         _strip(self._strip_buf, origin, e["tangent"], e["direction"], u,
                                0.5 * e["width"], 0.5 * self.l0, 0.5 * self.l0), self._out)
                if self._out[0] > 0:
                    e["advance"] = min(e["advance"], self.l0)     # wait for the inlet to clear
                    break
                if state.n + e["count"] > state.capacity:
                    self.refused += e["count"]
                    e["advance"] -= self.l0
                    continue
                _emit(state.pos, state.vel, state.mat, state.mu, state.acc, state.pred_acc, state.dvel,
                      state.lap, state.lap_next, state.p, state.wnear, state.n, e["count"],
                      ti.math.vec2(*corner), ti.math.vec2(*(e["tangent"] * e["width"] / e["count"])),
                      ti.math.vec2(*u), e["material"], e["viscosity"])
                state.n += e["count"]
                added += e["count"]
                e["advance"] -= self.l0
        self.emitted += added
        return added
