"""The HDF5 store round-trips hand-written LIGGGHTS dumps exactly."""
import numpy as np
import pytest

from coupling import store
from coupling.store import Store

HEAD = "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF {what}\n{n}\nITEM: BOX BOUNDS pp ff pp\n0 1\n0 1\n0 1\n"


def write_grains(path, step, rows):
    cols = "id type x y xu yu vx vy omegaz radius mass fx fy f_frictionHeat"
    text = HEAD.format(step=step, what="ATOMS", n=len(rows)) + f"ITEM: ATOMS {cols} \n"
    text += "".join(" ".join(repr(v) for v in r) + "\n" for r in rows)
    path.write_text(text)


def write_contacts(path, step, rows):
    text = HEAD.format(step=step, what="ENTRIES", n=len(rows))
    text += "ITEM: ENTRIES " + " ".join(f"c_cpl[{i}]" for i in range(1, 14)) + " \n"
    text += "".join(" ".join(repr(float(v)) for v in r) + "\n" for r in rows)
    path.write_text(text)


@pytest.fixture
def shear_dir(tmp_path):
    d = tmp_path / "shear"
    d.mkdir()
    # step x_top y_top vy fx fy ke erot ; dt = 1e-10, V = 2 -> x advances 2e-10 per step
    wall = np.array([[10, 1e-6 + 2e-9, 5e-6, 0.0, -3e-4, 1e-3, 1e-15, 2e-16, 1e-14, 1e-15, 2e-14, 6e-4, -3e-4, 1e-3, 3e-15, 1.5e-14],
                     [20, 1e-6 + 4e-9, 5.1e-6, 0.1, -5e-4, 1e-3, 1e-15, 2e-16, 2e-14, 2e-15, 4e-14, 1e-3, -5e-4, 1e-3, 5e-15, 2.9e-14]])
    np.savetxt(d / "wall.txt", wall, header="step x_top y_top vy fx fy ke erot W_slide W_roll W_contacts P fxm fym W_damp W_dissipated")
    for k, step in enumerate((10, 20)):
        rows = [[1, 1, 1e-6, 2e-6 + k * 1e-8, 1e-6, 2e-6, 0.5, 0.0, 1e3, 5e-7, 1.4e-15, 0.0, 0.0, k * 1e-15],
                [2, 1, 3e-6, 2e-6, 3e-6 + k * 1e-6, 2e-6, 1.0, 0.1, -1e3, 4e-7, 7e-16, 0.0, 0.0, k * 3e-15],
                [3, 2, 2e-6, 1e-6, 2e-6, 1e-6, 0.0, 0.0, 0.0, 5e-7, 1.4e-15, 0.0, 0.0, 0.0],
                [4, 3, 2e-6, 3e-6, 2e-6, 3e-6, 2.0, 0.0, 0.0, 5e-7, 1.4e-15, 0.0, 0.0, k * 2e-15]]
        write_grains(d / f"grains.{step}.dump", step, rows)
        # ids, periodic, Fn (3), Ft (3), overlap, contact point (3)
        con = [[1, 2, 0, 1e-4, 0, 0, 0, 0.8e-4, 0, 1e-8, 2e-6, 2e-6, 0],      # sliding: |Ft| = 0.8 |Fn|
               [1, 3, 0, 0, 2e-4, 0, 1e-5, 0, 0, 2e-8, 1.5e-6, 1.5e-6, 0],     # bottom wall, sticking
               [2, 4, 1, 0, -3e-4, 0, 0.9e-4, 0, 0, 3e-8, 2.5e-6, 2.5e-6, 0]][: 3 - k]
        write_contacts(d / f"contacts.{step}.dump", step, con)
    return d


def test_round_trip(shear_dir, tmp_path):
    out = tmp_path / "store.h5"
    info = store.build(shear_dir, out, friction=0.8, length=1e-5, slab=1e-6, normal_stress=1e8,
                       attrs={"timestep_s": 1e-10, "velocity_m_per_s": 2.0})
    assert info == {"samples": 2, "atoms": 4, "melt_spheres": 0, "contacts_stored": 5, "max_overlap_m": 3e-8}
    with Store(out) as st:
        assert st.attrs["units"] == "SI" and st.attrs["slab_thickness_m"] == 1e-6
        assert list(st.steps) == [10, 20]
        assert list(st.ids) == [1, 2, 3, 4] and list(st.type) == [1, 1, 2, 3]
        assert st.mass[1] == 7e-16 and st.radius[1] == 4e-7
        assert st.field("yu")[1, 1] == 2e-6 and st.field("xu")[1, 1] == 4e-6
        assert st.sample(1, "omegaz")["omegaz"][1] == -1e3
        assert list(st.field("heat_J")[1]) == [1e-15, 3e-15, 0.0, 2e-15]
        w = st.wall()
        # slip counts from step 0: first row at V dt * 10 = 2e-9
        assert np.allclose(w["slip_m"], [2e-9, 4e-9], rtol=1e-12, atol=0)
        assert np.allclose(w["shear_stress_Pa"], [3e-4 / 1e-11, 5e-4 / 1e-11])
        assert np.allclose(w["normal_stress_Pa"], 1e8)
        assert list(w["W_slide_J"]) == [1e-14, 2e-14] and list(w["W_roll_J"]) == [1e-15, 2e-15]
        assert list(w["P_wall_mean_W"]) == [6e-4, 1e-3]
        assert list(w["W_damp_J"]) == [3e-15, 5e-15] and list(w["W_dissipated_J"]) == [1.5e-14, 2.9e-14]
        assert list(w["erot_grains_J"]) == [2e-16, 2e-16]
        c0, c1 = st.contacts(0), st.contacts(1)
        assert list(c0["id1"]) == [1, 1, 2] and list(c0["id2"]) == [2, 3, 4]
        assert list(c0["kind"]) == [0, 2, 3] and list(c0["periodic"]) == [0, 0, 1]
        assert np.allclose(c0["fn"], [1e-4, 2e-4, 3e-4]) and np.allclose(c0["ft"], [0.8e-4, 1e-5, 0.9e-4])
        assert list(c0["sliding"]) == [True, False, False]
        assert len(c1["id1"]) == 2 and list(c1["kind"]) == [0, 2]
        assert c0["cx"][2] == 2.5e-6 and c0["overlap"][1] == 2e-8


def test_missing_or_inconsistent_dumps(shear_dir, tmp_path):
    (shear_dir / "contacts.20.dump").unlink()
    with pytest.raises(ValueError, match="not at the same steps"):
        store.build(shear_dir, tmp_path / "s.h5", friction=0.8, length=1e-5, slab=1e-6, normal_stress=1e8)
    for p in shear_dir.glob("grains.*"):
        p.unlink()
    with pytest.raises(FileNotFoundError, match="no grains"):
        store.build(shear_dir, tmp_path / "s.h5", friction=0.8, length=1e-5, slab=1e-6, normal_stress=1e8)


def test_wall_series_of_the_first_version(shear_dir, tmp_path):
    """A wall.txt of 14 columns (runs before W_damp / W_dissipated): the two are NaN, and the
    rotational energy, written as compute erotate/sphere gives it (2/5 m r^2) while LIGGGHTS
    integrates 2D grains as discs (1/2 m r^2), is rescaled by 1.25."""
    wall = np.loadtxt(shear_dir / "wall.txt", ndmin=2)[:, :14]
    np.savetxt(shear_dir / "wall.txt", wall)
    out = tmp_path / "store.h5"
    store.build(shear_dir, out, friction=0.8, length=1e-5, slab=1e-6, normal_stress=1e8,
                attrs={"timestep_s": 1e-10, "velocity_m_per_s": 2.0})
    with Store(out) as st:
        w = st.wall()
        assert np.isnan(w["W_damp_J"]).all() and np.isnan(w["W_dissipated_J"]).all()
        assert np.allclose(w["erot_grains_J"], 2.5e-16, rtol=1e-15, atol=0)
        assert list(w["W_slide_J"]) == [1e-14, 2e-14]
    wall[:, 13] = np.nan
    np.savetxt(shear_dir / "wall.txt", wall[:, :13])
    with pytest.raises(ValueError, match="13 columns, expected 20"):
        store.build(shear_dir, tmp_path / "bad.h5", friction=0.8, length=1e-5, slab=1e-6, normal_stress=1e8)
