"""CoupledStep (rock blocks factorised once per dt, rocks eliminated through the contact
points, grains solved by Cholesky) against MonolithicStep (the former one-matrix LU step):
the same temperatures and energy terms to round-off, energy conserved to round-off, bounds on
stiff cases, the per-dt factorisations and the grain pattern reused."""
import numpy as np
import pytest

pytest.importorskip("dolfinx")

from coupling.network import Links
from fem.coupled import CoupledStep, MonolithicStep, chain_operators, rock_operators
from fem.mesh import build_rock_mesh

K, RHO_CP = 2.9e-6, 2.9e6 * 1e-6          # per slab of 1 um


@pytest.fixture(scope="module")
def fem_ops():
    return rock_operators(build_rock_mesh(10e-6, 20e-6, 0.5e-6, 3e-6), conductivity=K, rho_cp=RHO_CP, t_far=300.0)


@pytest.fixture(scope="module")
def chain_ops():
    return chain_operators(length=10e-6, depth=20e-6, h_interface=0.5e-6, h_far=3e-6, conductivity=K,
                           rho_cp=RHO_CP, t_far=300.0)


def _case(rng, ng, kc):
    i, j = rng.integers(0, ng, 2 * ng), rng.integers(0, ng, 2 * ng)
    keep = i != j
    links = Links(i[keep], j[keep], kc)
    contacts = []
    for _ in range(2):
        g = rng.choice(ng, 25, replace=True)                  # some grains with several contacts
        w = rng.uniform(0.0, 1.0, 25)
        w[:3] = 0.0                                           # contacts of zero conductance (weight 0)
        contacts.append((g, rng.uniform(-10e-6, 20e-6, 25), kc * w))
    sources = [(rng.uniform(0, 10e-6, 4), rng.uniform(0, 1e-9, 4)), None]
    return links, contacts, sources


@pytest.mark.parametrize("kind", ["fem", "chain"])
def test_coupled_step_is_the_monolithic_step(kind, fem_ops, chain_ops):
    ops = fem_ops if kind == "fem" else chain_ops
    rng = np.random.default_rng(21)
    ng = 150
    C = rng.uniform(1e-15, 5e-15, ng)
    kc = 1.5e-6
    new, old = CoupledStep(C, ops, ops), MonolithicStep(C, ops, ops)
    T0 = rng.uniform(300.0, 1300.0, ng)
    Tn, Rn = T0, [np.full(ops.K.shape[0], 300.0)] * 2
    for dt in (1e-10, 1e-8, 1e-6, 1e-6, 1e-4):
        links, contacts, sources = _case(rng, ng, kc)
        src = rng.uniform(0, 1e-6, ng)
        a = new.step(Tn, Rn, dt, links, kc, contacts, source=src, rock_sources=sources)
        b = old.step(Tn, Rn, dt, links, kc, contacts, source=src, rock_sources=sources)
        scale = 1000.0
        assert np.abs(a[0] - b[0]).max() <= 1e-11 * scale
        for ra, rb in zip(a[1], b[1]):
            assert np.abs(ra - rb).max() <= 1e-11 * scale
        e_before = np.sum(C * Tn) + sum(np.sum(ops.M * t) for t in Rn)
        e_in = dt * (src.sum() + sources[0][1].sum())
        e_after = a[2]["grains_J"] + sum(a[2]["rocks_J"]) + sum(a[2]["far_out_J"])
        assert abs(e_after - e_before - e_in) <= 1e-13 * e_before
        for x, y in zip(a[2]["far_out_J"], b[2]["far_out_J"]):
            assert x == pytest.approx(y, rel=1e-8, abs=1e-14 * e_before)
        Tn, Rn = a[0], a[1]


def test_coupled_step_stiff_solves_the_monolithic_system_to_round_off(fem_ops):
    """Tiny grains and a strong k_c (C/dt down to 1e-15 k_c), steps from far below to far
    above every time scale: the answer may differ from the LU's by cond x eps, but it solves
    the monolithic system (MonolithicStep.system) to round-off, the energy balances to
    round-off (the former step's: at dt = 1e-3 both lose 2e-11 of the energy, a balance of
    far fluxes of terms 1e6 times larger) and the grains stay within [300, 1300] K.  (The rock itself may undershoot
    300 K by a little, as the former step did: a contact between two interface dofs adds a
    positive off-diagonal k_c phi_a phi_b to the rock block.)"""
    rng = np.random.default_rng(22)
    ng = 200
    C = rng.uniform(1e-18, 5e-18, ng)
    step, mono = CoupledStep(C, fem_ops), MonolithicStep(C, fem_ops)
    T_g, T_r = rng.uniform(300.0, 1300.0, ng), [np.full(fem_ops.K.shape[0], 300.0)]
    e_prev = np.sum(C * T_g) + np.sum(fem_ops.M * T_r[0])
    for dt in (1e-12, 1e-9, 1e-6, 1e-3):
        links, contacts, _ = _case(rng, ng, 2e-3)
        A, rhs = mono.system(T_g, T_r, dt, links, 2e-3, contacts[:1])
        _, _, e_old = mono.step(T_g, T_r, dt, links, 2e-3, contacts[:1])
        T_g, T_r, e = step.step(T_g, T_r, dt, links, 2e-3, contacts[:1])
        res = rhs - A @ np.r_[T_g, T_r[0]]
        assert np.abs(res).max() <= 1e-11 * np.abs(rhs).max()
        e_now = e["grains_J"] + e["rocks_J"][0]
        err_old = e_prev - e_old["grains_J"] - e_old["rocks_J"][0] - e_old["far_out_J"][0]
        assert abs(e_prev - e_now - e["far_out_J"][0]) <= max(1e-13 * e_prev, 4 * abs(err_old))
        e_prev = e_now
        assert T_g.min() >= 300.0 - 1e-8 and T_g.max() <= 1300.0 + 1e-8


def test_factorisations_are_kept_per_dt_and_the_grain_pattern_reused(fem_ops):
    rng = np.random.default_rng(23)
    ng = 80
    C = rng.uniform(1e-15, 5e-15, ng)
    step = CoupledStep(C, fem_ops, fem_ops)
    links, contacts, _ = _case(rng, ng, 1e-6)
    T, R = np.full(ng, 400.0), [np.full(fem_ops.K.shape[0], 300.0)] * 2
    step.step(T, R, 1e-6, links, 1e-6, contacts)

    def analysis():                                                  # the grain system's symbolic analysis
        return step._solver
    f, s = step.factors(1e-6), analysis()
    assert s is not None
    out1 = step.step(T, R, 1e-6, links, 1e-6, contacts)
    assert step.factors(1e-6) is f and analysis() is s               # nothing refactorised symbolically
    mono = MonolithicStep(C, fem_ops, fem_ops)
    for dt in (2e-6, 3e-6):                                          # the same pattern, new values
        new, old = step.step(T, R, dt, links, 1e-6, contacts), mono.step(T, R, dt, links, 1e-6, contacts)
        assert analysis() is s
        assert np.abs(new[0] - old[0]).max() <= 1e-12 * 400
        assert max(np.abs(x - y).max() for x, y in zip(new[1], old[1])) <= 1e-12 * 400
    assert set(step._factors) == {2e-6, 3e-6}                        # the last two dt
    # the same step again after the others: the same answer (values refilled, not stale)
    out2 = step.step(T, R, 1e-6, links, 1e-6, contacts)
    assert np.array_equal(out1[0], out2[0]) or np.abs(out1[0] - out2[0]).max() < 1e-12 * 400


@pytest.mark.parametrize("kind", ["fem", "chain"])
def test_the_sub_steps_of_a_sample_solved_together_are_the_steps_one_by_one(kind, fem_ops, chain_ops):
    """CoupledStep.steps (the matrices of the sub-steps made first and, sharing a pattern,
    factorised together; the contact geometry made once for the shared arrays; contacts of
    zero conductance left out of the dense blocks) gives the temperatures and energy terms of
    step() called in turn, and of the monolithic step, to round-off."""
    ops = fem_ops if kind == "fem" else chain_ops
    rng = np.random.default_rng(25)
    ng, kc = 120, 1.5e-6
    C = rng.uniform(1e-15, 5e-15, ng)
    links0, contacts0, sources = _case(rng, ng, kc)
    links1, contacts1, _ = _case(rng, ng, kc)
    pts = [(np.concatenate([a[0], b[0]]), np.concatenate([a[1], b[1]]), a[0].size) for a, b in zip(contacts0, contacts1)]
    src = rng.uniform(0, 1e-6, ng)
    subs = []
    for w in (0.25, 0.5, 0.75, 1.0):                                 # the last: sample 0's contacts at k_c = 0
        links = Links(np.r_[links0.i, links1.i], np.r_[links0.j, links1.j],
                      np.r_[np.full(links0.i.size, (1 - w) * kc), np.full(links1.i.size, w * kc)])
        contacts = [(g, x, np.where(np.arange(g.size) < na, (1 - w) * kc, w * kc)) for g, x, na in pts]
        subs.append({"links": links, "k_c": kc, "contacts": contacts, "source": src, "rock_sources": sources})
    T0, R0 = rng.uniform(300.0, 1300.0, ng), [np.full(ops.K.shape[0], 300.0)] * 2
    together = CoupledStep(C, ops, ops).steps(T0, R0, 1e-7, subs)
    one, mono = CoupledStep(C, ops, ops), MonolithicStep(C, ops, ops)
    T, R, Tm, Rm = T0, R0, T0, R0
    for s, (Tt, Rt, et) in zip(subs, together):
        T, R, e = one.step(T, R, 1e-7, s["links"], kc, s["contacts"], source=src, rock_sources=sources)
        Tm, Rm, _ = mono.step(Tm, Rm, 1e-7, s["links"], kc, s["contacts"], source=src, rock_sources=sources)
        for a, b in ((Tt, T), (Tt, Tm)) + tuple(zip(Rt, R)) + tuple(zip(Rt, Rm)):
            assert np.abs(a - b).max() <= 1e-11 * 1000.0
        assert et["grains_J"] == pytest.approx(e["grains_J"], rel=1e-13)
        assert et["far_out_J"] == pytest.approx(e["far_out_J"], rel=1e-8, abs=1e-25)


def test_rock_pass_schur_is_the_monolithic_pass(fem_ops):
    """fem.rock_pass over a made-up run (grains touching both walls, heated grains and wall
    atoms, sample intervals differing by round-off) gives the former monolithic pass's
    temperatures to round-off and balances energy to round-off."""
    from coupling.thermal import NetworkSamples
    from fem.rock_pass import rock_pass
    rng = np.random.default_rng(24)
    n, nsmp = 60, 4
    slip = np.cumsum(np.r_[0.0, np.full(nsmp - 1, 0.5e-6) * (1 + 1e-13 * rng.normal(size=nsmp - 1))])
    links, pts = [], []
    for _ in range(nsmp):
        i, j = rng.integers(0, n, 150), rng.integers(0, n, 150)
        keep = i != j
        links.append((i[keep], j[keep]))
        pts.append({w: (rng.choice(n, 12), rng.uniform(0, 10e-6, 12)) for w in (2, 3)})
    heat = np.cumsum(rng.uniform(0, 1e-12, (nsmp, n)), axis=0)
    wall_heat = {w: np.cumsum(rng.uniform(0, 1e-13, (nsmp, 5)), axis=0) for w in (2, 3)}
    wall_x = {w: np.tile(rng.uniform(0, 10e-6, 5), (nsmp, 1)) for w in (2, 3)}
    ns = NetworkSamples(slip=slip, links=links, wall_contacts=np.zeros((nsmp, n)), heat=heat,
                        heat_walls=np.zeros(nsmp), y=np.zeros((nsmp, n)), mass=rng.uniform(1e-15, 4e-15, n),
                        wall_points=pts, wall_x=wall_x, wall_heat=wall_heat)
    kw = dict(k_c=1.5e-6, cp=800.0, velocity=0.5, substeps=4)
    new = rock_pass(ns, fem_ops, fem_ops, **kw)
    old = rock_pass(ns, fem_ops, fem_ops, method="monolithic", **kw)
    rise = old["T"].max() - 300.0
    assert rise > 0.1
    assert np.abs(new["T"] - old["T"]).max() <= 1e-11 * rise
    assert max(np.abs(a - b).max() for a, b in zip(new["T_rocks"], old["T_rocks"])) <= 1e-11 * rise
    assert abs(new["energy_rel_error"]) < 1e-12 and abs(old["energy_rel_error"]) < 1e-12
    assert new["rock_heat_fraction"] == pytest.approx(old["rock_heat_fraction"], rel=1e-10, abs=0)
    # every sample's heat enters once, whatever dt the pass takes for its interval
    total = (heat[-1] - heat[0]).sum() + sum((h[-1] - h[0]).sum() for h in wall_heat.values())
    assert new["heat_created_J"] == pytest.approx(total, rel=1e-13, abs=0)
