"""fix heat/friction's conduction (keyword 'conduct', SPEC Eq. 2 inside the run) against
exact answers: two grains held in contact exchange k_c (T_j - T_i) dt s per step, so their
temperature difference shrinks by exactly (1 - k_c dt s (1/C_1 + 1/C_2)) a step and their
heat is conserved; a grain against an atom outside the fix group (a wall sphere at T0) loses
its heat to it by (1 - k_c dt s / C_2) a step; two ranks (one grain each, the partner a
ghost) give the serial series; a step that would break the maximum principle is refused."""
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "two_grains_conducting.in"
KC, CP, T0, DT, Q0 = 1.5e-6, 1074.0, 300.0, 5e-11, 1e-4   # Q0: 69 K on the second grain

# side by side along x, so that two ranks (split in x) own one grain each
DATA = """two grains

2 atoms
2 atom types

-5e-6 5e-6 xlo xhi
-5e-6 5e-6 ylo yhi
-5e-7 5e-7 zlo zhi

Atoms

1 1 1e-6 2700 -0.45e-6 0 0
2 2 0.8e-6 2700 0.44e-6 0 0
"""


def run(tmp_path, *, scale=100.0, nsteps=2000, group="all", ranks=1, check=True):
    (tmp_path / "two.data").write_text(DATA)
    out = tmp_path / "out.txt"
    cmd = [str(EXE), "-in", str(DECK), "-log", str(tmp_path / "log"), "-screen", "none",
           "-var", "datafile", str(tmp_path / "two.data"), "-var", "kc", repr(KC), "-var", "cp", repr(CP),
           "-var", "t0", repr(T0), "-var", "scale", repr(scale), "-var", "q0", repr(Q0),
           "-var", "nsteps", str(nsteps), "-var", "outfile", str(out), "-var", "fixgroup", group]
    if ranks > 1:
        from coupling.liggghts import clean_env, mpirun_prefix
        cmd = mpirun_prefix(ranks) + cmd
        r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=clean_env())
    else:
        r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    if not check:
        return r
    assert r.returncode == 0, (tmp_path / "log").read_text()[-2000:]
    series = np.loadtxt(out)
    mass = np.loadtxt(str(out) + ".atoms", skiprows=9)[:, 1]
    return series, mass


def test_two_grains_relax_by_the_exact_explicit_factor_and_keep_their_heat(tmp_path):
    series, mass = run(tmp_path)
    step, c1, c2 = series[:, 0], series[:, 1], series[:, 2]
    C1, C2 = mass * CP
    kdt = KC * DT * 100.0
    x = kdt * (1.0 / C1 + 1.0 / C2)                       # T_2 - T_1 shrinks by 1 - x a step
    c1_exact = C1 * Q0 / (C1 + C2) * -np.expm1(step * np.log1p(-x))   # (1 - (1 - x)^n without cancellation)
    assert np.abs(c1 - c1_exact).max() <= 1e-13 * np.abs(c1_exact).max()   # seen: 6e-15 (15 printed digits)
    assert np.abs(c1 + c2 - Q0).max() <= 1e-14 * Q0       # conduction moves heat, creates none (seen: 8e-16)
    # and the continuous exchange's exact answer to first order in the step
    tau = 1.0 / (KC * (1.0 / C1 + 1.0 / C2))
    t = step * DT * 100.0
    c1_cont = C1 * Q0 / (C1 + C2) * (1.0 - np.exp(-t / tau))
    assert np.abs(c1 - c1_cont).max() <= 2 * (DT * 100.0 / tau) * np.abs(c1_cont).max()
    assert np.all(series[:, 4:6] == 0.0)                  # held grains create no frictional heat


def test_a_grain_against_a_wall_sphere_loses_its_heat_to_it(tmp_path):
    series, mass = run(tmp_path, group="second")
    step, c1, c2, to_walls = series[:, 0], series[:, 1], series[:, 2], series[:, 3]
    C2 = mass[1] * CP
    c2_exact = Q0 * np.exp(step * np.log1p(-KC * DT * 100.0 / C2))
    assert np.abs(c2 - c2_exact).max() <= 1e-12 * Q0
    assert np.abs(to_walls - (Q0 - c2)).max() <= 1e-13 * Q0   # every joule that left went to the wall
    assert np.all(c1 == 0.0)                                  # the wall sphere's own heat is not kept


def test_two_ranks_give_the_serial_series(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    serial, _ = run(tmp_path / "a", nsteps=500)
    parallel, _ = run(tmp_path / "b", nsteps=500, ranks=2)
    assert np.abs(parallel[:, 1:4] - serial[:, 1:4]).max() <= 1e-14 * Q0


def test_a_step_past_the_maximum_principle_is_refused(tmp_path):
    # k_c dt s / C_2 > 1: the explicit update would overshoot
    C2 = 2700 * math.pi * 0.4e-6 ** 2 * CP                  # LIGGGHTS' 2D disc of unit depth
    scale = 2.0 * C2 / (KC * DT)
    r = run(tmp_path, scale=scale, nsteps=5, check=False)
    assert r.returncode != 0
    assert "maximum principle" in (tmp_path / "log").read_text(errors="replace")
