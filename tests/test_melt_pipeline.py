"""The tiny melt scene end to end: clusters placed, run, put back together as grains,
audited (SPEC 6)."""
import json

import h5py
import numpy as np
import pytest

from coupling import atomtypes
from coupling.store import Store


def test_melt_scene_audit_closes_with_the_melt_heat(tiny_melt):
    s = json.loads((tiny_melt / "summary.json").read_text())
    assert abs(s["energy_audit_rel_error"]) < 1e-3
    assert abs(s["energy_audit_whole_run"]["rel_error"]) < 1e-3
    a = s["energy_audit"]
    # the heat is the contacts' and the dashpots'; W_c + W_v is all of it
    assert a["Q_J"] == pytest.approx(a["W_dissipated_J"] + a["Q_dashpot_J"], rel=1e-12)
    assert a["W_c_J"] + a["W_v_J"] == pytest.approx(a["Q_J"], rel=1e-12)
    assert a["Q_dashpot_J"] > 0 and a["W_v_J"] > 0
    # F, F_c, F_v: the split of the plateau's dissipation per unit slip and normal force
    assert s["F"] == pytest.approx(s["F_c"] + s["F_v"], abs=2e-4)
    assert 0 < s["F_v"] < s["F"]


def test_clusters_are_their_grains_again_in_the_store(tiny_melt):
    s = json.loads((tiny_melt / "summary.json").read_text())
    with Store(tiny_melt / "store.h5") as st, h5py.File(tiny_melt / "packing.h5") as pk:
        table = json.loads((tiny_melt / "shear" / "clusters.json").read_text())
        # one node per grain of the packing, the same ids, masses and radii
        assert np.array_equal(st.ids, pk["id"][()])
        assert np.allclose(st.mass, pk["mass"][()], rtol=1e-12, atol=0)
        # the spheres moved with melt.density_scale times their share of the grain's mass
        scale = np.where(st.molten, 4.0, 1.0)
        assert table["density_scale"] == 4.0 and st.attrs["melt_density_scale"] == 4.0
        assert np.allclose(st.dynamic_mass, scale * pk["mass"][()], rtol=1e-12, atol=0)
        assert np.allclose(st.radius, pk["radius"][()], rtol=0, atol=0)
        assert st.molten.sum() == len(table["molten_grains"]) == s["molten_grains"] > 0
        assert np.array_equal(st.ids[st.molten], np.sort(table["molten_grains"]))
        assert set(np.unique(st.type)) <= {atomtypes.GRAIN, atomtypes.WALL_BOTTOM, atomtypes.WALL_TOP}
        # half of the central layer's grains, as asked
        y_c = 0.5 * (pk.attrs["y_wall_bottom_m"] + pk.attrs["y_wall_top_m"])
        layer = (pk["type"][()] == atomtypes.GRAIN) & (np.abs(pk["y"][()] - y_c) <= 1.5e-6)
        assert st.molten.sum() == round(0.5 * layer.sum())
        # a cluster's heat is its spheres' and all heat is on the grains
        w = st.wall()
        heat = st.field("heat_J")[-1]
        # (every atom's: the grains', and the walls' half of the grain-wall contacts)
        assert heat.sum() == pytest.approx(w["W_dissipated_J"][-1] + w["Q_dashpot_J"][-1], rel=1e-6)
        assert heat[st.molten].min() > 0
        # no contact within a cluster, one per pair of grains
        c = st.contacts(st.steps.size - 1)
        assert np.all(c["id1"] != c["id2"])
        pairs = np.stack([np.minimum(c["id1"], c["id2"]), np.maximum(c["id1"], c["id2"])], axis=1)
        assert np.unique(pairs, axis=0).shape[0] == pairs.shape[0]
        # a contact with melt never slides (frictionless)
        assert not np.any(c["sliding"] & (st.molten[np.searchsorted(st.ids, c["id1"])]
                                          | st.molten[np.searchsorted(st.ids, c["id2"])]))
    assert (tiny_melt / "figures" / "grains_molten.png").exists()


def test_maps_are_drawn_at_the_slip_asked(tiny_melt):
    """analysis.maps_at_um = 8: the displacement and melt maps use the sample nearest 8 um."""
    with h5py.File(tiny_melt / "analysis.h5") as f:
        g = f["grains"]
        assert g.attrs["map_slip_um"] == pytest.approx(8.0, abs=0.51)      # samples every 1 um
        with Store(tiny_melt / "store.h5") as st:
            k = int(g.attrs["map_sample"])
            xu = st.field("xu")
            assert np.array_equal(g["map_displacement_x_m"][()], xu[k] - xu[0])


def test_the_melt_area_of_the_store_is_the_molten_grains_area(tiny_melt):
    """/spheres: at step 0 (clusters at rest) their triangles plus the ring shared by the
    boundary spheres are exactly the molten grains' discs; the solid-fraction profile uses
    them."""
    from coupling.analysis import triangle_area_profile
    with Store(tiny_melt / "store.h5") as st:
        sp = st.f["spheres"]
        L = st.attrs["length_m"]
        edges = np.linspace(-20e-6, 40e-6, 61)
        phi = triangle_area_profile(sp["x"][0], sp["y"][0], sp["triangles"][()], 1.0, edges, L)
        total = phi.sum() * 1e-6 * L + sp["ring_area_m2"][()].sum()
        assert total == pytest.approx(np.sum(np.pi * st.radius[st.molten] ** 2), rel=1e-9)


def test_the_spheres_of_a_cluster_never_touch_each_other(tiny_melt):
    """Inside a cluster the bonds and area terms are the material: its spheres (one molecule
    id per cluster) are left out of the neighbour lists, so no LIGGGHTS contact joins two
    of them, while the spheres of different clusters and the solid grains do touch them."""
    from coupling.dem import read_text_dump
    table = json.loads((tiny_melt / "shear" / "clusters.json").read_text())
    grain_of = dict(zip(table["sphere_id"], table["grain_id"]))
    melt_contacts = 0
    for f in sorted((tiny_melt / "shear").glob("contacts.*.dump")):
        _, cols, a = read_text_dump(f)
        i1, i2 = a[:, 0].astype(np.int64), a[:, 1].astype(np.int64)
        g1 = np.array([grain_of.get(int(i), -1) for i in i1])
        g2 = np.array([grain_of.get(int(i), -2) for i in i2])
        assert not np.any(g1 == g2), f"{f.name}: contacts between spheres of one cluster"
        melt_contacts += int(np.count_nonzero((g1 >= 0) | (g2 >= 0)))
    assert melt_contacts > 0


def test_a_melt_scene_on_two_ranks_is_the_serial_run(tiny_melt, tmp_path):
    """The whole tiny melt scene (solid grains, walls, clusters crossing the subdomain
    boundary) sheared 600 steps on 1 and on 2 ranks from the same packing: the wall series
    (forces, kinetic energy, every heat total, the dashpot heat and the bond energy) are
    the same to round-off (the two runs add the same terms in other orders)."""
    from conftest import shear_on_ranks
    from coupling.store import WALL_COLUMNS
    shears = shear_on_ranks(tiny_melt / "scene.json", tiny_melt / "packing.h5", tmp_path, slip_um=0.3,
                            sample_every_um=0.1, restart_every_um=0.3)   # 600 steps of 5e-11 s at 10 m/s
    one, two = [np.loadtxt(shears[n] / "wall.txt", comments="#") for n in (1, 2)]
    assert one.shape == two.shape and one.shape[0] >= 3
    for name in ("fx_on_top_N", "fy_on_top_N", "ke_grains_J", "W_dissipated_J", "W_melt_contacts_J",
                 "Q_dashpot_J", "E_bond_J", "E_area_J"):
        c = WALL_COLUMNS.index(name)
        scale = np.abs(one[:, c]).max()
        assert scale > 0, name
        assert np.abs(two[:, c] - one[:, c]).max() <= 1e-9 * scale, name
