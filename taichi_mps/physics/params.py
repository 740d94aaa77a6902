"""The per-step constants every solver kernel reads, as one Taichi struct argument."""
import taichi as ti

DIM = 2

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
    hyper=float,         # hyperviscosity nu4 = alpha4 c0 l0^3 [m^4/s]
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
)
