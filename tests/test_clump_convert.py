"""Melting on the fly with clumped grains (fix melt/cluster 'convert ... clumps', fix
rigid/clumps, fix heat/friction 'bodies' with 'melt_at'): a clump whose body has taken its
latent heat becomes one melt cluster in the run, the lattice in its outline.  Against exact
answers: the cluster has the body's mass, momentum, angular momentum (fix rigid's: the
union's inertia) and heat; its lattice is coupling/melt.py's in the clump's outline; the
body leaves fix rigid's kinetic energy; the kinetic and contact elastic energy the
conversion changes is what the fix reports; a body melts whole, not sphere by sphere; a
restart lists the live bodies only and resumes; two ranks give the serial run."""
import math
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_deck
from coupling import atomtypes, clumps, geometry as geo, melt
from coupling.scene import load_scene

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "clump_convert.in"
SLAB = 1e-6
R = 2.5e-6                     # the grain's radius
S = 5e-6 / 7                   # lattice spacing: d50 / 7
RS = 0.5 * S                   # the melt spheres' contact radius
CP, T0, TM, LAT = 1074.0, 300.0, 1400.0, 4e5
MASS = 2650.0 * math.pi * R * R * SLAB
H2 = MASS * (CP * (TM - T0) + LAT)          # the heat at which the latent heat is paid
COEF = melt.coefficients(shear_modulus=50e6, bulk_modulus=5e9, viscosity=0.3, slab=SLAB)
DT = 2.5e-11
COLS = ("id", "type", "mol", "x", "y", "vx", "vy", "omegaz", "radius", "mass", "q", "c", "f")
SERIES = ("step", "atoms", "ke_bodies", "ke_melt", "heat", "e_converted", "converted")


def shapes(seed, n, mass=MASS):
    rng = np.random.default_rng(seed)
    return [clumps.make_clump(rng, R, mass, spheres=3 + k % 2, spread=0.5, sphere_ratio=0.6) for k in range(n)]


def run(tmp_path, bodies, *, q0, nsteps, every=1, kc=1e-6, ranks=1, nrestart=0, resume=None, length=20e-6):
    """bodies: (Clump, centre, velocity, spin) each, molecule ids from 1; returns the series
    (columns SERIES) and the dumps by step."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    x, y, rad, mass, mol, vx, vy, wz, rows = ([] for _ in range(9))
    for k, (c, centre, v, w) in enumerate(bodies, start=1):
        for o in c.offsets:
            x.append(centre[0] + o[0]); y.append(centre[1] + o[1]); rad.append(c.radius)
            mass.append(c.mass / len(c.offsets)); mol.append(k)
            vx.append(v[0] - w * o[1]); vy.append(v[1] + w * o[0]); wz.append(w)
        rows.append({"grain": k, "mass": c.mass, "x": centre[0], "y": centre[1], "izz": c.inertia})
    n = len(x)
    geo.write_liggghts_data(tmp_path / "g.data", x=np.array(x), y=np.array(y), radius=np.array(rad),
                            kind=np.full(n, atomtypes.GRAIN), mass=np.array(mass), length=length,
                            y_low=-10e-6, y_high=10e-6, depth=SLAB, vx=np.array(vx), vy=np.array(vy),
                            omegaz=np.array(wz), atom_style="hybrid granular molecular", molecule=np.array(mol))
    (tmp_path / "bodies.txt").write_text(clumps.infile_text(rows))
    scene = load_scene(ROOT / "workflow" / "scenes" / "demo.toml")
    (tmp_path / "materials.in").write_text(atomtypes.deck(scene, friction=0.8, rolling=0.0))
    melt.write_topology(tmp_path / "topology.txt", [])
    out = tmp_path / "out.txt"
    var = {"datafile": tmp_path / "g.data", "materials": tmp_path / "materials.in", "infile": tmp_path / "bodies.txt",
           "topology": tmp_path / "topology.txt", "dt": repr(DT), "q0": repr(q0), "cp": repr(CP), "t0": repr(T0),
           "tm": repr(TM), "latent": repr(LAT), "kc": repr(kc), "spacing": repr(S), "rs": repr(RS),
           "k": repr(COEF.k), "c": repr(COEF.c), "kappa": repr(COEF.kappa), "nsteps": nsteps, "every": every,
           "outfile": out, "ghostcut": repr(4 * R), "nrestart": nrestart,
           "kefactor": repr(clumps.kinetic_energy_factor(len(bodies)))}
    if resume is not None:
        live = int(next(l for l in Path(f"{resume}.rigid").read_text().splitlines() if l and not l.startswith("#")))
        var.update(resume=1, restartfile=resume, infile=f"{resume}.rigid",
                   kefactor=repr(clumps.kinetic_energy_factor(live)))
    run_deck(EXE, DECK, var, tmp_path, ranks)
    series = np.loadtxt(out, ndmin=2)
    return series, lambda step: dict(zip(COLS, np.loadtxt(f"{out}.{step}.dump", skiprows=9, ndmin=2).T))


def body_centre(a, k, c):
    """Body k's centroid (its spheres' centroid weights: exact in any rigid motion)."""
    s = a["mol"] == k
    w = clumps.centroid_weights(c.offsets)
    return np.array([w @ a["x"][s], w @ a["y"][s]])


def test_a_molten_clump_becomes_one_cluster_with_its_bodys_mass_momentum_angular_momentum_and_heat(tmp_path):
    (cl,) = shapes(5, 1)
    x0, v0, w0 = np.array([10.7e-6, -0.4e-6]), np.array([1.3, -0.7]), 3e5
    series, dump = run(tmp_path, [(cl, x0, v0, w0)], q0=1.01 * H2, nsteps=12)
    col = {k: i for i, k in enumerate(SERIES)}
    n_sph = len(cl.offsets)
    first = int(series[np.argmax(series[:, col["atoms"]] != n_sph), 0])
    # heat set at step 0, shared over the body at step 1 -> fraction 1 -> seen after step 2 -> step 3
    assert first == 3 and np.all(series[series[:, 0] < 3, col["atoms"]] == n_sph)
    before, a = dump(2), dump(first)
    # the body melted whole: at step 2 every sphere had the body's fraction, 1
    assert np.all(before["f"] == 1.0) and np.all(before["type"] == atomtypes.GRAIN)
    # the body's motion at step 2, from its spheres (centroid weights; fix rigid's spin): fix
    # rigid found its own from the atoms' velocities, not quite (x0, v0, w0)
    c2 = body_centre(before, 1, cl)
    w = clumps.centroid_weights(cl.offsets)
    v2 = np.array([w @ before["vx"], w @ before["vy"]])
    w2 = before["omegaz"][0]
    assert np.ptp(before["omegaz"]) == 0.0 and w2 > 0
    # the lattice of coupling/melt.py in the clump's outline as it lay at the conversion, one
    # step on (the centre drifted at v2, the spheres turned by w2 dt)
    centre = c2 + v2 * DT
    turn = w2 * DT
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    discs = np.c_[(np.c_[before["x"], before["y"]] - c2) @ rot.T, np.full(n_sph, cl.radius)]
    pts, _, _ = melt.lattice_in_disc(R, S, inset=RS, discs=discs)
    n = len(pts)
    assert len(a["id"]) == n and np.all(a["type"] == atomtypes.MELT) and np.all(a["mol"] == 1)
    assert np.array_equal(a["id"], np.arange(n_sph + 1, n_sph + n + 1))     # new tags after the largest
    assert series[-1, col["converted"]] == 1
    m = a["mass"].sum()
    assert abs(m - MASS) <= 1e-14 * MASS and np.allclose(a["mass"], MASS / n, rtol=1e-14, atol=0)
    xc = np.array([np.sum(a["mass"] * a["x"]), np.sum(a["mass"] * a["y"])]) / m
    assert np.hypot(*(xc - centre)) <= 1e-12 * R
    rel = np.c_[a["x"] - centre[0], a["y"] - centre[1]]
    assert np.abs(rel - (pts - pts.mean(axis=0))).max() <= 1e-9 * S
    # momentum and angular momentum (about the origin: the body's, with the union's inertia)
    p = np.array([np.sum(a["mass"] * a["vx"]), np.sum(a["mass"] * a["vy"])])
    assert np.abs(p - MASS * v2).max() <= 1e-12 * MASS * np.hypot(*v2)
    L0 = MASS * (c2[0] * v2[1] - c2[1] * v2[0]) + cl.inertia * w2
    L = float(np.sum(a["mass"] * (a["x"] * a["vy"] - a["y"] * a["vx"]) + 0.5 * a["mass"] * a["radius"] ** 2 * a["omegaz"]))
    assert abs(L - L0) <= 1e-12 * abs(L0)
    # the heat, shared equally; melt fraction 1
    assert abs(np.sum(a["q"] + a["c"]) - 1.01 * H2) <= 1e-14 * H2
    assert np.allclose(a["q"] + a["c"], 1.01 * H2 / n, rtol=1e-12, atol=0) and np.all(a["f"] == 1.0)
    # the body left fix rigid's kinetic energy; the change (same L, another inertia) is reported
    row, row0 = series[series[:, 0] == first][0], series[series[:, 0] == 2][0]
    ke0 = 0.5 * MASS * v2 @ v2 + 0.5 * cl.inertia * w2 ** 2
    assert row0[col["ke_bodies"]] == pytest.approx(ke0, rel=1e-12) and row0[col["ke_melt"]] == 0.0
    assert row[col["ke_bodies"]] == 0.0
    assert abs(row[col["ke_melt"]] - ke0 - row[col["e_converted"]]) <= 1e-9 * abs(row[col["e_converted"]])
    assert row[col["e_converted"]] != 0.0
    # later: a free cluster keeps its momentum, angular momentum and heat; the body stays out
    b = dump(12)
    Lb = float(np.sum(b["mass"] * (b["x"] * b["vy"] - b["y"] * b["vx"]) + 0.5 * b["mass"] * b["radius"] ** 2 * b["omegaz"]))
    assert abs(Lb - L0) <= 1e-12 * abs(L0)
    assert abs(np.sum(b["mass"] * b["vx"]) - MASS * v2[0]) <= 1e-12 * MASS * abs(v2[0])
    assert series[-1, col["ke_bodies"]] == 0.0


def touching(c1, c2, overlap=0.02e-6):
    """Centres of two clumps at rest, c2's nearest sphere overlapping c1's by ``overlap``."""
    e = np.array([1.0, 0.0])
    i1, i2 = np.argmax(c1.offsets @ e), np.argmin(c2.offsets @ e)
    x1 = np.array([8e-6, 0.0])
    x2 = x1 + ((c1.offsets[i1] - c2.offsets[i2]) @ e + 2 * c1.radius - overlap) * e
    x2[1] += c1.offsets[i1][1] - c2.offsets[i2][1]
    return x1, x2


def test_a_clump_short_of_its_latent_heat_stays_whole_and_melts_as_one(tmp_path):
    # the heated clump conducts into a cold one through one of its spheres: its spheres' own
    # heat differs, but the body has one melt fraction, its heat over its mass
    c1, c2 = shapes(9, 2)
    x1, x2 = touching(c1, c2)
    series, dump = run(tmp_path, [(c1, x1, (0.0, 0.0), 0.0), (c2, x2, (0.0, 0.0), 0.0)], q0=0.999 * H2,
                       nsteps=10, kc=1e-5)
    assert np.all(series[:, 1] == len(c1.offsets) + len(c2.offsets)) and series[-1, -1] == 0
    a = dump(10)
    b1 = a["mol"] == 1
    assert np.all(a["type"] == atomtypes.GRAIN) and a["c"][~b1].sum() > 0          # it conducted
    h = a["q"][b1] + a["c"][b1]
    assert np.ptp(h / a["mass"][b1]) > 1e-6 * np.mean(h / a["mass"][b1])           # unequal spheres
    f = a["f"][b1]
    assert np.ptp(f) == 0.0 and 0.9 < f[0] < 1.0
    m = a["mass"][b1].sum()
    assert f[0] == pytest.approx((h.sum() - m * CP * (TM - T0)) / (m * LAT), rel=1e-12)


def hertz(r1, r2, d, y1=70e9, n1=0.25, y2=70e9, n2=0.25):
    delta = r1 + r2 - d
    ystar = 1.0 / ((1 - n1 ** 2) / y1 + (1 - n2 ** 2) / y2)
    return np.where(delta > 0, 8.0 / 15.0 * ystar * np.sqrt(r1 * r2 / (r1 + r2)) * np.clip(delta, 0, None) ** 2.5, 0.0)


def test_the_contacts_elastic_energy_the_conversion_changes_is_counted_and_a_restart_has_the_live_bodies(tmp_path):
    # body 1 (heated) pressed against body 2 (cold), both at rest and heavy (1e4 x: the push of
    # their overlap over the 3 steps before the conversion moves them by little); a restart after
    # the conversion
    c1, c2 = shapes(9, 2, mass=1e4 * MASS)
    x1, x2 = touching(c1, c2)              # body 2's nearest sphere overlapping body 1's by 20 nm
    series, dump = run(tmp_path / "whole", [(c1, x1, (0, 0), 0.0), (c2, x2, (0, 0), 0.0)], q0=1.01e4 * H2,
                       nsteps=6, nrestart=4)
    before, a = dump(2), dump(3)
    sph, solid = a["type"] == atomtypes.MELT, a["type"] == atomtypes.GRAIN
    assert solid.sum() == len(c2.offsets) and sph.sum() > 1
    # body 1's spheres where they were at the conversion: their offsets of step 2 about the
    # centre, turned by a step of its spin, on the cluster's centre of mass (the body's)
    b1 = before["mol"] == 1
    m = a["mass"][sph].sum()
    xc = np.array([np.sum(a["mass"][sph] * a["x"][sph]), np.sum(a["mass"][sph] * a["y"][sph])]) / m
    t = before["omegaz"][b1][0] * DT
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    old1 = (np.c_[before["x"][b1], before["y"][b1]] - body_centre(before, 1, c1)) @ rot.T + xc
    d_old = np.hypot(old1[:, 0][:, None] - a["x"][solid][None, :], old1[:, 1][:, None] - a["y"][solid][None, :])
    old = float(np.sum(hertz(c1.radius, c2.radius, d_old)))
    d_new = np.hypot(a["x"][sph][:, None] - a["x"][solid][None, :], a["y"][sph][:, None] - a["y"][solid][None, :])
    new = float(np.sum(hertz(RS, c2.radius, d_new, y1=50e9, n1=0.45)))
    assert old > 0
    # the kinetic energy the conversion changes: the body's spin from the contact's push, the
    # cluster's inertia (its spheres' spin w' = L / I_cluster)
    w1 = a["omegaz"][sph][0]
    i_cl = float(np.sum(a["mass"][sph] * ((a["x"][sph] - xc[0]) ** 2 + (a["y"][sph] - xc[1]) ** 2
                                          + 0.5 * a["radius"][sph] ** 2)))
    lz = i_cl * w1
    ke_change = 0.5 * lz ** 2 * (1.0 / i_cl - 1.0 / c1.inertia)
    assert abs(series[series[:, 0] == 3][0][5] - (new - old + ke_change)) <= 1e-6 * old
    # the restart after the conversion lists the live body only, and the run goes on from it
    rigid = [l for l in Path(f"{tmp_path / 'whole' / 'out.txt'}.4.restart.rigid").read_text().splitlines()
             if l and not l.startswith("#")]
    assert rigid[0] == "1" and rigid[1].split()[0] == "2"
    s2, d2 = run(tmp_path / "resumed", [(c1, x1, (0, 0), 0.0), (c2, x2, (0, 0), 0.0)], q0=1.01e4 * H2,
                 nsteps=2, resume=tmp_path / "whole" / "out.txt.4.restart")
    w4, r4, w6, r6 = dump(4), d2(4), dump(6), d2(6)
    assert np.array_equal(w4["id"], r4["id"]) and np.array_equal(w6["id"], r6["id"])
    for k in ("x", "y", "vx", "vy", "omegaz", "q", "c"):     # the restart's state: exact
        assert np.array_equal(w4[k], r4[k]) or np.abs(w4[k] - r4[k]).max() <= 1e-15 * np.abs(w4[k]).max()
    # then: the same run, but for the first step's contact damping, which a resumed run computes
    # at the restart's full-step velocities (LIGGGHTS' restart, round grains alike)
    assert np.abs(w6["x"] - r6["x"]).max() <= 1e-12 * R
    for k in ("vx", "vy"):
        assert np.abs(w6[k] - r6[k]).max() <= 1e-5 * np.abs(w6[k]).max()
    assert s2[-1][2] == pytest.approx(series[-1][2], rel=1e-6)      # the live body's kinetic energy


def test_two_ranks_give_the_serial_conversion(tmp_path):
    # the heated clump straddles the two subdomains (split at x = 10 um); a cold clump thrown at
    # it reaches its spheres and takes heat from those across the split
    c1, c2 = shapes(11, 2)
    kw = dict(bodies=[(c1, (10.3e-6, 0.0), (0.0, 0.0), 1e5), (c2, (10.3e-6 + 2 * R + 0.3e-6, 0.1e-6), (-30.0, 0.0), 0.0)],
              q0=1.01 * H2, nsteps=600, every=600, kc=1e-4)
    s_series, s_dump = run(tmp_path / "s", **kw)
    p_series, p_dump = run(tmp_path / "p", ranks=2, **kw)
    a, b = s_dump(600), p_dump(600)
    assert np.array_equal(a["id"], b["id"]) and (a["type"] == atomtypes.MELT).sum() > 2
    for k in ("x", "y"):
        assert np.abs(a[k] - b[k]).max() <= 1e-12 * R
    for k in ("vx", "vy", "q", "c"):
        assert np.abs(a[k] - b[k]).max() <= 1e-9 * np.abs(a[k]).max()
    assert np.allclose(s_series[-1, 1:], p_series[-1, 1:], rtol=1e-9, atol=1e-30)
    # the spheres conducted to the solid clump after the conversion
    solid = a["type"] == atomtypes.GRAIN
    assert np.sum(a["c"][solid]) > 0 and abs(np.sum(a["c"])) <= 1e-12 * np.sum(a["c"][solid])
