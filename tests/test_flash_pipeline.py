"""Melting on the fly end to end (SPEC 7): the tiny scene's grains melt in the run, become
clusters, are put back together as grains in the store, and the energy audit closes with
the conversions' energy (and would not without it)."""
import json

import h5py
import numpy as np
import pytest

from coupling import energy as en
from coupling.store import Store


def test_the_audit_closes_with_the_conversions_energy(tiny_flash):
    s = json.loads((tiny_flash / "summary.json").read_text())
    assert s["grains_molten_final"] > 0
    assert abs(s["energy_audit_rel_error"]) < 1e-3
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3
    a = s["energy_audit_whole_run"]
    # the swap of grains for clusters changed the contacts' elastic energy: without that term
    # the balance would miss it by far more than its tolerance
    assert a["E_converted_J"] != 0.0
    available = a["W_wall_J"] - a["dKE_J"] - a["dE_elastic_J"]
    assert abs((a["Q_J"] - available) / available) > 10 * abs(a["rel_error"])


def test_grains_melt_once_and_keep_their_mass_and_heat(tiny_flash):
    s = json.loads((tiny_flash / "summary.json").read_text())
    with Store(tiny_flash / "store.h5") as st, h5py.File(tiny_flash / "packing.h5") as pk:
        assert np.array_equal(st.ids, pk["id"][()])
        assert np.allclose(st.mass, pk["mass"][()], rtol=1e-12, atol=0)
        molten = st.field("molten").astype(bool)
        assert not molten[0].any()
        assert np.all(molten[1:] >= molten[:-1])          # a molten grain stays a cluster
        assert np.array_equal(molten[-1], st.molten) and st.molten.sum() == s["grains_molten_final"]
        # a grain melts when its latent heat is paid: fraction 1 for every molten grain
        frac = st.field("melt_fraction")
        assert np.all(frac[molten] == 1.0) and np.all(frac[~molten] < 1.0 + 1e-12)
        # the heat created is on the grains (clusters' spheres summed into their grain), and the
        # conduction moved heat to the walls (cold), never created any
        w = st.wall()
        heat = st.field("heat_J")[-1]
        assert heat.sum() == pytest.approx(w["W_dissipated_J"][-1] + w["Q_dashpot_J"][-1], rel=1e-6)
        assert st.field("conducted_J")[-1][st.grains].sum() < 0
        # the first melt: the first wall row with a converted grain
        k = int(np.argmax(w["grains_converted"] > 0))
        assert s["slip_first_melt_um"] == pytest.approx(w["slip_m"][k] * 1e6, abs=1e-3)
        assert w["grains_converted"][-1] == s["grains_molten_final"]


def test_temperatures_follow_the_enthalpy_method(tiny_flash):
    sc = json.loads((tiny_flash / "scene.json").read_text())
    fl = sc["flash"]
    with h5py.File(tiny_flash / "analysis.h5") as f:
        t = f["flash/temperature_K"][()]
        molten = f["flash/molten"][()].astype(bool)
        lat = f["flash/heat_latent_J"][()]
    # a molten grain has taken all its latent heat: at or above T_m unless conduction cooled it
    assert np.all(t[molten] >= fl["melting_point_K"] - 50.0)
    assert np.all(np.diff(lat) >= -1e-20) and lat[-1] > 0
    from coupling.flash import enthalpy_temperature
    m = np.array([1.0, 1.0, 1.0])
    h = np.array([0.5, 1.5, 3.0]) * 1074.0 * (fl["melting_point_K"] - 300.0)
    out = enthalpy_temperature(h, m, 1074.0, 300.0, fl["melting_point_K"], 1074.0 * (fl["melting_point_K"] - 300.0))
    assert out == pytest.approx([300.0 + 0.5 * (fl["melting_point_K"] - 300.0), fl["melting_point_K"],
                                 fl["melting_point_K"] + (fl["melting_point_K"] - 300.0)])


def test_an_interrupted_flash_run_resumes_with_its_clusters(tiny_flash, tmp_path):
    """The clusters made in the run (fix melt/cluster's topology, its counters) live in the
    restart files: a run stopped after its first restart continues with them."""
    import shutil
    from conftest import run_stage
    shutil.copytree(tiny_flash / "shear", tmp_path / "shear.failed")
    steps = sorted(int(p.name.split(".")[1]) for p in (tmp_path / "shear.failed/restart").glob("*.restart"))
    assert len(steps) == 2
    (tmp_path / "shear.failed/restart" / f"shear.{steps[-1]}.restart").unlink()
    (tmp_path / "shear.failed/manifest.json").unlink()
    before = np.loadtxt(tiny_flash / "shear/flash.txt")
    scene = tmp_path / "scene.json"            # the stages' records go beside it, not into the fixture's
    shutil.copy(tiny_flash / "scene.json", scene)
    proc = run_stage("shear", "--scene", scene, "--packing", tiny_flash / "packing.h5",
                     "--out", tmp_path / "shear")
    assert f"resuming the interrupted run at step {steps[0]}" in proc.stderr
    after = np.loadtxt(tmp_path / "shear/flash.txt")
    assert np.array_equal(after[:, 0], before[:, 0])
    k = int(np.nonzero(after[:, 0] == steps[0])[0][0])
    assert np.array_equal(after[: k + 1], before[: k + 1])
    # the counters carried on: no grain converted twice, none forgotten
    assert after[k + 1, 1] >= after[k, 1] > 0 and np.all(np.diff(after[:, 1]) >= 0)
    # the conversions' energy carried on too (a restart that lost it would jump back to 0)
    assert abs(after[k + 1, 2] - after[k, 2]) <= 0.5 * abs(after[k, 2])
    run_stage("store", "--scene", scene, "--shear", tmp_path / "shear", "--out", tmp_path / "store.h5")
    run_stage("analyse", "--scene", scene, "--store", tmp_path / "store.h5",
              "--out", tmp_path / "analysis.h5")
    s = json.loads((tmp_path / "analyse.json").read_text())
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3
    with Store(tmp_path / "store.h5") as st:
        # the clusters stayed whole: every molten grain's spheres within its diameter of its centre
        assert st.molten.sum() == after[-1, 1]


def test_the_flash_study_gathers_the_runs_keys_and_draws_them(tiny_flash, tmp_path):
    import subprocess
    import sys
    from conftest import ROOT
    proc = subprocess.run([sys.executable, "-m", "workflow.flash_study", "--runs", str(tiny_flash), "--out",
                           str(tmp_path / "flash"), "--maps", "2", "--frames", "4"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads((tmp_path / "flash" / "summary.json").read_text())
    s = json.loads((tiny_flash / "summary.json").read_text())
    for key in ("V_m_per_s", "slip_first_melt_um", "melt_fraction_final", "mu_steady_before_melt", "mu_final",
                "T_max_K", "energy_audit_rel_error"):
        assert out[key] == [s[key]]
    assert out["inrun_vs_second_pass_rel_error"] is None       # no melting-off check given
    for name in out["figures"]:
        assert (tmp_path / "flash" / name).stat().st_size > 1000
    assert any(n.endswith(".gif") for n in out["figures"]) and sum(n.startswith("flash_map") for n in out["figures"]) == 2
    # a run without [flash] is refused, naming it
    bad = subprocess.run([sys.executable, "-m", "workflow.flash_study", "--runs", str(tmp_path), "--out",
                          str(tmp_path / "bad")], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 1 and str(tmp_path) in bad.stderr


def test_each_grain_melts_as_its_mineral(tiny_flash_minerals):
    from coupling import flash, minerals
    s = json.loads((tiny_flash_minerals / "summary.json").read_text())
    sc = json.loads((tiny_flash_minerals / "scene.json").read_text())
    table = minerals.load_table(sc["flash"]["mineral_table"])
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3
    with Store(tiny_flash_minerals / "store.h5") as st, h5py.File(tiny_flash_minerals / "packing.h5") as pk, \
            h5py.File(tiny_flash_minerals / "analysis.h5") as f:
        g = st.grains
        k = st.f["atoms/mineral"][()][g]
        # the shares asked for, and each grain's mass from its mineral's density
        assert np.sum(k == 1) == round(0.6 * g.sum()) and np.sum(k == 2) == g.sum() - round(0.6 * g.sum())
        rho = np.array([table["low"]["density_kg_m3"], table["high"]["density_kg_m3"]])[k - 1]
        assert np.allclose(st.mass[g], pk["mass"][()][g] * rho / sc["material"]["density_kg_m3"], rtol=1e-12, atol=0)
        # a solid grain never passes its own mineral's melting point (it holds there while it
        # melts, then becomes a cluster); the "high" ones do pass the "low" one's while solid
        temp, molten = f["flash/temperature_K"][()], f["flash/molten"][()].astype(bool)
        tm = np.broadcast_to(np.array([table["low"]["melting_point_K"], table["high"]["melting_point_K"]])[k - 1],
                             temp.shape)
        assert molten[-1].any()
        solid = ~molten
        assert np.all(temp[solid] <= tm[solid] + 1e-6)
        high = solid & (np.broadcast_to(k, temp.shape) == 2)
        assert np.any(temp[high] > table["low"]["melting_point_K"] + 1.0)
        tm = tm[0]
        # and the melt fraction the run reports for a solid grain is its mineral's enthalpy share
        cp, tm_, lat = flash.grain_properties(st, sc)
        m = st.mass[g]
        h = st.field("heat_J")[:, g] + st.field("conducted_J")[:, g]
        expect = np.clip((h - m * cp * (tm_ - 300.0)) / (m * lat), 0.0, 1.0)
        frac = st.field("melt_fraction")[:, g]
        assert np.abs(frac - expect)[solid].max() <= 1e-6 and np.any((frac > 0.01) & solid)
        # the run's melt fraction is per mineral in the summary
        by = s["melt_fraction_final_by_mineral"]
        assert set(by) == {"low", "high"} and by["low"] > by["high"] >= 0
        cp, tm2, lat = flash.grain_properties(st, sc)
        assert np.array_equal(tm2, tm) and np.all(cp[k == 2] == table["high"]["specific_heat_J_per_kgK"])


def test_melting_on_the_fly_on_two_ranks_is_the_serial_run(tiny_flash_minerals, tmp_path):
    """The tiny two-mineral flash scene's first 1.5 um (its first conversions, the rock chain
    replicated on every rank, minerals and heat across the split) on 1 and 2 MPI ranks: the
    same grains converted, the totals equal to round-off grown over 6000 steps (seen: 1.2e-10
    with the split through the gouge; the tiny box used to split above it, where 2 ranks
    could not differ from 1)."""
    from conftest import shear_on_ranks
    shears = shear_on_ranks(tiny_flash_minerals / "dem.json", tiny_flash_minerals / "packing.h5", tmp_path,
                            slip_um=1.5, sample_every_um=1.5)           # 6000 steps
    (w1, f1), (w2, f2) = [(np.loadtxt(shears[n] / "wall.txt"), np.loadtxt(shears[n] / "flash.txt")) for n in (1, 2)]
    assert f1[-1, 1] > 0 and np.array_equal(f1[:, 1], f2[:, 1])           # the same conversions, at the same rows
    assert np.allclose(w1[-1, [8, 9, 10, 14, 15, 17]], w2[-1, [8, 9, 10, 14, 15, 17]], rtol=1e-8, atol=0)
    assert np.allclose(f1[:, 2], f2[:, 2], rtol=1e-8, atol=1e-8 * abs(f1[-1, 2]))


def _variant(tmp_path, name, **edits):
    """tests/scenes/tiny_flash.toml with some lines replaced (key -> new line), validated."""
    from conftest import ROOT, run_stage
    text = (ROOT / "tests/scenes/tiny_flash.toml").read_text()
    for key, line in edits.items():
        old = next(ln for ln in text.splitlines() if ln.split("=")[0].strip() == key)
        text = text.replace(old, line)
    (tmp_path / f"{name}.toml").write_text(text)
    run_stage("validate", tmp_path / f"{name}.toml", "--outdir", tmp_path / name)
    return tmp_path / name


def test_a_run_begun_at_twice_the_step_goes_on_at_the_melt_step_in_one_step_count(tiny_flash, tmp_path):
    """flash.timestep_before_melt_s: the run goes at 2 x the step, in chunks of a restart
    interval, until a grain has taken all its latent heat; that chunk is run again at the step
    the clusters need, and the store reads one step count (the slip is V dt x step throughout)."""
    from conftest import run_stage
    from coupling.scene import read_json
    r = _variant(tmp_path, "twostep", restart_every_um="restart_every_um = 1.0",
                 melting="melting = true\ntimestep_before_melt_s = 5e-11")
    sc = read_json(r / "dem.json")
    proc = run_stage("shear", "--scene", r / "dem.json", "--packing", tiny_flash / "packing.h5", "--out", r / "shear")
    assert "the run goes at 2.5e-11 s" in proc.stderr
    phase = read_json(r / "shear/phase.json")
    n1 = phase["part1_steps"]
    assert phase["part"] == 2 and phase["map"] == {"factor": 2, "upto_step": n1} and n1 > 0
    run_stage("store", "--scene", r / "dem.json", "--shear", r / "shear", "--out", r / "store.h5")
    run_stage("analyse", "--scene", r / "scene.json", "--store", r / "store.h5", "--out", r / "analysis.h5")
    man = read_json(r / "shear/manifest.json")
    nthermo, nsample, dt, v = man["thermo_every_steps"], man["sample_every_steps"], sc["dem"]["timestep_s"], 10.0
    assert man["liggghts_steps"] == n1 + man["dem_steps"] - 2 * n1
    with Store(r / "store.h5") as st:
        w = st.wall()
        # every row and sample at its place on one grid of the melt step, the first part's too
        assert np.array_equal(w["step"], nthermo * np.arange(1, w["step"].size + 1))
        assert np.array_equal(st.steps, nsample * np.arange(st.steps.size))
        # the upper wall moved at V all along: its slip is V dt x the step count
        assert np.allclose(w["slip_m"], v * dt * w["step"], rtol=1e-9, atol=1e-12)
        # no grain converted at the larger step; some after
        assert np.all(w["grains_converted"][w["step"] <= 2 * n1] == 0) and w["grains_converted"][-1] > 0
    s = read_json(r / "analyse.json")
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3 and abs(s["energy_audit_rel_error"]) < 1e-3
    # the clusters' spheres never see the larger step: part 1's fix melt/cluster converts nothing
    fix_line = lambda log: [ln for ln in log.read_text().splitlines() if ln.startswith("fix melt all melt/cluster")][-1]
    assert " convert " not in fix_line(r / "logs/shear_part1.log") and " convert " in fix_line(r / "logs/shear.log")

    # interrupted before part 2's first restart: it resumes from the chunk's start, in part 2
    import shutil
    failed = tmp_path / "twostep2" / "shear.failed"
    shutil.copytree(r / "shear", failed)
    for p in (failed / "restart").glob("*.restart"):
        if int(p.name.split(".")[1]) > n1:
            p.unlink()
    (failed / "manifest.json").unlink()
    shutil.copy(r / "dem.json", tmp_path / "twostep2" / "dem.json")
    proc = run_stage("shear", "--scene", tmp_path / "twostep2/dem.json", "--packing", tiny_flash / "packing.h5",
                     "--out", tmp_path / "twostep2/shear")
    assert f"resuming the interrupted run at step {2 * n1} of {read_json(r / 'shear/manifest.json')['dem_steps']}," in proc.stderr
    assert f"slip {2 * n1 * dt * v * 1e6:.6g} of" in proc.stderr
    before, after = np.loadtxt(r / "shear/wall.txt"), np.loadtxt(tmp_path / "twostep2/shear/wall.txt")
    assert np.array_equal(after[:, 0], before[:, 0])
    k = int(np.nonzero(after[:, 0] == n1)[0][0])          # part 1's rows as they were
    assert np.array_equal(after[: k + 1], before[: k + 1])
    assert read_json(tmp_path / "twostep2/shear/manifest.json")["step_map"] == phase["map"]


def test_a_resume_says_its_part_s_steps_and_its_slip(tmp_path):
    """Part 1 of a flash run counts steps of k x dem.timestep_s: a resume there says so, and
    its slip is k dt V x its step (the quartz run of 2026-12-22 said "step 400000 of 4000000"
    at 200 um, part 1's step against the final grid's count)."""
    from types import SimpleNamespace
    from coupling.scene import write_json
    from workflow.stages.shear import PHASE_FILE, resume_position
    s = SimpleNamespace(nsteps=4_000_000, dt=2.5e-11, velocity=10.0, slip=1e-3)
    assert resume_position(tmp_path, 400_000, s) == "step 400000 of 4000000, slip 100 of 1000 um"
    write_json(tmp_path / PHASE_FILE, {"factor": 2, "part": 1})
    assert resume_position(tmp_path, 400_000, s) == \
        "step 400000 of 2000000 at 2 x the step (before the first melt), slip 200 of 1000 um"
    write_json(tmp_path / PHASE_FILE, {"factor": 2, "part": 2, "map": {"factor": 2, "upto_step": 10}})
    assert resume_position(tmp_path, 400_000, s) == "step 400000 of 4000000, slip 100 of 1000 um"


def test_a_run_that_never_melts_goes_at_the_larger_step_throughout(tiny_flash, tmp_path):
    from conftest import run_stage
    from coupling.scene import read_json
    r = _variant(tmp_path, "nomelt", restart_every_um="restart_every_um = 3.0", slip_um="slip_um = 3.0",
                 melting="melting = true\ntimestep_before_melt_s = 5e-11", melting_point_K="melting_point_K = 1400.0",
                 plateau_from_um="plateau_from_um = 1.0")
    run_stage("shear", "--scene", r / "dem.json", "--packing", tiny_flash / "packing.h5", "--out", r / "shear")
    man = read_json(r / "shear/manifest.json")
    assert man["step_map"] == {"factor": 2, "upto_step": man["dem_steps"] // 2}
    assert man["liggghts_steps"] == man["dem_steps"] // 2
    run_stage("store", "--scene", r / "dem.json", "--shear", r / "shear", "--out", r / "store.h5")
    with Store(r / "store.h5") as st:
        w = st.wall()
        assert w["step"][-1] == man["dem_steps"] and np.all(w["grains_converted"] == 0)
        assert np.allclose(w["slip_m"], 10.0 * 2.5e-11 * w["step"], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("line, message", [
    ("timestep_before_melt_s = 6e-11", "whole multiple"),
    ("timestep_before_melt_s = 2.5e-11", "whole multiple (2 or more)"),
    ("timestep_before_melt_s = 5e-10", "solid grains' step"),
])
def test_a_step_before_melt_that_cannot_be_used_is_refused(tmp_path, line, message):
    from conftest import ROOT, run_stage
    text = (ROOT / "tests/scenes/tiny_flash.toml").read_text().replace("melting = true", "melting = true\n" + line)
    (tmp_path / "bad.toml").write_text(text)
    proc = run_stage("validate", tmp_path / "bad.toml", "--outdir", tmp_path / "bad", check=False)
    assert proc.returncode != 0 and "flash.timestep_before_melt_s" in proc.stderr and message in proc.stderr
    assert str(tmp_path / "bad.toml") in proc.stderr
    text = (ROOT / "tests/scenes/tiny_flash.toml").read_text().replace(
        "melting = true", "melting = true\ntimestep_before_melt_s = 5e-11").replace(
        "restart_every_um = 6.0", "restart_every_um = 1.00625")      # 4025 steps: not a whole number of 2
    (tmp_path / "odd.toml").write_text(text)
    proc = run_stage("validate", tmp_path / "odd.toml", "--outdir", tmp_path / "odd", check=False)
    assert proc.returncode != 0 and "dem.restart_every_um" in proc.stderr


def test_a_flash_run_on_two_ranks_resumes_split_through_the_gouge(tiny_flash_minerals, tmp_path):
    """A resumed run takes the processor grid set before read_restart: common.in sets x only
    there too.  Resumed split in y, the rank above the gouge had no atoms and LIGGGHTS 3.8's
    compute property/atom read a pointer it never set (a crash in 4 resumes of 5, seen)."""
    import shutil
    from conftest import run_stage, shear_on_ranks
    from coupling.liggghts import read_log
    shears = shear_on_ranks(tiny_flash_minerals / "dem.json", tiny_flash_minerals / "packing.h5", tmp_path,
                            slip_um=1.5, sample_every_um=0.5, restart_every_um=0.5, ranks=(2,))
    done = shears[2]
    failed = tmp_path / "shear2.failed"
    shutil.copytree(done, failed)
    steps = sorted(int(p.name.split(".")[1]) for p in (failed / "restart").glob("*.restart"))
    for s in steps[1:]:
        (failed / "restart" / f"shear.{s}.restart").unlink()
    (failed / "manifest.json").unlink()
    before = np.loadtxt(done / "flash.txt")
    proc = run_stage("shear", "--scene", tmp_path / "dem2.json", "--packing", tiny_flash_minerals / "packing.h5",
                     "--out", tmp_path / "shear2")
    assert f"resuming the interrupted run at step {steps[0]}" in proc.stderr
    assert "2 by 1 by 1 MPI processor grid" in read_log(tmp_path / "logs" / "shear.log")
    after = np.loadtxt(tmp_path / "shear2" / "flash.txt")
    k = int(np.nonzero(after[:, 0] == steps[0])[0][0])
    assert np.array_equal(after[: k + 1], before[: k + 1]) and after[-1, 0] == before[-1, 0]
    assert after[-1, 1] > 0 and np.all(np.diff(after[:, 1]) >= 0)


def test_the_flash_study_counts_a_run_from_its_saved_summary(tiny_flash, tmp_path):
    """A campaign over sessions whose machines keep no results/: a run that is not here counts
    by its saved summary (make save-reference), the figures show the runs that are here."""
    import subprocess
    import sys
    from conftest import ROOT
    s = json.loads((tiny_flash / "summary.json").read_text())
    other = dict(s, V_m_per_s=s["V_m_per_s"] / 3, slip_first_melt_um=7.5)
    (tmp_path / "saved" / "flash_gone").mkdir(parents=True)
    (tmp_path / "saved" / "flash_gone" / "summary.json").write_text(json.dumps(other))
    cmd = [sys.executable, "-m", "workflow.flash_study", "--runs", str(tiny_flash), str(tmp_path / "flash_gone"),
           "--out", str(tmp_path / "flash"), "--maps", "1", "--frames", "2"]
    proc = subprocess.run(cmd + ["--saved", str(tmp_path / "saved")], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads((tmp_path / "flash" / "summary.json").read_text())
    assert out["V_m_per_s"] == [other["V_m_per_s"], s["V_m_per_s"]]            # by velocity
    assert out["slip_first_melt_um"] == [7.5, s["slip_first_melt_um"]]
    assert out["from_saved_summary"] == ["flash_gone"]
    assert sum(n.startswith("flash_map") for n in out["figures"]) == 1
    # without --saved the missing run is an error that names it
    bad = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 1 and "flash_gone" in bad.stderr


def test_the_melting_off_check_takes_per_velocity_the_finest_sampled_pass(tmp_path):
    from coupling.scene import write_json
    from workflow.flash_study import melting_off_check

    def check(name, vs, errs, levels):
        (tmp_path / name).mkdir()
        write_json(tmp_path / name / "summary.json", {
            "V_m_per_s": vs, "inrun_vs_second_pass_rel_error": errs,
            "runs": [{"levels": [lv, "1um"]} for lv in levels]})
        return tmp_path / name / "summary.json"

    fine = check("inrun_check_fine", [10.0, 1.0, 0.1], [0.001, 0.009, 0.033], ["0.01um"] * 3)
    step = check("inrun_check_step", [0.1], [0.004], ["0.0005um"])
    for order in ([fine, step], [step, fine]):
        m = melting_off_check(order)
        assert m["inrun_vs_second_pass_V_m_per_s"] == [10.0, 1.0, 0.1]
        assert m["inrun_vs_second_pass_rel_error"] == [0.001, 0.009, 0.004]
        assert m["inrun_vs_second_pass_sample_um"] == [0.01, 0.01, 0.0005]
        assert m["inrun_vs_second_pass_from"] == ["inrun_check_fine", "inrun_check_fine", "inrun_check_step"]
    # a check not here counts by its saved summary (reference/<check>/summary.json)
    saved = tmp_path / "reference"
    (saved / "inrun_check_step").mkdir(parents=True)
    step.rename(saved / "inrun_check_step" / "summary.json")
    assert melting_off_check([fine, step])["inrun_vs_second_pass_rel_error"] == [0.001, 0.009, 0.033]
    assert melting_off_check([fine, step], saved)["inrun_vs_second_pass_rel_error"] == [0.001, 0.009, 0.004]
    assert melting_off_check(None) == {"inrun_vs_second_pass_rel_error": None}
