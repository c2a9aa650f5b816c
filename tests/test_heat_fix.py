"""fix heat/friction (liggghts_ext/) against exact answers: two grains held in place, one
spinning, so that the contact slides (and rolls) at a known normal force and slip rate."""
import math
import os
from pathlib import Path
import subprocess

import numpy as np
import pytest

from conftest import ROOT

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "two_grains_sliding.in"
E, NU, R, GAP, DT = 7e10, 0.25, 0.5e-6, 0.96e-6, 5e-11

DATA = """two grains

2 atoms
2 atom types

-5e-6 5e-6 xlo xhi
-5e-6 5e-6 ylo yhi
-5e-7 5e-7 zlo zhi

Atoms

1 1 1e-6 3600 0 0 0
2 2 1e-6 3600 0 {gap!r} 0
"""


def run_pair(tmp_path, mu, mu_r, w, nsteps):
    (tmp_path / "two.data").write_text(DATA.format(gap=GAP))
    out = tmp_path / "out.txt"
    subprocess.run([str(EXE), "-in", str(DECK), "-log", str(tmp_path / "log"), "-screen", "none",
                    "-var", "datafile", str(tmp_path / "two.data"), "-var", "mu", str(mu), "-var", "mu_r",
                    str(mu_r), "-var", "w", str(w), "-var", "nsteps", str(nsteps), "-var", "outfile", str(out)],
                   check=True, cwd=tmp_path)
    series = np.loadtxt(out)
    atoms = np.loadtxt(str(out) + ".atoms", skiprows=9)
    return series, atoms


def hertz():
    """Normal force and tangential stiffness of LIGGGHTS' Hertz model for this pair."""
    delta = 2 * R - GAP
    e_star = E / (2 * (1 - NU ** 2))
    r_star = R / 2
    g_star = E / (2 * (1 + NU)) / (2 * (2 - NU))
    fn = 4 / 3 * e_star * math.sqrt(r_star) * delta ** 1.5
    kt = 8 * g_star * math.sqrt(r_star * delta)
    return fn, kt, delta


@pytest.mark.parametrize("mu, w", [(0.8, 1e6), (0.3, 4e5)])
def test_sliding_heat_is_mu_fn_v_t(tmp_path, mu, w):
    fn, kt, delta = hertz()
    v = w * (R - delta / 2)                       # slip rate of the spinning surface
    nsteps = 4000
    series, atoms = run_pair(tmp_path, mu, 0.0, w, nsteps)
    # the tangential spring grows by v dt a step until it reaches mu Fn: onset step known
    onset = math.floor(mu * fn / (kt * v * DT)) + 1
    sliding = series[:, 2] > 0
    assert series[sliding, 0][0] == onset
    assert sliding[series[:, 0] >= onset].all()
    expected = mu * fn * v * DT * (nsteps - onset + 1)
    assert series[-1, 1] == pytest.approx(expected, rel=1e-9)
    assert series[-1, 4] == 0.0                    # no rolling resistance, no rolling heat
    # half to each grain
    assert atoms[0, 2] == pytest.approx(expected / 2, rel=1e-9)
    assert atoms[1, 2] == pytest.approx(expected / 2, rel=1e-9)


def test_rolling_resistance_heat_at_its_limit(tmp_path):
    fn, kt, delta = hertz()
    mu, mu_r, w, nsteps = 0.8, 0.3, 1e6, 4000
    r_eff = R / 2
    series, atoms = run_pair(tmp_path, mu, mu_r, w, nsteps)
    # rolling spring k_r = kt r_eff^2 grows by k_r w dt a step up to mu_r r_eff Fn
    onset = math.floor(mu_r * fn / (kt * r_eff * w * DT)) + 1
    expected_roll = mu_r * r_eff * fn * w * DT * (nsteps - onset + 1)
    assert series[-1, 4] == pytest.approx(expected_roll, rel=1e-6)
    v = w * (R - delta / 2)
    slide_onset = math.floor(mu * fn / (kt * v * DT)) + 1
    assert series[-1, 3] == pytest.approx(mu * fn * v * DT * (nsteps - slide_onset + 1), rel=1e-9)
    assert atoms[:, 2].sum() == pytest.approx(series[-1, 1], rel=1e-12)
