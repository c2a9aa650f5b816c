"""Monolithic grain network + rock step (fem/coupled.py): energy balance to round-off,
bounds on stiff cases, the rock operators against the exact erfc solution."""
import numpy as np
import pytest

pytest.importorskip("dolfinx")

from coupling.network import Links
from fem.coupled import CoupledStep, rock_operators, surface_interpolation
from fem.mesh import build_rock_mesh

ALPHA, K = 1e-6, 2.9
RHO_CP = K / ALPHA


@pytest.fixture(scope="module")
def rock():
    return build_rock_mesh(10e-6, 20e-6, 0.5e-6, 3e-6)


@pytest.fixture(scope="module")
def ops(rock):
    return rock_operators(rock, conductivity=K, rho_cp=RHO_CP, t_far=300.0)


def test_interpolation_rows_sum_to_one_and_are_periodic(ops):
    x = np.array([0.0, 1.234e-6, 9.99e-6, 10e-6, 11.234e-6, -8.766e-6])
    phi = surface_interpolation(ops, x)
    assert np.allclose(np.asarray(phi.sum(axis=1)).ravel(), 1.0)
    assert abs(phi[1] - phi[4]).max() < 1e-12 and abs(phi[1] - phi[5]).max() < 1e-12
    # linear interpolation of a linear function of x along the interface (away from the seam)
    f = ops.coords[:, 0]
    assert (phi[1] @ f)[0] == pytest.approx(1.234e-6, rel=1e-9, abs=0)


def erfc_error(h, nsteps=400):
    """Surface held at 1300 K by stiff, huge 'grains' on every interface node: the rock must
    follow erfc.  Returns the max nodal error (K) at t1."""
    from scipy.special import erfc
    ops = rock_operators(build_rock_mesh(4e-6, 20e-6, h, h), conductivity=K, rho_cp=RHO_CP, t_far=300.0)
    on = np.abs(ops.coords[:, 1]) < 1e-15
    xs = ops.coords[on, 0]
    step = CoupledStep(np.full(xs.size, 1e30), ops)      # infinite capacity: stays at 1300 K
    t0, t1 = 2e-6, 10e-6
    T_r = 300.0 + 1000.0 * erfc(ops.coords[:, 1] / (2 * np.sqrt(ALPHA * t0)))
    T_g = np.full(xs.size, 1300.0)
    for _ in range(nsteps):
        T_g, (T_r,), _ = step.step(T_g, [T_r], (t1 - t0) / nsteps, Links([], [], 0.0), 1e3, [(np.arange(xs.size), xs)])
    exact = 300.0 + 1000.0 * erfc(ops.coords[:, 1] / (2 * np.sqrt(ALPHA * t1)))
    return np.max(np.abs(T_r - exact))


@pytest.mark.slow
def test_lumped_rock_reproduces_erfc_and_converges():
    # dt small enough that the space error dominates (observed here: 1.77 K and 0.56 K,
    # max-norm order 1.67 for the lumped P1 rock; 2 asymptotically, 1.75 at dt / 4)
    e1, e2 = erfc_error(1e-6, 1600), erfc_error(0.5e-6, 1600)
    assert e2 < 1.0                                    # K, out of a 1000 K step
    assert np.log2(e1 / e2) > 1.5


def test_coupled_step_conserves_energy_and_stays_in_bounds(ops):
    rng = np.random.default_rng(4)
    ng = 200
    C = rng.uniform(1e-15, 5e-15, ng)
    T_g = rng.uniform(300.0, 1300.0, ng)
    T_r = np.full(ops.K.shape[0], 300.0)
    step = CoupledStep(C, ops)
    e_prev = np.sum(C * T_g) + np.sum(ops.M * T_r)
    out_total = 0.0
    for dt in (1e-12, 1e-9, 1e-6, 1e-3):            # up to far beyond every time scale
        i, j = rng.integers(0, ng, 400), rng.integers(0, ng, 400)
        keep = i != j
        wall = rng.choice(ng, 30, replace=False)
        T_g, (T_r,), e = step.step(T_g, [T_r], dt, Links(i[keep], j[keep], 2e-3), 2e-3 * 1000,
                                   [(wall, rng.uniform(0, 10e-6, 30))])
        e_now = e["grains_J"] + e["rocks_J"][0]
        assert e_prev - e_now == pytest.approx(e["far_out_J"][0], rel=1e-8, abs=1e-12 * e_prev)
        out_total += e["far_out_J"][0]
        e_prev = e_now
        assert T_g.min() >= 300.0 - 1e-8 and T_g.max() <= 1300.0 + 1e-8
        assert T_r.min() >= 300.0 - 1e-8 and T_r.max() <= 1300.0 + 1e-8
    assert out_total > 0


def test_rock_step_is_the_coupled_step_rock_block(ops):
    """RockStep (the verified and benchmarked bare rock, matrix factorised once) steps the
    rock exactly as CoupledStep does when no grain touches it: same temperatures and far
    flux to round-off, with a surface power shared by the P1 basis values."""
    from fem.coupled import RockStep
    rng = np.random.default_rng(7)
    T0 = 300.0 + 500.0 * rng.random(ops.K.shape[0])
    xs, ps = rng.uniform(-5e-6, 15e-6, 20), rng.uniform(0.0, 1e-3, 20)
    coupled = CoupledStep(np.zeros(0), ops)
    T_r = [T0]
    bare = RockStep(ops, 1e-8)
    T = T0
    for _ in range(3):
        _, T_r, e = coupled.step(np.zeros(0), T_r, 1e-8, Links([], [], 0.0), 0.0, [(np.zeros(0, int), np.zeros(0))],
                                 rock_sources=[(xs, ps)])
        T = bare.step(T, (xs, ps))
        assert np.abs(T - T_r[0]).max() < 1e-10 * 800.0
    far = 1e-8 * float(np.sum(ops.K @ T) + np.sum(ops.K_far @ np.full(ops.n_far, 300.0)))
    assert far == pytest.approx(e["far_out_J"][0], rel=1e-6, abs=1e-14 * np.sum(ops.M * T))
