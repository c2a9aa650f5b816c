"""The wall rock: the 1D chain against exact answers, the dolfinx solver serial against two
ranks, and the thermal_rock stage on the tiny scene's run (energy, bounds, outputs)."""
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from conftest import ROOT, run_stage
from coupling.network import Links
from fem.coupled import CoupledStep, chain_operators, surface_interpolation


def test_chain_capacity_and_steady_flux_are_exact():
    L, depth, k, rho_cp = 10e-6, 50e-6, 2.9e-6, 2.7e6 * 1e-6       # per slab of 1 um
    ops = chain_operators(length=L, depth=depth, h_interface=0.25e-6, h_far=5e-6, conductivity=k,
                          rho_cp=rho_cp, t_far=300.0, growth=1.2)
    z = np.r_[ops.coords[:, 1], depth]
    assert z[0] == 0.0 and np.all(np.diff(z) > 0) and np.diff(z).max() <= 5e-6 * 1.5
    # the capacities tile the column: rho c_p L depth less the far node's half cell
    assert ops.M.sum() + rho_cp * L * 0.5 * (z[-1] - z[-2]) == pytest.approx(rho_cp * L * depth, rel=1e-12, abs=0)
    # steady state under a surface power P: linear profile, T(0) = T_far + P depth / (k L)
    P = 1e-3
    rhs = np.zeros(ops.K.shape[0])
    rhs[0] = P
    rhs -= ops.K_far @ np.array([300.0])
    T = np.linalg.solve(ops.K.toarray(), rhs)
    assert T[0] == pytest.approx(300.0 + P * depth / (k * L), rel=1e-12, abs=0)
    assert np.allclose(T, 300.0 + P * (depth - ops.coords[:, 1]) / (k * L), rtol=1e-12, atol=0)
    # every point of the interface is the surface node
    phi = surface_interpolation(ops, np.array([0.0, 3e-6, 12e-6]))
    assert np.array_equal(phi.toarray()[:, 0], [1.0, 1.0, 1.0]) and phi.nnz == 3


def test_coupled_step_with_a_chain_conserves_energy():
    ops = chain_operators(length=10e-6, depth=40e-6, h_interface=0.5e-6, h_far=4e-6, conductivity=2.9e-6,
                          rho_cp=2.9, t_far=300.0)
    rng = np.random.default_rng(5)
    C = rng.uniform(1e-15, 5e-15, 50)
    T_g, T_r = rng.uniform(300, 1300, 50), [np.full(ops.K.shape[0], 300.0)] * 2
    step = CoupledStep(C, ops, ops)
    e0 = np.sum(C * T_g) + 2 * np.sum(ops.M * T_r[0])
    out = 0.0
    for dt in (1e-10, 1e-7, 1e-4):
        T_g, T_r, e = step.step(T_g, T_r, dt, Links(np.arange(49), np.arange(1, 50), 1e-6), 1e-6,
                                 [(np.arange(5), np.zeros(5)), (np.arange(45, 50), np.zeros(5))],
                                 rock_sources=[(np.zeros(1), np.array([1e-6])), None])
        out += sum(e["far_out_J"])
        e0 += 1e-6 * dt
        assert T_g.min() >= 300 - 1e-9 and T_g.max() <= 1300 + 1e-9 + 1e-6 * dt / C.min()
        assert abs(e["grains_J"] + sum(e["rocks_J"]) + out - e0) <= 1e-12 * e0


SERIAL_VS_RANKS = """
import sys
from mpi4py import MPI
from fem import verify
s, err = verify.run(verify.DEPTH / 40, 20, sys.argv[1])
energy = s.energy()                      # collective: every rank calls it
if MPI.COMM_WORLD.rank == 0:
    print(repr(err), repr(energy), MPI.COMM_WORLD.size)
"""


@pytest.mark.parametrize("case", ["dirichlet", "flux"])
def test_rock_solver_serial_and_two_ranks_agree(tmp_path, case):
    """The dolfinx rock (periodic constraint, MUMPS LU) on 1 and 2 ranks: same L2 error and
    energy to the direct solver's round-off."""
    from coupling.liggghts import clean_env, mpirun_prefix
    script = tmp_path / "run.py"
    script.write_text(SERIAL_VS_RANKS)
    env = clean_env()
    env["PYTHONPATH"] = str(ROOT)
    got = []
    for ranks in (1, 2):
        cmd = [sys.executable, str(script), case]
        if ranks > 1:
            cmd = mpirun_prefix(2) + cmd
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=ROOT,
                             timeout=600).stdout.split()
        assert int(out[2]) == ranks
        got.append((float(out[0]), float(out[1])))
    assert got[1][0] == pytest.approx(got[0][0], rel=1e-8, abs=0)
    assert got[1][1] == pytest.approx(got[0][1], rel=1e-12, abs=0)


@pytest.fixture(scope="module")
def rock_run(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_rock")
    run_stage("validate", ROOT / "tests/scenes/tiny_rock.toml", "--outdir", out)
    run_stage("thermal_rock", "--scene", out / "scene.json", "--store", tiny / "store.h5", "--kc", out / "none.json",
              "--out", out / "thermal_rock.h5")
    return out


def test_thermal_rock_stage(rock_run):
    s = json.loads((rock_run / "thermal_rock.json").read_text())
    assert s["V_m_per_s"] == [0.3, 10.0]
    assert s["coupled_energy_rel_error"] < 1e-12           # grains + rocks + far boundary
    f_slow, f_fast = s["rock_heat_fraction"]
    assert 0.0 < f_fast < f_slow < 1.0                     # slower: more time to conduct away
    # a warming rock cools the gouge less than walls held at 300 K (comparison principle
    # of the M-matrix scheme), and every temperature is above the initial one
    for Tm, Tf in zip(s["T_max_K"], s["T_max_K_fixed"]):
        assert Tm >= Tf - 1e-9
    assert s["fem_cells"] > 0 and s["fem_dofs"] > 0 and s["chain_nodes"] > 2
    assert 1.3 < s["erf_L2_rate_h"] < 2.5 and 0.8 < s["erf_L2_rate_dt"] < 1.3
    for name in ("rock_lower.xdmf", "rock_lower.h5", "rock_upper.xdmf", "thermal_rock.h5"):
        assert (rock_run / name).exists()
    assert "rock_lower.h5" in (rock_run / "rock_lower.xdmf").read_text()
    figs = json.loads((rock_run / "figures" / "index_thermal_rock.json").read_text())["figures"]
    assert "rock_profiles.png" in figs and all((rock_run / "figures" / f).stat().st_size > 1000 for f in figs)
    import h5py
    with h5py.File(rock_run / "thermal_rock.h5") as f:
        for V in ("V_0.3", "V_10"):
            assert f[f"fem/{V}/T_rock_lower_K"][()].min() >= 300.0 - 1e-9
            assert f[f"fem/{V}/T_final_K"][()].min() >= 300.0 - 1e-9
