"""Scene validation: every bad input stops with file, key, value and what is allowed."""
import subprocess
import sys

import pytest

from conftest import ROOT
from coupling.scene import SceneError, load_scene, STAGES


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_all_shipped_scenes_are_valid():
    for p in sorted((ROOT / "workflow/scenes").glob("*.toml")):
        s = load_scene(p)
        assert s["name"] == p.stem
        assert set(s["scene"]["stages"]) <= set(STAGES)


def test_defaults_filled(tmp_path):
    s = load_scene(write(tmp_path, "[loading]\nslip_um = 50.0\n[analysis]\nplateau_from_um = 20.0\n"))
    assert s["loading"]["slip_um"] == 50.0
    assert s["material"]["friction"] == 0.8
    assert s["loading"]["normal_stress_MPa"] == 200.0


@pytest.mark.parametrize("text, key, value, allowed", [
    ("[loading]\nvelocity = 10.0\n", "loading.velocity", "10.0", "unknown key"),
    ("[loadings]\nslip_um = 1.0\n", "loadings", "[section]", "unknown section"),
    ("[loading]\nslip_um = 'far'\n", "loading.slip_um", "'far'", "must be a number"),
    ("[material]\nfriction = -0.1\n", "material.friction", "-0.1", "must be in [0, 5]"),
    ("[dem]\nranks = 1.5\n", "dem.ranks", "1.5", "must be an integer"),
    ("[scene]\nstages = ['pack', 'melt']\n", "scene.stages", "['pack', 'melt']", "allowed: pack"),
    ("[geometry]\nwall_wavelength_um = 3.0\n", "geometry.wall_wavelength_um", "3.0", "must divide"),
    ("[scene]\nstages = ['pack', 'store']\n", "scene.stages", "['pack', 'store']", "needs shear"),
    ("[melt]\nfraction = 0.5\nbulk_modulus_GPa = 40.0\n", "dem.timestep_s", "5e-11", "stability bound of the melt"),
    ("[melt]\nfraction = 0.5\n[material]\nheat_sources = 'coulomb'\n", "material.heat_sources", "'coulomb'",
     "must be 'all'"),
    ("[melt]\nfraction = 1.5\n", "melt.fraction", "1.5", "must be in [0, 1]"),
    # 2700 x 30 x 10 m/s x 8 um / 10 Pa s = 0.65: no longer a viscous layer
    ("[melt]\nfraction = 0.5\ndensity_scale = 30.0\n", "melt.density_scale", "30.0", "Reynolds number"),
    # the default step, 5e-11 s, is 0.145 of a melt sphere's Rayleigh time
    ("[melt]\nfraction = 0.5\n", "dem.timestep_s", "5e-11", "Rayleigh time of a melt sphere"),
    # the default 100 um at 10 m/s and 5e-11 s: 200 000 steps, not a whole number of 300-step wall rows
    ("[dem]\nthermo_every_steps = 300\n", "dem.restart_every_um", "100.0", "not a whole number of the wall"),
    # the default clumps (3 spheres, spread 0.5, ratio 0.6) at the round grains' step
    ("[grains]\nmodel = 'clumps'\n[material]\nrolling_friction = 0.0\n", "dem.timestep_s", "5e-11",
     "clump's spheres"),
])
def test_error_names_file_key_value_allowed(tmp_path, text, key, value, allowed):
    p = write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        load_scene(p)
    msg = str(err.value)
    assert str(p) in msg
    assert f"'{key}'" in msg
    assert value in msg
    assert allowed in msg


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(write(tmp_path, "[loading\nslip_um = 1\n"))
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nothing.toml")


def test_validate_cli_stops_before_any_stage(tmp_path):
    p = write(tmp_path, "[material]\npoisson_ratio = 0.7\n")
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-m", "workflow.stages.validate", str(p), "--outdir", str(out)],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2
    assert "material.poisson_ratio" in proc.stderr and "0.7" in proc.stderr and "[0, 0.49]" in proc.stderr
    assert not (out / "scene.json").exists()


def _rules(scene_file, outdir):
    from workflow.stages.validate import make_rules
    return make_rules(load_scene(scene_file), scene_file, outdir)


def _targets(mk: str) -> dict:
    """target -> prerequisites of the rules of a scene.mk."""
    out = {}
    for line in mk.splitlines():
        if line and not line.startswith(("\t", "#", "-include", "ifndef", "endif", "SCENE_MK", "SUMMARY_DEPS")):
            t, _, deps = line.partition(": ")
            out[t] = deps.split()
    return out


def test_scene_rules_follow_the_table_of_stages(tmp_path):
    """scene.mk has one rule per listed stage, on the files of the table; the DEM stages
    depend on dem.json, not on the whole scene; the summary on every stage's output."""
    from coupling import pipeline
    scene_file = ROOT / "workflow/scenes/dry_H45.toml"
    out = tmp_path / "dry_H45"
    t = _targets(_rules(scene_file, out))
    stages = load_scene(scene_file)["scene"]["stages"]
    for name in stages:
        st = pipeline.BY_NAME[name]
        deps = t[f"{out}/{st.output}"]
        assert f"{out}/{st.scene_file}" in deps
        assert all(f"{out}/{pipeline.BY_NAME[n].output}" in deps for n in st.needs)
    for name in ("pack", "shear", "store"):
        deps = t[f"{out}/{pipeline.BY_NAME[name].output}"]
        assert f"{out}/dem.json" in deps and f"{out}/scene.json" not in deps
    assert set(t) == {f"{out}/{pipeline.BY_NAME[n].output}" for n in stages} | {f"{out}/summary.json"}


def test_network_scene_rules_read_the_source_store_and_kc(tmp_path):
    scene_file = ROOT / "workflow/scenes/thermal_rock.toml"
    out = tmp_path / "thermal_rock"
    mk = _rules(scene_file, out)
    assert f"-include {tmp_path}/dry_H45/scene.mk" in mk and f"-include {tmp_path}/kc_calibration/scene.mk" in mk
    t = _targets(mk)
    from workflow.stages.thermal_rock import pass_files
    passes = [f"{out}/{rel}" for _, _, rel in pass_files(load_scene(scene_file))]
    assert len(passes) == 15                    # 3 boundaries x 5 velocities, each its own target
    for p in passes:
        assert {f"{tmp_path}/dry_H45/store.h5", f"{tmp_path}/kc_calibration/kc_calibration.json"} <= set(t[p])
    assert set(passes) <= set(t[f"{out}/thermal_rock.h5"])


def test_a_dem_step_the_grains_cannot_resolve_is_refused_naming_the_bound(tmp_path):
    """0.2 x the smallest grain's Rayleigh time binds at 200 MPa (3.54e-10 s for d50 = 1 um,
    dmax/dmin = 2, 2700 kg/m3, 70 GPa, nu = 0.25); at 1 GPa the Hertz contact of two smallest
    grains is the faster one (its time falls as the force^-1/6)."""
    from coupling.dem import hertz_time, rayleigh_time
    base = "[loading]\nslip_um = 50.0\nnormal_stress_MPa = {s}\n[analysis]\nplateau_from_um = 20.0\n[dem]\ntimestep_s = {dt}\n"
    s = load_scene(write(tmp_path, base.format(s=200.0, dt=5e-11), "ok.toml"))
    r_min, rho, G, nu = 1e-6 / 3, 2700.0, 70e9 / 2.5, 0.25
    assert rayleigh_time(s) == pytest.approx(3.14159265 * r_min * (rho / G) ** 0.5 / (0.1631 * nu + 0.8766), rel=1e-8)
    hz = hertz_time(s)
    e_star = 70e9 / (2 * (1 - nu ** 2))
    assert 4 / 3 * e_star * (r_min / 2) ** 0.5 * hz["overlap_m"] ** 1.5 == pytest.approx(hz["force_N"], rel=1e-12)
    for stress, dt, bound in ((200.0, 8e-11, "Rayleigh time"), (200.0, 1e-6, "Rayleigh time"),
                              (1000.0, 6.8e-11, "Hertz contact")):
        with pytest.raises(SceneError) as err:
            load_scene(write(tmp_path, base.format(s=stress, dt=dt)))
        msg = str(err.value)
        assert "bad.toml" in msg and "dem.timestep_s" in msg and f"{dt:g}" in msg and bound in msg, msg
    load_scene(write(tmp_path, base.format(s=1000.0, dt=5e-11), "ok.toml"))   # sigma_n = 1 GPa at the default step


def test_inrun_conduction_with_the_calibrated_kc_waits_for_it(tmp_path):
    """[inrun] k_c_W_per_K = 0: the shear rule reads the kc_calibration scene's file (a
    prerequisite and --kc), and includes that scene's rules; a given k_c needs neither; a
    scene without [inrun] keeps a scene.json and dem.json without it."""
    from coupling.scene import dem_part
    base = (ROOT / "tests/scenes/tiny.toml").read_text()
    calibrated = tmp_path / "scenes" / "inrun0.toml"
    calibrated.parent.mkdir()
    calibrated.write_text(base + "\n[inrun]\nconduction = true\nvelocity_m_per_s = 1.0\n")
    for name in ("kc_calibration", "dry_H45"):
        (tmp_path / "scenes" / f"{name}.toml").write_text((ROOT / f"workflow/scenes/{name}.toml").read_text())
    mk = _rules(calibrated, tmp_path / "results" / "inrun0")
    shear = next(line for line in mk.splitlines() if line.startswith(f"{tmp_path}/results/inrun0/shear/manifest.json:"))
    kc = f"{tmp_path}/results/kc_calibration/kc_calibration.json"
    assert kc in shear
    assert f"--kc {kc}" in mk and f"-include {tmp_path}/results/kc_calibration/scene.mk" in mk
    given = tmp_path / "scenes" / "inrun1.toml"
    given.write_text(base + "\n[inrun]\nconduction = true\nk_c_W_per_K = 1.5e-6\n")
    assert "--kc" not in _rules(given, tmp_path / "results" / "inrun1")
    plain = load_scene(ROOT / "tests/scenes/tiny.toml")
    assert "inrun" not in plain and "inrun" not in dem_part(plain)
    assert dem_part(load_scene(given))["inrun"]["k_c_W_per_K"] == 1.5e-6
