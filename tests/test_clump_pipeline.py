"""Clumped grains through the pipeline (issue 14): tests/scenes/tiny_clumps.toml packed,
sheared (LIGGGHTS' fix rigid), stored with one node per grain, analysed."""
import json

import h5py
import numpy as np
import pytest

from coupling import atomtypes, clumps
from coupling.store import Store


def test_the_store_has_one_node_per_clumped_grain_with_its_disc_mass_and_radius(tiny_clumps):
    with h5py.File(tiny_clumps / "packing.h5") as f:
        grain, radius, mass = (f["clumps"][k][()] for k in ("grain", "radius", "mass"))
        n_walls = int(np.sum(f["type"][()] != atomtypes.GRAIN))
        spheres = f["molecule"][()][f["type"][()] == atomtypes.GRAIN]
    assert np.all(np.bincount(spheres)[grain] == 3)              # tiny_clumps: 3 spheres each
    with Store(tiny_clumps / "store.h5") as st:
        assert st.ids.size == grain.size + n_walls
        g = st.grains
        order = np.argsort(grain)
        assert np.array_equal(st.ids[g], grain[order])
        assert np.array_equal(st.radius[g], radius[order]) and np.array_equal(st.mass[g], mass[order])
        assert st.attrs["clump_spheres"] == 3 * grain.size
        # every contact between two grains (or a grain and a wall), none inside a clump
        for k in range(st.steps.size):
            c = st.contacts(k)
            assert np.all(c["id1"] != c["id2"]) and np.all(np.isin(c["id1"], st.ids)) and np.all(np.isin(c["id2"], st.ids))


def test_the_stored_centres_are_fix_rigids_bodies(tiny_clumps):
    """The centroid from the spheres' dumped centres (their centroid weights) against the
    centre fix rigid integrates, which it wrote with its restart (the .rigid file)."""
    rigid = sorted((tiny_clumps / "shear" / "restart").glob("shear.*.restart.rigid"))
    assert rigid
    step = int(rigid[0].name.split(".")[1])
    rows = np.loadtxt(rigid[0], skiprows=3)
    with Store(tiny_clumps / "store.h5") as st:
        k = int(np.nonzero(st.steps == step)[0][0])
        s = st.sample(k, "x", "y")
        length = st.attrs["length_m"]
        node = np.searchsorted(st.ids, rows[:, 0].astype(np.int64))
        dx = s["x"][node] - rows[:, 2]
        dx -= length * np.rint(dx / length)
        # the dumps' 10 digits of a position (1e-5 m): 1e-15 m
        assert np.abs(dx).max() < 1e-13 and np.abs(s["y"][node] - rows[:, 3]).max() < 1e-13
        assert np.allclose(rows[:, 1], st.mass[node], rtol=1e-14)


def test_the_clumps_unwrapped_positions_follow_them_across_the_boundary(tiny_clumps):
    with Store(tiny_clumps / "store.h5") as st:
        x, xu = st.field("x"), st.field("xu")
        length = st.attrs["length_m"]
        g = st.grains
        turns = (xu[:, g] - x[:, g]) / length
        assert np.allclose(turns, np.rint(turns), atol=1e-9)
        assert np.abs(np.diff(xu[:, g], axis=0)).max() < 0.25 * length
        # grains near the upper wall went across the periodic boundary (10 um of slip in L = 10 um)
        assert np.any(np.rint(turns[-1]) != 0)


def test_a_clumped_run_closes_its_energy_audit_and_has_no_rolling_heat(tiny_clumps):
    a = json.loads((tiny_clumps / "analyse.json").read_text())
    assert abs(a["energy_audit_rel_error"]) < 1e-3
    assert abs(a["energy_audit_whole_run"]["rel_error"]) < 1e-3
    assert a["W_c_rolling_J_per_m"] == 0.0 and a["W_c_sliding_J_per_m"] > 0


def test_a_clumped_scene_refuses_rolling_resistance_and_the_round_packing(tiny_clumps, tmp_path):
    from conftest import ROOT, run_stage
    from coupling.scene import SceneError, load_scene
    text = (ROOT / "tests/scenes/tiny_clumps.toml").read_text().replace("rolling_friction = 0.0", "rolling_friction = 0.2")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(SceneError, match="material.rolling_friction.*clumps"):
        load_scene(tmp_path / "bad.toml")
    # a clump in pieces: two spheres further apart than their diameter
    (tmp_path / "apart.toml").write_text((ROOT / "tests/scenes/tiny_clumps.toml").read_text()
                                         + "clump_spread = 0.7\nclump_sphere_ratio = 0.6\n")
    with pytest.raises(SceneError, match="grains.clump_spread.*0.7.*one piece"):
        load_scene(tmp_path / "apart.toml")
    # the clumped scene on a round packing: refused before LIGGGHTS runs, naming both
    from conftest import run_mechanics  # noqa: F401  (the fixture's helpers)
    round_dem = json.loads((tiny_clumps / "dem.json").read_text())
    round_dem.pop("grains")
    (tmp_path / "round.json").write_text(json.dumps(round_dem))
    p = run_stage("shear", "--scene", tmp_path / "round.json", "--packing", tiny_clumps / "packing.h5",
                  "--out", tmp_path / "shear", check=False)
    assert p.returncode != 0 and "clumped" in p.stderr and "round" in p.stderr
    assert not (tmp_path / "shear").exists()


def test_a_resumed_clumped_shear_stage_ends_as_the_uninterrupted_one(tiny_clumps, tmp_path):
    """The shear stage stopped after its restart and run again resumes (fix clump/resume,
    the .rigid file): its wall series at the end equal the whole run's (seen: to 1e-6, the
    restart rebuilds the neighbour lists)."""
    import shutil
    from conftest import run_stage
    dem = json.loads((tiny_clumps / "dem.json").read_text())
    dem["loading"]["slip_um"] = 3.0
    dem["dem"]["sample_every_um"] = 1.0
    dem["dem"]["restart_every_um"] = 1.0
    sc = tmp_path / "dem.json"
    sc.write_text(json.dumps(dem))
    run_stage("shear", "--scene", sc, "--packing", tiny_clumps / "packing.h5", "--out", tmp_path / "whole")
    run_stage("shear", "--scene", sc, "--packing", tiny_clumps / "packing.h5", "--out", tmp_path / "shear")
    shutil.move(tmp_path / "shear", tmp_path / "shear.failed")
    restarts = sorted((tmp_path / "shear.failed" / "restart").glob("shear.*.restart"), key=lambda p: int(p.name.split(".")[1]))
    for r in restarts[1:]:
        r.unlink()
    (tmp_path / "shear.failed" / "manifest.json").unlink()
    p = run_stage("shear", "--scene", sc, "--packing", tiny_clumps / "packing.h5", "--out", tmp_path / "shear")
    assert "resuming" in p.stderr
    w0 = np.loadtxt(tmp_path / "whole" / "wall.txt")
    w1 = np.loadtxt(tmp_path / "shear" / "wall.txt")
    assert w0.shape == w1.shape
    # the spheres' velocities and spins as the resumed run starts (its dump at the restart
    # step, after fix rigid's set-up) are the uninterrupted run's, to the dumps' 10 digits
    # (without fix clump/resume: 12 %, 25 % and 48 % off, seen)
    from coupling.dem import read_text_dump
    first = int(restarts[0].name.split(".")[1])
    _, cols, a = read_text_dump(tmp_path / "whole" / f"grains.{first}.dump")
    _, _, b = read_text_dump(tmp_path / "shear" / f"grains.{first}.dump")
    for name in ("vx", "vy", "omegaz"):
        k = cols.index(name)
        assert np.abs(b[:, k] - a[:, k]).max() <= 1e-8 * np.abs(a[:, k]).max()
    i = int(np.nonzero(w0[:, 0] == first)[0][0])
    assert w1[i + 1, 6] == pytest.approx(w0[i + 1, 6], rel=1e-6)
    assert np.allclose(w1[-1, [8, 10, 14, 15]], w0[-1, [8, 10, 14, 15]], rtol=1e-6)


def test_a_compaction_stopped_at_its_cap_goes_on_from_its_restart_as_the_uninterrupted_one(tiny_clumps, tmp_path):
    """A pack of clumps that reaches dem.pack_max_chunks keeps its work folder; run again with
    the cap raised it continues from its last restart (every RESTART_CHUNKS chunks: fix
    clump/resume, the .rigid file) and ends where the uninterrupted compaction ends: the same
    chunk, step and positions (seen: to 5e-21 m)."""
    from conftest import run_stage
    from workflow.stages.pack import RESTART_CHUNKS
    dem = json.loads((tiny_clumps / "dem.json").read_text())
    dem["dem"]["pack_chunk_steps"] = 100          # tiny_clumps then takes 64 chunks: restarts at 25 and 50
    scenes = {}
    for name, cap in (("whole", 200), ("capped", RESTART_CHUNKS + 5), ("raised", 200)):
        dem["dem"]["pack_max_chunks"] = cap
        scenes[name] = tmp_path / name / "dem.json"
        scenes[name].parent.mkdir()
        scenes[name].write_text(json.dumps(dem))
    run_stage("pack", "--scene", scenes["whole"], "--out", tmp_path / "whole" / "packing.h5")
    p = run_stage("pack", "--scene", scenes["capped"], "--out", tmp_path / "res" / "packing.h5", check=False)
    assert p.returncode != 0 and "Raised, the cap" in p.stderr
    assert not (tmp_path / "res" / "packing.h5").exists()
    assert (tmp_path / "res" / "pack_work.failed" / "restart" / f"pack.{RESTART_CHUNKS * 100}.restart.rigid").exists()
    p = run_stage("pack", "--scene", scenes["raised"], "--out", tmp_path / "res" / "packing.h5")
    assert f"resuming the interrupted compaction at chunk {RESTART_CHUNKS + 1}" in p.stderr
    whole = json.loads((tmp_path / "whole" / "pack.json").read_text())
    resumed = json.loads((tmp_path / "raised" / "pack.json").read_text())
    assert whole["pack_chunks"] > 2 * RESTART_CHUNKS and resumed["pack_invocations"] == 2
    assert resumed["pack_chunks"] == whole["pack_chunks"] and resumed["pack_steps"] == whole["pack_steps"]
    with h5py.File(tmp_path / "whole" / "packing.h5") as a, h5py.File(tmp_path / "res" / "packing.h5") as b:
        for key in ("x", "y"):
            assert np.abs(a[key][()] - b[key][()]).max() < 1e-12 * dem["geometry"]["length_um"] * 1e-6
    assert not (tmp_path / "res" / "pack_work" / "restart").exists()    # converged: restarts removed


def test_clumps_on_two_ranks_are_the_serial_run(tmp_path):
    """fix rigid's bodies across the split of 2 MPI ranks: tiny_clumps made 30 um long, so
    that the ranks split it along x, through the gouge (the tiny box splits above it), its
    first 1.5 um as in serial: fix rigid sums each body over the ranks in another order, which
    the contacts grow to 2.3e-8 of the kinetic energy and 1e-9 of the works in 6000 steps
    (seen); without the repair of the ghosts' body masses (fix heat/friction) 18 % and 0.5 %."""
    from conftest import ROOT, run_stage, shear_on_ranks
    text = (ROOT / "tests/scenes/tiny_clumps.toml").read_text().replace("length_um = 10.0", "length_um = 30.0")
    (tmp_path / "wide_clumps.toml").write_text(text)
    run_stage("validate", tmp_path / "wide_clumps.toml", "--outdir", tmp_path)
    run_stage("pack", "--scene", tmp_path / "dem.json", "--out", tmp_path / "packing.h5")
    shears = shear_on_ranks(tmp_path / "dem.json", tmp_path / "packing.h5", tmp_path, slip_um=1.5, sample_every_um=1.5)
    walls = [np.loadtxt(shears[n] / "wall.txt") for n in (1, 2)]
    for col in (6, 8, 10, 14, 15):          # ke_grains, W_slide, W_contacts, W_damp, W_dissipated
        a, b = walls[0][:, col], walls[1][:, col]
        assert np.abs(a - b).max() <= 1e-7 * np.abs(a).max(), col


def test_the_network_stages_take_a_clumped_store(tiny_clumps, tmp_path):
    """kc_calibration and the second thermal pass on the clumped store (one node per grain,
    the conductances of two clumps' several contacts added): the flux balance and the
    energy balance close, the maximum principle holds, as on round grains."""
    from conftest import ROOT, run_stage
    run_stage("validate", ROOT / "tests/scenes/tiny_network_clumps.toml", "--outdir", tmp_path)
    sc = tmp_path / "scene.json"
    run_stage("kc_calibration", "--scene", sc, "--store", tiny_clumps / "store.h5", "--out", tmp_path / "kc_calibration.json")
    run_stage("thermal", "--scene", sc, "--store", tiny_clumps / "store.h5", "--kc", tmp_path / "kc_calibration.json",
              "--out", tmp_path / "thermal.h5")
    kc = json.loads((tmp_path / "kc_calibration.json").read_text())
    assert abs(kc["flux_balance_rel"]) < 1e-10 and kc["k_c_W_per_K"] > 0
    th = json.loads((tmp_path / "thermal.json").read_text())
    assert all(abs(e) < 1e-12 for e in th["thermal_energy_rel_error"])
    assert 300.0 < th["T_max_K"][0] < th["T_max_K"][1] < th["T_adiabatic_max_K"]
    with h5py.File(tmp_path / "thermal.h5") as f:
        assert f["V_10"]["T_final_K"][()].min() >= 300.0 - 1e-9


def test_coordination_counts_distinct_grain_pairs(tmp_path):
    """On the square lattice store of test_network_stages: sample 0 links every grain to its
    right and upper neighbours, sample 1 drops the vertical links of every other column.  A
    pair touching at two places (a clump's two spheres) counts once."""
    from test_network_stages import NX, NY, _lattice_store
    from coupling import analysis as an
    from coupling.geometry import CONTACT_GRAINS
    from coupling.store import Store
    _lattice_store(tmp_path / "lattice.h5")
    with Store(tmp_path / "lattice.h5") as st:
        z = []
        for k in range(2):
            c = st.contacts(k)
            gg = c["kind"] == CONTACT_GRAINS
            z.append(an.coordination(c["id1"][gg], c["id2"][gg], int(st.grains.sum())))
            # the same pairs again, reversed: a second contact of each pair adds nothing
            twice = an.coordination(np.r_[c["id1"][gg], c["id2"][gg]], np.r_[c["id2"][gg], c["id1"][gg]],
                                    int(st.grains.sum()))
            assert twice == z[-1]
    assert z[0] == pytest.approx(2 * (NX * NY + NX * (NY - 1)) / (NX * NY), rel=1e-14)
    assert z[1] == pytest.approx(2 * (NX * NY + NX // 2 * (NY - 1)) / (NX * NY), rel=1e-14)


def test_the_proxy_comparison_reads_both_models(tiny, tiny_clumps, tmp_path, monkeypatch):
    from conftest import ROOT, run_stage
    from workflow import proxy_comparison
    runs = {}
    for name, store_dir in (("tiny_network", tiny), ("tiny_network_clumps", tiny_clumps)):
        out = tmp_path / name
        run_stage("validate", ROOT / f"tests/scenes/{name}.toml", "--outdir", out)
        run_stage("kc_calibration", "--scene", out / "scene.json", "--store", store_dir / "store.h5",
                  "--out", out / "kc_calibration.json")
        run_stage("thermal", "--scene", out / "scene.json", "--store", store_dir / "store.h5",
                  "--kc", out / "kc_calibration.json", "--out", out / "thermal.h5")
        run_stage("summary", "--scene", out / "scene.json", "--out", out / "summary.json")
        runs[name] = out
    # the tiny runs stand for H45 and H90 alike; the thermal passes ran at 0.3 and 10 m/s
    monkeypatch.setattr(proxy_comparison, "VELOCITIES", (0.3, 10.0))
    proxy_comparison.main(["--round", str(tiny), str(tiny), str(runs["tiny_network"]), str(runs["tiny_network"]),
                           "--clumps", str(tiny_clumps), str(tiny_clumps), str(runs["tiny_network_clumps"]),
                           "--out", str(tmp_path / "cmp")])
    s = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    r, c = s["round"], s["clumps"]
    assert r["mu_steady"] == json.loads((tiny / "summary.json").read_text())["mu_steady"]
    assert c["heat_share_rolling"] == 0.0 and r["heat_share_rolling"] > 0
    assert 0 < r["coordination_sheared"] < 6 and 0 < c["coordination_sheared"] < 6
    # the analyse stage's figures, as its summary has them (the store's samples, by hand)
    from coupling import analysis as an
    from coupling.geometry import CONTACT_GRAINS
    from coupling.store import Store
    with Store(tiny_clumps / "store.h5") as st:
        c0 = st.contacts(0)
        gg = c0["kind"] == CONTACT_GRAINS
        assert c["coordination_compacted"] == round(an.coordination(c0["id1"][gg], c0["id2"][gg],
                                                                    int(st.grains.sum())), 3)
    with h5py.File(tiny / "analysis.h5") as f:
        assert r["T_adiabatic_profile_max_K"] == round(float(np.nanmax(f["profiles/T_adiabatic_K"][-1])), 2)
    # a run not here counts by its saved summary (reference/<run>/summary.json), and says so
    saved = tmp_path / "saved"
    (saved / tiny.name).mkdir(parents=True)
    (saved / tiny.name / "summary.json").write_text((tiny / "summary.json").read_text())
    gone = tmp_path / "elsewhere" / tiny.name
    proxy_comparison.main(["--round", str(gone), str(gone), str(runs["tiny_network"]), str(runs["tiny_network"]),
                           "--clumps", str(tiny_clumps), str(tiny_clumps), str(runs["tiny_network_clumps"]),
                           "--out", str(tmp_path / "cmp2"), "--saved", str(saved)])
    s2 = json.loads((tmp_path / "cmp2" / "summary.json").read_text())
    assert s2["from_saved_summary"] == [tiny.name] and s2["round"]["mu_steady"] == r["mu_steady"]
    with pytest.raises(SystemExit, match="no .*summary.json"):
        proxy_comparison.main(["--round", str(gone), str(gone), str(runs["tiny_network"]),
                               str(runs["tiny_network"]), "--clumps", str(tiny_clumps), str(tiny_clumps),
                               str(runs["tiny_network_clumps"]), "--out", str(tmp_path / "cmp3")])
    # partial (make proxy-gather): a run found nowhere is listed, its figures n/a, the others kept
    proxy_comparison.main(["--round", str(tiny), str(gone), str(runs["tiny_network"]), str(runs["tiny_network"]),
                           "--clumps", str(tiny_clumps), str(tiny_clumps), str(runs["tiny_network_clumps"]),
                           "--out", str(tmp_path / "cmp4"), "--partial"])
    s4 = json.loads((tmp_path / "cmp4" / "summary.json").read_text())
    assert s4["missing"] == [tiny.name] and s4["round"]["accommodation_zone_um_H90"] is None
    assert s4["round"]["mu_steady"] == r["mu_steady"] and s4["clumps"] == c
    assert "| accommodation zone H90 (um) | n/a |" in (tmp_path / "cmp4" / "table.md").read_text()
    assert c["k_c_W_per_K"] == json.loads((runs["tiny_network_clumps"] / "kc_calibration.json").read_text())["k_c_W_per_K"]
    assert "| mu_steady |" in (tmp_path / "cmp" / "table.md").read_text()


def test_a_calibration_interpolates_only_a_bracketed_monotonic_sweep():
    from workflow.calibrate_angularity import at_target
    assert at_target(np.array([0.2, 0.35, 0.5]), np.array([0.40, 0.44, 0.50]), 0.46, "x") == pytest.approx(0.4)
    assert at_target(np.array([0.2, 0.35, 0.5]), np.array([0.40, 0.44, 0.45]), 0.46, "x") is None   # not reached
    assert at_target(np.array([0.2, 0.35, 0.5]), np.array([0.40, 0.48, 0.47]), 0.46, "x") is None   # not monotonic
    assert at_target(np.array([0.2, 0.35, 0.5]), np.array([0.50, 0.44, 0.40]), 0.46, "x") == pytest.approx(0.3)


def test_a_lattice_in_a_clumps_outline():
    from coupling import melt
    s = 0.2
    plain = melt.lattice_in_disc(1.0, s, inset=0.1)
    one = melt.lattice_in_disc(1.0, s, inset=0.1, discs=[(0.0, 0.0, 1.0)])
    assert np.array_equal(plain[0], one[0]) and plain[1] == one[1] and plain[2] == one[2]
    rng = np.random.default_rng(3)
    c = clumps.make_clump(rng, 1.0, 1.0, spheres=3, spread=0.5, sphere_ratio=0.6)
    discs = np.c_[c.offsets, np.full(3, c.radius)]
    pts, bonds, tris = melt.lattice_in_disc(1.0, s, inset=0.1, discs=discs)
    d = np.hypot(pts[:, None, 0] - discs[None, :, 0], pts[:, None, 1] - discs[None, :, 1]) - discs[None, :, 2]
    assert np.all(d.min(axis=1) <= -0.1 + 1e-12)                  # every site's sphere inside the outline
    # about as many sites as the disc of the clump's area (the same boundary layer left out), all
    # bonded into one cluster
    assert len(pts) == pytest.approx(len(plain[0]), rel=0.25)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    b = np.array(bonds)
    assert connected_components(coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(len(pts),) * 2))[0] == 1
    assert tris


def test_a_molten_grain_replaces_its_whole_clump(tiny_clumps_melt):
    with h5py.File(tiny_clumps_melt / "packing.h5") as f:
        grains = f["clumps"]["grain"][()]
        mass = dict(zip(grains.tolist(), f["clumps"]["mass"][()].tolist()))
    clusters = json.loads((tiny_clumps_melt / "shear" / "clusters.json").read_text())
    bodies = json.loads((tiny_clumps_melt / "shear" / "clumps.json").read_text())
    molten = set(clusters["molten_grains"])
    assert len(molten) == 18 and not molten & set(bodies["body_grain_id"])     # no clump left of a molten grain
    assert set(bodies["body_grain_id"]) | molten == set(grains.tolist())
    with Store(tiny_clumps_melt / "store.h5") as st:
        g = st.grains
        assert np.array_equal(np.sort(st.ids[g]), np.sort(grains))           # one node per grain, molten or not
        assert set(st.ids[st.molten].tolist()) == molten
        assert all(st.mass[st.ids == i][0] == pytest.approx(mass[i], rel=1e-12) for i in grains)
        # the cluster's centre of mass where its clump's centroid was (the first sample: the
        # start; the other grains' centres are their clumps')
        s0 = st.sample(0, "x", "y")
        view = clumps.grain_view(*_packing_clumps(tiny_clumps_melt / "packing.h5"), st.attrs["length_m"])
        at = dict(zip(view["id"].tolist(), zip(view["x"], view["y"])))
        for i in list(molten)[:5]:
            k = int(np.nonzero(st.ids == i)[0][0])
            dx = (s0["x"][k] - at[i][0] + 0.5 * st.attrs["length_m"]) % st.attrs["length_m"] - 0.5 * st.attrs["length_m"]
            assert abs(dx) < 1e-12 and abs(s0["y"][k] - at[i][1]) < 1e-12
    a = json.loads((tiny_clumps_melt / "analyse.json").read_text())
    assert abs(a["energy_audit_rel_error"]) < 1e-3 and abs(a["energy_audit_whole_run"]["rel_error"]) < 1e-3
    assert a["molten_grains"] == 18


def _packing_clumps(path):
    with h5py.File(path) as f:
        atoms = {k: f[k][()] for k in ("id", "type", "x", "y", "radius", "mass", "molecule", "weight")}
        bodies = {k: f["clumps"][k][()] for k in ("grain", "radius", "mass", "izz")}
    return atoms, bodies


def test_calibrate_clumps_refuses_a_shape_beyond_the_step_bound_before_it_runs(tmp_path, monkeypatch, capsys):
    # 6 spheres of 0.3 R on a polygon of 0.28 R: scaled to the disc's area, the smallest spheres
    # are 0.539 x the smallest grain's radius, and their Rayleigh bound (3.82e-11 s) is below
    # dryc_H45's 4e-11 s; 3 spheres of 0.6 R at 0.55 stay within it (4.32e-11 s)
    from workflow import calibrate_clumps
    from workflow.stages import validate as validate_stage
    assert validate_stage.main(["workflow/scenes/dryc_H45.toml", "--outdir", str(tmp_path / "v")]) == 0
    ran = []
    monkeypatch.setattr(calibrate_clumps, "run_and_measure", lambda jobs, done, *a: ran.append(jobs) or {k: (0.4, 0.02) for k in done})
    out = tmp_path / "cal"
    rc = calibrate_clumps.main(["--scene", str(tmp_path / "v" / "dem.json"), "--out", str(out), "--layout", "polygon", "--spheres", "6",
                                "--sphere-ratio", "0.3", "--values", "0.2,0.28"])
    err = capsys.readouterr().err
    assert rc == 2 and not ran and not list(out.glob("n6_*"))
    assert "--values 0.28" in err and "'dem.timestep_s' = 4e-11" in err and "3.82e-11" in err
    # a spread not below the sphere ratio (a clump in two pieces) is refused the same way
    rc = calibrate_clumps.main(["--scene", str(tmp_path / "v" / "dem.json"), "--out", str(out), "--layout", "polygon", "--spheres", "3",
                                "--sphere-ratio", "0.6", "--values", "0.3,0.6"])
    assert rc == 2 and not ran and not list(out.glob("n3_*"))
    assert "'grains.clump_spread' = 0.6" in capsys.readouterr().err
    rc = calibrate_clumps.main(["--scene", str(tmp_path / "v" / "dem.json"), "--out", str(out), "--layout", "polygon", "--spheres", "3",
                                "--sphere-ratio", "0.6", "--values", "0.55", "--slip-um", "75",
                                "--plateau-from-um", "35"])
    assert len(ran) == 1 and (out / "n3_r0.6_spread_0.55" / "dem.json").exists()
    # elongated: spread 0.45 overlaps on a circle but not on an ellipse of aspect 2 (0.64 > 0.6);
    # 0.4 does (0.57), its folder and scene named by the aspect
    rc = calibrate_clumps.main(["--scene", str(tmp_path / "v" / "dem.json"), "--out", str(out), "--layout", "polygon", "--spheres", "3",
                                "--sphere-ratio", "0.6", "--aspect", "2", "--values", "0.4,0.45"])
    assert rc == 2 and len(ran) == 1 and not list(out.glob("n3_r0.6_a2_*"))
    assert "'grains.clump_spread' = 0.45" in (e := capsys.readouterr().err) and "clump_aspect = 2" in e
    rc = calibrate_clumps.main(["--scene", str(tmp_path / "v" / "dem.json"), "--out", str(out), "--layout", "polygon", "--spheres", "3",
                                "--sphere-ratio", "0.6", "--aspect", "2", "--values", "0.4"])
    dem = json.loads((out / "n3_r0.6_a2_spread_0.4" / "dem.json").read_text())
    assert rc == 0 and len(ran) == 2 and dem["grains"]["clump_aspect"] == 2.0 and dem["grains"]["clump_spread"] == 0.4
