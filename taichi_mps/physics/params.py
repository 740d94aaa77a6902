"""The per-step constants every solver kernel reads.

They travel to a kernel as one small array (Simulation.step_array) (`pack_step`) and are unpacked into the `StepParams` struct
at the top of the kernel (`step_params`), with the time step dt as a scalar argument: a struct
argument of two dozen members costs the host about ten times more per launch than the whole
arithmetic of a step of a small scene (measured 380 us against 27 us for an array, Taichi 1.7 on the
CPU), and the step makes several launches.
"""
import numpy as np
import taichi as ti

DIM = 2


def serial_light():
    """Whether the light loops (a few operations per element: copies, reductions, the counting sort,
    the integration) run serially, decided when a kernel compiles. On the CPU a parallel loop costs tens
    of microseconds of handing work to the threads (measured here: seven parallel loops over 200
    elements 213-597 us, serial 20 us; over 100k elements 557-881 against 453 us), more than such a
    loop takes on one core; the neighbour passes, hundreds of operations per particle, stay parallel.
    On a GPU every loop stays parallel."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def real_type():
    """The float type of the running Taichi (f32 or f64, from ti.init's default_fp)."""
    return ti.lang.impl.get_runtime().default_fp

StepParams = ti.types.struct(
    l0=float,            # initial particle spacing [m]
    re_n=float,          # support of the number density and pressure gradient [m]
    re_l=float,          # support of the Laplacian [m]
    n0=float,            # lattice number density with re_n
    n0_lap=float,        # lattice number density with re_l
    lam=float,           # Laplacian lambda [m^2] with re_l (eq 7)
    c0=float,            # speed of sound [m/s]
    gamma=float,         # Tait exponent
    bulk=float,          # artificial bulk viscosity coefficient alpha
    hyper=float,         # hyperviscosity nu4 = alpha4 c0 l0^3 [m^4/s] of Newtonian particles
    coll_dist=float,     # pairwise collision distance [m]
    restitution=float,   # collision restitution
    gravity=ti.math.vec2,
    no_slip=ti.i32,
    implicit=ti.i32,     # 1: the viscous term is solved implicitly (implicit_viscosity.py)
    yield_stress=ti.i32,  # 1 when a material is a Bingham plastic (the velocity gradient is needed)
    dt=float,            # time step [s]
    dmin=ti.math.vec2,   # domain
    dmax=ti.math.vec2,
    clearance=float,     # least distance kept from a wall face [m]
    pore_mat=ti.i32,     # material index of the pore fluid of submerged sand, -1: none (pore_pressure.py)
    pore_rho=float,      # its density [kg/m^3]
    col_x0=float,        # left edge of the water-table columns (width l0) [m]
    ncol=ti.i32,         # number of water-table columns
    hyper_granular=float,  # hyperviscosity nu4 of Bingham (sand) particles [m^4/s]
    sand_corrected=ti.i32,  # 1: submerged sand's pressure gradient with the corrective matrix (mps.corrected)
)

# slots of each member in the packed array (vectors take two), in the order of step_params below
STEP_LAYOUT = ("l0", "re_n", "re_l", "n0", "n0_lap", "lam", "c0", "gamma", "bulk", "hyper", "coll_dist",
               "restitution", "gravity.x", "gravity.y", "no_slip", "implicit", "yield_stress", "dmin.x",
               "dmin.y", "dmax.x", "dmax.y", "clearance", "pore_mat", "pore_rho", "col_x0", "ncol",
               "hyper_granular", "sand_corrected")


def pack_step(values, dtype):
    """The array `step_params` reads: ``values`` maps member names (vectors as pairs) to numbers."""
    out = []
    for slot in STEP_LAYOUT:
        name, _, comp = slot.partition(".")
        v = values[name]
        out.append(v["xy".index(comp)] if comp else v)
    return np.asarray(out, dtype)


@ti.func
def step_params(a: ti.template(), dt) -> StepParams:
    """The StepParams packed by `pack_step` (integers travel as exact small floats)."""
    return StepParams(l0=a[0], re_n=a[1], re_l=a[2], n0=a[3], n0_lap=a[4], lam=a[5], c0=a[6], gamma=a[7],
                      bulk=a[8], hyper=a[9], coll_dist=a[10], restitution=a[11],
                      gravity=ti.math.vec2(a[12], a[13]), no_slip=ti.cast(a[14], ti.i32),
                      implicit=ti.cast(a[15], ti.i32), yield_stress=ti.cast(a[16], ti.i32), dt=dt,
                      dmin=ti.math.vec2(a[17], a[18]), dmax=ti.math.vec2(a[19], a[20]), clearance=a[21],
                      pore_mat=ti.cast(ti.round(a[22]), ti.i32), pore_rho=a[23], col_x0=a[24],
                      ncol=ti.cast(ti.round(a[25]), ti.i32), hyper_granular=a[26],
                      sand_corrected=ti.cast(a[27], ti.i32))
