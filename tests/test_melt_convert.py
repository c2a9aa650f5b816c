"""Melting on the fly (fix melt/cluster 'convert', SPEC 7): a solid grain whose latent heat
is paid becomes a melt cluster in the run.  Against exact answers: the cluster has the
grain's mass, momentum, angular momentum and heat; its lattice is coupling/melt.py's; the
kinetic and contact elastic energy the conversion changes is what the fix reports; a
grain short of its latent heat stays solid; the viscosity follows the VFT law of the
cluster's temperature; two ranks give the serial run."""
import math
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_deck
from coupling import atomtypes, geometry as geo, melt
from coupling.scene import load_scene

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "melt_convert.in"
SLAB = 1e-6
R = 2.5e-6                     # the grain's radius
S = 5e-6 / 7                   # lattice spacing: d50 / 7
RS = S                         # the spheres' contact radius (contact_radius_factor 2)
CP, T0, TM, LAT = 1074.0, 300.0, 1400.0, 4e5
MASS = 2650.0 * math.pi * R * R * SLAB
H2 = MASS * (CP * (TM - T0) + LAT)          # the heat at which the latent heat is paid
COEF = melt.coefficients(shear_modulus=50e6, bulk_modulus=5e9, viscosity=0.3, slab=SLAB)
DT = 2.5e-11
COLS = ("id", "type", "mol", "x", "y", "vx", "vy", "omegaz", "radius", "mass", "q", "c", "f")


def run(tmp_path, *, x, y, vx, vy, w, q0, nsteps, every=1, kc=1e-6, ranks=1, vft="", length=20e-6):
    n = len(x)
    geo.write_liggghts_data(tmp_path / "g.data", x=np.asarray(x), y=np.asarray(y), radius=np.full(n, R),
                            kind=np.full(n, atomtypes.GRAIN), mass=np.full(n, MASS), length=length,
                            y_low=-10e-6, y_high=10e-6, depth=SLAB, vx=np.asarray(vx), vy=np.asarray(vy),
                            omegaz=np.asarray(w), atom_style="hybrid granular molecular",
                            molecule=np.arange(1, n + 1))
    scene = load_scene(ROOT / "workflow" / "scenes" / "demo.toml")
    (tmp_path / "materials.in").write_text(atomtypes.deck(scene, friction=0.8, rolling=0.3))
    melt.write_topology(tmp_path / "topology.txt", [])
    out = tmp_path / "out.txt"
    var = {"datafile": tmp_path / "g.data", "materials": tmp_path / "materials.in", "topology": tmp_path / "topology.txt",
           "dt": repr(DT), "q0": repr(q0), "cp": repr(CP), "t0": repr(T0), "tm": repr(TM), "latent": repr(LAT),
           "kc": repr(kc), "spacing": repr(S), "rs": repr(RS), "k": repr(COEF.k), "c": repr(COEF.c),
           "kappa": repr(COEF.kappa), "nsteps": nsteps, "every": every, "outfile": out, "vft": vft,
           "ghostcut": repr(4 * R)}
    run_deck(EXE, DECK, var, tmp_path, ranks)
    series = np.loadtxt(out, ndmin=2)
    return series, lambda step: dict(zip(COLS, np.loadtxt(f"{out}.{step}.dump", skiprows=9, ndmin=2).T))


def angular_momentum(a):
    """About the origin: orbital sum of m x v plus the spins, I = m r^2 / 2 (discs)."""
    return float(np.sum(a["mass"] * (a["x"] * a["vy"] - a["y"] * a["vx"]) + 0.5 * a["mass"] * a["radius"] ** 2 * a["omegaz"]))


def kinetic(a):
    return float(np.sum(0.5 * a["mass"] * (a["vx"] ** 2 + a["vy"] ** 2) + 0.25 * a["mass"] * a["radius"] ** 2 * a["omegaz"] ** 2))


def test_a_molten_grain_becomes_its_cluster_with_its_mass_momentum_angular_momentum_and_heat(tmp_path):
    x0, v0, w0 = (10.7e-6, -0.4e-6), (1.3, -0.7), 3e5     # in a box 0 .. 20 um in x
    series, dump = run(tmp_path, x=[x0[0]], y=[x0[1]], vx=[v0[0]], vy=[v0[1]], w=[w0], q0=1.01 * H2, nsteps=12)
    natoms = series[:, 1]
    first = int(series[np.argmax(natoms > 1), 0])
    # heat set at step 0 -> fraction 1 after step 1 -> seen by the melt fix after step 2 -> step 3
    assert first == 3 and np.all(natoms[series[:, 0] < 3] == 1)
    a = dump(first)
    pts, _, _ = melt.lattice_in_disc(R, S, inset=RS)
    n = len(pts)
    assert len(a["id"]) == n and np.all(a["type"] == atomtypes.MELT) and np.all(a["mol"] == 1)
    assert np.array_equal(a["id"], np.arange(2, n + 2))          # new tags after the largest
    assert series[-1, 8] == 1                                    # one cluster
    m = a["mass"].sum()
    assert abs(m - MASS) <= 1e-14 * MASS and np.allclose(a["mass"], MASS / n, rtol=1e-14, atol=0)
    # the lattice of coupling/melt.py, centred on the grain's centre (which drifted at v0 for 3 steps)
    centre = np.array(x0) + np.array(v0) * 3 * DT
    xc = np.sum(a["mass"] * a["x"]) / m, np.sum(a["mass"] * a["y"]) / m
    assert np.hypot(xc[0] - centre[0], xc[1] - centre[1]) <= 1e-12 * R
    rel = np.c_[a["x"] - centre[0], a["y"] - centre[1]]
    assert np.abs(rel - (pts - pts.mean(axis=0))).max() <= 1e-9 * S
    # momentum, angular momentum (about the origin, conserved since step 0: the grain is free)
    p = np.array([np.sum(a["mass"] * a["vx"]), np.sum(a["mass"] * a["vy"])])
    assert np.abs(p - MASS * np.array(v0)).max() <= 1e-13 * MASS * np.hypot(*v0)
    L0 = MASS * (x0[0] * v0[1] - x0[1] * v0[0]) + 0.5 * MASS * R * R * w0
    assert abs(angular_momentum(a) - L0) <= 1e-12 * abs(L0)
    # the heat, shared equally; melt fraction 1
    assert abs(np.sum(a["q"] + a["c"]) - 1.01 * H2) <= 1e-14 * H2
    assert np.allclose(a["q"], 1.01 * H2 / n, rtol=1e-13, atol=0) and np.all(a["f"] == 1.0)
    # the kinetic energy changed (same angular momentum, another inertia) is what the fix reports
    ke0 = 0.5 * MASS * (v0[0] ** 2 + v0[1] ** 2) + 0.25 * MASS * R * R * w0 ** 2
    row = series[series[:, 0] == first][0]
    assert abs(kinetic(a) - ke0 - row[7]) <= 1e-9 * abs(row[7]) and row[7] != 0.0
    # later steps: a free cluster keeps its momentum, angular momentum and heat
    b = dump(12)
    assert abs(angular_momentum(b) - L0) <= 1e-12 * abs(L0)
    assert abs(np.sum(b["mass"] * b["vx"]) - MASS * v0[0]) <= 1e-13 * MASS * abs(v0[0])
    assert abs(np.sum(b["q"] + b["c"]) - 1.01 * H2) <= 1e-13 * H2


def test_a_grain_short_of_its_latent_heat_stays_solid(tmp_path):
    series, dump = run(tmp_path, x=[10e-6], y=[0.0], vx=[0.0], vy=[0.0], w=[0.0], q0=0.999 * H2, nsteps=10)
    assert np.all(series[:, 1] == 1) and series[-1, 8] == 0
    a = dump(10)
    assert a["type"][0] == atomtypes.GRAIN and 0.99 < a["f"][0] < 1.0


def hertz(r1, r2, d, y1=70e9, n1=0.25, y2=70e9, n2=0.25):
    delta = r1 + r2 - d
    ystar = 1.0 / ((1 - n1 ** 2) / y1 + (1 - n2 ** 2) / y2)
    return np.where(delta > 0, 8.0 / 15.0 * ystar * np.sqrt(r1 * r2 / (r1 + r2)) * np.clip(delta, 0, None) ** 2.5, 0.0)


def test_the_contacts_elastic_energy_the_conversion_changes_is_counted(tmp_path):
    # grain 1 (heated) pressed against grain 2 (cold), both at rest: at the conversion the
    # grains' overlap is replaced by the spheres' smaller ones
    d = 2 * R - 0.02e-6
    series, dump = run(tmp_path, x=[10e-6 - 0.5 * d, 10e-6 + 0.5 * d], y=[0.0, 0.0], vx=[0, 0], vy=[0, 0], w=[0, 0],
                       q0=1.01 * H2, nsteps=3)
    a = dump(3)
    sph, solid = a["type"] == atomtypes.MELT, a["type"] == atomtypes.GRAIN
    assert solid.sum() == 1 and sph.sum() > 1
    m = a["mass"][sph].sum()
    c = np.array([np.sum(a["mass"][sph] * a["x"][sph]) / m, np.sum(a["mass"][sph] * a["y"][sph]) / m])
    g = np.array([a["x"][solid][0], a["y"][solid][0]])
    before = float(hertz(R, R, np.hypot(*(g - c))))
    after = float(np.sum(hertz(RS, R, np.hypot(a["x"][sph] - g[0], a["y"][sph] - g[1]), y1=50e9, n1=0.45)))
    assert before > 0
    ke_change = 0.0                               # at rest up to the contact's push: below 1e-6 of it
    assert abs(series[-1, 7] - (after - before + ke_change)) <= 1e-6 * before


def test_the_clusters_viscosity_follows_the_vft_law_of_its_temperature(tmp_path):
    A, B, C, ETA = -4.55, 9000.0, 500.0, 10.0
    q0 = 1.2 * H2
    series, dump = run(tmp_path, x=[10e-6], y=[0.0], vx=[0.0], vy=[0.0], w=[1e4], q0=q0, nsteps=10,
                       vft=f"vft {A} {B} {C} {ETA} every 1")
    t = TM + (q0 - H2) / (MASS * CP)             # the cluster's temperature (no heat added: at rest)
    assert series[-1, 8] == 1
    assert abs(series[-1, 9] - (A + B / (t - C))) <= 1e-9


def test_two_ranks_give_the_serial_conversion(tmp_path):
    # the grain straddles the two subdomains (split at x = 10 um); a cold grain thrown at it
    # reaches its spheres and takes heat from those across the split (ghosts of the anchor's rank)
    kw = dict(x=[10.3e-6, 10.3e-6 + 2 * R - 0.2e-6], y=[0.0, 0.1e-6], vx=[0.0, -30.0], vy=[0.0, 0.0], w=[1e5, 0.0],
              q0=1.01 * H2, nsteps=600, every=600, kc=1e-4)
    (tmp_path / "s").mkdir()
    (tmp_path / "p").mkdir()
    s_series, s_dump = run(tmp_path / "s", **kw)
    p_series, p_dump = run(tmp_path / "p", ranks=2, **kw)
    a, b = s_dump(600), p_dump(600)
    assert np.array_equal(a["id"], b["id"]) and len(a["id"]) > 2
    for k in ("x", "y"):
        assert np.abs(a[k] - b[k]).max() <= 1e-12 * R
    for k in ("vx", "vy", "q", "c"):
        assert np.abs(a[k] - b[k]).max() <= 1e-9 * np.abs(a[k]).max()
    assert np.allclose(s_series[-1, 2:9], p_series[-1, 2:9], rtol=1e-9, atol=0)
    # the spheres conducted to the solid grain after the conversion: it holds more than it
    # took from the grain in the 3 steps before
    solid = a["type"] == atomtypes.GRAIN
    assert a["c"][solid][0] > 0 and abs(np.sum(a["c"])) <= 1e-12 * a["c"][solid][0]
