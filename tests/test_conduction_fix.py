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


def run(tmp_path, *, scale=100.0, nsteps=2000, group="all", ranks=1, check=True, extra="", data=DATA, deck=DECK):
    """The deck (two held grains, or tests/test_clumps.py's two clumps) on ``data``: the printed
    series and the atoms' masses."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "two.data").write_text(data)
    out = tmp_path / "out.txt"
    cmd = [str(EXE), "-in", str(deck), "-log", str(tmp_path / "log"), "-screen", "none",
           "-var", "datafile", str(tmp_path / "two.data"), "-var", "kc", repr(KC), "-var", "cp", repr(CP),
           "-var", "t0", repr(T0), "-var", "scale", repr(scale), "-var", "q0", repr(Q0),
           "-var", "nsteps", str(nsteps), "-var", "outfile", str(out), "-var", "fixgroup", group,
           "-var", "extra", extra]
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


def chain_solution(cap, g, t_far, t0, C2, steps, kdt, h, q0):
    """The fix's scheme in Python: the grain explicit (k_c dt s (T_surface - T_g) a step), the
    chain by backward Euler over h with the heat the grain gave it; returns per step the
    grain's conducted heat, the chain's heat in and to the far boundary."""
    import scipy.linalg as sl
    n = len(cap)
    A = np.diag(np.asarray(cap) / h) + np.diag(np.r_[0.0, g[:-1]] + np.asarray(g))
    A -= np.diag(g[:-1], 1) + np.diag(g[:-1], -1)
    T = np.full(n, t_far)
    c2, q_in, q_far, out = q0, 0.0, 0.0, []
    for _ in range(steps):
        tg = t0 + c2 / C2
        q = kdt * (tg - T[0])                     # from the grain into the surface node
        c2 -= q
        rhs = np.asarray(cap) / h * T
        rhs[0] += q / h
        rhs[-1] += g[-1] * t_far
        T = sl.solve(A, rhs)
        q_in += q
        q_far += g[-1] * (T[-1] - t_far) * h
        out.append((c2, q_in, q_far))
    return np.array(out)


def test_the_wall_chain_takes_the_heat_as_the_scheme_says_and_keeps_it(tmp_path):
    # the first grain stands for a wall sphere whose temperature is the chain's surface node
    cap = [2e-12, 3e-12, 5e-12, 8e-12]
    g = [4e-3, 3e-3, 2e-3, 1e-3]
    (tmp_path / "chain.txt").write_text("gouge-melt chain 1\nnodes 4\nt_far 300\n"
                                        + "".join(f"{c!r} {k!r}\n" for c, k in zip(cap, g)))
    series, mass = run(tmp_path, group="second", extra=f"chain first {tmp_path / 'chain.txt'}", nsteps=1500)
    C2 = mass[1] * CP
    exact = chain_solution(cap, g, 300.0, T0, C2, 1500, KC * DT * 100.0, DT * 100.0, Q0)
    c2, q_in, q_far = series[:, 2], series[:, 6], series[:, 7]
    assert np.abs(c2 - exact[:, 0]).max() <= 1e-11 * Q0
    assert np.abs(q_in - exact[:, 1]).max() <= 1e-11 * Q0 and np.abs(q_far - exact[:, 2]).max() <= 1e-11 * Q0
    assert q_far[-1] > 0 and q_in[-1] > q_far[-1]          # the chain holds heat and passes some on
    assert np.abs(series[:, 3] - q_in).max() <= 1e-14 * Q0  # all the heat to the walls went into it
    # a chain short of heat capacity would warm its surface faster: the grain keeps less
    assert c2[-1] < Q0


def test_two_minerals_relax_by_their_own_heat_capacities_and_mean_conductance(tmp_path):
    # mineral 1 (first grain): c_p 700, factor 3; mineral 2 (second): c_p 1200, factor 0.5
    (tmp_path / "minerals.txt").write_text("gouge-melt minerals 1\nminerals 2\n1700 1.6e5 700 3\n1400 2.5e5 1200 0.5\n"
                                           "atoms 2\n1 1\n2 2\n")
    series, mass = run(tmp_path, extra=f"minerals {tmp_path / 'minerals.txt'}")
    step, c1, c2 = series[:, 0], series[:, 1], series[:, 2]
    C1, C2 = mass[0] * 700.0, mass[1] * 1200.0
    kdt = KC * DT * 100.0 * 2 * 3.0 * 0.5 / 3.5               # the harmonic mean of the two factors
    x = kdt * (1.0 / C1 + 1.0 / C2)
    c1_exact = C1 * Q0 / (C1 + C2) * -np.expm1(step * np.log1p(-x))
    assert np.abs(c1 - c1_exact).max() <= 1e-13 * np.abs(c1_exact).max()
    assert np.abs(c1 + c2 - Q0).max() <= 1e-14 * Q0
