"""Melting on the fly with clumped grains end to end: tests/scenes/tiny_clumps_flash.toml's
clumps melt in the run (fix melt/cluster 'convert ... clumps', fix rigid/clumps), are put
back together as grains in the store, and the energy audit closes with the conversions'
energy; an interrupted run resumes with the bodies still solid."""
import json
import shutil

import h5py
import numpy as np
import pytest

from coupling.store import WALL_COLUMNS, Store


def test_the_audit_closes_with_the_conversions_energy(tiny_clumps_flash):
    s = json.loads((tiny_clumps_flash / "summary.json").read_text())
    assert s["grains_molten_final"] > 0
    assert abs(s["energy_audit_rel_error"]) < 1e-3
    a = s["energy_audit_whole_run"]
    assert abs(a["rel_error"]) < 1e-3
    # without the conversions' energy (kinetic: the clusters' other inertia; the contacts'
    # elastic energy) the balance would miss by far more than its tolerance
    assert a["E_converted_J"] != 0.0
    available = a["W_wall_J"] - a["dKE_J"] - a["dE_elastic_J"] - a["dE_bonds_J"]
    assert abs((a["Q_J"] - available) / a["Q_J"]) > 10 * abs(a["rel_error"])


def test_clumps_melt_once_whole_and_stay_one_node_each(tiny_clumps_flash):
    s = json.loads((tiny_clumps_flash / "summary.json").read_text())
    with h5py.File(tiny_clumps_flash / "packing.h5") as f:
        grain, mass = f["clumps"]["grain"][()], f["clumps"]["mass"][()]
    with Store(tiny_clumps_flash / "store.h5") as st:
        g = st.grains
        order = np.argsort(grain)
        assert np.array_equal(st.ids[g], grain[order])              # one node per grain, molten or not
        assert np.allclose(st.mass[g], mass[order], rtol=1e-12, atol=0)
        molten = st.field("molten").astype(bool)
        assert not molten[0].any() and np.all(molten[1:] >= molten[:-1])
        assert molten[-1].sum() == s["grains_molten_final"] and 0 < s["grains_molten_final"] < g.size
        frac = st.field("melt_fraction")
        assert np.all(frac[molten] == 1.0) and np.all(frac[~molten] < 1.0)
        # a grain's centre goes on smoothly through its conversion and the maps made again
        # (a clump's unwrapped position carried over; a lost one would jump by the box length)
        xu = st.field("xu")[:, g]
        assert np.abs(np.diff(xu, axis=0)).max() < 0.2 * st.attrs["length_m"]
        w = st.wall()
        heat = st.field("heat_J")[-1]
        assert heat.sum() == pytest.approx(w["W_dissipated_J"][-1] + w["Q_dashpot_J"][-1], rel=1e-6)
        assert w["grains_converted"][-1] == s["grains_molten_final"]
    # every melt sphere of the run carries the id of a grain that is molten in the store
    last = sorted((tiny_clumps_flash / "shear").glob("grains.*.dump"), key=lambda p: int(p.name.split(".")[1]))[-1]
    cols = last.read_text().splitlines()[8].split()[2:]
    d = np.loadtxt(last, skiprows=9)
    sph = d[:, cols.index("type")] == 4
    with Store(tiny_clumps_flash / "store.h5") as st:
        assert set(np.unique(d[sph, cols.index("mol")]).astype(int)) == set(st.ids[st.molten].tolist())
        # and no sphere of a molten grain's clump is left
        solid = d[:, cols.index("type")] == 1
        assert not set(d[solid, cols.index("mol")].astype(int)) & set(st.ids[st.molten].tolist())


def test_an_interrupted_clumped_flash_run_resumes_with_the_bodies_still_solid(tiny_clumps_flash, tmp_path):
    """The restart's rigid file lists the clumps still solid; the resumed run reads it, counts
    their kinetic energy with them only, and closes its audit."""
    from conftest import run_stage
    shutil.copytree(tiny_clumps_flash / "shear", tmp_path / "shear.failed")
    steps = sorted(int(p.name.split(".")[1]) for p in (tmp_path / "shear.failed/restart").glob("*.restart"))
    assert len(steps) == 2
    (tmp_path / "shear.failed/restart" / f"shear.{steps[-1]}.restart").unlink()
    (tmp_path / "shear.failed/manifest.json").unlink()
    rigid = (tmp_path / "shear.failed/restart" / f"shear.{steps[0]}.restart.rigid").read_text().splitlines()
    live = int(next(l for l in rigid if l.strip() and not l.startswith("#")))
    before = np.loadtxt(tiny_clumps_flash / "shear/flash.txt")
    k = int(np.nonzero(before[:, 0] == steps[0])[0][0])
    with h5py.File(tiny_clumps_flash / "packing.h5") as f:
        assert live == f["clumps"]["grain"].size - int(before[k, 1]) and before[k, 1] > 0
    scene = tmp_path / "scene.json"
    shutil.copy(tiny_clumps_flash / "scene.json", scene)
    proc = run_stage("shear", "--scene", scene, "--packing", tiny_clumps_flash / "packing.h5",
                     "--out", tmp_path / "shear")
    assert f"resuming the interrupted run at step {steps[0]}" in proc.stderr
    after = np.loadtxt(tmp_path / "shear/flash.txt")
    assert np.array_equal(after[: k + 1], before[: k + 1]) and np.all(np.diff(after[:, 1]) >= 0)
    # the kinetic energy of the first row after the restart: the run's own, to the first step's
    # contact damping (a resumed run computes it at full-step velocities)
    ke = WALL_COLUMNS.index("ke_grains_J")
    w0, w1 = np.loadtxt(tiny_clumps_flash / "shear/wall.txt"), np.loadtxt(tmp_path / "shear/wall.txt")
    assert w1[k + 1, ke] == pytest.approx(w0[k + 1, ke], rel=1e-2)
    run_stage("store", "--scene", scene, "--shear", tmp_path / "shear", "--out", tmp_path / "store.h5")
    run_stage("analyse", "--scene", scene, "--store", tmp_path / "store.h5", "--out", tmp_path / "analysis.h5")
    s = json.loads((tmp_path / "analyse.json").read_text())
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3


def test_a_clumped_flash_scene_refuses_minerals(tmp_path):
    """A clump melts whole, as one thermal node of the material's c_p, melting point and
    latent heat: minerals, given sphere by sphere, are refused before any stage, by key."""
    from conftest import ROOT
    from coupling.scene import SceneError, load_scene
    base = (ROOT / "tests/scenes/tiny_clumps_flash.toml").read_text()
    load_scene(ROOT / "tests/scenes/tiny_clumps_flash.toml")                  # valid as it is
    (tmp_path / "bad.toml").write_text(base.replace("[flash]\n", "[flash]\nminerals = [\"quartz\", \"plagioclase\"]\n"
                                                    "mineral_fractions = [0.5, 0.5]\n"))
    with pytest.raises(SceneError, match="flash.minerals.*clumps"):
        load_scene(tmp_path / "bad.toml")


def test_a_clumped_run_begun_at_twice_the_step_goes_on_from_its_bodies(tiny_clumps_flash, tmp_path):
    """flash.timestep_before_melt_s with clumps: part 2 starts from the restart of the chunk in
    which a clump took its latent heat, with that restart's bodies (not the packing's), and
    closes its audit."""
    from conftest import ROOT, run_stage
    from coupling.scene import read_json
    text = (ROOT / "tests/scenes/tiny_clumps_flash.toml").read_text()
    text = text.replace("timestep_s = 2.5e-11 ", "timestep_s = 2e-11 ").replace("restart_every_um = 6.0",
                                                                             "restart_every_um = 1.0")
    text = text.replace("melting = true", "melting = true\ntimestep_before_melt_s = 4e-11")
    (tmp_path / "twostep.toml").write_text(text)
    r = tmp_path / "twostep"
    run_stage("validate", tmp_path / "twostep.toml", "--outdir", r)
    sc = read_json(r / "dem.json")
    sc["loading"]["slip_um"] = 6.0                      # past the first melts (2.4 um in the fixture's run)
    (r / "dem.json").write_text(__import__("json").dumps(sc))
    proc = run_stage("shear", "--scene", r / "dem.json", "--packing", tiny_clumps_flash / "packing.h5", "--out", r / "shear")
    assert "the run goes at 2e-11 s" in proc.stderr
    phase = read_json(r / "shear/phase.json")
    n1 = phase["part1_steps"]
    assert phase["part"] == 2 and n1 > 0
    log = (r / "logs/shear.log").read_text()
    assert f"shear.{n1}.restart.rigid" in log and "bodies.txt" not in log.split("read_restart")[-1]
    run_stage("store", "--scene", r / "dem.json", "--shear", r / "shear", "--out", r / "store.h5")
    run_stage("analyse", "--scene", r / "scene.json", "--store", r / "store.h5", "--out", r / "analysis.h5")
    s = read_json(r / "analyse.json")
    assert s["grains_molten_final"] > 0 and abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3
