"""Heat conducted inside the DEM run ([inrun] conduction: fix heat/friction 'conduct'), on the
tiny scene at a physical velocity of 1 m/s, against the second pass over the same run: the
run itself does not depend on how often it is sampled, the pass converges to it at first
order in the sampling interval, and conduction creates no heat."""
import numpy as np
import pytest

from conftest import ROOT, run_stage
from coupling import material, thermal
from coupling.scene import read_json
from coupling.store import Store

pytestmark = pytest.mark.slow
KC, V = 1.5e-6, 1.0


def _run(tmp, packing, every, scene="tiny_inrun"):
    # the Coulomb heat (SPEC Eq. 1): sources >= 0, so the explicit conduction's maximum
    # principle makes T >= T0 exact.  The default heat "all" also credits the tangential
    # springs' energy when they load and takes it back when they unload: a grain near T0 can
    # then end below it (seen: -1.3e-3 K, a clump by a wall, with its created heat 0.08 %
    # under its maximum), which is the sources' sign, not the conduction.
    text = (ROOT / f"tests/scenes/{scene}.toml").read_text().replace("sample_every_um = 1.0",
                                                                       f"sample_every_um = {every}")
    assert "[material]\n" in text
    text = text.replace("[material]\n", '[material]\nheat_sources = "coulomb"\n', 1)
    toml = tmp / f"tiny_inrun_{every}.toml"
    toml.write_text(text)
    out = tmp / f"every_{every}"
    run_stage("validate", toml, "--outdir", out)
    if packing is None:
        packing = out / "packing.h5"
        run_stage("pack", "--scene", out / "dem.json", "--out", packing)
    run_stage("shear", "--scene", out / "dem.json", "--packing", packing, "--out", out / "shear")
    run_stage("store", "--scene", out / "dem.json", "--shear", out / "shear", "--out", out / "store.h5")
    return out, packing


def _compare(out):
    cp = material.specific_heat(read_json(out / "scene.json")["material"])
    with Store(out / "store.h5") as st:
        g = st.grains
        heat, cond = st.f["samples/heat_J"][()], st.f["samples/conducted_J"][()]
        T_in = 300.0 + (heat[-1][g] + cond[-1][g]) / (st.mass[g] * cp)
        ns = thermal.load_samples(st)
        walls_cond = cond[:, ~g]
    r = thermal.second_pass(ns, k_c=KC, cp=cp, velocity=V, substeps=64)
    err = np.abs(T_in - r["T"]) / (r["T"].max() - 300.0)
    return T_in, err, cond[:, g], walls_cond


@pytest.mark.parametrize("scene", ["tiny_inrun", "tiny_clumps_inrun"])
def test_inrun_temperatures_and_the_second_pass_converging_to_them(tmp_path, scene):
    """Round grains, and clumps (each clump one thermal node in the run: fix heat/friction
    'bodies'; one node in the store, its contacts' conductances added)."""
    coarse, packing = _run(tmp_path, None, 1.0, scene)
    fine, _ = _run(tmp_path, packing, 0.2, scene)
    T1, e1, cond1, walls1 = _compare(coarse)
    T2, e2, _, _ = _compare(fine)
    assert np.array_equal(T1, T2)                     # the run is the run, however it is sampled
    assert T1.min() >= 300.0 - 1e-9 and T1.max() > 320.0
    # the pass's error: first order in the sampling interval (seen: 2.05 % -> 0.65 % mean for 1 -> 0.2 um)
    assert e2.mean() < e1.mean() / 2.5 and e2.mean() < 0.01
    # conduction moves heat: what the grains gave by conduction went to the walls' spheres,
    # which are held at T0 (their own conducted heat stays 0); it never grows in all
    assert np.all(walls1 == 0.0)
    total = cond1.sum(axis=1)
    assert total[-1] < 0 and np.all(np.diff(total) <= 1e-22)
    if scene == "tiny_inrun":
        # make inrun-check's program over the fine run: every sample (0.2 um) and every 5th (1 um)
        import subprocess
        import sys
        proc = subprocess.run([sys.executable, "-m", "workflow.inrun_check", "--stores", str(fine / "store.h5"),
                               "--strides", "1,5", "--out", str(tmp_path / "check")], cwd=ROOT, capture_output=True,
                              text=True)
        assert proc.returncode == 0, proc.stderr[-2000:]
        s = read_json(tmp_path / "check" / "summary.json")
        assert s["sample_interval_um"] == pytest.approx(0.2) and s["runs"][0]["levels"] == ["0.2um", "1um"]
        fine_err, coarse_err = s["inrun_vs_second_pass_rel_error"][0], s["inrun_vs_second_pass_1um_rel_error"][0]
        assert 0 < fine_err < coarse_err
        assert s["runs"][0]["T_max_inrun_K"] == pytest.approx(float(T2.max()), rel=1e-12)
