"""Colours for the renderer: material palette, scalar colour maps, wall colour.

Everything here is plain NumPy (no matplotlib, no Taichi), so it can be used
by the renderer, the overlays and the tests alike.  Colours are RGB uint8.
"""
from __future__ import annotations

import numpy as np

WALL_COLOR = (128, 128, 128)

# Default colour by material keyword (matched as a substring of the lower-cased
# material name, first match wins).
_NAMED = (
    ("water", (40, 110, 220)),
    ("sand", (204, 153, 51)),
    ("mud", (121, 85, 58)),
    ("clay", (150, 100, 70)),
    ("silt", (140, 110, 80)),
    ("air", (225, 235, 245)),
)

# Distinct colours for materials without a known name (not blue/ochre/grey).
_CYCLE = (
    (214, 39, 40),    # red
    (44, 160, 44),    # green
    (148, 103, 189),  # purple
    (23, 190, 207),   # cyan
    (255, 127, 14),   # orange
    (227, 119, 194),  # pink
    (188, 189, 34),   # olive
    (140, 86, 75),    # brown-red
)

# 17 evenly spaced samples of the colour maps (values taken from matplotlib's
# tables); intermediate values are linearly interpolated.
_TABLES = {
    "viridis": (
        (68, 1, 84), (72, 24, 106), (71, 45, 123), (66, 64, 134), (59, 82, 139),
        (51, 99, 141), (44, 114, 142), (38, 130, 142), (33, 145, 140),
        (31, 160, 136), (40, 174, 128), (63, 188, 115), (94, 201, 98),
        (132, 212, 75), (173, 220, 48), (216, 226, 25), (253, 231, 37),
    ),
    "coolwarm": (
        (59, 76, 192), (78, 104, 216), (98, 130, 234), (119, 154, 247),
        (141, 176, 254), (163, 194, 254), (185, 208, 249), (204, 217, 237),
        (221, 220, 220), (236, 211, 197), (245, 196, 172), (247, 176, 147),
        (244, 152, 122), (235, 125, 98), (221, 95, 75), (202, 59, 55),
        (180, 4, 38),
    ),
}
COLORMAPS = tuple(_TABLES)


def parse_color(value) -> tuple[int, int, int]:
    """Return an (r, g, b) tuple of ints from "#rrggbb"/"rrggbb"/"#rgb" or a 0-255 triple."""
    if isinstance(value, str):
        s = value.strip().lstrip("#")
        if len(s) == 3:
            s = "".join(ch * 2 for ch in s)
        if len(s) != 6:
            raise ValueError(f"bad hex colour {value!r}")
        try:
            return tuple(int(s[i:i + 2], 16) for i in (0, 2, 4))
        except ValueError:
            raise ValueError(f"bad hex colour {value!r}") from None
    rgb = tuple(value)
    if len(rgb) != 3 or not all(0 <= float(c) <= 255 for c in rgb):
        raise ValueError(f"colour must be 3 values in 0..255, got {value!r}")
    return tuple(int(round(float(c))) for c in rgb)


def material_colors(names, overrides=None) -> np.ndarray:
    """Colour table (K, 3) uint8 for the materials ``names`` (index = material id).

    Known names (water, sand, mud, air, ...) get their usual colour, other
    names take the next colour of a distinct cycle.  ``overrides`` maps a
    material name to a colour (0-255 triple or hex string) and wins.
    """
    overrides = overrides or {}
    out = np.zeros((len(names), 3), dtype=np.uint8)
    n_unknown = 0
    for k, name in enumerate(names):
        if name in overrides and overrides[name] is not None:
            out[k] = parse_color(overrides[name])
            continue
        low = str(name).lower()
        rgb = next((c for key, c in _NAMED if key in low), None)
        if rgb is None:
            rgb = _CYCLE[n_unknown % len(_CYCLE)]
            n_unknown += 1
        out[k] = rgb
    return out


def colormap(values, vmin=None, vmax=None, name: str = "viridis") -> np.ndarray:
    """Map scalars to (N, 3) uint8 colours through a built-in colour map.

    Values are normalised to [0, 1] with ``vmin``/``vmax`` (default: finite
    data range) and clipped.  If vmin == vmax every value maps to the middle
    colour; NaNs map to the vmin colour.
    """
    if name not in _TABLES:
        raise ValueError(f"unknown colour map {name!r}; choose from {COLORMAPS}")
    v = np.asarray(values, dtype=np.float64).ravel()
    finite = v[np.isfinite(v)]
    if vmin is None:
        vmin = float(finite.min()) if finite.size else 0.0
    if vmax is None:
        vmax = float(finite.max()) if finite.size else 1.0
    if vmax > vmin:
        t = (v - vmin) / (vmax - vmin)
    else:
        t = np.full_like(v, 0.5)
    t = np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0)
    table = np.asarray(_TABLES[name], dtype=np.float64)
    x = t * (len(table) - 1)
    i = np.minimum(x.astype(np.int64), len(table) - 2)
    f = (x - i)[:, None]
    rgb = table[i] * (1.0 - f) + table[i + 1] * f
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
