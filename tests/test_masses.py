"""The mass convention of the 2D slab (coupling.material) as LIGGGHTS actually holds it:
a data file written by the project, read by LIGGGHTS in every atom style the project
uses, dumped back.  LIGGGHTS derives the mass from the file's density by a rule that
depends on the style (a disc per unit depth for granular in 2D, a sphere for hybrid)."""
import math
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from coupling import geometry as geo, material

pytestmark = pytest.mark.slow

DECK = ROOT / "tests" / "decks" / "read_masses.in"
SLAB, RHO = 1e-6, 2700.0


def test_material_functions_are_those_of_a_disc():
    r = 0.5e-6
    assert material.volume(r, SLAB) == pytest.approx(math.pi * r * r * SLAB, rel=1e-15)
    m = material.mass(r, SLAB, RHO)
    assert m == pytest.approx(RHO * math.pi * r * r * SLAB, rel=1e-15)
    assert material.inertia(m, r) == pytest.approx(0.5 * m * r * r, rel=1e-15)
    mat = {"conductivity_W_per_mK": 2.9, "density_kg_m3": RHO, "diffusivity_m2_per_s": 1e-6}
    assert material.specific_heat(mat) == pytest.approx(2.9 / (RHO * 1e-6), rel=1e-15)
    assert material.heat_capacity(m, mat) == pytest.approx(m * 2.9 / (RHO * 1e-6), rel=1e-15)


@pytest.mark.parametrize("style", ["granular", "hybrid granular molecular"])
def test_liggghts_holds_the_disc_masses(tmp_path, style):
    r = np.array([0.34e-6, 0.5e-6, 0.66e-6, 0.5e-6])
    m = material.mass(r, SLAB, RHO)
    m[-1] *= 3.7                                  # a wall atom of another mass
    data = tmp_path / "atoms.data"
    geo.write_liggghts_data(data, x=np.array([1e-6, 3e-6, 5e-6, 7e-6]), y=np.full(4, 2e-6), radius=r,
                            kind=np.array([1, 1, 1, 2]), mass=m, length=10e-6, y_low=0.0, y_high=5e-6,
                            depth=SLAB, n_types=2, atom_style=style)
    dump = tmp_path / "atoms.dump"
    subprocess.run(["liggghts", "-in", str(DECK), "-log", "none", "-screen", "none", "-var", "style", style,
                    "-var", "datafile", str(data), "-var", "dumpfile", str(dump)], check=True, cwd=tmp_path)
    a = np.loadtxt(dump, skiprows=9)
    a = a[np.argsort(a[:, 0])]
    assert np.allclose(a[:, 2], r, rtol=1e-15, atol=0)
    assert np.allclose(a[:, 3], m, rtol=1e-14, atol=0)
