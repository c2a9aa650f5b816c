"""fix balance/slabs (the ranks' slabs along x moved to equal loads) on grains that drift at
one velocity through the periodic box, apart from each other: every grain is where the
exact drift puts it after the slabs moved many times (none lost, none doubled, none moved
by the rebalancing), and the ranks hold equal shares during the run and after the last
set-up, on 2 and 3 ranks, where equal slabs leave them all on one rank."""
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "balance_slabs.in"
L, V, DT, NSTEPS = 10e-6, 100.0, 5e-11, 1000       # the block drifts half the box length


def block():
    """A sheared lattice in a third of the box (every grain at its own x), its grains farther
    apart than the neighbour cut-off (0.4 um: each weighs 1): ids, x, y."""
    i, j = np.meshgrid(np.arange(6), np.arange(15), indexing="ij")
    x = -4.9e-6 + 0.5e-6 * i + 0.5e-6 / 15 * j
    y = -3.5e-6 + 0.5e-6 * j
    return np.arange(1, x.size + 1), x.ravel(), y.ravel()


def run(tmp_path, ranks, balance, grains=None, nsteps=NSTEPS, types=None, extra=""):
    ids, x, y = block() if grains is None else grains
    types = np.ones(ids.size, int) if types is None else types
    rows = "\n".join(f"{k} {c} 2e-7 2700 {a!r} {b!r} 0" for k, c, a, b in zip(ids, types, x, y))
    (tmp_path / "block.data").write_text(
        f"drifting block\n\n{ids.size} atoms\n2 atom types\n\n{-L / 2} {L / 2} xlo xhi\n-5e-6 5e-6 ylo yhi\n"
        f"-5e-7 5e-7 zlo zhi\n\nAtoms\n\n{rows}\n")
    from coupling.liggghts import clean_env, mpirun_prefix
    out = tmp_path / "final.txt"
    cmd = mpirun_prefix(ranks) + [str(EXE), "-in", str(DECK), "-log", str(tmp_path / "log"), "-screen", "none",
                                  "-var", "datafile", str(tmp_path / "block.data"), "-var", "balance", str(balance),
                                  "-var", "nsteps", str(nsteps), "-var", "outfile", str(out),
                                  "-var", "extra", extra]
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=clean_env())
    log = (tmp_path / "log").read_text()
    assert r.returncode == 0, log[-2000:]
    stats = lambda name: [tuple(float(v) for v in m) for m in re.findall(name + r":\s+(\S+) ave (\S+) max (\S+) min", log)]
    nlocal = stats("Nlocal")
    assert len(nlocal) == 2
    return np.loadtxt(out, skiprows=9), nlocal, stats("Neighs"), log


@pytest.mark.parametrize("ranks", [2, 3])
def test_the_slabs_follow_the_grains_and_lose_none(tmp_path, ranks):
    final, ((ave, mx, mn), (_, mx0, _)), _, log = run(tmp_path, ranks, balance=20)
    assert f"{ranks} by 1 by 1 MPI processor grid" in log
    ids, x0, y0 = block()
    assert np.array_equal(final[:, 0], ids)
    # the exact drift, through the periodic boundary: no grain moved by the slabs' changes
    dx = (final[:, 1] - (x0 + V * DT * NSTEPS) + L / 2) % L - L / 2
    assert np.abs(dx).max() < 1e-15 and np.array_equal(final[:, 2], y0)
    # the slabs followed the block during the run: at its end, equal shares to the threshold
    # (1.05 x the mean) and the grains that crossed a cut since the last check (at most 40
    # steps, 0.2 um, 6 grains); at the last set-up, to the threshold and one grain
    assert mx <= 1.05 * ave + 6, (ave, mx, mn)
    assert mx0 <= 1.05 * ave + 1, (ave, mx0)


def test_equal_slabs_leave_the_block_on_one_rank(tmp_path):
    _, nlocal, _, _ = run(tmp_path, 2, balance=0)
    assert nlocal == [(45, 90, 0), (45, 90, 0)]


def test_a_grain_weighs_one_and_its_neighbours(tmp_path):
    """A dense block (each grain a neighbour 0.3 um to its right, none in contact) and a
    sparse one: the first set-up (no neighbour list yet) shares the grains, the second the
    weights (grains plus neighbour pairs), which leaves the counts unequal."""
    i, j = np.meshgrid(np.arange(10), np.arange(15), indexing="ij")
    dense = (-4.9e-6 + 0.3e-6 * i + 0.3e-6 / 15 * j).ravel(), (-3.5e-6 + 0.5e-6 * j).ravel()
    _, xs, ys = block()
    x, y = np.r_[dense[0], xs + 5.4e-6], np.r_[dense[1], ys]
    _, nlocal, neighs, _ = run(tmp_path, 2, balance=20, grains=(np.arange(1, x.size + 1), x, y), nsteps=0)
    (_, mx1, mn1), (ave, mx, mn) = nlocal
    (_, nmx, nmn) = neighs[1]
    assert mx1 - mn1 <= 1                      # grains alone: 120 and 120
    assert mx - mn >= 30, nlocal               # the dense block's grains weigh about 2
    # the rank of more grains has fewer pairs: the weights, grains + pairs, equal to 5 %
    assert abs((mx + nmn) - (mn + nmx)) <= 0.05 * (mx + nmn + mn + nmx) / 2, (nlocal, neighs)


def test_type_weight_adds_to_one_type_s_grains(tmp_path):
    """60 grains of type 2 weighing 1 more (type_weight 2 1) left of 60 of type 1, none
    neighbours: the weights (180) share 90 and 90, so one rank holds 45 grains of type 2 and
    the other the 15 left and the 60 of type 1."""
    ids, x, y = block()
    x2, y2 = np.r_[x[:60], x[:60] + 5.4e-6], np.r_[y[:60], y[:60]]
    types = np.r_[np.full(60, 2), np.full(60, 1)]
    _, nlocal, _, _ = run(tmp_path, 2, balance=20, grains=(np.arange(1, 121), x2, y2), nsteps=0, types=types,
                          extra="type_weight 2 1.0")
    (_, mx, mn), _ = nlocal
    assert mx + mn == 120 and 43 <= mn <= 47, nlocal
