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
