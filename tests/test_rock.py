"""The wall rock: the 1D chain against exact answers, the upper rock's moving frame, and the
thermal_rock stage on the tiny scene's run through its pass / verify / gather file targets
(energy, bounds, outputs, the same answer as the one-process run)."""
import json
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from conftest import ROOT, run_stage
from coupling.network import Links
from fem.coupled import CoupledStep, chain_operators, rock_operators, surface_interpolation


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


# -- the upper rock's moving frame -----------------------------------------------------------
L_FRAME = 10e-6


@pytest.fixture(scope="module")
def frame_ops():
    from fem.mesh import build_rock_mesh
    rock = build_rock_mesh(L_FRAME, 5e-6, 0.25e-6, 1e-6)
    return rock_operators(rock, conductivity=2.9e-6, rho_cp=2.9, t_far=300.0)


def _one_grain_run(ops, *, slip0, grain_x=None, atom_x=None):
    """rock_pass over two samples (slip0 -> slip0 + 10 nm at 1 m/s) of one grain touching both
    walls at ``grain_x`` (gouge frame) and heated, or (``atom_x``) of one heated atom of each
    wall at those gouge-frame x and a grain touching nothing.  Returns the result."""
    from coupling.thermal import NetworkSamples
    from fem.rock_pass import rock_pass
    slip = np.array([slip0, slip0 + 10e-9])
    E = 1e-12                                                  # J
    none = (np.zeros(0, np.int64), np.zeros(0))
    if grain_x is not None:
        pts = [{2: (np.array([0]), np.array([grain_x])), 3: (np.array([0]), np.array([grain_x]))}] * 2
        heat, wall_heat = np.array([[0.0], [E]]), {2: np.zeros((2, 1)), 3: np.zeros((2, 1))}
        wall_x = {2: np.zeros((2, 1)), 3: np.zeros((2, 1))}
    else:
        pts = [{2: none, 3: none}] * 2
        heat, wall_heat = np.zeros((2, 1)), {2: np.array([[0.0], [E]]), 3: np.array([[0.0], [E]])}
        wall_x = {2: np.full((2, 1), atom_x[0]), 3: np.full((2, 1), atom_x[1])}
    ns = NetworkSamples(slip=slip, links=[(np.zeros(0, np.int64), np.zeros(0, np.int64))] * 2,
                        wall_contacts=np.zeros((2, 1)), heat=heat, heat_walls=np.zeros(2), y=np.zeros((2, 1)),
                        mass=np.array([1e-18]), wall_points=pts, wall_x=wall_x, wall_heat=wall_heat)
    return rock_pass(ns, ops, ops, k_c=1e-6, cp=1000.0, velocity=1.0, substeps=4)


def _heat_centre(ops, T, near):
    """Where the heat of a rock is: the heat-weighted mean x, offsets wrapped around ``near``
    (the rock is periodic)."""
    w = ops.M * (T - 300.0)
    off = np.mod(ops.coords[:, 0] - near + 0.5 * L_FRAME, L_FRAME) - 0.5 * L_FRAME
    return near + float(np.sum(w * off) / np.sum(w)), float(np.sum(w))


@pytest.mark.parametrize("source", ["grain contact", "wall atom"])
def test_upper_rock_moves_with_the_upper_wall(frame_ops, source):
    """A point x of the gouge frame is at x - slip (mod L) in the upper rock and at x in the
    lower one.  Slip 13 um on L = 10 um: a hot grain at x = 7 um heats the upper rock at
    4 um (x + slip would give 0 um), a hot wall atom at x = 2 um heats it at 9 um (x + slip:
    5 um); the lower rock at 7 um and at its atom's 6 um."""
    ops = frame_ops
    if source == "grain contact":
        res = _one_grain_run(ops, slip0=13e-6, grain_x=7e-6)
        want_lower, want_upper = 7e-6, 7e-6 - 13.005e-6 + 2 * L_FRAME     # mean slip of the two samples
    else:
        res = _one_grain_run(ops, slip0=13e-6, atom_x=(6e-6, 2e-6))
        want_lower, want_upper = 6e-6, 2e-6 - 13e-6 + 2 * L_FRAME          # the atoms' sample-k slip
    lower, e_lo = _heat_centre(ops, res["T_rocks"][0], want_lower)
    upper, e_up = _heat_centre(ops, res["T_rocks"][1], want_upper)
    assert e_lo > 0 and e_up > 0 and abs(res["energy_rel_error"]) < 1e-9
    assert abs(lower - want_lower) < 0.03e-6, lower
    assert abs(upper - want_upper) < 0.03e-6, upper


# -- the stage on the tiny scene -------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_store(request):
    """store.h5 of the tiny scene: $GOUGE_TINY_STORE when set (a store of an earlier run, to
    spare a LIGGGHTS run), else the session's tiny run."""
    p = os.environ.get("GOUGE_TINY_STORE")
    return Path(p) if p else request.getfixturevalue("tiny") / "store.h5"


@pytest.fixture(scope="module")
def rock_run(tiny_store, tmp_path_factory):
    """The stage as make runs it: every pass, the verification, then gather."""
    from coupling.scene import read_json
    from workflow.stages.thermal_rock import pass_files
    out = tmp_path_factory.mktemp("tiny_rock")
    run_stage("validate", ROOT / "tests/scenes/tiny_rock.toml", "--outdir", out)
    sc = out / "scene.json"
    files = []
    for b, V, name in pass_files(read_json(sc)):
        run_stage("thermal_rock", "pass", "--scene", sc, "--store", tiny_store,       # the scene sets k_c
                  "--boundary", b, "--velocity", repr(V), "--orders", out / f"rock/orders_{b}.npz", "--out", out / name)
        files.append(out / name)
    run_stage("thermal_rock", "verify", "--scene", sc, "--out", out / "rock/verify.json")
    run_stage("thermal_rock", "gather", "--scene", sc, "--store", tiny_store, "--kc", out / "none.json",
              "--verify", out / "rock/verify.json",
              "--passes", *files, "--out", out / "thermal_rock.h5")
    return out


def test_pass_files_of_the_tiny_scene(rock_run):
    from coupling.scene import read_json
    from workflow.stages.thermal_rock import pass_files
    assert pass_files(read_json(rock_run / "scene.json")) == [
        ("fem", 0.3, "rock/fem_V0.3.h5"), ("fixed", 0.3, "rock/fixed_V0.3.h5"), ("chain", 0.3, "rock/chain_V0.3.h5"),
        ("fem", 10.0, "rock/fem_V10.h5"), ("fixed", 10.0, "rock/fixed_V10.h5"), ("chain", 10.0, "rock/chain_V10.h5")]


def test_a_pass_reusing_the_orders_of_another_is_the_pass_without_them(rock_run, tiny_store, tmp_path):
    """The second velocity's passes took their fill-reducing orders from the first ones'
    (--orders, as make runs them): the same temperatures to the last bit as a pass that makes
    its own."""
    import h5py
    from coupling.network import OrderCache
    for b in ("fem", "chain", "fixed"):
        assert OrderCache.load(rock_run / f"rock/orders_{b}.npz").orders        # written by the first pass
    alone = tmp_path / "fem_V10.h5"
    run_stage("thermal_rock", "pass", "--scene", rock_run / "scene.json", "--store", tiny_store,
              "--boundary", "fem", "--velocity", "10.0", "--out", alone)
    with h5py.File(rock_run / "rock/fem_V10.h5") as a, h5py.File(alone) as b:
        names = []
        a.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        assert "T_final_K" in names and "T_rock_lower_K" in names
        for n in names:
            assert np.array_equal(a[n][()], b[n][()]), n


def test_thermal_rock_stage(rock_run):
    import h5py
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
    # the verification of the operators the passes use, as verify.json has it
    ver = json.loads((rock_run / "rock/verify.json").read_text())
    assert "rock_operators" in s["rock_verification_operators"] == ver["operators"]
    assert s["erf_L2_rate_h"] == round(ver["cases"]["dirichlet"]["rate_h"][-1], 3)
    assert s["erf_L2_rate_dt"] == round(ver["cases"]["dirichlet"]["rate_dt"][-1], 3)
    assert s["ierfc_L2_rate_h"] == round(ver["cases"]["flux"]["rate_h"][-1], 3)
    assert 1.3 < s["erf_L2_rate_h"] < 2.5 and 0.8 < s["erf_L2_rate_dt"] < 1.3
    # each pass's own wall-clock, as its file has it, and their sum
    walls = []
    for b in ("fem", "chain", "fixed"):
        for i, V in enumerate(("0.3", "10")):
            with h5py.File(rock_run / f"rock/{b}_V{V}.h5") as f:
                assert f.attrs["boundary"] == b and f.attrs["velocity_m_per_s"] == float(V)
                assert s["pass_wall_clock_s"][b][i] == round(float(f.attrs["wall_clock_s"]), 2)
                walls.append(float(f.attrs["wall_clock_s"]))
    assert s["pass_wall_clock_sum_s"] == round(sum(walls), 2)
    for name in ("rock_lower.xdmf", "rock_lower.h5", "rock_upper.xdmf", "thermal_rock.h5"):
        assert (rock_run / name).exists()
    assert not list(rock_run.rglob("*.tmp*"))
    assert "rock_lower.h5" in (rock_run / "rock_lower.xdmf").read_text()
    figs = json.loads((rock_run / "figures" / "index_thermal_rock.json").read_text())["figures"]
    assert "rock_profiles.png" in figs and all((rock_run / "figures" / f).stat().st_size > 1000 for f in figs)
    with h5py.File(rock_run / "thermal_rock.h5") as f:
        for V in ("V_0.3", "V_10"):
            assert f[f"fem/{V}/T_rock_lower_K"][()].min() >= 300.0 - 1e-9
            assert f[f"fem/{V}/T_final_K"][()].min() >= 300.0 - 1e-9
        with h5py.File(rock_run / "rock/chain_V10.h5") as p:
            assert np.array_equal(f["chain/V_10/T_rock_upper_K"][()], p["T_rock_upper_K"][()])


def test_pass_refuses_what_the_scene_does_not_run(rock_run, tiny_store, tmp_path):
    for b, V, rc, why in (("fem", "1.0", 1, "velocity 1 m/s is not one of this scene's"),
                          ("walls", "0.3", 2, "invalid choice: 'walls'")):
        proc = run_stage("thermal_rock", "pass", "--scene", rock_run / "scene.json", "--store", tiny_store,
                         "--boundary", b, "--velocity", V, "--out", tmp_path / "p.h5", check=False)
        assert proc.returncode == rc and why in proc.stderr and not (tmp_path / "p.h5").exists()


def test_gather_refuses_a_missing_pass(rock_run, tiny_store, tmp_path):
    files = sorted((rock_run / "rock").glob("*.h5"))
    assert len(files) == 6
    proc = run_stage("thermal_rock", "gather", "--scene", rock_run / "scene.json", "--store", tiny_store,
                     "--verify", rock_run / "rock/verify.json", "--passes", *files[1:],
                     "--out", tmp_path / "thermal_rock.h5", check=False)
    assert proc.returncode == 1 and "passes missing" in proc.stderr and files[0].stem.split("_V")[0] in proc.stderr
    assert not (tmp_path / "thermal_rock.h5").exists()


def test_one_process_run_is_the_split_run(rock_run, tiny_store, tmp_path):
    """Without a subcommand the stage runs passes, verification and gather in one process:
    the same thermal_rock.h5 and the same metrics (but the wall-clocks)."""
    import h5py
    run_stage("validate", ROOT / "tests/scenes/tiny_rock.toml", "--outdir", tmp_path)
    run_stage("thermal_rock", "--scene", tmp_path / "scene.json", "--store", tiny_store, "--kc", tmp_path / "none.json",
              "--out", tmp_path / "thermal_rock.h5")
    a = json.loads((rock_run / "thermal_rock.json").read_text())
    b = json.loads((tmp_path / "thermal_rock.json").read_text())
    clocks = {"wall_clock_s", "pass_wall_clock_s", "pass_wall_clock_sum_s", "pass_integration_s", "verify_wall_clock_s",
              "wall_clock_parts_s", "stage_elapsed_s"}
    assert set(a) == set(b) and {k: v for k, v in a.items() if k not in clocks} == \
        {k: v for k, v in b.items() if k not in clocks}
    with h5py.File(rock_run / "thermal_rock.h5") as fa, h5py.File(tmp_path / "thermal_rock.h5") as fb:
        names = []
        fa.visit(lambda n: names.append(n) if isinstance(fa[n], h5py.Dataset) else None)
        assert names and all(np.array_equal(fa[n][()], fb[n][()]) for n in names)


def test_a_rock_pass_on_two_ranks_gives_the_serial_answer(rock_run, tiny_store, tmp_path):
    """The FEM rock pass under mpirun -np 2 (each rank builds the rock operators whole, the grain
    system with its rock blocks is solved by MUMPS over the ranks) against the serial pass."""
    import subprocess
    import sys
    import h5py
    out = tmp_path / "fem_V0.3.h5"
    cmd = [sys.executable, "-m", "coupling.launch", "-n", "2", "--", sys.executable, "-m", "workflow.stages.thermal_rock",
           "pass", "--scene", str(rock_run / "scene.json"), "--store", str(tiny_store), "--boundary", "fem",
           "--velocity", "0.3", "--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    with h5py.File(rock_run / "rock" / "fem_V0.3.h5") as a, h5py.File(out) as b:
        for key in ("T_final_K", "T_rock_lower_K", "T_rock_upper_K"):
            x, y = a[key][()], b[key][()]
            assert np.abs(x - y).max() <= 1e-10 * (x.max() - 300.0), key
