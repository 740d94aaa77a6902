"""Plane geometry for building scenes: polygons, distances to segments, offset chains (numpy)."""
import numpy as np


def left_normal(d):
    """Unit normal to the left of direction d (the material side of a wall face)."""
    d = np.asarray(d, float)
    n = np.array([-d[1], d[0]])
    return n / np.linalg.norm(n)


def offset_chain(points, dist, closed=False):
    """The chain shifted by ``dist`` to its right (negative: left), with mitred joints."""
    p = np.asarray(points, float)
    m = len(p)
    seg = [(p[k], p[(k + 1) % m]) for k in range(m if closed else m - 1)]
    right = [-left_normal(b - a) for a, b in seg]
    out = []
    for k in range(m):
        if closed:
            n_in, n_out = right[k - 1], right[k % len(seg)]
        else:
            n_in = right[k - 1] if k > 0 else right[0]
            n_out = right[k] if k < len(seg) else right[-1]
        bis = n_in + n_out
        nb = np.linalg.norm(bis)
        if nb < 1e-9:             # a full reversal: no mitre, keep the incoming normal
            out.append(p[k] + dist * n_in)
            continue
        bis /= nb
        cosang = max(float(np.dot(bis, n_in)), 0.25)     # limit very sharp mitres
        out.append(p[k] + dist * bis / cosang)
    return np.array(out)


def points_in_polygon(pts, poly):
    """Even-odd test of points (N, 2) against a closed polygon (K, 2); boundary points are ambiguous."""
    pts = np.asarray(pts, float)
    poly = np.asarray(poly, float)
    inside = np.zeros(len(pts), bool)
    if len(pts) == 0:
        return inside
    x, y = pts[:, 0], pts[:, 1]
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        cross = (yi > y) != (yj > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = xi + (y - yi) * (xj - xi) / (yj - yi)
        inside ^= cross & (x < xint)
        j = i
    return inside


def segment_distance(pts, a, b):
    """Distance of points (N, 2) to segment a-b, and the nearest points on it."""
    pts = np.asarray(pts, float)
    a = np.asarray(a, float)
    ab = np.asarray(b, float) - a
    t = np.clip(((pts - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    near = a + t[:, None] * ab
    return np.linalg.norm(pts - near, axis=1), near


def nearest_on_segments(pts, segments):
    """Distance of points to the nearest of a list of segments, and that nearest point."""
    pts = np.asarray(pts, float)
    best = np.full(len(pts), np.inf)
    near = np.zeros_like(pts)
    for a, b in segments:
        d, q = segment_distance(pts, a, b)
        closer = d < best
        best[closer] = d[closer]
        near[closer] = q[closer]
    return best, near


def chain_segments(points, closed=False):
    p = [np.asarray(q, float) for q in points]
    segs = [(p[k], p[k + 1]) for k in range(len(p) - 1)]
    if closed:
        segs.append((p[-1], p[0]))
    return segs


def prune_close(pts, min_dist):
    """Indices of the points kept when each point closer than min_dist to one kept earlier is
    dropped (greedy in order, grid hashed)."""
    keep = []
    cells = {}
    h = min_dist
    for idx, (x, y) in enumerate(pts):
        cx, cy = int(np.floor(x / h)), int(np.floor(y / h))
        ok = True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for k in cells.get((cx + dx, cy + dy), ()):
                    if (pts[k][0] - x) ** 2 + (pts[k][1] - y) ** 2 < min_dist * min_dist:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            keep.append(idx)
            cells.setdefault((cx, cy), []).append(idx)
    return np.asarray(keep, dtype=np.int64)
