"""kc_calibration and thermal stages on the tiny scene's store."""
import json

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_stage


@pytest.fixture(scope="module")
def network_run(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_network")
    run_stage("validate", ROOT / "tests/scenes/tiny_network.toml", "--outdir", out)
    sc = out / "scene.json"
    run_stage("kc_calibration", "--scene", sc, "--store", tiny / "store.h5", "--out", out / "kc_calibration.json")
    run_stage("thermal", "--scene", sc, "--store", tiny / "store.h5", "--kc", out / "kc_calibration.json",
              "--out", out / "thermal.h5")
    return out


NX, NY, A, T_SLAB = 10, 9, 1e-6, 1e-6


def _lattice_store(path):
    """A store of two samples of a square lattice: NX columns (periodic, L = NX a) x NY rows
    of identical grains at y = a ... NY a, between a lower wall row at y = 0 and an upper
    one at (NY + 1) a (radius a / 2: surfaces at a / 2 and (NY + 1/2) a, mid-height 5 a).
    Sample 0 links every grain to its right and upper neighbours (and the outer rows to
    the walls); sample 1 drops the vertical links of every other column."""
    ids = np.arange(1, NX * (NY + 2) + 1)
    col = np.tile(np.arange(NX), NY + 2)
    row = np.repeat(np.arange(NY + 2), NX)                    # row 0: lower wall, NY + 1: upper
    kind = np.where(row == 0, 2, np.where(row == NY + 1, 3, 1))
    x, y = (col + 0.5) * A, row * A
    at = lambda r, c: r * NX + (c % NX)                       # noqa: E731
    samples = []
    for vertical_cols in (range(NX), range(0, NX, 2)):
        i1, i2, kd = [], [], []
        for r in range(1, NY + 1):
            for c in range(NX):
                i1.append(at(r, c)); i2.append(at(r, c + 1)); kd.append(0)
                if r < NY and c in vertical_cols:
                    i1.append(at(r, c)); i2.append(at(r + 1, c)); kd.append(0)
        for c in range(NX):                                   # grain-wall contacts
            i1 += [at(0, c), at(NY + 1, c)]; i2 += [at(1, c), at(NY, c)]; kd += [2, 3]
        samples.append((ids[i1], ids[i2], np.array(kd, np.int8)))
    with h5py.File(path, "w") as f:
        f.attrs.update(length_m=NX * A, slab_thickness_m=T_SLAB, d50_m=A, timestep_s=1e-10)
        f["atoms/id"], f["atoms/type"] = ids, kind.astype(np.int32)
        f["atoms/radius"], f["atoms/mass"] = np.full(ids.size, A / 2), np.full(ids.size, 1e-15)
        f["samples/step"] = np.array([0, 1000])
        f["samples/x"], f["samples/y"] = np.array([x, x]), np.array([y, y])
        f["wall/step"], f["wall/slip_m"] = np.array([500, 1000]), np.array([0.5e-6, 1e-6])
        f["contacts/offsets"] = np.cumsum([0] + [s[0].size for s in samples])
        for k, key in enumerate(("id1", "id2", "kind")):
            f[f"contacts/{key}"] = np.concatenate([s[k] for s in samples])


def test_kc_calibration_on_a_square_lattice(tmp_path):
    """The stage on a lattice whose k_eff is exact: the gap of 3 a centred at 5 a holds
    rows 1-3 cold and 7-9 hot; rows 4-6 are free, so each column is 4 links of k_c in series
    and the NX columns are in parallel (the horizontal links carry no heat):
    Q = NX k_c dT / 4, k_eff = Q / (L t) x 3 a / dT = 3 k_c / (4 t).  Sheared: half the
    columns lose their vertical links, so k_eff halves."""
    run_stage("validate", ROOT / "tests/scenes/tiny_network.toml", "--outdir", tmp_path)
    store = tmp_path / "lattice_store.h5"
    _lattice_store(store)
    run_stage("kc_calibration", "--scene", tmp_path / "scene.json", "--store", store,
              "--out", tmp_path / "kc_calibration.json")
    kc = json.loads((tmp_path / "kc_calibration.json").read_text())
    k_eff = 3.0 / (4.0 * T_SLAB)                              # W/m/K for k_c = 1 W/K
    assert kc["k_eff_kc1_W_per_mK"] == pytest.approx(k_eff, rel=5e-6, abs=0)      # the json keeps 6 digits
    assert kc["k_c_W_per_K"] == pytest.approx(0.7 * 2.9 / k_eff, rel=5e-6, abs=0)
    assert kc["k_c_W_per_K_per_m_depth"] == pytest.approx(0.7 * 2.9 / k_eff / T_SLAB, rel=5e-6, abs=0)
    assert kc["conductivity_ratio_sheared"] == pytest.approx(0.5, rel=1e-9, abs=0)
    assert kc["k_eff_sheared_W_per_mK"] == pytest.approx(0.5 * 0.7 * 2.9, rel=5e-6, abs=0)
    assert abs(kc["flux_balance_rel"]) < 1e-12
    assert kc["grains_unconnected_compacted"] == 0 and kc["grains_unconnected_sheared"] == 0
    assert kc["contacts_compacted"] == NX * NY + NX * (NY - 1)
    assert kc["contacts_sheared"] == NX * NY + NX // 2 * (NY - 1)
    assert kc["sheared_slip_um"] == pytest.approx(1.0, rel=1e-12, abs=0)


def test_kc_calibration(network_run):
    """On the tiny run: the stage's outputs agree with each other (the values are those of
    a random packing; the lattice test above checks them against exact ones)."""
    kc = json.loads((network_run / "kc_calibration.json").read_text())
    assert abs(kc["flux_balance_rel"]) < 1e-10
    assert kc["k_eff_sheared_W_per_mK"] == pytest.approx(kc["k_c_W_per_K"] * kc["k_eff_kc1_W_per_mK"]
                                                         * kc["conductivity_ratio_sheared"], rel=1e-4, abs=0)
    assert set(kc) >= {"k_eff_kc1_W_per_mK", "k_c_W_per_K", "conductivity_ratio_sheared", "wall_clock_s"}


def test_thermal_pass(network_run, tiny):
    th = json.loads((network_run / "thermal.json").read_text())
    assert th["V_m_per_s"] == [0.3, 10.0]
    assert all(abs(e) < 1e-12 for e in th["thermal_energy_rel_error"])      # heat in = stored + to walls
    t_ad = th["T_adiabatic_max_K"]
    assert 300.0 < th["T_max_K"][0] < th["T_max_K"][1] < t_ad                # slower: more diffusion
    assert th["T_std_K"][0] < th["T_std_K"][1]
    with h5py.File(network_run / "thermal.h5") as f:
        for v in ("V_0.3", "V_10"):
            T = f[v]["T_final_K"][()]
            assert T.min() >= 300.0 - 1e-9                                   # sources only heat
            assert "T_at_6um" in f[v] and "T_at_12um" in f[v]
    s = json.loads((tiny / "summary.json").read_text())
    assert s["T_adiabatic_max_K"] == pytest.approx(t_ad, abs=0.01)


def test_the_thermal_stage_on_two_ranks_gives_the_serial_answer(network_run, tiny, tmp_path):
    """The same stage under mpirun -np 2 (the network distributed over the ranks, MUMPS's
    Cholesky) against the serial native Cholesky: every grain within 1e-10 of the rise, the
    energy balance to round-off, one writer."""
    import shutil
    import subprocess
    import sys
    for f in ("scene.json", "kc_calibration.json"):
        shutil.copy(network_run / f, tmp_path / f)
    cmd = [sys.executable, "-m", "coupling.launch", "-n", "2", "--", sys.executable, "-m", "workflow.stages.thermal",
           "--scene", str(tmp_path / "scene.json"), "--store", str(tiny / "store.h5"), "--kc",
           str(tmp_path / "kc_calibration.json"), "--out", str(tmp_path / "thermal.h5")]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads((tmp_path / "thermal.json").read_text())
    assert m["thermal_ranks"] == 2
    assert json.loads((network_run / "thermal.json").read_text())["thermal_ranks"] == 1
    assert max(abs(e) for e in m["thermal_energy_rel_error"]) < 1e-12
    with h5py.File(network_run / "thermal.h5") as a, h5py.File(tmp_path / "thermal.h5") as b:
        for V in a:
            if not V.startswith("V_"):
                continue
            ta, tb = a[V]["T_final_K"][()], b[V]["T_final_K"][()]
            rise = ta.max() - 300.0
            assert rise > 0 and np.abs(ta - tb).max() <= 1e-10 * rise
    assert not list(tmp_path.glob("*.tmp*"))
