"""The rock the coupled passes use (fem.coupled.rock_operators: lumped P1, stepped with
backward Euler by fem.coupled.RockStep) against exact half-space solutions (fem/verify.py):
fixed surface temperature (erfc) and constant surface flux (ierfc); observed convergence
rates in h and dt, the L2 quadrature, the energy balance, the verify-rock CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

dolfinx = pytest.importorskip("dolfinx")

from conftest import ROOT
from fem.coupled import RockStep, uniform_surface_power
from fem.mesh import FAR, INTERFACE, build_rock_mesh
from fem.verify import DEPTH, Q, T0, T1, WIDTH, exact, l2_error, operators, rates, run, study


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


@pytest.fixture(scope="module")
def ops20():
    return operators(DEPTH / 20)


def test_l2_error_integrates_exactly(ops20):
    ops = ops20
    # a P1 field against itself (linear in x and y, periodic merge and far dofs included:
    # far dofs hold t_far = 300, so take a field equal to 300 at y = depth)
    f = lambda x, y: 300.0 + 7.0 * (DEPTH - y) / DEPTH + 0.0 * x        # noqa: E731
    T = f(ops.coords[:, 0], ops.coords[:, 1])
    assert l2_error(ops, T, f) < 1e-12 * 300.0 * np.sqrt(WIDTH * DEPTH)
    # a constant error c: ||c|| = c sqrt(area); a quadratic error (y/D)^2: int_0^D (y/D)^4 dy = D / 5
    assert l2_error(ops, T, lambda x, y: f(x, y) - 2.0) == pytest.approx(2.0 * np.sqrt(WIDTH * DEPTH), rel=1e-12)
    assert l2_error(ops, T, lambda x, y: f(x, y) - (y / DEPTH) ** 2) == pytest.approx(
        np.sqrt(WIDTH * DEPTH / 5.0), rel=1e-12)


def test_rock_step_holds_the_surface_and_solves_the_interior(ops20):
    """Dirichlet surface: the interface dofs at 1300 K, every other row of
    (M/dt + K) T = M/dt T_old - K_far T_far satisfied to round-off."""
    ops = ops20
    dt = 1e-7
    s = RockStep(ops, dt, t_surface=1300.0)
    T_old = exact("dirichlet", ops.coords[:, 1], T0)
    T = s.step(T_old)
    surf = np.abs(ops.coords[:, 1]) < 1e-15
    assert surf.sum() == s.fixed.size > 0 and np.all(T[surf] == 1300.0)
    res = s.A @ T - (ops.M / dt * T_old - ops.K_far @ np.full(ops.n_far, 300.0))
    assert np.abs(res[~surf]).max() < 1e-12 * np.abs(ops.M / dt * T_old).max()


def test_uniform_surface_power_is_the_exact_p1_load(ops20):
    """Two Gauss points per edge: node loads Q (h_left + h_right) / 2, total Q x width."""
    ops = ops20
    from fem.coupled import surface_interpolation
    xs, ps = uniform_surface_power(ops, Q)
    load = surface_interpolation(ops, xs).T @ ps
    assert load.sum() == pytest.approx(Q * WIDTH, rel=1e-13)
    x_lo, x_hi, d_lo, d_hi = ops.edges
    want = np.bincount(d_lo, 0.5 * Q * (x_hi - x_lo), load.size) + np.bincount(d_hi, 0.5 * Q * (x_hi - x_lo), load.size)
    assert np.allclose(load, want, rtol=1e-12, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["dirichlet", "flux"])
def test_convergence_in_h_and_dt(case):
    """Measured here: dirichlet 2.22, 1.94 in h and 0.95, 0.97 in dt; flux 1.82, 2.02 and
    0.95, 0.98 (divisions 20, 40, 80 of the depth; 4, 8, 16 steps)."""
    r = study(case)
    assert np.all(np.array(r["rate_h"]) > 1.7), r             # lumped P1: second order in L2
    assert np.all(np.array(r["rate_dt"]) > 0.8) and np.all(np.array(r["rate_dt"]) < 1.3), r   # backward Euler
    assert r["L2_h_K_m"][-1] < 1e-6                           # K m: 0.1 K rms over the 22 um x 2 um strip


def test_flux_energy_balance():
    """Stored + out through the far boundary = Q x width x (t1 - t0), to round-off."""
    ops, T, _ = run(DEPTH / 40, 50, "flux")
    T_init = exact("flux", ops.coords[:, 1], T0)
    dt = (T1 - T0) / 50
    s = RockStep(ops, dt)
    power = uniform_surface_power(ops, Q)
    Tn, far = T_init, 0.0
    for _ in range(50):
        Tn = s.step(Tn, power)
        far += dt * float(np.sum(ops.K @ Tn) + np.sum(ops.K_far @ np.full(ops.n_far, 300.0)))
    assert np.array_equal(Tn, T)
    gained = float(np.sum(ops.M * (T - T_init)))
    assert gained + far == pytest.approx(Q * WIDTH * (T1 - T0), rel=1e-11, abs=0)
    assert abs(far) < 1e-6 * gained                          # the far boundary is out of reach


@pytest.mark.slow
def test_verify_rock_cli(tmp_path):
    out = tmp_path / "v" / "verify.json"
    cmd = [sys.executable, "-m", "fem.verify", "--out", str(out), "--h-divisions", "20", "40", "--dt-steps", "4", "8"]
    ok = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    v = json.loads(out.read_text())
    assert v["passed"] and set(v["cases"]) == {"dirichlet", "flux"} and "rock_operators" in v["operators"]
    assert v["cases"]["dirichlet"]["rate_h"][0] > 2.0 and v["min_rate_h"] == 1.7
    bad = subprocess.run(cmd[:4] + [str(tmp_path / "bad.json")] + cmd[5:] + ["--min-rate-h", "2.5"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1 and "FAILED" in bad.stderr and "below the threshold 2.5" in bad.stderr
    assert not (tmp_path / "bad.json").exists()
