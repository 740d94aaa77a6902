"""The hydrostatic start (initial.py): a tank at rest should start with p = rho g d at every particle,
beside the walls and on the floor as in the interior, so that no wall sends a pressure shock into it.

Not yet so (strict xfails): the wall and dummy particles stay at the lattice spacing while the fluid
beside them is compressed, and a fluid particle counts them in its number density. Compressing the
walls with the fluid (commit 42ac498, reverted) met both tests, but moved two slow validation cases
onto their bounds (docs/method.md, Starting and settling)."""
import numpy as np
import pytest

from taichi_mps import validation as V

TOLERANCE = 0.02
WALL_SHOCK = ("issue 3: the walls are not compressed with the fluid at the start, so the fluid beside "
              "them starts short of its pressure (docs/method.md)")


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=WALL_SHOCK)
def test_tank_starts_at_rho_g_d_beside_its_walls(simulation):
    """The bundled tank at 10 mm, at t = 0: every particle below the free surface's support (whose
    rows have a truncated number density) within 2 % of rho g d, the floor row, the columns at the
    side walls and the corners included. Today the floor row starts at 69 % and the side columns at
    73 %; with the walls compressed (42ac498) every particle was within 1 %."""
    text = (V.SCENES / "hydrostatic.toml").read_text()
    sim = simulation(text, ["scene.spacing=0.01"])
    s = sim.state
    pos, p = s.pos.to_numpy()[s.n_wall:s.n], s.p.to_numpy()[s.n_wall:s.n]
    l0 = 0.01
    depth = pos[:, 1].max() + 0.5 * l0 - pos[:, 1]
    deep = depth > sim.re_n + l0
    ratio = p[deep] / (1000.0 * 9.81 * depth[deep])
    x, y = pos[deep, 0], pos[deep, 1]
    for name, where in (("on the floor", y < l0), ("beside the left wall", x < l0),
                        ("beside the right wall", x > 0.4 - l0), ("everywhere", np.ones_like(x, bool))):
        worst = ratio[where][np.argmax(np.abs(ratio[where] - 1.0))]
        assert abs(worst - 1.0) < TOLERANCE, f"{name}: p starts at {worst:.3f} of rho g d"


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=WALL_SHOCK)
def test_tank_starts_without_a_pressure_shock(ti_session, tmp_path):
    """The bundled tank at 10 mm over its first 0.2 s, probes read every 5 ms: no probe's pressure
    swings by more than 5 % of its mean. Today 14.6-30.9 % (at 20 mm 27-56 %), a shock from every
    wall; with the walls compressed (42ac498) 1.8-3.1 % (at 20 mm 5.5-10.6 %)."""
    scene, out = V.run("hydrostatic", tmp_path, ["scene.spacing=0.01", "scene.end_time=0.2",
                                                 "output.every=0.005"])
    probes = V.read_probes(out)
    for p in scene.probes:
        if p["kind"] == "pressure":
            v = probes[p["name"]]
            swing = (v.max() - v.min()) / v.mean()
            assert swing < 0.05, f"{p['name']} swings by {swing:.1%} of its mean in the first 0.2 s"
