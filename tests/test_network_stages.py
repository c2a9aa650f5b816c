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


def test_kc_calibration(network_run):
    kc = json.loads((network_run / "kc_calibration.json").read_text())
    assert kc["k_eff_kc1_W_per_mK"] > 0 and abs(kc["flux_balance_rel"]) < 1e-10
    # k_c makes the compacted gouge conduct 0.7 x 2.9 W/m/K exactly
    assert kc["k_c_W_per_K"] * kc["k_eff_kc1_W_per_mK"] == pytest.approx(0.7 * 2.9, rel=1e-5, abs=0)
    assert kc["k_eff_gouge_W_per_mK"] == pytest.approx(2.03, rel=1e-5, abs=0)
    assert 0 < kc["conductivity_ratio_sheared"] < 2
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
