"""The ParaView export: what ParaView reads back equals the store, sample by sample."""
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np

import subprocess
import sys

from conftest import ROOT
from coupling.store import Store
from workflow.export import sample_slip


def test_the_vtu_series_reads_back_as_the_store(tiny, tmp_path):
    out = tmp_path / "pv" / "grains.pvd"
    subprocess.run([sys.executable, "-m", "workflow.export", "--store", str(tiny / "store.h5"), "--analysis",
                    str(tiny / "analysis.h5"), "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    coll = ET.parse(out).getroot().find("Collection")
    entries = [(float(d.get("timestep")), d.get("file")) for d in coll]
    with Store(tiny / "store.h5") as st, h5py.File(tiny / "analysis.h5") as an:
        slip = sample_slip(st)
        assert len(entries) == st.steps.size
        assert np.allclose([t for t, _ in entries], slip / 1e-6, rtol=1e-5, atol=1e-9)
        t_ad = an["grains/T_adiabatic_K"][()]
        for k in (0, st.steps.size // 2, st.steps.size - 1):
            m = meshio.read(out.parent / entries[k][1])
            smp = st.sample(k, "x", "y", "vx", "heat_J")
            assert np.array_equal(m.points[:, 0], smp["x"]) and np.array_equal(m.points[:, 1], smp["y"])
            assert np.array_equal(m.point_data["heat_J"], smp["heat_J"])
            assert np.array_equal(m.point_data["velocity"][:, 0], smp["vx"])
            assert np.array_equal(m.point_data["id"], st.ids)
            assert np.array_equal(m.point_data["T_adiabatic_K"][st.grains], t_ad[k])
            assert np.isnan(m.point_data["T_adiabatic_K"][~st.grains]).all()
            assert np.array_equal(m.point_data["kind"][st.grains], np.zeros(st.grains.sum()))
            c = st.contacts(k)
            keep = c["periodic"] == 0
            lines = m.cells_dict["line"]
            assert lines.shape == (keep.sum(), 2)
            pos = {int(a): i for i, a in enumerate(st.ids)}
            assert np.array_equal(st.ids[lines[:, 0]], c["id1"][keep])
            assert np.array_equal(st.ids[lines[:, 1]], c["id2"][keep])
            fn = m.cell_data["fn_N"][[b.type for b in m.cells].index("line")]
            assert np.array_equal(fn, c["fn"][keep])
            assert len(pos) == m.points.shape[0]
