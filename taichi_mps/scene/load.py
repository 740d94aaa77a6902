"""TOML scene file -> validated Scene, with errors that name the file and the key path.

Validation here is of types, ranges, names and simple geometry; `build.py` adds the checks that need
particles (a region that yields none, an emitter aimed into a wall).
"""
import math
import re
from dataclasses import dataclass
from pathlib import Path

import tomli

from ..errors import SceneError
from .schema import REQUIRED, TABLES


@dataclass
class Scene:
    """A validated scene: every key present, defaults filled in."""
    path: Path
    scene: dict
    domain: dict
    solver: dict
    materials: dict      # name -> material dict, in file order
    walls: list
    fluids: list
    emitters: list
    probes: list
    output: dict
    every_derived: bool = False     # output.every was not given: end_time / 100

    @property
    def name(self):
        return self.scene["name"]

    @property
    def spacing(self):
        return self.scene["spacing"]

    @property
    def end_time(self):
        return self.scene["end_time"]

    @property
    def gravity(self):
        return self.scene["gravity"]

    @property
    def material_names(self):
        return list(self.materials)

    def error(self, key, reason, expected=None):
        return SceneError(self.path, key, reason, expected)


def load_scene(path, overrides=()):
    """Read, override (``--set KEY=VALUE``) and validate a scene file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(path, "file", "no such scene file", "a path to a .toml scene")
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(path, "file", f"cannot read it ({e.__class__.__name__})", "a UTF-8 TOML file")
    try:
        raw = tomli.loads(text)
    except tomli.TOMLDecodeError as e:
        raise SceneError(path, _toml_line(e), f"TOML syntax error: {_toml_reason(e)}", "valid TOML")
    for item in overrides:
        apply_override(raw, item, path)
    return validate(raw, path)


def _toml_line(err):
    m = re.search(r"line (\d+)", str(err))
    return f"line {m.group(1)}" if m else "line ?"


def _toml_reason(err):
    return re.sub(r"\s*\(at (end of document|line \d+, column \d+)\)", "", str(err))


def parse_override(item, path):
    """Split ``KEY=VALUE``; the value is read as a TOML value, else taken as a bare string."""
    if "=" not in item:
        raise SceneError(path, item, "--set needs KEY=VALUE", "e.g. --set scene.spacing=0.005")
    key, value = item.split("=", 1)
    key = key.strip()
    if not key:
        raise SceneError(path, item, "--set needs a key before '='", "e.g. --set scene.spacing=0.005")
    try:
        parsed = tomli.loads(f"v = {value}")["v"]
    except tomli.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def apply_override(raw, item, path):
    """Set one value in the raw TOML tree by its dotted path; array entries by index."""
    key, value = parse_override(item, path)
    parts = key.split(".")
    node = raw
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            idx = _index(part, node, where, path)
            node = node[idx]
            continue
        if part not in node:
            if part in TABLES and TABLES[part].array:
                raise SceneError(path, where, "the scene has no such array of tables to override",
                                 f"[[{part}]] entries in the file")
            node[part] = {}
        node = node[part]
        if not isinstance(node, (dict, list)):
            raise SceneError(path, where, "is a value, not a table (from --set)", "a table path")
    last = parts[-1]
    if isinstance(node, list):
        node[_index(last, node, key, path)] = value
    else:
        node[last] = value


def _index(part, node, where, path):
    if not part.isdigit() or int(part) >= len(node):
        raise SceneError(path, where, f"no entry {part} (from --set)",
                         f"an index 0..{len(node) - 1}" if node else "an existing entry")
    return int(part)


# ---------------------------------------------------------------- validation

def validate(raw, path):
    for name in raw:
        if name not in TABLES:
            raise SceneError(path, name, "unknown table", "one of " + ", ".join(TABLES))
    for name, table in TABLES.items():
        if table.required and name not in raw:
            raise SceneError(path, name, "missing table", f"a [{name}] table")
    out = {}
    for name, table in TABLES.items():
        value = raw.get(name, [] if table.array else {})
        if table.array:
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise SceneError(path, name, "must be an array of tables", f"[[{name}]] entries")
            out[name] = [_table(table, v, f"{name}.{i}", path) for i, v in enumerate(value)]
        elif table.named:
            if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
                raise SceneError(path, name, "must hold named tables", f"[{name}.NAME] tables")
            if table.required and not value:
                raise SceneError(path, name, "no material defined", "at least one [materials.NAME]")
            out[name] = {k: _table(table, v, f"{name}.{k}", path) for k, v in value.items()}
        else:
            if not isinstance(value, dict):
                raise SceneError(path, name, "must be a table", f"[{name}]")
            out[name] = _table(table, value, name, path)
    scene = Scene(path=path, scene=out["scene"], domain=out["domain"], solver=out["solver"],
                  materials=out["materials"], walls=out["walls"], fluids=out["fluids"],
                  emitters=out["emitters"], probes=out["probes"], output=out["output"])
    _check_semantics(scene)
    return scene


def _table(table, value, where, path):
    keys = dict(table.keys)
    if table.variant:
        vkey = table.keys[table.variant]
        chosen = value.get(table.variant, vkey.default)
        if chosen == REQUIRED:
            raise SceneError(path, f"{where}.{table.variant}", "missing key",
                             vkey.range_text())
        chosen = _value(vkey, chosen, f"{where}.{table.variant}", path)
        keys = table.keys_for(chosen)
    result = {}
    for k in value:
        if k not in keys:
            raise SceneError(path, f"{where}.{k}", "unknown key", "one of " + ", ".join(keys))
    for k, spec in keys.items():
        key_path = f"{where}.{k}"
        if k in value:
            result[k] = _value(spec, value[k], key_path, path)
        elif spec.default == REQUIRED:
            raise SceneError(path, key_path, "missing key", f"{spec.type} [{spec.unit}]: {spec.doc}")
        else:
            result[k] = spec.default if not isinstance(spec.default, list) else list(spec.default)
    return result


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _value(spec, v, key, path):
    def bad(reason, expected=None):
        return SceneError(path, key, reason, expected)

    t = spec.type
    if t == "speed" and isinstance(v, list):
        return _speed_table(v, bad, spec.max)
    if t in ("float", "speed"):
        if not _number(v):
            raise bad(f"wrong type {_tname(v)}", f"a number in {spec.unit}" +
                      (" or a table [[time, speed], ...]" if t == "speed" else ""))
        v = float(v)
        if not math.isfinite(v):
            raise bad("must be finite", "a finite number")
    elif t == "int":
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if not isinstance(v, int) or isinstance(v, bool):
            raise bad(f"wrong type {_tname(v)}", "an integer")
    elif t == "bool":
        if not isinstance(v, bool):
            raise bad(f"wrong type {_tname(v)}", "true or false")
    elif t == "str":
        if not isinstance(v, str):
            raise bad(f"wrong type {_tname(v)}", "a string" + (f": {spec.range_text()}" if spec.choices
                                                              else ""))
    elif t == "vec":
        v = _vector(v, bad, spec.unit)
    elif t == "points":
        if not isinstance(v, list) or len(v) < 2:
            raise bad("needs at least two points", "[[x0, y0], [x1, y1], ...]")
        v = [_vector(p, bad, spec.unit) for p in v]
    elif t == "window":
        if not isinstance(v, list) or len(v) != 2:
            raise bad("needs two corners", "[[xmin, ymin], [xmax, ymax]]")
        v = [_vector(p, bad, spec.unit) for p in v]
        if not (v[0][0] < v[1][0] and v[0][1] < v[1][1]):
            raise bad("corners out of order", "xmin < xmax and ymin < ymax")
    elif t == "strlist":
        if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
            raise bad(f"wrong type {_tname(v)}", "a list of strings, e.g. [\"x\"]")
        for s in v:
            if spec.choices and s not in spec.choices:
                raise bad(f"unknown entry {s!r}", "entries from " + spec.range_text())
        return v
    elif t == "color":
        v = _color(v, bad)
        return v
    if spec.choices and v not in spec.choices:
        raise bad(f"{v!r} is not allowed", spec.range_text())
    if _number(v):
        if spec.min is not None and (v < spec.min or (spec.min_exclusive and v == spec.min)):
            raise bad(f"{v:g} is out of range", spec.range_text() + (f" {spec.unit}"
                                                                    if spec.unit != "-" else ""))
        if spec.max is not None and v > spec.max:
            raise bad(f"{v:g} is out of range", spec.range_text() + (f" {spec.unit}"
                                                                    if spec.unit != "-" else ""))
    return v


def _speed_table(v, bad, top):
    """An inflow speed table [[time, speed], ...]: times >= 0 and increasing, speeds 0..top, not all 0."""
    form = "a table [[time, speed], ...] of numbers in s and m/s"
    if not v:
        raise bad("the speed table is empty", form)
    rows = []
    for k, row in enumerate(v):
        if not (isinstance(row, list) and len(row) == 2 and all(_number(c) for c in row)):
            raise bad(f"row {k} is not a [time, speed] pair", form)
        t, u = float(row[0]), float(row[1])
        if not (math.isfinite(t) and math.isfinite(u)):
            raise bad(f"row {k} is not finite", "finite times and speeds")
        if t < 0:
            raise bad(f"row {k}: time {t:g} s is negative", "times >= 0 s")
        if rows and t <= rows[-1][0]:
            raise bad(f"row {k}: time {t:g} s does not increase", f"times after {rows[-1][0]:g} s")
        if not 0 <= u <= top:
            raise bad(f"row {k}: speed {u:g} m/s is out of range", f"speeds >= 0, <= {top:g} m/s")
        rows.append([t, u])
    if not any(u > 0 for _, u in rows):
        raise bad("every speed in the table is zero", "at least one speed > 0 m/s")
    return rows


def _vector(v, bad, unit):
    if not isinstance(v, list) or len(v) != 2 or not all(_number(c) for c in v):
        raise bad(f"wrong type {_tname(v)}", f"two numbers [x, y] in {unit}")
    out = [float(c) for c in v]
    if not all(math.isfinite(c) for c in out):
        raise bad("must be finite", "two finite numbers [x, y]")
    return out


def _color(v, bad):
    if isinstance(v, str):
        if re.fullmatch(r"#[0-9a-fA-F]{6}", v):
            return [int(v[i:i + 2], 16) for i in (1, 3, 5)]
        raise bad(f"{v!r} is not a colour", "\"#rrggbb\" or [r, g, b]")
    if isinstance(v, list) and len(v) == 3 and all(isinstance(c, int) and 0 <= c <= 255 for c in v):
        return list(v)
    raise bad(f"{v!r} is not a colour", "\"#rrggbb\" or [r, g, b] with 0-255 integers")


def _tname(v):
    return {bool: "bool", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


# ---------------------------------------------------------------- meaning

def _check_semantics(s):
    err = s.error
    if s.scene["name"] is None:
        s.scene["name"] = s.path.stem
    mats = s.materials
    for where, items in (("fluids", s.fluids), ("emitters", s.emitters)):
        for i, it in enumerate(items):
            if it["material"] not in mats:
                raise err(f"{where}.{i}.material", f"material {it['material']!r} is not defined",
                          _defined(mats))
    for name, m in mats.items():
        pf = m["pore_fluid"]
        if m["rheology"] == "bingham" and pf not in ("auto", "none"):
            if pf not in mats:
                raise err(f"materials.{name}.pore_fluid", f"material {pf!r} is not defined",
                          '"auto", "none" or ' + _defined(mats))
            if mats[pf]["rheology"] != "newtonian":
                raise err(f"materials.{name}.pore_fluid", f"{pf!r} is not a Newtonian fluid",
                          '"auto", "none" or a Newtonian material such as water')
    _resolve_pore_fluids(s)
    for i, w in enumerate(s.walls):
        if w["shape"] in ("tank", "box"):
            if not (w["min"][0] < w["max"][0] and w["min"][1] < w["max"][1]):
                raise err(f"walls.{i}", "min must be below and left of max", "min < max in x and y")
            if min(w["max"][0] - w["min"][0], w["max"][1] - w["min"][1]) < 2 * s.spacing:
                raise err(f"walls.{i}", "smaller than two particle spacings", "a larger box")
        elif w["shape"] == "polyline":
            for k in range(len(w["points"]) - 1):
                a, b = w["points"][k], w["points"][k + 1]
                if math.hypot(b[0] - a[0], b[1] - a[1]) < s.spacing:
                    raise err(f"walls.{i}.points", f"segment {k} is shorter than one spacing",
                              "distinct points at least one spacing apart")
        elif w["shape"] == "hopper":
            if w["top_width"] <= w["outlet_width"]:
                raise err(f"walls.{i}.top_width", "not wider than the outlet", "top_width > outlet_width")
            if w["outlet_width"] < 2 * s.spacing:
                raise err(f"walls.{i}.outlet_width", "narrower than two particle spacings",
                          f">= {2 * s.spacing:g} m")
            if w["fill"] is not None and w["fill"] not in mats:
                raise err(f"walls.{i}.fill", f"material {w['fill']!r} is not defined", _defined(mats))
    for i, f in enumerate(s.fluids):
        if f["shape"] == "box" and not (f["min"][0] < f["max"][0] and f["min"][1] < f["max"][1]):
            raise err(f"fluids.{i}", "min must be below and left of max", "min < max in x and y")
        if f["shape"] == "polygon" and len(f["points"]) < 3:
            raise err(f"fluids.{i}.points", "a polygon needs at least three points", "[[x, y], ...] x3+")
    for i, e in enumerate(s.emitters):
        if math.hypot(*e["direction"]) < 1e-12:
            raise err(f"emitters.{i}.direction", "must not be zero", "a flow direction such as [0.0, -1.0]")
        if e["stop"] is not None and e["stop"] <= e["start"]:
            raise err(f"emitters.{i}.stop", "not after start", f"stop > start = {e['start']:g} s")
        if e["width"] < s.spacing:
            raise err(f"emitters.{i}.width", "narrower than one particle spacing", f">= {s.spacing:g} m")
    names = set()
    for i, p in enumerate(s.probes):
        if p["name"] == "time" or p["name"] in names or not p["name"].strip() or "," in p["name"]:
            raise err(f"probes.{i}.name", f"{p['name']!r} is not a usable column name",
                      "a unique name without commas, not \"time\"")
        names.add(p["name"])
        if "material" in p and p["material"] not in mats:
            raise err(f"probes.{i}.material", f"material {p['material']!r} is not defined",
                      _defined(mats))
    d = s.domain
    if (d["min"] is None) != (d["max"] is None):
        raise err("domain", "give both min and max, or neither", "domain.min and domain.max")
    if d["min"] is not None and not (d["min"][0] < d["max"][0] and d["min"][1] < d["max"][1]):
        raise err("domain", "min must be below and left of max", "min < max in x and y")
    if d["periodic"] and d["min"] is None:
        raise err("domain.periodic", "a periodic domain needs its extent", "domain.min and domain.max")
    s.every_derived = s.output["every"] is None
    if s.every_derived:
        s.output["every"] = s.end_time / 100.0
    if s.output["every"] > s.end_time:
        raise err("output.every", f"{s.output['every']:g} s is longer than the run",
                  f"<= scene.end_time = {s.end_time:g} s")
    if s.end_time / s.output["every"] > 1e6:
        raise err("output.every", "more than a million output intervals", "a larger interval")
    if s.output["video"] is not None and not s.output["video"].lower().endswith(".mp4"):
        raise err("output.video", f"{s.output['video']!r} is not an .mp4 name", "a name like \"movie.mp4\"")
    if s.output["video"] is not None and ("/" in s.output["video"] or "\\" in s.output["video"]):
        raise err("output.video", "must be a file name, written into the run directory", "\"movie.mp4\"")
    if s.output["vtk"]:
        from ..vtk import available
        if not available():
            raise err("output.vtk", "VTK output needs meshio, which is not installed",
                      "pip install 'taichi-mps[vtk]', or output.vtk = false")
    if not s.fluids and not s.emitters and not any(w.get("fill") for w in s.walls):
        raise err("fluids", "the scene has no material to simulate",
                  "at least one [[fluids]] region, [[emitters]] inlet or filled hopper")


def _resolve_pore_fluids(s):
    """Replace "auto" by the densest Newtonian material lighter than the sand (or "none"); the solver
    keeps one water table, so Bingham materials must agree on their pore fluid."""
    chosen = set()
    for name, m in s.materials.items():
        if m["rheology"] != "bingham":
            continue
        if m["pore_fluid"] == "auto":
            lighter = [(o["density"], n) for n, o in s.materials.items()
                       if o["rheology"] == "newtonian" and o["density"] < m["density"]]
            m["pore_fluid"] = max(lighter)[1] if lighter else "none"
        if m["pore_fluid"] != "none":
            chosen.add(m["pore_fluid"])
    if len(chosen) > 1:
        raise s.error("materials", "the sand materials have different pore fluids: " + ", ".join(sorted(chosen)),
                      "one pore_fluid for every Bingham material")


def _defined(mats):
    return "one of " + ", ".join(mats) if mats else "a [materials.NAME] table"
