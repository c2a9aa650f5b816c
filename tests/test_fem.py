"""Rock heat solver (fem/) against exact half-space solutions: fixed surface temperature
(erfc) and constant surface flux (ierfc); observed convergence rates in h and dt, errors
integrated with a raised quadrature degree."""
import numpy as np
import pytest

dolfinx = pytest.importorskip("dolfinx")
pytest.importorskip("dolfinx_mpc")

from fem.heat import RockHeat
from fem.mesh import FAR, INTERFACE, build_rock_mesh

from fem.verify import ALPHA, DEPTH, K, Q, RHO_CP, T0, T1, WIDTH, ierfc_np, rates, run


def test_mesh_tags_and_periodic_nodes():
    rock = build_rock_mesh(WIDTH, DEPTH, DEPTH / 40, DEPTH / 10)
    ft = rock.facet_tags
    assert ft.find(INTERFACE).size > 0 and ft.find(FAR).size > 0
    x = rock.mesh.geometry.x
    left = np.sort(x[np.isclose(x[:, 0], 0.0), 1])
    right = np.sort(x[np.isclose(x[:, 0], WIDTH), 1])
    assert np.allclose(left, right)              # node-matching periodic edges
    # graded: finer near the interface than far away
    assert np.sum(x[:, 1] < DEPTH / 4) > 2 * np.sum(x[:, 1] > 3 * DEPTH / 4)


@pytest.mark.parametrize("case", ["dirichlet", "flux"])
def test_convergence_in_h(case):
    errs = [run(DEPTH / n, 1000, case)[1] for n in (20, 40, 80)]
    r = rates(errs)
    assert np.all(r > 1.7), (errs, r)             # P1: second order in L2


@pytest.mark.parametrize("case", ["dirichlet", "flux"])
def test_convergence_in_dt(case):
    errs = [run(DEPTH / 160, n, case)[1] for n in (4, 8, 16)]
    r = rates(errs)
    assert np.all(r > 0.8) and np.all(r < 1.3), (errs, r)   # backward Euler: first order


def test_flux_energy_balance():
    s, _ = run(DEPTH / 40, 50, "flux")
    # energy gained = Q * width * (t1 - t0) (per unit depth); far boundary still at 300 K
    rock0 = build_rock_mesh(WIDTH, DEPTH, DEPTH / 40, DEPTH / 40)
    s0 = RockHeat(rock0, conductivity=K, rho_cp=RHO_CP, dt=1.0, t_far=300.0, t_init=300.0)
    s0.T.interpolate(lambda x: 300.0 + 2 * Q / K * np.sqrt(ALPHA * T0) * ierfc_np(x[1] / (2 * np.sqrt(ALPHA * T0))))
    gained = s.energy() - s0.energy()
    assert gained == pytest.approx(Q * WIDTH * (T1 - T0), rel=1e-3, abs=0)
