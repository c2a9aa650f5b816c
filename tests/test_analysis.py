"""Analysis functions against hand-built inputs with known answers."""
import numpy as np
import pytest

from coupling import analysis as an


def test_disc_area_below_exact():
    r = np.array([1.0, 2.0])
    yc = np.array([0.0, 5.0])
    assert np.allclose(an.disc_area_below(yc, r, -10.0), 0.0)
    assert np.allclose(an.disc_area_below(yc, r, 10.0), np.pi * r ** 2)
    assert np.allclose(an.disc_area_below(yc, r, yc), np.pi * r ** 2 / 2)
    # segment of height r/2 below the chord: r^2 (theta - sin theta)/2 with cos(theta/2) = 1/2
    theta = 2 * np.arccos(0.5)
    assert an.disc_area_below(np.array([0.0]), np.array([1.0]), -0.5)[0] == pytest.approx((theta - np.sin(theta)) / 2, rel=1e-6, abs=0)


def test_solid_fraction_profile_square_lattice():
    a, r, L = 1.0, 0.4, 10.0
    x, y = np.meshgrid(np.arange(10) * a, np.arange(20) * a + 0.5)
    edges = np.arange(0, 21) * a           # each slice holds one row of discs whole
    phi = an.solid_fraction_profile(y.ravel(), np.full(x.size, r), edges, L)
    assert np.allclose(phi, np.pi * r * r / a / a)
    # slices cutting every disc in half: each slice holds two halves, same fraction
    phi2 = an.solid_fraction_profile(y.ravel(), np.full(x.size, r), edges[:-1] + 0.5, L)
    assert np.allclose(phi2, np.pi * r * r / a / a)


def test_linear_velocity_profile_gives_uniform_shear_rate():
    rng = np.random.default_rng(0)
    y = rng.permutation((np.arange(2000) + 0.5) * 10e-6 / 2000)   # 100 evenly spread per slice
    gamma = 1e6
    vx = gamma * y
    edges = np.linspace(0, 10e-6, 21)
    centres = 0.5 * (edges[1:] + edges[:-1])
    prof = an.slice_mean(y, vx, np.ones_like(y), edges)
    rate = an.shear_rate(centres, prof)
    assert np.allclose(rate, gamma, rtol=1e-9)


def test_slice_mean_weighting_and_empty_slices():
    y = np.array([0.5, 0.5, 2.5])
    v = np.array([1.0, 4.0, 7.0])
    w = np.array([3.0, 1.0, 1.0])
    m = an.slice_mean(y, v, w, np.array([0.0, 1.0, 2.0, 3.0]))
    assert m[0] == pytest.approx((3 * 1 + 4) / 4, rel=1e-6, abs=0)
    assert np.isnan(m[1]) and m[2] == 7.0


def test_moving_average():
    x = np.linspace(0, 10, 101)
    assert np.allclose(an.moving_average(x, np.full_like(x, 3.0), 2.0), 3.0)
    assert np.allclose(an.moving_average(x, 2 * x + 1, 2.0), 2 * x + 1)    # centred: linear kept
    assert np.allclose(an.moving_average(x, x ** 2, 0.0), x ** 2)


def test_friction_stats_synthetic_curve():
    slip = np.linspace(0, 500e-6, 5001)
    mu = 0.46 + 0.3 * np.exp(-((slip - 20e-6) / 5e-6) ** 2)
    mu = mu + 0.01 * np.sin(2 * np.pi * slip / 7e-6)
    st = an.friction_stats(slip, mu, window=1e-6, plateau_from=100e-6)
    assert st["mu_steady"] == pytest.approx(0.46, abs=5e-4)
    assert st["mu_steady_std"] == pytest.approx(0.01 / np.sqrt(2), rel=0.02, abs=0)
    assert st["slip_at_peak_m"] == pytest.approx(20e-6, abs=1e-6)
    assert st["mu_peak"] == pytest.approx(0.76, abs=0.01)
    assert 5e-6 < st["weakening_distance_m"] < 20e-6


def test_shear_band_top_hat():
    centres = np.arange(30) + 0.5
    rate = np.where((centres > 10) & (centres < 16), 5.0, 0.1)
    b = an.shear_band(centres, rate, 0.5)
    assert b["width_m"] == pytest.approx(6.0, rel=1e-6, abs=0)
    assert b["locus_m"] == pytest.approx(13.0, rel=1e-6, abs=0)
    assert b["rate_mean_per_s"] == pytest.approx(5.0, rel=1e-6, abs=0)


def test_local_solid_fraction_square_lattice():
    a, r = 1.0, 0.45
    x, y = np.meshgrid(np.arange(8) * a + 0.5, np.arange(8) * a)
    phi = an.local_solid_fraction(x.ravel(), y.ravel(), np.full(64, r), 8.0)
    inner = (y.ravel() > 0.5) & (y.ravel() < 6.5)
    assert np.allclose(phi[inner], np.pi * r * r / (a * a))
    assert np.isnan(phi[y.ravel() == 0]).all()      # open edges: unbounded cells


def test_inertial_number():
    assert an.inertial_number(1e6, 1e-6, 2700.0, 2e8) == pytest.approx(np.sqrt(2700 / 2e8), rel=1e-6, abs=0)


# -- profiles bounded by the walls, accommodation zone, instantaneous band (issue 8) -------

def test_shear_rate_stops_at_nan_slices():
    c = np.arange(10) + 0.5
    v = 3.0 * c
    v[[0, 6, 8, 9]] = np.nan                          # outside the gouge / empty: runs 1-5 and 7
    rate = an.shear_rate(c, v)
    assert np.allclose(rate[1:6], 3.0, rtol=1e-12, atol=0)     # one-sided at the run's ends, no NaN leak
    assert np.isnan(rate[[0, 6, 7, 8, 9]]).all()               # a run of one slice has no rate
    # a step at the edge of the run is not smoothed into the NaN slice beyond it
    v2 = np.array([np.nan, 0.0, 0.0, 10.0, np.nan])
    assert np.allclose(an.shear_rate(np.arange(5.0), v2)[1:4], [0.0, 5.0, 10.0], rtol=1e-12, atol=0)


def test_in_gouge_per_sample():
    c = np.arange(6) + 0.5
    m = an.in_gouge(c, np.array([0.0, 1.0]), np.array([6.0, 4.5]))
    assert m.shape == (2, 6)
    assert m[0].all() and m[1].tolist() == [False, True, True, True, False, False]
    assert an.in_gouge(c, 2.5, 4.0).tolist() == [False, False, False, True, False, False]   # strict


def test_accommodation_zone_of_a_linear_profile_is_0_9_of_the_gouge():
    yb, yt, V = 1.0, 11.0, 10.0
    c = yb + np.arange(10) + 0.5
    z = an.accommodation_zone(c, V * (c - yb) / (yt - yb), V, yb, yt)
    assert z["lo_m"] == pytest.approx(yb + 0.05 * 10, rel=1e-12, abs=0)
    assert z["hi_m"] == pytest.approx(yb + 0.95 * 10, rel=1e-12, abs=0)
    assert z["width_m"] == pytest.approx(9.0, rel=1e-12, abs=0)


def test_accommodation_zone_of_a_band_of_known_width():
    # vx = V clip((y - 10) / 6, 0, 1): the band is 6 thick, its 5-95 % part 5.4, from 10.3
    c = np.arange(1.0, 30.0)
    V = 2.0
    z = an.accommodation_zone(c, V * np.clip((c - 10) / 6, 0, 1), V, 0.0, 30.0)
    assert (z["lo_m"], z["hi_m"]) == (pytest.approx(10.3, rel=1e-12, abs=0), pytest.approx(15.7, rel=1e-12, abs=0))
    assert z["width_m"] == pytest.approx(5.4, rel=1e-12, abs=0)
    # slices outside the gouge (and NaN ones) are not used, whatever they hold
    vx = V * np.clip((c - 10) / 6, 0, 1)
    vx[-3:] = 0.0
    vx[5] = np.nan
    z2 = an.accommodation_zone(c, vx, V, 0.0, 26.5)
    assert z2["width_m"] == pytest.approx(5.4, rel=1e-12, abs=0)


def test_accommodation_zone_of_steps():
    c = np.arange(10) + 0.5                     # gouge [0, 10]
    step = np.where(c > 4, 1.0, 0.0)            # slip between the slices at 3.5 and 4.5
    z = an.accommodation_zone(c, step, 1.0, 0.0, 10.0)
    assert (z["lo_m"], z["width_m"]) == (pytest.approx(3.55, rel=1e-12, abs=0), pytest.approx(0.9, rel=1e-12, abs=0))
    # the whole gouge moves with the upper wall: the step is at the lower wall's surface,
    # between it (vx = 0) and the first slice centre
    z = an.accommodation_zone(c, np.ones(10), 1.0, 0.0, 10.0)
    assert (z["lo_m"], z["hi_m"]) == (pytest.approx(0.025, rel=1e-12, abs=0), pytest.approx(0.475, rel=1e-12, abs=0))
    # not monotonic: the zone runs from the first 5 % to the last 95 % crossing
    u = np.array([0.0, 0.0, 0.5, 1.0, 1.0, 0.5, 1.0, 1.0, 1.0, 1.0])
    z = an.accommodation_zone(c, u, 1.0, 0.0, 10.0)
    assert (z["lo_m"], z["hi_m"]) == (pytest.approx(1.6, rel=1e-12, abs=0), pytest.approx(6.4, rel=1e-12, abs=0))


def test_displacement_profiles_of_a_simple_shear():
    """Grains in a simple shear of rate gamma, samples 0.5 us apart: each slice's velocity
    from the displacements is the mean of gamma y over the grains counted at their mean
    height over the interval (grains that move up or down change slice)."""
    rng = np.random.default_rng(4)
    n, gamma = 4000, 2e5
    y0 = rng.uniform(0.0, 10e-6, n)
    times = np.array([0.0, 0.5e-6, 1.0e-6, 1.5e-6])
    # each grain moves up or down by a little over the run (it changes slice)
    dy = rng.uniform(-0.3e-6, 0.3e-6, n)
    y = np.array([y0 + dy * t / times[-1] for t in times])
    ym = 0.5 * (y[1:] + y[:-1])
    xu = np.zeros((4, n))
    for k in range(1, 4):
        xu[k] = xu[k - 1] + gamma * ym[k - 1] * (times[k] - times[k - 1])
    edges = np.linspace(-1e-6, 11e-6, 13)
    centres = 0.5 * (edges[1:] + edges[:-1])
    prof = an.displacement_velocity_profiles(xu, y, np.ones(n), times, edges, np.zeros(4), np.full(4, 10e-6))
    assert prof.shape == (3, 12)
    assert np.isnan(prof[:, [0, 11]]).all()          # outside the gouge [0, 10 um]
    # each slice: the mean of gamma y over its grains (their mean heights)
    for k in range(3):
        expect = an.slice_mean(ym[k], gamma * ym[k], np.ones(n), edges)[1:11]
        assert np.allclose(prof[k, 1:11], expect, rtol=1e-12, atol=0)
        assert np.allclose(prof[k, 1:11], gamma * centres[1:11], rtol=0, atol=0.05 * gamma * 1e-6)


def test_instantaneous_bands_width_and_peak():
    widths = np.full(20, 0.5)
    r = np.full((3, 20), 1.0)
    r[0, 5:11] = 4.0                                   # one band of 6 slices: 3.0 wide
    r[1, 2:4] = -6.0                                   # two bands (sign does not matter): 2 + 3 slices
    r[1, 15:18] = 5.0
    r[2] = np.nan                                      # no finite slice
    r[0, 0] = np.nan
    b = an.instantaneous_bands(r, widths, 0.5)
    assert b["peak_per_s"][:2].tolist() == [4.0, 6.0]
    assert b["width_m"][:2].tolist() == [3.0, 2.5]
    assert np.isnan(b["peak_per_s"][2]) and np.isnan(b["width_m"][2])
    # a linear velocity gives a uniform rate: the whole gouge is the band
    assert an.instantaneous_bands(np.full(7, 3e5), np.full(7, 1e-6))["width_m"][0] == pytest.approx(7e-6, rel=1e-12, abs=0)


def test_undeformed_fraction_of_a_step_displacement():
    """Grains below h did not move, those above moved with the upper wall: the fraction is
    (h - y_bot) / (y_top - y_bot), with slices cut by the surfaces counted by their part."""
    rng = np.random.default_rng(5)
    y = rng.uniform(0.2, 9.7, 5000)
    slip = 100.0
    disp = np.where(y < 4.0, 0.01 * rng.uniform(-1, 1, y.size), slip)    # < 5 % of the slip below 4
    edges = np.arange(0.0, 11.0)
    f = an.undeformed_fraction(y, disp, np.ones_like(y), edges, 0.2, 9.7, slip)
    assert f == pytest.approx((4.0 - 0.2) / 9.5, rel=1e-12, abs=0)
    # a linear profile of displacement: the slices of mean below 5 % of the slip
    disp = slip * (y - 0.2) / 9.5
    f = an.undeformed_fraction(y, disp, np.ones_like(y), edges, 0.2, 9.7, slip)
    assert f == pytest.approx(0.8 / 9.5, rel=1e-12, abs=0)      # only the slice [0.2, 1]: mean 4.2 % of the slip
    # moving backwards is moving: grains below 4 that went back by 10 % of the slip
    disp = np.where(y < 4.0, -0.1 * slip, slip)
    assert an.undeformed_fraction(y, disp, np.ones_like(y), edges, 0.2, 9.7, slip) == 0.0


def test_layer_shear_rate_of_an_affine_flow_is_exact():
    """Grains moving with v_x = a + gdot y (any masses, any heights): the slope is gdot in
    every interval, whatever the grains outside the layer do."""
    from coupling.analysis import layer_shear_rate
    rng = np.random.default_rng(2)
    n, ns, gdot = 50, 4, 3.7e5
    times = np.array([0.0, 1e-7, 2.5e-7, 3e-7])
    y = np.repeat(rng.uniform(0, 1e-5, n)[None, :], ns, axis=0) + 1e-8 * np.arange(ns)[:, None]
    mass = rng.uniform(1, 3, n)
    xu = np.zeros((ns, n))
    for k in range(1, ns):
        h = 0.5 * (y[k] + y[k - 1])
        xu[k] = xu[k - 1] + (2.0 + gdot * h) * (times[k] - times[k - 1])
    members = np.zeros(n, dtype=bool)
    members[:30] = True
    xu[:, 30:] += rng.normal(0, 1e-6, (ns, n - 30))          # the others move anyhow
    rates = layer_shear_rate(xu, y, mass, times, members, np.array([True, False, True]))
    assert rates.shape == (2,) and np.allclose(rates, gdot, rtol=1e-9)


def test_a_run_off_its_normal_stress_or_off_the_gouge_is_refused():
    """analyse refuses a wall series whose upper wall did not carry the imposed load over the
    plateau (mu = shear stress / imposed normal stress would be wrong), or had no contact
    force over a whole block, and passes one within 10 %."""
    import pytest
    from coupling import stage
    from workflow.stages.analyse import NORMAL_STRESS_TOL, check_normal_stress
    sigma = 200e6
    slip = np.linspace(0, 100e-6, 101)
    plateau = slip >= 30e-6
    rng = np.random.default_rng(1)
    ok = sigma * (1 + 0.05 * rng.standard_normal(slip.size))
    check_normal_stress({"normal_stress_Pa": ok, "fy_on_top_mean_N": ok * 1e-10, "slip_m": slip},
                        plateau, sigma, 30, "s.h5")
    high = ok * (1 + NORMAL_STRESS_TOL + 0.02)
    with pytest.raises(stage.StageError, match="not at its normal stress.*loading.normal_stress_MPa = 200"):
        check_normal_stress({"normal_stress_Pa": high, "fy_on_top_mean_N": high, "slip_m": slip},
                            plateau, sigma, 30, "s.h5")
    low = ok * (1 - NORMAL_STRESS_TOL - 0.02)
    with pytest.raises(stage.StageError, match="not at its normal stress"):
        check_normal_stress({"normal_stress_Pa": low, "fy_on_top_mean_N": low, "slip_m": slip},
                            plateau, sigma, 30, "s.h5")
    lifted = ok.copy()
    block = ok * 1e-10
    block[40] = 0.0                     # one block without any contact force: the wall was off the gouge
    with pytest.raises(stage.StageError, match="lost contact.*1 of 101 blocks.*slip 40 um"):
        check_normal_stress({"normal_stress_Pa": lifted, "fy_on_top_mean_N": block, "slip_m": slip},
                            plateau, sigma, 30, "s.h5")
