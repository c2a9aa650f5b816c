"""The DEM-step and melt studies' bookkeeping (workflow.numerics_dem, numerics_melt): the step
bound they scale is validate's, the scene's own step is run exactly, the runs are the scene
cut short, and the errors are the ones the README states."""
import math

import pytest

from coupling.scene import SceneError, load_scene, timestep_bound
from workflow import numerics_dem, numerics_melt

BASE = "[loading]\nslip_um = 50.0\n[analysis]\nplateau_from_um = 20.0\n[dem]\ntimestep_s = {dt!r}\n"


def test_the_bound_is_the_largest_step_validate_accepts(tmp_path):
    ok = tmp_path / "ok.toml"
    ok.write_text(BASE.format(dt=5e-11))
    bound = timestep_bound(load_scene(ok))
    at = tmp_path / "at.toml"
    at.write_text(BASE.format(dt=bound * (1 - 1e-12)))
    load_scene(at)
    above = tmp_path / "above.toml"
    above.write_text(BASE.format(dt=bound * (1 + 1e-6)))
    with pytest.raises(SceneError, match="dem.timestep_s"):
        load_scene(above)


def test_runs_are_the_scene_cut_short_at_the_step_asked(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE.format(dt=5e-11))
    sc = load_scene(path)
    bound = timestep_bound(sc)
    default = round(sc["dem"]["timestep_s"] / bound, 4)
    assert numerics_dem.step_of(sc, default, bound, default) == 5e-11          # the scene's own, exactly
    assert numerics_dem.step_of(sc, 0.25, bound, default) == pytest.approx(0.25 * bound, rel=1e-6)
    run = numerics_dem.run_scene(sc, 1.5e-11, "r", slip_um=20.0, plateau_um=8.0)
    assert run["dem"]["timestep_s"] == 1.5e-11 and run["loading"]["slip_um"] == 20.0
    assert run["analysis"]["plateau_from_um"] == 8.0 and run["dem"]["ranks"] == 1
    assert run["dem"]["restart_every_um"] <= 5.0 and run["scene"]["stages"] == ["shear", "store", "analyse"]
    assert sc["loading"]["slip_um"] == 50.0                                   # the base is left alone


def test_errors_are_relative_and_the_adiabatic_maximum_counts_its_rise():
    ref = {"mu_steady": 0.5, "W_c_J_per_m": 4.0, "T_adiabatic_max_K": 1300.0, "max_overlap_over_d50": 0.2}
    f = dict(ref, mu_steady=0.51, T_adiabatic_max_K=1310.0, max_overlap_over_d50=0.19)
    e = numerics_dem.relative_errors(f, ref, t0=300.0)
    assert e["mu_steady"] == pytest.approx(0.02) and e["W_c_J_per_m"] == 0.0
    assert e["T_adiabatic_max_K"] == pytest.approx(0.01)                    # 10 K of a 1000 K rise
    assert e["max_overlap_over_d50"] == pytest.approx(0.05)


def test_melt_runs_keep_their_lattice_within_its_step_bound(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[loading]\nslip_um = 30.0\n[analysis]\nplateau_from_um = 15.0\n[dem]\ntimestep_s = 2.5e-11\n"
                    "[melt]\nfraction = 1.0\nlayer_um = 4.0\n")
    sc = load_scene(path)
    fine = numerics_melt.run_scene(sc, "f", {"spheres_across": 20})
    assert fine["dem"]["timestep_s"] < 2.5e-11 and fine["melt"]["spheres_across"] == 20
    assert fine["dem"]["timestep_s"] == pytest.approx(numerics_melt.step_for(fine), rel=1e-6)
    same = numerics_melt.run_scene(sc, "s", {"fraction": 0.3})
    assert same["dem"]["timestep_s"] == 2.5e-11 and same["melt"]["fraction"] == 0.3
    longer = numerics_melt.run_scene(sc, "l", {}, step_factor=1.001)
    assert math.isclose(longer["dem"]["timestep_s"], 2.5025e-11, rel_tol=1e-9)
    assert sc["melt"]["spheres_across"] == 7                                  # the base is left alone


def test_a_run_ends_at_a_sample_whatever_its_step(tmp_path):
    """The energy audit ends at the last sample (its elastic energy): a step that does not
    divide the sample interval must still give a whole number of samples."""
    from coupling import dem
    for dt in (5e-11, 1.772e-11, 7.089e-11, 3.548e-11):
        path = tmp_path / "s.toml"
        path.write_text(BASE.format(dt=dt))
        s = dem.setup(load_scene(path))
        assert s.nsteps % s.nsample == 0, dt
        assert abs(s.nsteps * dt * s.velocity - 50e-6) <= s.nsample * dt * s.velocity / 2
