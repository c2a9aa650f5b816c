"""The second pass on one pattern per sample (coupling.network.pair_pattern, CholeskySolver;
coupling.thermal.second_pass): the same systems as the former LU path, solved to round-off;
energy balance to round-off; the maximum principle on stiff cases."""
import numpy as np
import pytest
import scipy.sparse as sp

from coupling.network import (CholeskySolver, Links, fill_reducing_order, laplacian, pair_pattern,
                              permute_pattern)
from coupling.thermal import NetworkSamples, second_pass

BACKENDS = ["native", "petsc-natural", "cholmod", "petsc", "splu"]


def _links(rng, n, m):
    i, j = rng.integers(0, n, m), rng.integers(0, n, m)
    keep = i != j
    return i[keep], j[keep]


def _dense(pat, values):
    n = len(pat["indptr"]) - 1
    return sp.csr_matrix((values, pat["indices"], pat["indptr"]), shape=(n, n)).toarray()


def test_pair_pattern_holds_both_laplacians_exactly():
    rng = np.random.default_rng(11)
    n = 60
    (i0, j0), (i1, j1) = _links(rng, n, 150), _links(rng, n, 150)
    i0, j0 = np.r_[i0, i0[:5]], np.r_[j0, j0[:5]]             # a link listed twice counts twice
    pat = pair_pattern(i0, j0, i1, j1, n)
    L0 = laplacian(Links(i0, j0, 1.0), n).toarray()
    L1 = laplacian(Links(i1, j1, 1.0), n).toarray()
    assert np.array_equal(_dense(pat, pat["lap0"]), L0)
    assert np.array_equal(_dense(pat, pat["lap1"]), L1)
    # the pattern is the union (and the diagonal), nothing more
    union = (np.abs(L0) + np.abs(L1) + np.eye(n)) > 0
    assert pat["indices"].size == union.sum()
    assert np.array_equal(pat["indices"][pat["diag"]], np.arange(n))
    # in a fill-reducing order: the same matrices, rows and columns permuted
    perm = fill_reducing_order(pat["indptr"], pat["indices"])
    assert np.array_equal(np.sort(perm), np.arange(n))
    pp = permute_pattern(pat, perm)
    assert np.array_equal(_dense(pp, pp["lap0"]), L0[np.ix_(perm, perm)])
    assert np.array_equal(_dense(pp, pp["lap1"]), L1[np.ix_(perm, perm)])
    assert np.array_equal(pp["indices"][pp["diag"]], np.arange(n))


@pytest.mark.parametrize("backend", BACKENDS + ["native-amd"])
def test_cholesky_solver_refactorises_when_the_values_change(backend):
    rng = np.random.default_rng(12)
    n = 200
    pat = pair_pattern(*_links(rng, n, 500), *_links(rng, n, 500), n)
    s = CholeskySolver(pat["indptr"], pat["indices"], backend=backend)
    for w in (0.0, 0.3, 1.0):
        s.data[:] = (1 - w) * pat["lap0"] + w * pat["lap1"]
        s.data[pat["diag"]] += rng.uniform(0.01, 1.0, n)
        s.refactor()
        A = _dense(pat, s.data)
        b = rng.normal(size=n)
        x = s.solve(b, sweeps=1)
        assert np.abs(A @ x - b).max() <= 64 * np.finfo(float).eps * np.abs(A).sum(axis=1).max() * np.abs(x).max()
        assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-11, atol=0)
    s.destroy()


def _samples(rng, n=300, ns=6, m=700, wall=20):
    """A made-up run: ns samples of changing random links, wall contacts and growing heat."""
    links = [_links(rng, n, m) for _ in range(ns)]
    walls = np.zeros((ns, n))
    for k in range(ns):
        np.add.at(walls[k], rng.integers(0, n, wall), 1.0)
    heat = np.cumsum(rng.uniform(0, 1e-12, (ns, n)), axis=0)
    heat[0] = 0.0
    return NetworkSamples(slip=np.linspace(0.0, 5e-6 * (ns - 1), ns), links=links, wall_contacts=walls, heat=heat,
                          heat_walls=np.zeros(ns), y=np.zeros((ns, n)), mass=rng.uniform(1e-15, 4e-15, n))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("velocity", [0.01, 10.0])
def test_pattern_pass_is_the_lu_pass(backend, velocity):
    """Same temperatures as the former path (links and an LU per sub-step) to round-off, at a
    slow velocity (C/dt << k_c: stiff) and a fast one; heat created = stored + to the walls to
    round-off; sources only heat (T >= t_wall)."""
    rng = np.random.default_rng(13)
    ns = _samples(rng)
    kw = dict(k_c=1.5e-6, cp=800.0, velocity=velocity, substeps=4, t0=300.0, t_wall=300.0,
              report_slips=[10e-6])
    old = second_pass(ns, method="lu", **kw)
    new = second_pass(ns, backend=backend, **kw)
    rise = old["T"].max() - 300.0
    assert rise > 0.1
    assert np.abs(new["T"] - old["T"]).max() <= 1e-12 * rise
    assert np.abs(new["reports"][10e-6] - old["reports"][10e-6]).max() <= 1e-12 * rise
    assert abs(new["energy_rel_error"]) < 1e-13 and abs(old["energy_rel_error"]) < 1e-13
    assert new["heat_created_J"] == pytest.approx(old["heat_created_J"], rel=1e-14, abs=0)
    assert new["T"].min() >= 300.0 - 1e-9
    # a second velocity on the same samples reuses the kept patterns and factorisations
    again = second_pass(ns, backend=backend, **kw)
    assert np.array_equal(again["T"], new["T"])


@pytest.mark.parametrize("backend", ["native", "petsc-natural", "cholmod"])
def test_pattern_pass_stiff_cooling_stays_in_bounds_and_balances(backend):
    """No sources, grains at 1300 K, walls at 300 K, tiny capacities and huge steps (dt up to
    1e6 C / k_c): every temperature stays in [300, 1300] K, never rises (the scheme is an
    M-matrix), and the heat lost to the walls is the heat the grains lost to round-off."""
    rng = np.random.default_rng(14)
    ns = _samples(rng, n=400, wall=40)
    ns.heat[:] = 0.0
    ns.mass = rng.uniform(1e-21, 1e-18, 400)
    C = ns.mass * 800.0
    prev = None
    for velocity in (1e-3, 1e-6, 1e-9):
        res = second_pass(ns, k_c=1e-3, cp=800.0, velocity=velocity, substeps=4, t0=1300.0, t_wall=300.0,
                          backend=backend)
        T = res["T"]
        assert T.min() >= 300.0 - 1e-9 and T.max() <= 1300.0 + 1e-9
        lost = float(np.sum(C * (1300.0 - T)))
        assert res["to_walls_J"] == pytest.approx(lost, rel=1e-12, abs=64 * np.finfo(float).eps * C.sum() * 1300.0)
        if prev is not None:                       # a slower run has cooled more
            assert np.all(T <= prev + 1e-9)
        prev = T


def test_native_cholesky_is_built_and_is_the_default():
    """make setup builds the library; without it the passes would fall back to PETSc silently."""
    from coupling import native
    from coupling.network import default_backend
    assert native.available(), native.why_unavailable()
    assert default_backend() == "native"


def test_native_threads_change_nothing():
    """The sub-steps' factorisations on 1 and 3 threads: the same temperatures, bit for bit."""
    rng = np.random.default_rng(15)
    ns = _samples(rng)
    kw = dict(k_c=1.5e-6, cp=800.0, velocity=0.1, substeps=5, backend="native", keep_factors=False)
    one = second_pass(ns, threads=1, **kw)
    three = second_pass(ns, threads=3, **kw)
    assert np.array_equal(one["T"], three["T"])
    assert one["to_walls_J"] == three["to_walls_J"]


def test_native_batches_are_the_single_factorisations_bit_for_bit():
    """factor_many takes its matrices four at a time in one interleaved sweep (vector lanes):
    7 matrices (batches of 4 and 3), on 1 and 2 threads, give the factors of one-at-a-time
    factorisations to the last bit, and each solves its own system."""
    from coupling import native
    rng = np.random.default_rng(21)
    n = 300
    pat = pair_pattern(*_links(rng, n, 700), *_links(rng, n, 700), n)
    ch = native.Cholesky(pat["indptr"], pat["indices"])
    sets = []
    for m in range(7):
        w = rng.random()
        v = (1 - w) * pat["lap0"] + w * pat["lap1"] * rng.uniform(0.5, 2.0)
        v = v.astype(float)
        v[pat["diag"]] += rng.uniform(0.1, 3.0, n)
        sets.append(v)
    single = [ch.factor_many([v])[0].copy() for v in sets]
    for threads in (1, 2):
        batch = ch.factor_many(sets, threads=threads)
        for f, g in zip(batch, single):
            assert np.array_equal(f, g)
    b = rng.normal(size=n)
    for v, f in zip(sets, single):
        assert np.allclose(_dense(pat, v) @ ch.solve_with(f, b), b, rtol=0, atol=1e-10)
    bad = [s.copy() for s in sets[:3]]
    bad[1][pat["diag"][5]] = -1.0
    with pytest.raises(np.linalg.LinAlgError, match="matrix 1 is not positive definite"):
        ch.factor_many(bad)
    f, = ch.factor_many([sets[0]])                    # the work vectors were left clean
    assert np.array_equal(f, single[0])
    ch.close()


def test_native_cholesky_refuses_a_matrix_that_is_not_positive_definite():
    from coupling import native
    rng = np.random.default_rng(16)
    n = 50
    pat = pair_pattern(*_links(rng, n, 120), *_links(rng, n, 120), n)
    values = pat["lap1"].astype(float)
    values[pat["diag"]] += 1.0
    bad_row = 17
    values[pat["diag"][bad_row]] = -5.0
    ch = native.Cholesky(pat["indptr"], pat["indices"])
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        ch.factor_many([values, values])
    values[pat["diag"][bad_row]] = 10.0
    f, = ch.factor_many([values])
    b = rng.normal(size=n)
    assert np.allclose(_dense(pat, values) @ ch.solve_with(f, b), b, rtol=0, atol=1e-12)
    ch.close()


def test_shared_work_buffer_serves_patterns_of_any_size_bit_for_bit():
    """Every native factorisation of the process shares one work buffer (native._shared_work):
    a small pattern, a larger one that grows the buffer, a failed factorisation, then the small
    one again give each the factors of a fresh process (a fresh buffer) to the last bit."""
    from coupling import native
    rng = np.random.default_rng(33)

    def case(n, m):
        pat = pair_pattern(*_links(rng, n, m), *_links(rng, n, m), n)
        v = pat["lap0"] + 0.5 * pat["lap1"]
        v[pat["diag"]] += rng.uniform(0.1, 3.0, n)
        return native.Cholesky(pat["indptr"], pat["indices"]), v

    small, big = case(80, 200), case(400, 1200)
    native._WORK[0] = np.zeros(0)                     # a fresh process
    ref_small = small[0].factor_many([small[1]])[0].copy()
    native._WORK[0] = np.zeros(0)
    ref_big = big[0].factor_many([big[1]] * 3, threads=2)[0].copy()
    for (ch, v), f in ((small, ref_small), (big, ref_big)):           # and they are the factors
        A = sp.csr_matrix((v, ch.indices, ch.indptr), shape=(ch.n, ch.n))
        b = rng.normal(size=ch.n)
        assert np.allclose(A @ ch.solve_with(f, b), b, rtol=0, atol=1e-10)
    native._WORK[0] = np.zeros(0)
    assert np.array_equal(small[0].factor_many([small[1]])[0], ref_small)
    assert np.array_equal(big[0].factor_many([big[1]] * 3, threads=2)[0], ref_big)   # grows the buffer
    bad = big[1].copy()
    bad[0] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        big[0].factor_many([bad])
    assert np.array_equal(small[0].factor_many([small[1]])[0], ref_small)
    assert np.array_equal(big[0].factor_many([big[1]])[0], ref_big)


def test_coo_slots_place_every_entry_where_its_row_and_column_are():
    """native.coo_slots (CoupledStep's assembly): entry k lands at the position of its own
    (row, column) in the compressed rows, duplicates at the same place, so that summing the
    values by slot is the matrix scipy assembles; an entry outside the pattern is refused."""
    from coupling import native
    rng = np.random.default_rng(34)
    n, m = 60, 500
    rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
    vals = rng.normal(size=m)
    indptr, indices, _, _ = native.coo_to_csr(n, rows, cols)
    slot = native.coo_slots(indptr, indices, rows, cols)
    row_of = np.repeat(np.arange(n), np.diff(indptr))
    assert np.array_equal(row_of[slot], rows) and np.array_equal(indices[slot], cols)
    A = sp.csr_matrix((np.bincount(slot, weights=vals, minlength=indices.size), indices, indptr), shape=(n, n))
    ref = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).toarray()
    assert np.allclose(A.toarray(), ref, rtol=0, atol=1e-14)
    absent = next((r, c) for r in range(n) for c in range(n)
                  if c not in indices[indptr[r]:indptr[r + 1]])
    with pytest.raises(ValueError, match="not in the pattern"):
        native.coo_slots(indptr, indices, [absent[0]], [absent[1]])


def test_native_solve_of_several_sides_is_each_single_solve_bit_for_bit():
    """native.Cholesky.solve_many_with (the rock's interface block, SPDFactor on columns): for
    1 to 7 right-hand sides at once (groups of 4 and the rest), each column is the answer of
    solve_with to the last bit, and solves its system."""
    from coupling import native
    rng = np.random.default_rng(35)
    n = 200
    pat = pair_pattern(*_links(rng, n, 500), *_links(rng, n, 500), n)
    v = pat["lap0"] + 0.7 * pat["lap1"]
    v[pat["diag"]] += rng.uniform(0.1, 3.0, n)
    ch = native.Cholesky(pat["indptr"], pat["indices"])
    f, = ch.factor_many([v])
    A = _dense(pat, v)
    for k in (1, 2, 3, 4, 7):
        B = rng.normal(size=(n, k))
        X = ch.solve_many_with(f, B)
        for c in range(k):
            assert np.array_equal(X[:, c], ch.solve_with(f, B[:, c]))
        assert np.allclose(A @ X, B, rtol=0, atol=1e-10)
    ch.close()


def test_order_cache_reuses_an_order_across_processes_and_refuses_a_bad_file(tmp_path, capsys):
    """network.OrderCache: an order saved by one pass is the order the next one reuses (the
    very permutation AMD made, and the same solution), a file that is not an order file or
    holds a wrong order is ignored (the order made afresh), and a caller changing the order
    it got cannot change the cache's."""
    from coupling import network
    rng = np.random.default_rng(5)
    n = 80
    pat = pair_pattern(*_links(rng, n, 200), *_links(rng, n, 200), n)
    fresh = network._amd_order(pat["indptr"], pat["indices"], n)
    path = tmp_path / "orders.npz"
    try:
        cache = network.OrderCache.load(path)                 # no file yet: empty
        network.use_order_cache(cache)
        made = fill_reducing_order(pat["indptr"], pat["indices"])
        assert (cache.hits, cache.misses) == (0, 1) and np.array_equal(made, fresh)
        made[:] = 0                                           # the caller's copy only
        cache.orders["0" * 32] = np.arange(3)                 # an order this pass did not use
        cache.save(path)
        assert list(network.OrderCache.load(path).orders) == [cache.key(pat["indptr"], pat["indices"])]
        again = network.OrderCache.load(path)
        network.use_order_cache(again)
        reused = fill_reducing_order(pat["indptr"], pat["indices"])
        assert (again.hits, again.misses) == (1, 0) and np.array_equal(reused, fresh)
        reused[:] = 0
        assert np.array_equal(fill_reducing_order(pat["indptr"], pat["indices"]), fresh)
        # another pattern (one more link) is not taken for this one
        other = pair_pattern(*_links(np.random.default_rng(6), n, 201), *_links(rng, n, 200), n)
        fill_reducing_order(other["indptr"], other["indices"])
        assert again.misses == 1
        # a wrong order under the right key (two entries the same): made afresh
        bad = network.OrderCache()
        bad.orders[bad.key(pat["indptr"], pat["indices"])] = np.r_[fresh[:-1], fresh[0]]
        network.use_order_cache(bad)
        assert np.array_equal(fill_reducing_order(pat["indptr"], pat["indices"]), fresh) and bad.misses == 1
        # a file that is not an order file: a message, an empty cache
        path.write_bytes(b"not an npz")
        broken = network.OrderCache.load(path)
        assert broken.orders == {} and "not an order file" in capsys.readouterr().err
    finally:
        network.use_order_cache(None)
    # a pass using the cache factorises in the order it holds: the same solution to the last bit
    vals = (pat["lap0"] + 2.0 * pat["lap1"]).astype(float)
    vals[pat["diag"]] += 1.0
    b = rng.standard_normal(n)
    s1 = CholeskySolver(pat["indptr"], pat["indices"], vals, backend="native-amd")
    x1 = s1.solve(b)
    try:
        reused = network.OrderCache.load(tmp_path / "none.npz")
        network.use_order_cache(reused)
        fill_reducing_order(pat["indptr"], pat["indices"])
        s2 = CholeskySolver(pat["indptr"], pat["indices"], vals, backend="native-amd")
        assert reused.hits == 1
    finally:
        network.use_order_cache(None)
    assert np.array_equal(s2.solve(b), x1)
    A = sp.csr_matrix((vals, pat["indices"], pat["indptr"]), shape=(n, n))
    assert np.allclose(A @ x1, b, rtol=0, atol=1e-10 * np.abs(b).max())
