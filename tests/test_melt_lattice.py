"""coupling.melt: the lattice of a molten grain, its coefficients and stiffness (no LIGGGHTS)."""
import math

import numpy as np
import pytest

from coupling import melt
from coupling.scene import load_scene
from conftest import ROOT

SLAB = 1e-6
GRAIN_R = 0.5e-6
COEF = melt.coefficients(shear_modulus=1e8, bulk_modulus=1e10, viscosity=10.0, slab=SLAB)


def test_cluster_fills_the_grain_with_its_mass():
    pts, r_sphere, cl = melt.build_cluster(7, 101, (1e-6, 2e-6), GRAIN_R, 2 * GRAIN_R / 5, COEF)
    assert len(pts) == 19 and r_sphere == pytest.approx(0.1e-6)
    assert np.allclose(pts.mean(axis=0), (1e-6, 2e-6), atol=1e-12 * GRAIN_R)
    assert np.max(np.hypot(pts[:, 0] - 1e-6, pts[:, 1] - 2e-6)) + r_sphere <= GRAIN_R * (1 + 1e-12)
    assert cl.tags == list(range(101, 120)) and len(cl.bonds) == 42 and len(cl.triangles) == 24
    # every triangle counter-clockwise, every bond at the lattice spacing
    for a, b, c, area0, kappa in cl.triangles:
        e1, e2 = pts[b] - pts[a], pts[c] - pts[a]
        assert 0.5 * (e1[0] * e2[1] - e1[1] * e2[0]) == pytest.approx(area0, rel=1e-9)


@pytest.mark.parametrize("factor", [1.0, 1.5, 2.0])
def test_larger_contact_spheres_stay_inside_the_grain(factor):
    """melt.contact_radius_factor: spheres of radius factor x s/2, their centres pulled in
    so that the outermost ones touch the grain's outline from inside, and still a lattice
    of spacing s (bonds at s)."""
    s = 2 * GRAIN_R / 5
    pts, r_sphere, cl = melt.build_cluster(7, 1, (0.0, 0.0), GRAIN_R, s, COEF, factor)
    assert r_sphere == pytest.approx(0.5 * s * factor, rel=1e-15)
    reach = np.max(np.hypot(pts[:, 0], pts[:, 1])) + r_sphere
    assert reach <= GRAIN_R * (1 + 1e-12)
    assert reach >= GRAIN_R - s            # the outline is not left far inside either
    assert all(r0 == s for _, _, r0, _, _ in cl.bonds)
    if factor > 1.0:
        assert len(pts) < 19               # fewer sites than with touching spheres


def test_stiffness_of_one_bond_and_one_triangle():
    """One bond: the largest eigenvalue of the Hessian is 2 k (the stretch mode); one
    equilateral triangle with its area term alone: sqrt(3) kappa (kappa |grad A|^2 / A0)."""
    s = 0.2e-6
    cl = melt.Cluster(grain=1, tags=[1, 2], bonds=[(0, 1, s, 7.0, 0.0)])
    pts = np.array([[0.0, 0.0], [s, 0.0]])
    assert np.linalg.eigvalsh(melt.stiffness_matrix(pts, cl)).max() == pytest.approx(14.0, rel=1e-12)
    tri = np.array([[0.0, 0.0], [s, 0.0], [0.5 * s, s * math.sqrt(3) / 2]])
    cl = melt.Cluster(grain=1, tags=[1, 2, 3], triangles=[(0, 1, 2, math.sqrt(3) / 4 * s ** 2, 5.0)])
    assert np.linalg.eigvalsh(melt.stiffness_matrix(tri, cl)).max() == pytest.approx(math.sqrt(3) * 5.0, rel=1e-12)


def test_the_default_melt_scene_step_is_within_its_bound():
    s = load_scene(ROOT / "tests" / "scenes" / "tiny_melt.toml")
    assert s["dem"]["timestep_s"] <= 0.5 * melt.stable_timestep(s, SLAB)


def test_molten_grains_are_picked_in_the_layer_by_fraction_and_seed():
    rng = np.random.default_rng(0)
    n = 400
    atoms = {"id": np.arange(1, n + 1), "type": np.ones(n, dtype=int), "y": rng.uniform(0, 20e-6, n)}
    scene = {"melt": {"fraction": 0.3, "layer_um": 8.0, "seed": 5}}
    a = melt.choose_molten(atoms, 10e-6, scene)
    layer = np.abs(atoms["y"] - 10e-6) <= 4e-6
    assert a.size == round(0.3 * layer.sum()) and np.all(layer[a - 1])
    assert np.array_equal(a, melt.choose_molten(atoms, 10e-6, scene))
    scene["melt"]["seed"] = 6
    assert not np.array_equal(a, melt.choose_molten(atoms, 10e-6, scene))


def test_melt_campaign_gathers_the_runs_and_the_mixing_laws(tmp_path):
    """results/melt/summary.json: lists in phi_m order, and the laws of SPEC 6 from the end members."""
    import json
    from workflow import melt_campaign
    files = []
    for phi in (1.0, 0.0, 0.5):
        f = tmp_path / f"s{phi}.json"
        f.write_text(json.dumps({"phi_m": phi, "F": 0.5 - 0.2 * phi, "F_c": 0.5 * (1 - phi), "F_v": 0.3 * phi,
                                 "mu_steady": 0.4, "scene": f"melt_{phi}", "wall_clock_s": {"shear": 10.0},
                                 "accommodation_zone_um": 5.0, "T_adiabatic_max_K": 900.0}))
        files.append(f)
    assert melt_campaign.main(["--summaries", *map(str, files), "--out", str(tmp_path / "melt")]) == 0
    s = json.loads((tmp_path / "melt" / "summary.json").read_text())
    assert s["phi_m"] == [0.0, 0.5, 1.0] and s["scenes"] == ["melt_0.0", "melt_0.5", "melt_1.0"]
    laws = s["mixing_laws"]
    assert laws["F_c_linear"] == [0.5, 0.25, 0.0] and laws["F_v_linear"] == [0.0, 0.15, 0.3]
    assert laws["F_einstein"] == [pytest.approx(0.3 * 3.5), pytest.approx(0.3 * 2.25), pytest.approx(0.3)]
    assert (tmp_path / "melt" / "figures" / "melt_campaign.png").exists()


def test_topology_file_round_trip(tmp_path):
    """write_topology then read_topology: the same members, bonds and triangles (what the
    store reads back for the clusters' area)."""
    coef = melt.coefficients(shear_modulus=5e7, bulk_modulus=5e9, viscosity=10.0, slab=SLAB)
    clusters = [melt.build_cluster(g, 1 + 40 * k, (k * 2e-6, 0.0), GRAIN_R * (1 + 0.2 * k), 0.2e-6, coef)[2]
                for k, g in enumerate((17, 4))]
    melt.write_topology(tmp_path / "t.txt", clusters)
    back = melt.read_topology(tmp_path / "t.txt")
    assert [c.grain for c in back] == [17, 4]
    for a, b in zip(clusters, back):
        assert a.tags == b.tags and a.bonds == b.bonds and a.triangles == b.triangles
    (tmp_path / "bad.txt").write_text("melt/cluster topology 2\nclusters 0\n")
    with pytest.raises(ValueError, match="version 1"):
        melt.read_topology(tmp_path / "bad.txt")


@pytest.mark.parametrize("scale", [1.0, 4.0])
def test_melt_convergence_plans_and_judges_its_runs(tmp_path, monkeypatch, scale):
    """make melt-convergence without LIGGGHTS: its runs (3 levels x 2 fractions, and the
    remedy halved: the density scaling, or the step without it), the finest level's step
    within a third of its bound, and the summary's differences to the finest level."""
    import json
    from coupling.scene import MELT_STEP_SAFETY, write_json
    from workflow import melt_convergence as mc
    sc = load_scene(ROOT / "workflow/scenes/melt_calibration.toml")
    sc["melt"]["density_scale"] = scale
    write_json(tmp_path / "scene.json", sc)
    eta = {5: 13.0, 7: 12.5, 9: 12.0}             # the default (7) 4.2 % from the finest (9)
    seen = {}

    def fake_run_all(jobs, parallel, name):
        for label, d, cmd in jobs:
            s = json.loads((d / "scene.json").read_text())
            seen[d.name] = s
            lv = s["melt"]["spheres_across"]
            e = eta[lv] * (1.02 if ("_timestep_" in d.name or "_density_scale_" in d.name) else 1.0)
            write_json(d / "analyse.json", {"eta_eq_Pa_s": e, "mu_steady": 0.14 * e / 12.5, "cluster_spheres": lv,
                                            "melt_dashpot_ratio": 0.3, "energy_audit_rel_error": 1e-4})
            write_json(d / "shear.json", {"wall_clock_s": 100.0})

    monkeypatch.setattr(mc, "run_all", fake_run_all)
    assert mc.main(["--scene", str(tmp_path / "scene.json"), "--packing", "none", "--out", str(tmp_path / "c")]) == 0
    assert len(seen) == 7
    for name, s in seen.items():
        bound = melt.stable_timestep(s, s["geometry"]["d50_um"] * 1e-6)
        assert s["dem"]["timestep_s"] <= MELT_STEP_SAFETY * bound * (1 + 1e-12), name
        assert s["dem"]["timestep_s"] <= 0.1 * melt.rayleigh_time(s, 1e-6) * (1 + 1e-12), name
    out = json.loads((tmp_path / "c" / "summary.json").read_text())
    row = next(r for r in out["resolution"] if r["phi_m"] == 1.0 and r["spheres_across"] == 7)
    assert row["eta_rel_diff_to_finest"] == pytest.approx(0.5 / 12.0)
    assert out["default_within_5pct_of_finest"] is True
    r = out["remedy"]
    if scale == 1.0:
        assert r["halved"] == "timestep_s" and r["value_halved"] == pytest.approx(0.5 * sc["dem"]["timestep_s"])
    else:
        assert r["halved"] == "density_scale" and r["value_halved"] == 2.0
    assert r["eta_rel_change"] == pytest.approx(0.02) and r["within_3pct"] is True
    assert (tmp_path / "c" / "convergence.png").exists()


def test_a_sweep_run_of_other_parameters_is_set_aside_not_reused(tmp_path):
    """calibrate-melt / melt-convergence resume a run whose folder exists; one made with
    other parameters (the scene's defaults changed since) is moved aside and run afresh."""
    import json
    from workflow.calibrate_melt import job
    sc = load_scene(ROOT / "workflow/scenes/melt_calibration.toml")
    d = tmp_path / "eta_lattice_1"
    job(sc, d, tmp_path / "p.h5", viscosity=1.0, slip_um=60.0, plateau_um=30.0)
    (d / "analyse.json").write_text("{}")                    # a finished run
    job(sc, d, tmp_path / "p.h5", viscosity=1.0, slip_um=60.0, plateau_um=30.0)
    assert (d / "analyse.json").exists()                      # the same parameters: resumed
    sc["dem"]["timestep_s"] = 0.5 * sc["dem"]["timestep_s"]
    job(sc, d, tmp_path / "p.h5", viscosity=1.0, slip_um=60.0, plateau_um=30.0)
    assert not (d / "analyse.json").exists()
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("eta_lattice_1.stale-")]
    assert len(aside) == 1 and (aside[0] / "analyse.json").exists()
    assert json.loads((d / "scene.json").read_text())["dem"]["timestep_s"] == sc["dem"]["timestep_s"]
