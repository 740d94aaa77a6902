"""The typed scene schema: every key with its type, unit, default, allowed range and a one-line doc.

This table is the single source of truth for scene files: the loader validates against it and
`docs/scenes.md` is generated from it (``python -m taichi_mps.scene.docs``), so no key is undocumented
and no documented key is dead.
"""
from dataclasses import dataclass, field
from typing import Any, Optional

REQUIRED = "required"   # sentinel default: the key must be given
NONE = None             # optional key without a default value (absent means "not used" / "derived")

MAX_PARTICLES_DEFAULT = 4_000_000


@dataclass(frozen=True)
class Key:
    """One scene key."""
    type: str                 # float | int | bool | str | vec | points | strlist | color | window | speed
    doc: str
    unit: str = "-"
    default: Any = REQUIRED
    min: Optional[float] = None
    max: Optional[float] = None
    min_exclusive: bool = False
    choices: Optional[tuple] = None
    default_doc: Optional[str] = None   # how a derived default is found, for the docs

    def range_text(self):
        if self.choices:
            return " | ".join(repr(c) if isinstance(c, str) else str(c) for c in self.choices)
        lo = "" if self.min is None else (f"> {self.min:g}" if self.min_exclusive else f">= {self.min:g}")
        hi = "" if self.max is None else f"<= {self.max:g}"
        return ", ".join(t for t in (lo, hi) if t) or "any"

    def default_text(self):
        if self.default_doc:
            return self.default_doc
        if self.default == REQUIRED:
            return "required"
        if self.default is None:
            return "none"
        if isinstance(self.default, bool):
            return "true" if self.default else "false"
        if isinstance(self.default, str):
            return f'"{self.default}"'
        return str(self.default)


@dataclass(frozen=True)
class Table:
    """A TOML table, an array of tables (``array``) or a family of named tables (``named``).

    ``variant`` names the key that selects extra keys (``shape`` of walls, ``kind`` of probes).
    """
    name: str
    doc: str
    keys: dict
    array: bool = False
    named: bool = False
    required: bool = False
    variant: Optional[str] = None
    variants: dict = field(default_factory=dict)

    def keys_for(self, variant_value=None):
        keys = dict(self.keys)
        if self.variant and variant_value in self.variants:
            keys.update(self.variants[variant_value])
        return keys


def _vec(doc, unit="m", default=REQUIRED, **kw):
    return Key("vec", doc, unit, default, **kw)


SCENE = Table("scene", "What is simulated and for how long.", {
    "name": Key("str", "Title of the run, shown in videos and run.json.", default=None,
                default_doc="the file stem"),
    "dim": Key("int", "Spatial dimension; 2 is implemented.", default=2, choices=(2,)),
    "spacing": Key("float", "Initial particle spacing l0 of the square lattice.", "m", min=1e-6, max=1.0),
    "end_time": Key("float", "Simulated time at which the run ends.", "s", min=0.0, min_exclusive=True,
                    max=1e4),
    "gravity": _vec("Body force per unit mass; may point along x to drive channel flows.", "m/s^2",
                    default=[0.0, -9.81]),
}, required=True)

DOMAIN = Table("domain", "The box particles live in; particles leaving it are removed and counted.", {
    "min": _vec("Lower-left corner.", default=None,
                default_doc="bounding box of the walls (without walls: of fluids and emitters), "
                            "padded by 4 spacings"),
    "max": _vec("Upper-right corner.", default=None,
                default_doc="bounding box of the walls (without walls: of fluids and emitters), "
                            "padded by 4 spacings and a quarter of the height more above"),
    "periodic": Key("strlist", "Periodic axes; \"x\" wraps between domain.min[0] and domain.max[0].",
                    default=[], choices=("x",)),
})

SOLVER = Table("solver", "Numerical method settings; every key has a validated default.", {
    "sound_speed": Key("float", "Numerical speed of sound c0 of the Tait equation of state.", "m/s",
                       default=None, min=0.0, min_exclusive=True,
                       default_doc="10 max(sqrt(2 g H), U) (see docs/method.md)"),
    "support_radius": Key("float", "Kernel support re/l0 of the number density and pressure gradient.",
                          default=3.1, min=1.5, max=5.0),
    "laplacian_radius": Key("float", "Kernel support re/l0 of the viscous Laplacian.", default=3.1,
                            min=1.5, max=5.0),
    "courant": Key("float", "Acoustic Courant number: dt <= courant l0 / c0.", default=0.2, min=0.01,
                   max=1.0),
    "velocity_courant": Key("float", "Advective Courant number: dt <= velocity_courant l0 / |u|max.",
                            default=0.2, min=0.01, max=0.5),
    "viscous_solver": Key("str", "Viscous term: explicit, implicit (conjugate gradients), or auto "
                          "(implicit when the explicit viscous limit is below the acoustic one).",
                          default="auto", choices=("auto", "explicit", "implicit")),
    "viscous_number": Key("float", "Explicit viscous limit: dt <= viscous_number rho l0^2 / mu.",
                          default=0.1, min=0.01, max=0.5),
    "acceleration_number": Key("float", "Acceleration limit: dt <= acceleration_number sqrt(l0/|a|max).",
                               default=0.25, min=0.01, max=1.0),
    "max_time_step": Key("float", "Upper bound on the time step.", "s", default=None, min=0.0,
                         min_exclusive=True, default_doc="none (set by the limits above)"),
    "bulk_viscosity": Key("float", "Artificial bulk viscosity alpha: q = -alpha rho c0 l0 div u "
                          "(vanishes in shear and on a lattice at rest).", default=0.35, min=0.0, max=5.0),
    "hyperviscosity": Key("float", "Noise damping alpha4: -alpha4 c0 l0^3 lap(lap u) (vanishes for "
                          "linear and quadratic flows).", default=0.08, min=0.0, max=0.5),
    "granular_hyperviscosity": Key("float", "alpha4 of Bingham (granular) materials; the key above "
                                   "sets it for Newtonian ones.", default=0.02, min=0.0, max=0.5),
    "collision_distance": Key("float", "Pairwise collision distance / l0 (0 disables).", default=0.5,
                              min=0.0, max=0.95),
    "particle_shifting": Key("float", "Fickian particle shifting A (physics/shifting.py): after each step a "
                             "particle with a full support, sand not near its surface, moves by -A l0 |u| "
                             "dt grad(n / n0), against the break-up of rows under sustained shear "
                             "(docs/method.md; 6 cures a sheared film); 0: off.",
                             default=0.0, min=0.0, max=20.0),
    "submerged_sand_gradient": Key("str", "Pressure gradient of submerged sand with a full support: "
                                   "corrected (eq 5 with the corrective matrix, exact for a linear "
                                   "field on a deformed lattice; docs/rheology.md) or eq5 (the "
                                   "paper's, as everywhere else).", default="corrected",
                                   choices=("corrected", "eq5")),
    "restitution": Key("float", "Coefficient of restitution of the pairwise collision.", default=0.2,
                       min=0.0, max=1.0),
    "wall_slip": Key("str", "Velocity condition at the wall face.", default="no-slip",
                     choices=("no-slip", "free-slip")),
    "start": Key("str", "Initial state: hydrostatic pre-compression, or a lattice at rest.",
                 default="hydrostatic", choices=("hydrostatic", "rest")),
    "precision": Key("str", "Floating-point precision of the particle fields.", default="f32",
                     choices=("f32", "f64")),
    "max_particles": Key("int", "Refuse scenes needing more particles than this (memory guard).",
                         default=MAX_PARTICLES_DEFAULT, min=1, max=10**9),
    "divergence_speed": Key("float", "Stop as diverged when a speed exceeds this multiple of c0.",
                            default=2.0, min=0.5, max=100.0),
    "deterministic": Key("bool", "Reproducible runs: neighbour sums in a fixed order, so two runs on one "
                         "machine and backend give identical final.npz bytes (costs under 1 % of a step, "
                         "see docs/performance.md); false lets thread timing order them.", default=True),
})

MATERIAL = Table("materials", "A material, named by the table: [materials.water], [materials.sand].", {
    "density": Key("float", "Density rho.", "kg/m^3", min=0.0, min_exclusive=True, max=1e5),
    "viscosity": Key("float", "Dynamic viscosity; the plastic viscosity mu_B for Bingham.", "Pa s",
                     min=0.0, max=1e6),
    "rheology": Key("str", "Constitutive law.", default="newtonian", choices=("newtonian", "bingham")),
    "cohesion": Key("float", "Bingham: cohesion c of the Mohr-Coulomb yield stress.", "Pa", default=0.0,
                    min=0.0, max=1e7),
    "friction_angle": Key("float", "Bingham: internal friction angle phi; yield stress grows with "
                          "pressure.", "deg", default=30.0, min=0.0, max=60.0),
    "max_viscosity": Key("float", "Bingham: cap of the regularised apparent viscosity; unyielded sand "
                         "creeps at about tau_y H / max_viscosity.", "Pa s",
                         default=10000.0, min=0.0, min_exclusive=True, max=1e7),
    "grain_size": Key("float", "Bingham: grain diameter d of the mu(I) rheology (Jop et al. 2006): > 0 makes "
                      "the friction grow with the inertial number I = gamma_dot d / sqrt(p / grain_density), "
                      "by friction_rise I / (inertial_number_scale + I); 0: the paper's Bingham plastic, "
                      "friction tan(phi) at every rate.", "m", default=0.0, min=0.0, max=0.1),
    "grain_density": Key("float", "Bingham with a grain size: density of the grains themselves (quartz "
                         "2650), for the inertial number.", "kg/m^3", default=2650.0, min=0.0,
                         min_exclusive=True, max=1e5),
    "friction_rise": Key("float", "Bingham with a grain size: mu_2 - mu_s, the friction coefficient gained "
                         "at large inertial number (0.26: Jop et al.'s glass beads).", default=0.26,
                         min=0.0, max=2.0),
    "inertial_number_scale": Key("float", "Bingham with a grain size: I0, the inertial number at which half "
                                 "of friction_rise is gained (0.28: Jop et al.).", default=0.28, min=0.0,
                                 min_exclusive=True, max=10.0),
    "pore_fluid": Key("str", "Bingham: the material filling the pores of submerged sand; the yield stress "
                      "takes the total pressure less its hydrostatic pressure. \"auto\": the densest "
                      "Newtonian material lighter than this one; \"none\": dry sand (total pressure).",
                      default="auto"),
    "settling_velocity": Key("float", "Bingham with a pore fluid: the speed at which a pocket of pore fluid "
                             "trapped in the sand rises out of it as the grains settle into it, and at "
                             "which sand suspended in the water sinks through it (their settling "
                             "velocity; 0.05 m/s: medium sand of about 0.35 mm); 0 keeps both in place.", "m/s", default=0.05, min=0.0, max=10.0),
    "color": Key("color", "Colour in videos: \"#rrggbb\" or [r, g, b] (0-255).", default=None,
                 default_doc="by name: water blue, sand ochre, else a palette"),
}, named=True, required=True)

WALLS = Table("walls", "Rigid walls, built from one wall layer and dummy layers behind the face.", {
    "shape": Key("str", "Wall geometry.", choices=("tank", "box", "polyline", "hopper")),
}, array=True, variant="shape", variants={
    "tank": {"min": _vec("Tank: lower-left corner of the inside (floor and side-wall faces)."),
             "max": _vec("Tank: upper-right corner of the inside; side walls rise to max[1].")},
    "box": {"min": _vec("Box: lower-left corner of the inside."),
            "max": _vec("Box: upper-right corner of the inside (closed top).")},
    "polyline": {"points": Key("points", "Polyline: the face, an open chain; material on its left "
                                         "walking first to last.", "m"),
                 "two_sided": Key("bool", "Polyline: a thin wall centred on the points, material on "
                                          "both sides.", default=False)},
    "hopper": {"outlet": _vec("Hopper: centre of the outlet slot."),
               "outlet_width": Key("float", "Hopper: clear width of the outlet between the faces.", "m",
                                   min=0.0, min_exclusive=True),
               "top_width": Key("float", "Hopper: clear width at the top.", "m", min=0.0,
                                min_exclusive=True),
               "height": Key("float", "Hopper: height from outlet to top.", "m", min=0.0,
                             min_exclusive=True),
               "fill": Key("str", "Hopper: fill the funnel with this material at t = 0.", default=None)},
})

FLUIDS = Table("fluids", "Initial material regions, filled on the global square lattice.", {
    "material": Key("str", "Name of a [materials.NAME] table."),
    "shape": Key("str", "Region geometry.", default="box", choices=("box", "polygon", "circle")),
    "velocity": _vec("Initial velocity of the region's particles.", "m/s", default=[0.0, 0.0]),
}, array=True, variant="shape", variants={
    "box": {"min": _vec("Box: lower-left corner."), "max": _vec("Box: upper-right corner.")},
    "polygon": {"points": Key("points", "Polygon: vertices of a closed polygon.", "m")},
    "circle": {"center": _vec("Circle: centre."),
               "radius": Key("float", "Circle: radius.", "m", min=0.0, min_exclusive=True)},
})

EMITTERS = Table("emitters", "Inflow: rows of particles enter through a segment with a set velocity.", {
    "material": Key("str", "Name of a [materials.NAME] table."),
    "position": _vec("Centre of the inlet segment."),
    "width": Key("float", "Length of the inlet segment (normal to the direction).", "m", min=0.0,
                 min_exclusive=True),
    "direction": _vec("Flow direction, normalised by the code; must not be zero.", "-"),
    "speed": Key("speed", "Inflow speed: a number, or a time table [[t0, u0], [t1, u1], ...] (times "
                 "increasing, speeds >= 0, linear between rows, held outside them); no rows enter while "
                 "it is zero.", "m/s", min=0.0, min_exclusive=True, max=1e3),
    "start": Key("float", "Time the inflow starts.", "s", default=0.0, min=0.0),
    "stop": Key("float", "Time the inflow stops.", "s", default=None, default_doc="end of the run",
                min=0.0),
}, array=True)

PROBES = Table("probes", "Measurements, one column each in probes.csv.", {
    "name": Key("str", "Column name in probes.csv; unique, not \"time\"."),
    "kind": Key("str", "What is measured.", choices=("front", "pressure", "height", "count")),
}, array=True, variant="kind", variants={
    "front": {"material": Key("str", "Front: material whose extreme coordinate is taken."),
              "axis": Key("str", "Front: coordinate axis.", default="x", choices=("x", "y")),
              "side": Key("str", "Front: largest or smallest coordinate.", default="max",
                          choices=("max", "min"))},
    "pressure": {"position": _vec("Pressure: point of the kernel-weighted mean pressure.")},
    "height": {"material": Key("str", "Height: material measured."),
               "x": Key("float", "Height: abscissa; particles within one spacing of it count.", "m")},
    "count": {"material": Key("str", "Count: material counted."),
              "min": _vec("Count: lower corner of the counting box.", default=None,
                          default_doc="no bound"),
              "max": _vec("Count: upper corner of the counting box.", default=None,
                          default_doc="no bound")},
})

OUTPUT = Table("output", "What a run writes, and how often.", {
    "every": Key("float", "Interval of probe rows, frames and snapshots.", "s", default=None,
                 min=0.0, min_exclusive=True, default_doc="end_time / 100"),
    "video": Key("str", "MP4 file name written into the run directory (omit for no video).",
                 default=None),
    "snapshots": Key("bool", "Write snapshots/NNNNNN.npz every interval.", default=False),
    "fps": Key("float", "Frames per second of the video.", "1/s", default=25.0, min=1.0, max=120.0),
    "resolution": Key("int", "Video width in pixels (height from the window's aspect).", "px",
                      default=1280, min=64, max=7680),
    "color_by": Key("str", "Colouring of the video.", default="material",
                    choices=("material", "speed", "pressure", "viscosity")),
    "background": Key("color", "Background colour of the video: \"#rrggbb\" or [r, g, b].", default=[255, 255, 255],
                      default_doc="white"),
    "png_frames": Key("bool", "Also write every video frame as frames/NNNNNN.png.", default=False),
    "vtk": Key("bool", "Also write every interval as VTK (vtk/NNNNNN.vtu and series.pvd, for "
                "ParaView); needs the optional vtk extra (meshio).", default=False),
    "window": Key("window", "Camera window [[xmin, ymin], [xmax, ymax]].", "m", default=None,
                  default_doc="the domain"),
})

TABLES = {t.name: t for t in (SCENE, DOMAIN, SOLVER, MATERIAL, WALLS, FLUIDS, EMITTERS, PROBES, OUTPUT)}
