"""The time rule of the second pass's sub-steps (coupling.thermal.substep_weight), the
sub-sampled network samples (coupling.thermal.subsampled) and the error bookkeeping of the
numerics study (workflow.numerics): exact answers."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coupling.thermal import NetworkSamples, second_pass, subsampled, substep_weight
from workflow.numerics import errors_against, observed_orders

A, P = 4.0, 100.0           # k_c tau / C and P tau / C of the one-grain case


def _losing_grain(k_c=2.0e-6, C=1.0e-12, ds=5e-6, V=1.0):
    """One grain touching a wall (held at 300 K) at sample 0 and not at sample 1, heated at a
    constant power: over the interval its conductance to the wall falls linearly to zero."""
    tau = ds / V
    kc = A * C / tau
    cp = 1000.0
    ns = NetworkSamples(slip=np.array([0.0, ds]), links=[(np.zeros(0, int), np.zeros(0, int))] * 2,
                        wall_contacts=np.array([[1.0], [0.0]]), heat=np.array([[0.0], [P * C]]),
                        heat_walls=np.zeros(2), y=np.zeros((2, 1)), mass=np.array([C / cp]))
    return ns, kc, cp, V


def _exact():
    """theta(1) of C dtheta/dt = P - k_c (1 - t / tau) theta, theta(0) = 0, in units of tau."""
    sol = solve_ivp(lambda s, th: P - A * (1.0 - s) * th, (0.0, 1.0), [0.0], rtol=1e-13, atol=1e-12,
                    method="DOP853")
    return float(sol.y[0, -1])


@pytest.mark.parametrize("method", ["pattern", "lu"])
def test_one_sub_step_takes_the_network_at_its_end_or_its_middle(method):
    """One backward-Euler sub-step: at its end the grain has no contact left and heats
    adiabatically (P tau / C); at its middle it keeps half its conductance, P tau / C / (1 + A/2)."""
    ns, kc, cp, V = _losing_grain()
    for rule, want in (("end", P), ("mid", P / (1.0 + 0.5 * A))):
        T = second_pass(ns, k_c=kc, cp=cp, velocity=V, substeps=1, rule=rule, method=method)["T"]
        assert T[0] - 300.0 == pytest.approx(want, rel=1e-12)


def test_both_rules_converge_to_the_exact_solution_at_first_order():
    ns, kc, cp, V = _losing_grain()
    exact = _exact()
    for rule in ("end", "mid"):
        n = np.array([16, 32, 64, 128])
        err = np.array([abs(second_pass(ns, k_c=kc, cp=cp, velocity=V, substeps=int(m), rule=rule)["T"][0]
                            - 300.0 - exact) for m in n])
        orders = observed_orders(list(1.0 / n), list(err))
        assert all(0.9 < p < 1.1 for p in orders), (rule, orders)
        assert err[-1] < 0.01 * exact


def test_an_unknown_rule_is_refused():
    with pytest.raises(ValueError, match="mid"):
        substep_weight(0, 4, "start")


def _steady_run(n=40, nsamp=9, seed=3):
    """Samples of one unchanging network and a heat growing linearly in slip."""
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, n, 90), rng.integers(0, n, 90)
    keep = i != j
    links = [(i[keep], j[keep])] * nsamp
    walls = np.zeros((nsamp, n))
    walls[:, :4] = 1.0
    rate = rng.uniform(0, 1e-13, n)
    slip = np.linspace(0.0, 5e-6 * (nsamp - 1), nsamp)
    return NetworkSamples(slip=slip, links=links, wall_contacts=walls, heat=np.outer(slip / 5e-6, rate),
                          heat_walls=np.zeros(nsamp), y=np.zeros((nsamp, n)), mass=rng.uniform(1e-15, 4e-15, n))


def test_a_coarser_sampling_of_an_unchanging_network_at_the_same_dt_is_the_same_pass():
    ns = _steady_run()
    coarse = subsampled(ns, 4)
    assert coarse.slip.tolist() == ns.slip[::4].tolist() and len(coarse.links) == 3
    a = second_pass(ns, k_c=1e-6, cp=800.0, velocity=0.3, substeps=3)
    b = second_pass(coarse, k_c=1e-6, cp=800.0, velocity=0.3, substeps=12)
    assert np.abs(a["T"] - b["T"]).max() <= 1e-10 * (a["T"].max() - 300.0)
    with pytest.raises(ValueError, match="does not divide"):
        subsampled(ns, 3)


def test_errors_are_relative_to_the_reference_rise_and_orders_recover_the_power():
    ref = {"figures": {"1": {"T_max": 400.0, "T_p999": 380.0, "T_mean": 350.0, "T_std": 10.0}}}
    row = {"figures": {"1": {"T_max": 410.0, "T_p999": 380.0, "T_mean": 350.0, "T_std": 10.5}}}
    errors_against([row], ref, 300.0)
    assert row["errors"]["T_max@1"] == pytest.approx(0.1)        # 10 K of a 100 K rise
    assert row["errors"]["T_std@1"] == pytest.approx(0.05)       # std: relative to itself
    assert row["error"] == pytest.approx(0.1) and row["worst"] == "T_max@1"
    ref["figures"]["1"]["rock_share"], row["figures"]["1"]["rock_share"] = 0.5, 0.49
    errors_against([row], ref, 300.0)
    assert row["errors"]["rock_share@1"] == pytest.approx(0.02)  # a share: relative to itself
    h = [1.0, 0.5, 0.25]
    assert observed_orders(h, [3.0 * x ** 2 for x in h]) == pytest.approx([2.0, 2.0])


def _stiff_run(rng, n=120, nsamp=5, empty=None):
    """Samples of changing random links (sample ``empty`` without any contact at all), wall
    contacts on a few grains, grain 0 never touching anything, heat growing in every grain."""
    links, walls = [], np.zeros((nsamp, n))
    for k in range(nsamp):
        i, j = rng.integers(1, n, 300), rng.integers(1, n, 300)
        keep = i != j
        links.append((i[keep], j[keep]) if k != empty else (np.zeros(0, int), np.zeros(0, int)))
        if k != empty:
            walls[k, rng.integers(1, n, 10)] = 1.0
    heat = np.cumsum(rng.uniform(0, 1e-12, (nsamp, n)), axis=0)
    heat[0] = 0.0
    return NetworkSamples(slip=np.linspace(0.0, 5e-6 * (nsamp - 1), nsamp), links=links, wall_contacts=walls,
                          heat=heat, heat_walls=np.zeros(nsamp), y=np.zeros((nsamp, n)),
                          mass=rng.uniform(1e-15, 4e-15, n))


@pytest.mark.parametrize("dt", [1e-12, 1e-9, 1e-6, 1e-3, 1.0])
def test_the_pass_keeps_the_maximum_principle_and_the_energy_at_any_dt(dt):
    """k_c 1e-3 W/K on grains of 1e-12 J/K (C/dt from 1e-24 to 1 k_c): no grain below the
    initial and wall temperature, none above it by more than the sum over sub-steps of the
    largest P_i dt / C_i (the bound backward Euler on an M-matrix gives), energy to round-off;
    grain 0, which nothing touches, follows its own heat exactly."""
    rng = np.random.default_rng(31)
    ns, sub, cp = _stiff_run(rng, empty=2), 4, 800.0
    V = (ns.slip[1] - ns.slip[0]) / (sub * dt)
    r = second_pass(ns, k_c=1e-3, cp=cp, velocity=V, substeps=sub)
    C = ns.mass * cp
    bound = sum(np.max((ns.heat[k + 1] - ns.heat[k]) / C) for k in range(len(ns.slip) - 1))
    assert r["T"].min() >= 300.0 - 1e-9 * bound
    assert r["T"].max() <= 300.0 + bound * (1 + 1e-9)
    assert abs(r["energy_rel_error"]) < 1e-11
    assert r["T"][0] == pytest.approx(300.0 + ns.heat[-1, 0] / C[0], rel=1e-13)


def test_a_run_without_any_contact_heats_each_grain_by_its_own_heat():
    rng = np.random.default_rng(32)
    ns = _stiff_run(rng, nsamp=3)
    ns.links = [(np.zeros(0, int), np.zeros(0, int))] * 3
    ns.wall_contacts[:] = 0.0
    r = second_pass(ns, k_c=1e-6, cp=800.0, velocity=1.0, substeps=3)
    assert np.allclose(r["T"], 300.0 + ns.heat[-1] / (ns.mass * 800.0), rtol=1e-13, atol=0)
    assert r["to_walls_J"] == 0.0


def test_samples_a_pass_cannot_interpolate_are_refused_by_name():
    from coupling.stage import StageError
    from coupling.thermal import check_samples
    ns = _steady_run(nsamp=4)
    check_samples(ns, "good.h5")
    one = subsampled(ns, 3)
    one.slip, one.links, one.heat = one.slip[:1], one.links[:1], one.heat[:1]
    with pytest.raises(StageError, match="one.h5: 1 sample"):
        check_samples(one, "one.h5")
    back = _steady_run(nsamp=4)
    back.slip = back.slip[[0, 2, 1, 3]]
    with pytest.raises(StageError, match="back.h5: the slip goes back from sample 1"):
        check_samples(back, "back.h5")
    dup = _steady_run(nsamp=4)
    dup.slip[2] = dup.slip[1]
    with pytest.raises(StageError, match="dup.h5: samples 1 and 2 are at the same slip"):
        check_samples(dup, "dup.h5")
    nan = _steady_run(nsamp=4)
    nan.heat[3, 5] = np.nan
    with pytest.raises(StageError, match="nan.h5: sample 3 has non-finite heat_J"):
        check_samples(nan, "nan.h5")


def test_the_extreme_suite_bounds_hold_with_signed_sources_and_catch_a_breach(monkeypatch):
    """workflow.extreme.bounded_pass: heat sinks (negative increments, as the heat fix's
    per-atom kick correction gives some grains) widen the bound downwards; a temperature
    outside the bounds (here a pass made 1 mK too cold at one sample) is reported."""
    import coupling.thermal as th
    from workflow.extreme import bounded_pass
    rng = np.random.default_rng(33)
    ns = _stiff_run(rng)
    keep = ns.heat[:, 0].copy()
    ns.heat[:, 0] = -np.linspace(0.0, 1e-12, len(ns.slip))   # grain 0 (touching nothing) is a heat sink
    r = bounded_pass(ns, k_c=1e-6, cp=800.0, velocity=0.5, substeps=4, t0=300.0)
    assert r["max_principle_ok"] and r["negative_heat_increments"] >= 1 and r["lowest_K"] < 300.0
    true_pass = th.second_pass

    def too_cold(*a, **kw):
        out = true_pass(*a, **kw)
        s = sorted(out["reports"])[1]
        out["reports"][s] = np.minimum(out["reports"][s], 300.0 - 1e-3)
        return out
    monkeypatch.setattr(th, "second_pass", too_cold)
    ns.heat[:, 0] = keep                            # no sinks: nothing may fall below 300 K
    r = bounded_pass(ns, k_c=1e-6, cp=800.0, velocity=0.5, substeps=4, t0=300.0)
    assert not r["max_principle_ok"] and r["below_initial_K"] > 5e-4
