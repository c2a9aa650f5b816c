"""The tiny scene end to end through LIGGGHTS: stress, conservation, outputs, failures."""
import json
import os
import re
import shutil

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_stage
from coupling.store import Store

REQUIRED = ("grains", "length_um", "thickness_um", "slip_um", "mu_peak", "mu_steady", "mu_steady_std",
            "shear_band_width_um", "inertial_number", "max_overlap_over_d50", "solid_fraction_compacted",
            "normal_stress_mean_MPa", "dem_steps", "wall_clock_s")


def test_summary_has_the_issue_keys(tiny):
    s = json.loads((tiny / "summary.json").read_text())
    missing = [k for k in REQUIRED if k not in s]
    assert not missing
    assert set(s["wall_clock_s"]) >= {"pack", "shear", "store", "analyse", "render"}
    assert s["dem_steps"] == round(12e-6 / (10.0 * 5e-11))
    assert abs(s["slip_um"] - 12.0) < 1e-6


def test_measured_normal_stress_matches_imposed(tiny):
    with Store(tiny / "store.h5") as st:
        w = st.wall()
        sig = w["normal_stress_Pa"][w["slip_m"] >= 4e-6].mean()
        assert st.attrs["normal_stress_imposed_Pa"] == 200e6
    assert abs(sig / 200e6 - 1) < 0.02


def test_energy_audit_closes_with_every_dissipation_as_heat(tiny):
    """The tiny scene gives its grains every dissipation of the contact model (heat_sources =
    'all'): the heat created matches the wall's work less the changes of kinetic and normal
    elastic energy.  What is left is the tangential and rolling spring energy held at the two
    ends of the plateau (counted as heat while held) and the second-order error of the elastic
    term: 8e-5 here; the Coulomb heat alone (Eq. 1 + rolling) misses the damping and the
    dropped spring energy, several per cent."""
    s = json.loads((tiny / "summary.json").read_text())
    assert s["heat_sources"] == "all"
    assert abs(s["energy_audit_rel_error"]) < 5e-3
    assert s["energy_audit_rel_error_coulomb"] < -0.02
    a = s["energy_audit"]
    # the contact work at full-step velocities is the wall's work less dKE (velocity Verlet)
    assert abs(a["W_contacts_J"] / (a["W_wall_J"] - a["dKE_J"]) - 1) < 1e-3


def test_energy_datasets_and_whole_run_audit(tiny):
    """energy/Q_J of analysis.h5 is the heat the grains got (here W_dissipated: heat
    sources 'all'); the whole-run audit runs from step 0 (the store's first sample: no heat,
    grains at rest) to the end and counts the change of Hertz elastic energy between the
    first and the last contact samples (the compacted packing holds elastic energy)."""
    from coupling import energy as en
    s = json.loads((tiny / "summary.json").read_text())
    with Store(tiny / "store.h5") as st, h5py.File(tiny / "analysis.h5") as f:
        w = st.wall()
        assert st.steps[0] == 0
        q = f["energy/Q_J"][()]
        assert np.array_equal(q, w["W_dissipated_J"])
        assert f["energy"].attrs["heat_sources"] == "all"
        a_row = int(np.argmax(w["step"] >= st.steps[np.argmax(np.interp(st.steps, w["step"], w["slip_m"]) >= 4e-6)]))
        assert f["energy"].attrs["Q_J"] == pytest.approx(q[-1] - q[a_row], rel=1e-12, abs=0)
        e_first = en.hertz_elastic_energy(st.contacts(0)["fn"], st.contacts(0)["overlap"])
        e_last = en.hertz_elastic_energy(st.contacts(st.steps.size - 1)["fn"], st.contacts(st.steps.size - 1)["overlap"])
        ww = en.cumulative_wall_work(w["step"], w["P_wall_mean_W"], st.attrs["timestep_s"])
        g = st.grains
        s0 = st.sample(0, "vx", "vy", "omegaz", "heat_J")
        assert not s0["vx"][g].any() and not s0["vy"][g].any() and not s0["omegaz"][g].any()
        assert not s0["heat_J"].any()
    whole = s["energy_audit_whole_run"]
    assert s["energy_audit_whole_run_from"] == "step 0"
    # the json keeps 6 digits
    assert whole["W_wall_J"] == pytest.approx(ww[-1], rel=1e-5, abs=0)
    assert whole["Q_J"] == pytest.approx(w["W_dissipated_J"][-1], rel=1e-5, abs=0)
    assert whole["dKE_J"] == pytest.approx(w["ke_grains_J"][-1] + w["erot_grains_J"][-1], rel=1e-5, abs=0)
    assert whole["dE_elastic_J"] == pytest.approx(e_last - e_first, rel=1e-5, abs=0)
    avail = ww[-1] - (w["ke_grains_J"][-1] + w["erot_grains_J"][-1]) - (e_last - e_first)
    assert whole["rel_error"] == pytest.approx((w["W_dissipated_J"][-1] - avail) / avail, rel=1e-4, abs=1e-9)
    # and it closes as the plateau's does (without the elastic term it would be off by
    # dE_el / W, several per cent of the compacted packing's elastic energy)
    assert abs(whole["rel_error"]) < 5e-3 < abs(whole["dE_elastic_J"] / whole["W_wall_J"])


def test_profiles_stop_at_the_walls_and_accommodation_keys(tiny):
    """Every profile is NaN outside the gouge of its sample (slice centre not strictly
    between the walls' surfaces); the new keys are those of the stored profiles."""
    from coupling import analysis as an
    s = json.loads((tiny / "summary.json").read_text())
    with Store(tiny / "store.h5") as st, h5py.File(tiny / "analysis.h5") as f:
        p = f["profiles"]
        c, e = p["centres_m"][()], p["edges_m"][()]
        yb, yt = p["y_bottom_surface_m"][()], p["y_top_surface_m"][()]
        y = st.field("y")
        r = st.radius
        assert np.allclose(yb, y[:, st.type == 2].mean(axis=1) + r[st.type == 2].mean(), rtol=1e-12, atol=0)
        assert np.allclose(yt, y[:, st.type == 3].mean(axis=1) - r[st.type == 3].mean(), rtol=1e-12, atol=0)
        outside = (c[None, :] <= yb[:, None]) | (c[None, :] >= yt[:, None])
        assert outside.any()
        for name in ("vx_m_per_s", "shear_rate_per_s", "solid_fraction", "T_adiabatic_K"):
            assert np.isnan(p[name][()][outside]).all(), name
        assert np.isfinite(p["solid_fraction"][()][~outside]).all()
        # the displacement profile of one interval, grain by grain from the store
        g = st.grains
        xu = st.field("xu")
        k = 5
        dt = (st.steps[k] - st.steps[k - 1]) * st.attrs["timestep_s"]
        ym = 0.5 * (y[k, g] + y[k - 1, g])
        v = (xu[k, g] - xu[k - 1, g]) / dt
        m = st.mass[g]
        vd = p["vx_displacement_m_per_s"][()]
        inside = (c > 0.5 * (yb[k] + yb[k - 1])) & (c < 0.5 * (yt[k] + yt[k - 1]))
        for i in np.nonzero(inside)[0]:
            sel = (ym >= e[i]) & (ym < e[i + 1])
            assert vd[k - 1, i] == pytest.approx(np.sum(m[sel] * v[sel]) / np.sum(m[sel]), rel=1e-12, abs=0)
        assert np.isnan(vd[k - 1, ~inside]).all()
        on = p["interval_on_plateau"][()]
        # the plateau intervals: those starting at a sample at or past plateau_from_um = 4
        ss = p["sample_slip_m"][()]
        assert ss[0] == 0.0 and np.allclose(np.diff(ss), 1e-6, rtol=1e-9, atol=0)     # 1 um apart from 0
        assert np.array_equal(on, ss[:-1] >= 4e-6) and 0 < on.sum() < on.size
        assert s["instantaneous_band_um"] == pytest.approx(np.median(p["instantaneous_band_m"][()][on]) / 1e-6, abs=1e-3)
        assert s["max_shear_rate_per_s"] == pytest.approx(np.median(p["instantaneous_peak_rate_per_s"][()][on]), rel=1e-3, abs=0)
        # the band of each interval is a whole number of slices of 1 d50
        assert np.allclose(p["instantaneous_band_m"][()] / 1e-6, np.round(p["instantaneous_band_m"][()] / 1e-6), atol=1e-9)
        z = an.accommodation_zone(c, p["vx_plateau_m_per_s"][()], 10.0, p.attrs["y_bottom_plateau_m"],
                                  p.attrs["y_top_plateau_m"])
        assert s["accommodation_zone_um"] == pytest.approx(z["width_m"] / 1e-6, abs=1e-3)
        # undeformed: the slices (final heights) whose grains moved on average less than 5 %
        # of the slip relative to the lower wall, by their width inside the final gouge
        d = xu[-1] - xu[0]
        bottom, top = st.type == 2, st.type == 3
        slip = np.mean(d[top]) - np.mean(d[bottom])
        d = d[g] - np.mean(d[bottom])
        width = {"lower": 0.0, "upper": 0.0}          # moved with the lower / the upper wall
        for i in range(c.size):
            sel = (y[-1, g] >= e[i]) & (y[-1, g] < e[i + 1])
            if not sel.any():
                continue
            mean = np.sum(m[sel] * d[sel]) / np.sum(m[sel])
            for wall, ref in (("lower", 0.0), ("upper", slip)):
                if abs(mean - ref) < 0.05 * slip:
                    width[wall] += max(0.0, min(e[i + 1], yt[-1]) - max(e[i], yb[-1]))
    assert s["undeformed_fraction"] == pytest.approx(width["lower"] / (yt[-1] - yb[-1]), abs=1e-4)
    assert s["undeformed_fraction_upper"] == pytest.approx(width["upper"] / (yt[-1] - yb[-1]), abs=1e-4)


def test_compaction_reached_a_dense_state(tiny):
    s = json.loads((tiny / "summary.json").read_text())
    assert 0.80 < s["solid_fraction_compacted"] < 0.95


def test_grain_count_and_mass_conserved(tiny):
    with h5py.File(tiny / "packing.h5") as p:
        n_pack = int(p.attrs["n_grains"])
        mass_pack = p["mass"][()][p["type"][()] == 1].sum()
        ids_pack = p["id"][()]
    with Store(tiny / "store.h5") as st:
        g = st.grains
        assert g.sum() == n_pack
        assert np.array_equal(st.ids, ids_pack)
        assert st.mass[g].sum() == pytest.approx(mass_pack, rel=1e-12, abs=0)
        # the masses LIGGGHTS held (read back from its dumps): discs of the slab, m = rho pi r^2 t
        assert np.allclose(st.mass[g], np.pi * st.radius[g] ** 2 * 1e-6 * 2700.0, rtol=1e-8)
        y = st.field("y")
        assert np.isfinite(y).all() and y.shape == (st.steps.size, st.ids.size)
        # the lower wall did not move; the upper wall moved at V exactly
        bottom = st.type == 2
        assert np.ptp(y[:, bottom], axis=0).max() == 0.0
        w = st.wall()
        assert np.allclose(np.diff(w["x_top_m"]) / np.diff(w["step"]), 10.0 * 5e-11, rtol=1e-6)


def test_contacts_are_stored_with_walls_and_sliding(tiny):
    with Store(tiny / "store.h5") as st:
        c = st.contacts(st.steps.size - 1)
        assert set(np.unique(c["kind"])) <= {0, 2, 3}
        assert (c["kind"] == 2).any() and (c["kind"] == 3).any()
        assert (c["fn"] > 0).all() and (c["overlap"] > 0).all()
        ratio = c["ft"] / (0.8 * c["fn"])
        # sliding contacts sit on the Coulomb limit; sticking ones below it, but for
        # tangential damping, which can push a sticking contact a little past it
        assert np.array_equal(c["sliding"], np.abs(ratio - 1) <= 1e-6)
        assert 0 < c["sliding"].mean() < 0.5
        assert np.median(ratio[~c["sliding"]]) < 0.9


def test_figures_are_written(tiny):
    idx = json.loads((tiny / "figures/index.json").read_text())
    assert len(idx["figures"]) == 7
    for name in idx["figures"]:
        data = (tiny / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_liggghts_missing_gives_install_command(tiny, tmp_path):
    sc = tmp_path / "scene.json"
    shutil.copy(tiny / "scene.json", sc)
    env = dict(os.environ, LIGGGHTS="/nonexistent/liggghts")
    proc = run_stage("pack", "--scene", sc, "--out", tmp_path / "packing.h5", check=False, env=env)
    assert proc.returncode == 1
    assert "apt-get install -y liggghts" in proc.stderr
    assert not (tmp_path / "packing.h5").exists()


def test_failing_liggghts_leaves_no_output_and_shows_log_tail(tiny, tmp_path):
    sc = tmp_path / "scene.json"
    shutil.copy(tiny / "scene.json", sc)
    bad = tmp_path / "packing.h5"
    shutil.copy(tiny / "packing.h5", bad)
    with h5py.File(bad, "r+") as f:          # one grain far outside the box: read_data fails
        f["y"][0] = 1.0
    proc = run_stage("shear", "--scene", sc, "--packing", bad, "--out", tmp_path / "shear", check=False)
    assert proc.returncode == 1
    assert "LIGGGHTS failed" in proc.stderr and "tail of" in proc.stderr and "ERROR" in proc.stderr
    assert not (tmp_path / "shear").exists()
    assert (tmp_path / "shear.failed").is_dir()      # kept for inspection


def test_compaction_that_does_not_converge_is_an_error(tiny, tmp_path):
    scene = json.loads((tiny / "scene.json").read_text())
    scene["dem"]["pack_max_chunks"] = 1
    scene["dem"]["pack_chunk_steps"] = 10
    sc = tmp_path / "scene.json"
    sc.write_text(json.dumps(scene))
    proc = run_stage("pack", "--scene", sc, "--out", tmp_path / "packing.h5", check=False)
    assert proc.returncode == 1 and "did not converge" in proc.stderr and "pack_max_chunks" in proc.stderr
    assert not (tmp_path / "packing.h5").exists()


def test_heat_totals_serial_and_two_ranks_agree(tiny, tmp_path):
    """Same packing and steps on 1 and 2 MPI ranks: the heat totals agree to round-off
    (over a short run, before the two trajectories part by chaos)."""
    from conftest import shear_on_ranks
    shears = shear_on_ranks(tiny / "scene.json", tiny / "packing.h5", tmp_path, slip_um=0.5,
                            sample_every_um=0.5)                      # 1000 steps
    # W_slide, W_roll, W_contacts, W_damp, W_dissipated
    totals = [np.loadtxt(shears[n] / "wall.txt")[-1, [8, 9, 10, 14, 15]] for n in (1, 2)]
    assert totals[0][0] > 0 and totals[0][1] > 0 and totals[0][3] > 0 and totals[0][4] > totals[0][0]
    assert np.allclose(totals[0], totals[1], rtol=1e-10, atol=0)


def test_interrupted_shear_resumes_from_its_last_restart(tiny, tmp_path):
    """A shear run that stopped after its first restart file continues from it: nothing
    before the restart is recomputed, the heat totals carry on, the outputs are complete."""
    shutil.copytree(tiny / "shear", tmp_path / "shear.failed")
    steps = sorted(int(p.name.split(".")[1]) for p in (tmp_path / "shear.failed/restart").glob("*.restart"))
    assert steps == [12000, 24000]
    (tmp_path / "shear.failed/restart/shear.24000.restart").unlink()      # stopped before the end
    (tmp_path / "shear.failed/manifest.json").unlink()
    before = np.loadtxt(tiny / "shear/wall.txt")
    proc = run_stage("shear", "--scene", tiny / "scene.json", "--packing", tiny / "packing.h5",
                     "--out", tmp_path / "shear")
    assert "resuming the interrupted run at step 12000" in proc.stderr
    # the stage's wall-clock counts the interrupted invocation's time too (its clock went with it)
    first = json.loads((tiny / "shear/clock.json").read_text())["invocations_s"]
    clock = json.loads((tmp_path / "shear/clock.json").read_text())["invocations_s"]
    assert len(first) == 1 and len(clock) == 2 and clock[0] == first[0] > 0 and clock[1] > 0
    done = float(re.search(r"\[shear\] done in ([0-9.]+) s", proc.stderr).group(1))
    assert done >= clock[0] + clock[1] - 0.05
    assert (tmp_path / "shear/manifest.json").exists() and not (tmp_path / "shear.failed").exists()
    after = np.loadtxt(tmp_path / "shear/wall.txt")
    assert np.array_equal(after[:, 0], before[:, 0])                     # every row once, in order
    k = int(np.nonzero(after[:, 0] == 12000)[0][0])
    assert np.array_equal(after[: k + 1], before[: k + 1])                 # kept as computed
    # heat totals continue across the restart (no drop to zero), and end near the
    # uninterrupted run's (a granular restart is not bit-exact)
    assert np.all(np.diff(after[:, 8]) >= 0) and np.all(np.diff(after[:, 9]) >= 0)
    assert after[-1, 8] + after[-1, 9] == pytest.approx(before[-1, 8] + before[-1, 9], rel=0.2, abs=0)
    run_stage("store", "--scene", tiny / "scene.json", "--shear", tmp_path / "shear", "--out", tmp_path / "store.h5")


def test_interrupted_run_without_its_decks_is_not_resumed(tiny, tmp_path):
    """A work folder without the copies of the decks it read (a run of an earlier version)
    cannot be continued on the decks it started with: the stage starts afresh."""
    from workflow.stages.shear import interrupted_run
    shutil.copytree(tiny / "shear", tmp_path / "shear.failed")
    (tmp_path / "shear.failed/manifest.json").unlink()
    v = {k: v for k, v in json.loads((tiny / "shear/run.json").read_text()).items()}
    found = interrupted_run(tmp_path / "shear", v)
    assert found is not None and found[2] == 24000
    shutil.rmtree(tmp_path / "shear.failed/decks")
    assert interrupted_run(tmp_path / "shear", v) is None


def test_dry_profiles_figure(tiny, tmp_path):
    """workflow/dry_profiles.py: the normalised plateau profiles of several runs (here the
    tiny one twice) with their accommodation zones in one PNG; an analysis.h5 without the
    zone fails with a message."""
    import subprocess
    import sys
    from workflow import dry_profiles as dp
    out = tmp_path / "dry_profiles.png"
    a = tiny / "analysis.h5"
    proc = subprocess.run([sys.executable, "-m", "workflow.dry_profiles", "--analyses", a, a, "--out", out],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    s = json.loads((tiny / "summary.json").read_text())
    assert proc.stderr.count("accommodation zone") == 2
    c = dp.curve(a)
    with h5py.File(a) as f:
        at = f["profiles"].attrs
        yb, yt = at["y_bottom_plateau_m"], at["y_top_plateau_m"]
        assert c["zone"][0] == pytest.approx((at["accommodation_zone_lo_m"] - yb) / (yt - yb), rel=1e-12, abs=0)
        vx = f["profiles/vx_plateau_m_per_s"][()]
        assert np.allclose(c["u"], vx[np.isfinite(vx)] / 10.0, rtol=1e-12, atol=0)
    assert ((c["xi"] > 0) & (c["xi"] < 1)).all()
    assert c["zone_um"] == pytest.approx(s["accommodation_zone_um"], abs=1e-3)
    bad = tmp_path / "old.h5"
    with h5py.File(bad, "w") as f:
        f["profiles/centres_m"] = np.zeros(3)
    proc = subprocess.run([sys.executable, "-m", "workflow.dry_profiles", "--analyses", bad, "--out", tmp_path / "x.png"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 1 and "run analyse again" in proc.stderr and not (tmp_path / "x.png").exists()


def test_liggghts_ran_in_the_stage_work_folders(tiny):
    """LIGGGHTS ran in each stage's work folder on copies of the decks, and left nothing in
    the folder the stage was called from (the repository, as the Makefile calls them)."""
    from coupling.liggghts import DECKS
    for folder, deck in ((tiny / "shear", "shear.in"), (tiny / "pack_work", "pack.in")):
        assert (folder / "decks" / deck).read_text() == (DECKS / deck).read_text()
    assert not (ROOT / "log.liggghts").exists()
    assert not list(ROOT.glob("restart_forced_*"))
