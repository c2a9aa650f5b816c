"""fix melt/cluster (liggghts_ext/) and coupling.melt against exact answers: one damped bond,
a lattice strip under affine shear and dilation, a free cluster's invariants, 2 ranks."""
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from coupling import atomtypes, geometry as geo, melt
from coupling.liggghts import mpirun_prefix
from coupling.scene import load_scene

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "melt_free.in"
SLAB = 1e-6


def run(tmp_path, *, x, y, radius, mass, clusters, dt, nsteps, every=1, vx=None, vy=None,
        length=20e-6, y_low=-10e-6, y_high=10e-6, ybound="p", ranks=1):
    """Melt spheres (type MELT) with the given clusters; returns (series, atoms) where series
    rows are step, KE, dashpot heat, bond energy, area energy, heat given, p_x, p_y, and
    x_2 - x_1, y_2 - y_1 (atoms 1 and 2)."""
    # LIGGGHTS wants the atom types present to start at 1: one solid grain at rest, far from
    # the melt, is the last atom
    n = len(x) + 1
    zeros = np.zeros(n)
    far = (x[0] + 0.5 * length, y_low + 0.8 * (y_high - y_low))
    geo.write_liggghts_data(tmp_path / "melt.data", x=np.append(x, far[0]), y=np.append(y, far[1]),
                            radius=np.append(np.broadcast_to(radius, (n - 1,)), 0.5e-6),
                            kind=np.append(np.full(n - 1, atomtypes.MELT), atomtypes.GRAIN),
                            mass=np.append(np.broadcast_to(mass, (n - 1,)), 1e-15), length=length,
                            y_low=y_low, y_high=y_high, depth=SLAB,
                            vx=zeros if vx is None else np.append(vx, 0.0),
                            vy=zeros if vy is None else np.append(vy, 0.0), omegaz=zeros)
    scene = load_scene(ROOT / "workflow" / "scenes" / "demo.toml")
    (tmp_path / "materials.in").write_text(atomtypes.deck(scene, friction=0.8, rolling=0.3))
    melt.write_topology(tmp_path / "topology.txt", clusters)
    out = tmp_path / "out.txt"
    cmd = (mpirun_prefix(ranks) if ranks > 1 else []) + [
        str(EXE), "-in", str(DECK), "-log", str(tmp_path / "log"), "-screen", "none",
        "-var", "datafile", str(tmp_path / "melt.data"), "-var", "materials", str(tmp_path / "materials.in"),
        "-var", "topology", str(tmp_path / "topology.txt"), "-var", "dt", repr(dt), "-var", "nsteps",
        str(nsteps), "-var", "every", str(every), "-var", "outfile", str(out), "-var", "ybound", ybound]
    subprocess.run(cmd, check=True, cwd=tmp_path, capture_output=True)
    series = np.loadtxt(out, ndmin=2) if nsteps > 0 else None
    atoms = np.loadtxt(str(out) + ".atoms", skiprows=9, ndmin=2)[:-1]   # the melt spheres
    return series, atoms


# --- one damped bond -------------------------------------------------------------------

M, K_BOND, ZETA, R0, U0 = 1e-16, 100.0, 0.2, 0.6e-6, 2.0


def damped_bond(tmp_path, dt, nsteps):
    mu = M / 2
    c = 2 * ZETA * math.sqrt(K_BOND * mu)
    cl = melt.Cluster(grain=1, tags=[1, 2], bonds=[(0, 1, R0, K_BOND, c)])
    # the two spheres approach each other at U0 along x (no contact: r0 > 2 radii)
    return run(tmp_path, x=[5e-6, 5e-6 + R0], y=[0.0, 0.0], radius=0.1e-6, mass=M, clusters=[cl],
               dt=dt, nsteps=nsteps, vx=[U0 / 2, -U0 / 2])


def bond_exact(t):
    """Stretch r - r0 of the bond: mu s'' = -k s - c s', s(0) = 0, s'(0) = -U0."""
    mu = M / 2
    w0 = math.sqrt(K_BOND / mu)
    wd = w0 * math.sqrt(1 - ZETA ** 2)
    return -(U0 / wd) * np.exp(-ZETA * w0 * t) * np.sin(wd * t)


def test_one_damped_bond_loses_exactly_the_dashpot_heat_and_follows_the_oscillator(tmp_path):
    mu = M / 2
    period = 2 * math.pi / math.sqrt(K_BOND / mu)
    e0 = 0.5 * mu * U0 ** 2
    errors, peak, final = [], [], []
    for k, dt in enumerate((period / 200, period / 400)):
        nsteps = int(round(3 * period / dt))
        (tmp_path / str(k)).mkdir()
        series, atoms = damped_bond(tmp_path / str(k), dt, nsteps)
        ke, qd, eb, qh = series[:, 1], series[:, 2], series[:, 3], series[:, 5]
        # energy: what the bond lost is the dashpot heat, to the integrator's error
        balance = (ke + eb + qd - e0) / e0
        peak.append(np.max(np.abs(balance)))
        final.append(abs(balance[-1]))
        # the heat went to the two spheres, half each, and is the fix's heat
        assert qh[-1] == pytest.approx(qd[-1], rel=1e-12)
        assert atoms[0, 10] == pytest.approx(atoms[1, 10], rel=1e-12)
        assert atoms[0, 10] + atoms[1, 10] == pytest.approx(qd[-1], rel=1e-12)
        # after 3 periods e^(-2 zeta w0 t) = 5e-4 of the energy is left
        assert qd[-1] / e0 == pytest.approx(1 - math.exp(-2 * ZETA * 2 * math.pi * 3), abs=2e-3)
        # trajectory against the exact damped oscillator
        t = series[:, 0] * dt
        s = series[:, 8] - R0               # the stretch r - r0 (x_2 > x_1)
        errors.append(np.max(np.abs(s - bond_exact(t))) / (U0 / math.sqrt(K_BOND / mu)))
        # momentum stays zero, nothing leaves the plane
        assert np.max(np.abs(series[:, 6])) < 1e-12 * M * U0
        assert np.all(atoms[:, [3, 6, 7, 8]] == 0.0)
    # Observed orders in dt.  The dashpot update sits between the drift and the force (a Lie
    # splitting: first order), so within a period the balance is off by O(dt), oscillating
    # with the bond's energy; over whole periods it closes to O(dt^2) (no drift).
    assert peak[0] < 5e-3
    assert math.log2(peak[0] / peak[1]) == pytest.approx(1.0, abs=0.15)
    assert math.log2(final[0] / final[1]) == pytest.approx(2.0, abs=0.2)
    assert math.log2(errors[0] / errors[1]) == pytest.approx(1.0, abs=0.15)
    assert errors[1] < 0.01
