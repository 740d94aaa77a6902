"""Scene geometry -> particle arrays: lattice fill of regions, wall and dummy layers, the domain.

Rules (CONTRACT.md): all regions share one square lattice of points ((i + 1/2) l0, (j + 1/2) l0); a
region takes the points inside it (half-open boxes); where regions overlap the first listed keeps the
point. A wall line is the face the material touches; wall particle centres lie half a spacing behind
it, with dummy layers behind those until the kernel support of the first fluid row is full. Lattice
points closer than half a spacing to a face, or inside a wall, are left out.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import (chain_segments, left_normal, nearest_on_segments, offset_chain,
                       points_in_polygon, prune_close)

EPS = 1e-6          # relative tolerance (of l0) of the geometric tests
DOMAIN_PAD = 4      # spacings of padding around the derived domain


def wall_layer_count(support_ratio):
    """Layers (wall + dummies) so that a fluid particle half a spacing off the face has a full
    support: layer centres at (k + 1/2) l0 behind the face, k + 1 < re/l0."""
    return max(2, math.ceil(support_ratio - 1.0 - 1e-9))


@dataclass
class Wall:
    """One wall: its faces, a test for its solid, and its particles."""
    faces: list
    solid: object                      # callable(points) -> bool mask
    particles: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass
class Particles:
    """What the solver starts from (float64 numpy arrays)."""
    position: np.ndarray        # (N, 2) moving particles
    velocity: np.ndarray        # (N, 2)
    material: np.ndarray        # (N,) int32 index into material_names
    material_names: list
    wall_position: np.ndarray   # (M, 2)
    wall_normal: np.ndarray     # (M, 2) unit vector from the particle to its nearest face point
    wall_depth: np.ndarray      # (M,) distance behind that face
    wall_layer: np.ndarray      # (M,) 0 = wall layer, >= 1 dummy layers
    faces: list                 # all wall faces as (a, b) segments
    solids: list                # callables: points -> inside a wall's solid
    domain_min: np.ndarray
    domain_max: np.ndarray
    periodic_x: bool
    region_counts: list         # particles per [[fluids]] entry (and hopper fills)

    def inside_walls(self, pts):
        pts = np.asarray(pts, float).reshape(-1, 2)
        mask = np.zeros(len(pts), bool)
        for s in self.solids:
            mask |= s(pts)
        return mask

    def face_distance(self, pts):
        pts = np.asarray(pts, float).reshape(-1, 2)
        if not self.faces:
            return np.full(len(pts), np.inf)
        return nearest_on_segments(pts, self.faces)[0]


def build_particles(scene):
    l0 = scene.spacing
    ratio = max(scene.solver["support_radius"], scene.solver["laplacian_radius"])
    layers = wall_layer_count(ratio)
    _check_sizes(scene, l0, layers, ratio)
    walls = [_wall(w, l0, layers) for w in scene.walls]
    wall_pos, normal, depth, layer = _wall_arrays(walls, l0)
    faces = [f for w in walls for f in w.faces]
    solids = [w.solid for w in walls]

    def excluded(pts):
        mask = np.zeros(len(pts), bool)
        if faces:
            mask |= nearest_on_segments(pts, faces)[0] < 0.5 * l0 * (1 - EPS)
        for s in solids:
            mask |= s(pts)
        return mask

    names = scene.material_names
    regions = [(f"fluids.{i}", f) for i, f in enumerate(scene.fluids)]
    for i, w in enumerate(scene.walls):
        if w["shape"] == "hopper" and w["fill"]:
            regions.append((f"walls.{i}.fill", {"material": w["fill"], "shape": "polygon",
                                                "points": _hopper_faces(w)[2], "velocity": [0.0, 0.0]}))
    dmin, dmax = _domain(scene, regions, wall_pos)
    periodic = "x" in scene.domain["periodic"]
    if periodic:
        cells = (dmax[0] - dmin[0]) / (ratio * l0)
        if cells < 3:
            raise scene.error("domain", f"a periodic length of {dmax[0] - dmin[0]:g} m is under three "
                              "kernel supports", f">= {3 * ratio * l0:g} m")

    taken = set()
    pos, vel, mat, counts = [], [], [], []
    for key, reg in regions:
        lo, hi = _region_bbox(reg)
        if (lo[0] < dmin[0] - EPS * l0 or lo[1] < dmin[1] - EPS * l0 or hi[0] > dmax[0] + EPS * l0
                or hi[1] > dmax[1] + EPS * l0):
            raise scene.error(key, f"region [{lo[0]:g}, {lo[1]:g}]-[{hi[0]:g}, {hi[1]:g}] lies outside the "
                              f"domain [{dmin[0]:g}, {dmin[1]:g}]-[{dmax[0]:g}, {dmax[1]:g}]",
                              "a region inside the domain (move it, or set [domain])")
        ij, pts = _lattice_in(reg, lo, hi, l0)
        keys = ij[:, 0].astype(np.int64) * 4_000_003 + ij[:, 1]
        fresh = np.array([k not in taken for k in keys.tolist()], bool) if len(keys) else np.zeros(0, bool)
        pts, keys = pts[fresh], keys[fresh]
        keep = ~excluded(pts) if len(pts) else np.zeros(0, bool)
        pts, keys = pts[keep], keys[keep]
        if len(pts) == 0:
            raise scene.error(key, "the region holds no particle: it lies inside a wall, within half a "
                              "spacing of one, or is smaller than one spacing",
                              f"a region clear of the walls, at least {l0:g} m across")
        taken.update(keys.tolist())
        pos.append(pts)
        vel.append(np.tile(np.asarray(reg["velocity"], float), (len(pts), 1)))
        mat.append(np.full(len(pts), names.index(reg["material"]), np.int32))
        counts.append(len(pts))

    particles = Particles(
        position=np.concatenate(pos) if pos else np.zeros((0, 2)),
        velocity=np.concatenate(vel) if vel else np.zeros((0, 2)),
        material=np.concatenate(mat) if mat else np.zeros(0, np.int32),
        material_names=names, wall_position=wall_pos, wall_normal=normal, wall_depth=depth,
        wall_layer=layer, faces=faces, solids=solids, domain_min=dmin, domain_max=dmax,
        periodic_x=periodic, region_counts=counts)
    _check_emitters(scene, particles)
    return particles


# ---------------------------------------------------------------- regions

def _region_bbox(reg):
    if reg["shape"] == "box":
        return np.array(reg["min"]), np.array(reg["max"])
    if reg["shape"] == "circle":
        c, r = np.array(reg["center"]), reg["radius"]
        return c - r, c + r
    p = np.array(reg["points"])
    return p.min(axis=0), p.max(axis=0)


MAX_LATTICE_POINTS = 5e7     # lattice points scanned for one region (its bounding box)
MAX_GRID_CELLS = 5e7         # cells of the neighbour grid over the domain
MAX_WALL_PARTICLES = 1e6     # wall and dummy particles of one wall


def _check_sizes(scene, l0, layers, ratio):
    """Refuse, before allocating anything, walls, regions, inlets or domains too large to build."""
    limit = scene.solver["max_particles"]
    estimate = estimate_region_particles(scene)
    if not estimate <= limit:
        raise scene.error("scene.spacing", f"the regions would hold about {estimate:,.0f} particles, more "
                          f"than solver.max_particles = {limit:,}, needing about "
                          f"{estimate * 250 / 2**30:.1f} GiB", "a coarser spacing or a larger limit")
    for i, e in enumerate(scene.emitters):
        if not e["width"] / l0 <= limit:
            raise scene.error(f"emitters.{i}.width", f"{e['width'] / l0:,.0f} particles across the inlet",
                              f"fewer than solver.max_particles = {limit:,}")
    for i, w in enumerate(scene.walls):
        n = layers * _wall_length(w) / l0
        if not n <= min(limit, MAX_WALL_PARTICLES):
            raise scene.error(f"walls.{i}", f"about {n:,.0f} wall particles, more than "
                              f"{min(limit, MAX_WALL_PARTICLES):,.0f}", "a smaller wall or a coarser spacing")
    for i, f in enumerate(scene.fluids):
        lo, hi = _region_bbox(f)
        n = float(hi[0] - lo[0]) * float(hi[1] - lo[1]) / l0 ** 2
        if not math.isfinite(n) or n > MAX_LATTICE_POINTS:
            raise scene.error(f"fluids.{i}", f"the region spans about {n:,.0f} lattice points",
                              f"at most {MAX_LATTICE_POINTS:,.0f} (a smaller region or a coarser spacing)")
    d = scene.domain
    if d["min"] is not None:
        cells = (d["max"][0] - d["min"][0]) * (d["max"][1] - d["min"][1]) / (0.5 * ratio * l0) ** 2
        if cells > MAX_GRID_CELLS:
            raise scene.error("domain", f"the domain needs about {cells:,.0f} neighbour-grid cells",
                              f"at most {MAX_GRID_CELLS:,.0f} (a smaller domain or a coarser spacing)")


def _wall_length(w):
    if w["shape"] in ("tank", "box"):
        (x0, y0), (x1, y1) = w["min"], w["max"]
        return 2 * abs(x1 - x0) + 2 * abs(y1 - y0)
    if w["shape"] == "polyline":
        p = np.asarray(w["points"], float)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) * (2 if w["two_sided"] else 1)
    return 2 * math.hypot(0.5 * (w["top_width"] - w["outlet_width"]), w["height"]) * 2


def _lattice_in(reg, lo, hi, l0):
    i0, i1 = math.floor(lo[0] / l0 - 0.5) - 1, math.ceil(hi[0] / l0 - 0.5) + 1
    j0, j1 = math.floor(lo[1] / l0 - 0.5) - 1, math.ceil(hi[1] / l0 - 0.5) + 1
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
    ij = np.stack([ii.ravel(), jj.ravel()], axis=1)
    pts = (ij + 0.5) * l0
    tol = EPS * l0
    if reg["shape"] == "box":
        m = np.all((pts >= lo - tol) & (pts < hi - tol), axis=1)
    elif reg["shape"] == "circle":
        m = np.linalg.norm(pts - np.array(reg["center"]), axis=1) < reg["radius"] - tol
    else:
        m = points_in_polygon(pts, reg["points"])
    return ij[m], pts[m]


def estimate_region_particles(scene):
    """Lattice points of the regions, from their areas (for the memory guard before building);
    inf where the numbers overflow."""
    try:
        return _region_area(scene) / scene.spacing ** 2
    except (OverflowError, FloatingPointError):
        return math.inf


def _region_area(scene):
    total = 0.0
    for f in scene.fluids:
        if f["shape"] == "box":
            total += max(0.0, f["max"][0] - f["min"][0]) * max(0.0, f["max"][1] - f["min"][1])
        elif f["shape"] == "circle":
            total += math.pi * f["radius"] ** 2
        else:
            p = np.array(f["points"])
            total += 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], 1)) - np.dot(p[:, 1], np.roll(p[:, 0], 1)))
    for w in scene.walls:
        if w["shape"] == "hopper" and w["fill"]:
            total += 0.5 * (w["outlet_width"] + w["top_width"]) * w["height"]
    return total


# ---------------------------------------------------------------- walls

def _wall(w, l0, layers):
    shape = w["shape"]
    thick = layers * l0
    if shape == "tank":
        (x0, y0), (x1, y1) = w["min"], w["max"]
        return _one_sided([[x0, y1], [x0, y0], [x1, y0], [x1, y1]], l0, layers)
    if shape == "box":
        (x0, y0), (x1, y1) = w["min"], w["max"]
        return _closed([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], l0, layers)
    if shape == "polyline":
        if w["two_sided"]:
            return _two_sided(w["points"], l0, layers)
        return _one_sided(w["points"], l0, layers)
    left, right, _ = _hopper_faces(w)
    parts = []
    for inner, outward in ((left, +1.0), (right, -1.0)):
        a, b = np.array(inner[0]), np.array(inner[1])
        shift = outward * 0.5 * thick * left_normal(b - a)
        parts.append(_two_sided([a + shift, b + shift], l0, layers))
    return Wall(faces=parts[0].faces + parts[1].faces,
                solid=lambda p, s0=parts[0].solid, s1=parts[1].solid: s0(p) | s1(p),
                particles=np.concatenate([parts[0].particles, parts[1].particles]))


def _hopper_faces(w):
    """Inner faces of a hopper (bottom to top) and its funnel polygon."""
    (ox, oy), ow, tw, h = w["outlet"], w["outlet_width"], w["top_width"], w["height"]
    left = [[ox - ow / 2, oy], [ox - tw / 2, oy + h]]
    right = [[ox + ow / 2, oy], [ox + tw / 2, oy + h]]
    return left, right, [left[0], right[0], right[1], left[1]]


def _one_sided(points, l0, layers):
    pts = np.asarray(points, float)
    poly = np.concatenate([pts, offset_chain(pts, layers * l0)[::-1]])
    solid = lambda p, poly=poly: points_in_polygon(p, poly)
    return _place(pts, False, l0, layers, solid)


def _closed(points, l0, layers):
    pts = np.asarray(points, float)
    outer = offset_chain(pts, layers * l0, closed=True)
    solid = lambda p, o=outer, i=pts: points_in_polygon(p, o) & ~points_in_polygon(p, i)
    return _place(pts, True, l0, layers, solid)


def _two_sided(points, l0, layers):
    centre = np.asarray(points, float)
    half = 0.5 * layers * l0
    outline = np.concatenate([offset_chain(centre, -half), offset_chain(centre, half)[::-1]])
    solid = lambda p, o=outline: points_in_polygon(p, o)
    return _place(outline, True, l0, layers, solid)


def _place(chain, closed, l0, layers, solid):
    """Rows of wall particles (k + 1/2) l0 to the right of each face, corner blocks at the joints
    where the solid is on the outside of the turn, clipped to the solid and de-duplicated.

    A row particle is kept only where its own face is the nearest one (up to round-off): past a
    sharp joint, or near the end cap of a thin wall, the rows of the other face fill the place, so
    no wall particle sits on or near another face. Corner-block particles keep half a spacing from
    every face (a block can reach through a thin wall). Where the solid turns inward (a sharp ridge),
    particles on the bisector at (k + 1/2) l0 from both faces fill the tip the rows leave open."""
    segs = chain_segments(chain, closed)
    out, own = [], []
    for a, b in segs:
        length = float(np.linalg.norm(b - a))
        t = (b - a) / length
        nr = -left_normal(t)
        m = max(1, round(length / l0))
        ds = length / m
        s = (np.arange(m) + 0.5) * ds
        for k in range(layers):
            out.append(a + s[:, None] * t + (k + 0.5) * l0 * nr)
            own.append(np.full(m, (k + 0.5) * l0))
    joints = range(len(segs)) if closed else range(1, len(segs))
    for k in joints:
        (a1, b1), (a2, b2) = segs[k - 1], segs[k]
        t1, t2 = (b1 - a1) / np.linalg.norm(b1 - a1), (b2 - a2) / np.linalg.norm(b2 - a2)
        if t1[0] * t2[1] - t1[1] * t2[0] > 1e-9:       # left turn: a gap on the solid side
            n1, n2 = -left_normal(t1), -left_normal(t2)
            g = (np.arange(layers) + 0.5) * l0
            gi, gj = np.meshgrid(g, g, indexing="ij")
            out.append(a2 + gi.reshape(-1, 1) * n1 + gj.reshape(-1, 1) * n2)
            own.append(np.full(layers * layers, 0.5 * l0))
        elif t1[0] * t2[1] - t1[1] * t2[0] < -1e-9:    # right turn: the rows meet at the bisector
            bis = -left_normal(t1) - left_normal(t2)
            half = 0.5 * np.linalg.norm(bis)            # cos of half the turn
            depth = (np.arange(layers) + 0.5) * l0
            out.append(a2 + (depth / half)[:, None] * (bis / (2 * half)))
            own.append(depth)
    pts, own = np.concatenate(out), np.concatenate(own)
    inside = solid(pts)
    pts, own = pts[inside], own[inside]
    pts = pts[nearest_on_segments(pts, segs)[0] >= own - EPS * l0]
    pts = pts[prune_close(pts, 0.5 * l0)]
    return Wall(faces=segs, solid=solid, particles=pts)


def _wall_arrays(walls, l0):
    if not walls:
        z = np.zeros((0, 2))
        return z, z.copy(), np.zeros(0), np.zeros(0, np.int32)
    pos, normal, depth = [], [], []
    for w in walls:
        d, near = nearest_on_segments(w.particles, w.faces)
        pos.append(w.particles)
        normal.append((near - w.particles) / np.maximum(d, 1e-12)[:, None])
        depth.append(d)
    pos, normal, depth = np.concatenate(pos), np.concatenate(normal), np.concatenate(depth)
    keep = prune_close(pos, 0.5 * l0)
    layer = np.clip(np.rint(depth / l0 - 0.5), 0, None).astype(np.int32)
    return pos[keep], normal[keep], depth[keep], layer[keep]


# ---------------------------------------------------------------- domain, emitters

def _domain(scene, regions, wall_pos):
    d = scene.domain
    if d["min"] is not None:
        return np.array(d["min"], float), np.array(d["max"], float)
    l0 = scene.spacing
    if len(wall_pos):
        boxes = [wall_pos]
    else:
        boxes = [np.array(_region_bbox(reg)) for _, reg in regions]
        boxes += [np.array([e["position"]]) for e in scene.emitters]
    allp = np.concatenate(boxes)
    lo, hi = allp.min(axis=0) - DOMAIN_PAD * l0, allp.max(axis=0) + DOMAIN_PAD * l0
    hi[1] += 0.25 * (hi[1] - lo[1])
    return lo, hi


def _check_emitters(scene, parts):
    l0 = scene.spacing
    for i, e in enumerate(scene.emitters):
        p = np.array(e["position"])
        d = np.array(e["direction"]) / np.linalg.norm(e["direction"])
        if np.any(p < parts.domain_min) or np.any(p > parts.domain_max):
            raise scene.error(f"emitters.{i}.position", "outside the domain", "an inlet inside the domain")
        tangent = np.array([-d[1], d[0]])
        m = max(1, round(e["width"] / l0))
        s = ((np.arange(m) + 0.5) / m - 0.5) * e["width"]
        inlet = p + s[:, None] * tangent
        if parts.inside_walls(inlet).any() or (parts.face_distance(inlet) < 0.5 * l0 * (1 - EPS)).any():
            raise scene.error(f"emitters.{i}.position", "the inlet lies in or against a wall",
                              "an inlet at least half a spacing clear of every wall")
        ahead = np.concatenate([inlet + f * l0 * d for f in (0.5, 1.0, 1.5, 2.0)])
        if parts.inside_walls(ahead).any() or (parts.face_distance(ahead) < 0.5 * l0 * (1 - EPS)).any():
            raise scene.error(f"emitters.{i}.direction", "the emitter is aimed into a wall",
                              "a direction pointing into open space")
