"""Grain network: exact answers (two-grain exchange, steady chain), conservation, and the
discrete maximum principle on stiff cases."""
import numpy as np
import pytest

from coupling.network import ImplicitNetwork, Links, effective_conductivity, laplacian, steady_state


def test_laplacian_rows_sum_to_zero_and_symmetric():
    rng = np.random.default_rng(1)
    i, j = rng.integers(0, 50, 200), rng.integers(0, 50, 200)
    keep = i != j
    L = laplacian(Links(i[keep], j[keep], rng.uniform(0.1, 2, keep.sum())), 50)
    assert np.allclose(L.sum(axis=1), 0.0, atol=1e-12)
    assert abs(L - L.T).max() < 1e-15


def test_two_grains_exchange_exponential_decay_energy_constant():
    C = np.array([2e-9, 3e-9])
    k = 1e-3
    T0 = np.array([1300.0, 300.0])
    tau = 1.0 / (k * (1 / C[0] + 1 / C[1]))          # exact: dT(t) = dT(0) exp(-t / tau)
    t_end = 2 * tau
    errs = []
    for nsteps in (50, 100, 200, 400):
        net, T, dt = ImplicitNetwork(C), T0.copy(), t_end / nsteps
        for _ in range(nsteps):
            T, _ = net.step(T, dt, Links([0], [1], k))
            assert (C * T).sum() == pytest.approx((C * T0).sum(), rel=1e-14, abs=0)
        # backward Euler's own exact factor per step
        assert T[0] - T[1] == pytest.approx(1000.0 * (1 + dt / tau) ** (-nsteps), rel=1e-10, abs=0)
        errs.append(abs((T[0] - T[1]) - 1000.0 * np.exp(-t_end / tau)))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.allclose(rates, 1.0, atol=0.05)          # first order in dt


def test_steady_chain_linear_profile_and_flux():
    n, k_c = 11, 2.5
    links = Links(np.arange(n - 1), np.arange(1, n), k_c)
    T, q = steady_state(links, n, np.array([0, n - 1]), np.array([300.0, 1300.0]))
    assert np.allclose(T, np.linspace(300, 1300, n), rtol=1e-13)
    assert q[1] == pytest.approx(k_c * 1000.0 / (n - 1), rel=1e-12, abs=0)   # flux = k_c dT / (links)
    assert q[0] == pytest.approx(-q[1], rel=1e-12, abs=0)


def test_effective_conductivity_of_a_square_lattice():
    # nx columns x ny rows, spacing a, links to the right and up, all k: k_eff = k / t exactly
    nx, ny, a, k, t = 10, 31, 1e-6, 1.0, 1e-6
    idx = np.arange(nx * ny).reshape(ny, nx)
    right = (idx, np.roll(idx, -1, axis=1))
    up = (idx[:-1], idx[1:])
    links = Links(np.concatenate([right[0].ravel(), up[0].ravel()]),
                  np.concatenate([right[1].ravel(), up[1].ravel()]), k)
    y = np.repeat(np.arange(ny) * a, nx)
    res = effective_conductivity(links, nx * ny, y, y_low=0.5 * a, y_high=29.5 * a,
                                 t_low=300, t_high=1300, length=nx * a, slab=t)
    # 29 links in series between rows 0 and 30 per column, 10 columns in parallel
    q = nx * k * 1000.0 / 30
    assert res["heat_in_W"] == pytest.approx(q, rel=1e-12, abs=0)
    assert res["heat_out_W"] == pytest.approx(q, rel=1e-12, abs=0)
    assert res["k_eff"] == pytest.approx(q / (nx * a * t) * 29 * a / 1000.0, rel=1e-12, abs=0)


def test_unconnected_grains_are_left_out_of_steady_state():
    links = Links([0, 1], [1, 2], 1.0)                 # node 3 has no contact
    T, _ = steady_state(links, 4, np.array([0, 2]), np.array([0.0, 10.0]))
    assert T[1] == pytest.approx(5.0, rel=1e-12, abs=0) and np.isnan(T[3])


def _random_network(rng, n, m):
    i, j = rng.integers(0, n, m), rng.integers(0, n, m)
    keep = i != j
    return i[keep], j[keep]


def test_closed_network_conserves_energy_over_many_changing_steps():
    rng = np.random.default_rng(2)
    n = 300
    C = rng.uniform(1e-12, 5e-12, n)                  # grain-like heat capacities (J/K)
    T = rng.uniform(300, 1300, n)
    net = ImplicitNetwork(C)
    eps = np.finfo(float).eps
    for _ in range(500):
        i, j = _random_network(rng, n, 600)
        links = Links(i, j, rng.uniform(0.1, 10, i.size))
        e0 = (C * T).sum()
        # round-off scale of one step's balance: the terms of C T_new + dt L T_new
        scale = e0 + 1e-9 * (laplacian(links, n).diagonal() * T).sum()
        T, qb = net.step(T, 1e-9, links)
        assert qb == 0.0
        assert abs((C * T).sum() - e0) <= 16 * eps * scale


def test_stiff_network_large_step_stays_within_bounds_and_balances_boundary_heat():
    rng = np.random.default_rng(3)
    n = 400
    C = rng.uniform(1e-15, 1e-12, n)                  # tiny capacities
    T = rng.uniform(300, 1300, n)
    net = ImplicitNetwork(C)
    D = np.zeros(n)
    D[:20] = 1000.0                                   # k_c x 1000 to a 300 K boundary
    e_prev = (C * T).sum()
    for dt in (1e-3, 1.0, 1e3):                        # far above C / k
        i, j = _random_network(rng, n, 900)
        T, qb = net.step(T, dt, Links(i, j, 1000.0), to_boundary=D, t_boundary=300.0)
        assert T.min() >= 300.0 - 1e-9 and T.max() <= 1300.0 + 1e-9
        e = (C * T).sum()
        # lost = gone to the boundary, to the round-off of the energy sums (once all is at
        # 300 K the step's boundary heat is ~1e-13 of the energy: compare on that scale)
        assert abs((e_prev - e) - qb) <= 64 * np.finfo(float).eps * e_prev
        e_prev = e


def test_heat_source_of_an_isolated_grain_is_all_kept():
    C = np.array([1e-12, 2e-12])
    net = ImplicitNetwork(C)
    T, _ = net.step(np.array([300.0, 300.0]), 1e-6, Links([], [], 1.0), source=np.array([1e-6, 0.0]))
    assert T[0] == pytest.approx(300.0 + 1e-6 * 1e-6 / 1e-12, rel=1e-12, abs=0) and T[1] == 300.0
