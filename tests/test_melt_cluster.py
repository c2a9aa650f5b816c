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
from coupling.liggghts import clean_env, mpirun_prefix, tail
from coupling.scene import load_scene

pytestmark = pytest.mark.slow          # every test here runs LIGGGHTS

EXE = Path(os.environ.get("GOUGE_LIGGGHTS", ROOT / "build" / "gouge-liggghts"))
DECK = ROOT / "tests" / "decks" / "melt_free.in"
SLAB = 1e-6


def run(tmp_path, *, x, y, radius, mass, clusters, dt, nsteps, every=1, vx=None, vy=None,
        length=20e-6, y_low=-10e-6, y_high=10e-6, ybound="p", ranks=1, ghostcut=0.0, kinds=None,
        far_radius=0.5e-6):
    """Melt spheres (type MELT) with the given clusters; returns (series, atoms) where series
    rows are step, KE, dashpot heat, bond energy, area energy, heat given, p_x, p_y, and
    x_2 - x_1, y_2 - y_1 (atoms 1 and 2)."""
    # LIGGGHTS wants the atom types present to start at 1: one solid grain at rest, far from
    # the melt, is the last atom
    n = len(x) + 1
    zeros = np.zeros(n)
    far = (x[0] + 0.5 * length, y_low + 0.8 * (y_high - y_low))
    geo.write_liggghts_data(tmp_path / "melt.data", x=np.append(x, far[0]), y=np.append(y, far[1]),
                            radius=np.append(np.broadcast_to(radius, (n - 1,)), far_radius),
                            kind=np.append(np.full(n - 1, atomtypes.MELT) if kinds is None else kinds,
                                           atomtypes.GRAIN),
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
        str(nsteps), "-var", "every", str(every), "-var", "outfile", str(out), "-var", "ybound", ybound, "-var", "ghostcut", repr(ghostcut)]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=clean_env())
    if proc.returncode != 0:
        raise AssertionError(f"LIGGGHTS failed:\n{tail(tmp_path / 'log', 5)}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    series = np.loadtxt(out, ndmin=2) if nsteps > 0 else None
    atoms = np.loadtxt(str(out) + ".atoms", skiprows=9, ndmin=2)[:-1]   # all but the far grain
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
    errors, peak = [], []
    for k, dt in enumerate((period / 200, period / 400)):
        nsteps = int(round(3 * period / dt))
        (tmp_path / str(k)).mkdir()
        series, atoms = damped_bond(tmp_path / str(k), dt, nsteps)
        ke, qd, eb, qh = series[:, 1], series[:, 2], series[:, 3], series[:, 5]
        # energy: what the bond lost is the dashpot heat, to the integrator's error
        balance = (ke + eb + qd - e0) / e0
        peak.append(np.max(np.abs(balance)))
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
    # splitting: the trajectory is first order); the energy balance, with the springs' work
    # during the split step counted with the dashpots' heat (fix_melt_cluster.cpp), closes to
    # second order at every step.
    assert peak[0] < 3e-4
    assert math.log2(peak[0] / peak[1]) == pytest.approx(2.0, abs=0.15)
    assert math.log2(errors[0] / errors[1]) == pytest.approx(1.0, abs=0.15)
    assert errors[1] < 0.01


# --- a lattice strip: affine shear and the moduli -----------------------------------------

def strip(n=20, rows=8, s=0.25e-6):
    """A triangular lattice of n sites per row (periodic in x, length n s) and ``rows`` rows:
    positions, bonds (i, j) and counter-clockwise triangles, found with periodic images."""
    L = n * s
    pts = np.array([((i + 0.5 * (r % 2)) * s, r * s * math.sqrt(3) / 2) for r in range(rows) for i in range(n)])
    d = pts[:, None, :] - pts[None, :, :]
    d[..., 0] -= L * np.round(d[..., 0] / L)
    near = np.abs(np.linalg.norm(d, axis=2) - s) < 1e-9 * s
    bonds = [(i, j) for i in range(len(pts)) for j in range(i + 1, len(pts)) if near[i, j]]
    tris = []
    for i, j in bonds:
        for k in np.nonzero(near[i] & near[j])[0]:
            if k > j:
                cross = d[j, i, 0] * d[k, i, 1] - d[k, i, 0] * d[j, i, 1]
                tris.append((i, j, int(k)) if cross > 0 else (i, int(k), j))
    return pts, bonds, tris, L


def strip_run(tmp_path, *, k=0.0, c=0.0, kappa=0.0, shift=None, vx=None, dt=1e-20, radius_frac=0.3):
    s = 0.25e-6
    pts, bonds, tris, L = strip(s=s)
    area0 = math.sqrt(3) / 4 * s ** 2
    cl = melt.Cluster(grain=1, tags=list(range(1, len(pts) + 1)),
                      bonds=[(a, b, s, k, c) for a, b in bonds],
                      triangles=[(a, b, cc, area0, kappa) for a, b, cc in tris])
    x, y = pts[:, 0].copy(), pts[:, 1] - pts[:, 1].mean()
    if shift is not None:
        x = x + shift(y)
    series, atoms = run(tmp_path, x=x, y=y, radius=radius_frac * s, mass=1e-16, clusters=[cl], dt=dt,
                        nsteps=1, vx=vx(y) if vx else None, length=L, y_low=-3e-6, y_high=3e-6,
                        ybound="f", ghostcut=2 * L)
    rows = 8
    return series[-1], pts, bonds, tris, L * (rows - 1) * s * math.sqrt(3) / 2


def test_strip_under_affine_shear_dissipates_the_lattice_viscosity(tmp_path):
    """Affine simple shear v_x = gdot y of a lattice periodic in x: the dashpots dissipate
    eta_2D gdot^2 A per unit time, eta_2D = sqrt(3) c / 4 (MELT.md), A the area between the
    first and last rows; coupling.melt.coefficients inverts that relation."""
    gdot, c, dt = 1e6, 2e-5, 1e-18            # c dt / mu = 4e-7: the exact decay is linear here
    row, pts, bonds, tris, area = strip_run(tmp_path, c=c, vx=lambda y: gdot * y, dt=dt)
    power = row[2] / dt
    assert power == pytest.approx(math.sqrt(3) / 4 * c * gdot ** 2 * area, rel=1e-5)
    coef = melt.coefficients(shear_modulus=1e6, bulk_modulus=2e6, viscosity=10.0, slab=SLAB)
    assert math.sqrt(3) * coef.c / (4 * SLAB) == pytest.approx(10.0, rel=1e-14)


def test_strip_shear_modulus_and_isochoric_area_term(tmp_path):
    """Imposed affine shear u_x = gamma y: bond energy G_2D gamma^2 A / 2 with G_2D = sqrt(3) k / 4;
    the area term does not resist it (to O(gamma^4))."""
    gamma, k, kappa = 1e-4, 50.0, 500.0
    row, pts, bonds, tris, area = strip_run(tmp_path, k=k, kappa=kappa, shift=lambda y: gamma * y)
    assert row[3] == pytest.approx(0.5 * math.sqrt(3) / 4 * k * gamma ** 2 * area, rel=1e-3)
    assert row[4] < 1e-6 * row[3]
    coef = melt.coefficients(shear_modulus=1e6, bulk_modulus=2e6, viscosity=10.0, slab=SLAB)
    assert math.sqrt(3) * coef.k / (4 * SLAB) == pytest.approx(1e6, rel=1e-14)


# --- a free cluster: invariants, dilation, ranks --------------------------------------------

GRAIN_R, GRAIN_M = 0.5e-6, 2700 * math.pi * 0.25e-12 * SLAB
COEF = melt.coefficients(shear_modulus=1e8, bulk_modulus=1e10, viscosity=10.0, slab=SLAB)


def free_cluster(tmp_path, *, coef=COEF, dt=5e-12, nsteps=400, ranks=1, scale=1.0, seed=3, v0=1.0,
                 centre=(10e-6, 0.0), every=10, ghostcut=2e-6, far_radius=0.5e-6):
    pts, r_sphere, cl = melt.build_cluster(1, 1, centre, GRAIN_R, 2 * GRAIN_R / 5, coef)
    rng = np.random.default_rng(seed)
    vx, vy = v0 * rng.standard_normal(len(pts)), v0 * rng.standard_normal(len(pts))
    x = centre[0] + scale * (pts[:, 0] - centre[0])
    y = centre[1] + scale * (pts[:, 1] - centre[1])
    series, atoms = run(tmp_path, x=x, y=y, radius=r_sphere, mass=GRAIN_M / len(pts), clusters=[cl],
                        dt=dt, nsteps=nsteps, every=every, vx=vx, vy=vy, ranks=ranks, ghostcut=ghostcut,
                        far_radius=far_radius)
    return series, atoms, dict(x=x, y=y, vx=vx, vy=vy, m=GRAIN_M / len(pts), cl=cl)


def test_free_cluster_keeps_momentum_angular_momentum_and_energy(tmp_path):
    """No dashpot: velocity Verlet keeps KE + bond + area + contact energy; central forces keep
    momentum and angular momentum to round-off; the spheres never spin (frictionless)."""
    coef = melt.Coefficients(k=COEF.k, c=0.0, kappa=COEF.kappa)
    series, atoms, init = free_cluster(tmp_path, coef=coef)
    m = init["m"]
    e0 = 0.5 * m * np.sum(init["vx"] ** 2 + init["vy"] ** 2)
    energy = series[:, 1] + series[:, 3] + series[:, 4] + series[:, 10]
    assert np.max(np.abs(energy - e0)) / e0 < 2e-3
    p0 = m * np.array([init["vx"].sum(), init["vy"].sum()])
    assert np.max(np.abs(series[:, 6] - p0[0])) < 1e-13 * m * np.abs(init["vx"]).sum()
    x, y, vx, vy = atoms[:, 1], atoms[:, 2], atoms[:, 4], atoms[:, 5]
    l0 = m * np.sum(init["x"] * init["vy"] - init["y"] * init["vx"])
    l1 = m * np.sum(x * vy - y * vx)
    assert l1 == pytest.approx(l0, rel=1e-10, abs=1e-12 * m * GRAIN_R)
    assert np.all(atoms[:, [3, 6, 7, 8, 9]] == 0.0)


def test_free_cluster_with_dashpots_turns_the_lost_energy_into_its_heat(tmp_path):
    """With the dashpots (c dt / mu = 2: explicit dashpots would be unstable at this step), the
    energy lost is the heat of the cluster, and it stays with its spheres."""
    series, atoms, init = free_cluster(tmp_path, nsteps=2000)
    m = init["m"]
    e0 = 0.5 * m * np.sum(init["vx"] ** 2 + init["vy"] ** 2)
    mu = m / 2
    assert COEF.c * 5e-12 / mu > 1.5
    ke, qd, eb, ea, qh, wc = series[:, 1], series[:, 2], series[:, 3], series[:, 4], series[:, 5], series[:, 10]
    # the relative kinetic energy is gone; what is left is the motion of the whole cluster
    p = m * np.array([init["vx"].sum(), init["vy"].sum()])
    ke_cm = 0.5 * (p @ p) / (m * len(init["vx"]))
    assert ke[-1] - ke_cm < 0.01 * e0
    assert np.max(np.abs(ke + eb + ea + qd + wc - e0)) / e0 < 1e-3
    # all heat (dashpots, and the contacts of the cluster's spheres with each other) is on the
    # spheres: the per-atom heat is heat/friction's (contacts) plus melt/cluster's (dashpots)
    assert atoms[:, 10].sum() == pytest.approx(qh[-1] + qd[-1], rel=1e-12)
    assert qd[-1] > 0.5 * e0
    # every contact here has a melt sphere: all of the contacts' heat is melt heat ([7])
    assert qh[-1] > 0 and series[-1, 11] == pytest.approx(qh[-1], rel=1e-12)


def test_cluster_dilation_energies(tmp_path):
    """A cluster dilated by 1 + e: every bond stretched by s e, every triangle's area by
    (1 + e)^2, so bond energy k (s e)^2 / 2 per bond and area energy kappa A0 eps_v^2 / 2 per
    triangle (the area term adds kappa / t to the bulk modulus)."""
    e = 1e-3
    series, atoms, init = free_cluster(tmp_path, scale=1 + e, nsteps=1, dt=1e-20, v0=0.0, every=1)
    cl, s = init["cl"], 2 * GRAIN_R / 5
    area0 = math.sqrt(3) / 4 * s ** 2
    eps_v = (1 + e) ** 2 - 1
    assert series[-1, 3] == pytest.approx(0.5 * COEF.k * (s * e) ** 2 * len(cl.bonds), rel=1e-9)
    assert series[-1, 4] == pytest.approx(0.5 * COEF.kappa * area0 * eps_v ** 2 * len(cl.triangles), rel=1e-9)


def test_two_ranks_give_the_serial_cluster(tmp_path):
    """A cluster crossing the boundary between the two ranks' subdomains: the same motion
    and heat as in one rank, to the rounding of the sums."""
    runs = []
    for ranks in (1, 2):
        (tmp_path / str(ranks)).mkdir()
        runs.append(free_cluster(tmp_path / str(ranks), ranks=ranks, nsteps=1000, v0=2.0))
        assert f"on {ranks} procs" in (tmp_path / str(ranks) / "log").read_text(errors="replace")
    (s1, a1, _), (s2, a2, _) = runs
    assert np.allclose(a2[:, 1:3], a1[:, 1:3], rtol=0, atol=1e-9 * GRAIN_R)
    assert s2[-1, 2] == pytest.approx(s1[-1, 2], rel=1e-9)
    assert s2[-1, 5] == pytest.approx(s1[-1, 5], rel=1e-9)


def test_a_cluster_wider_than_the_pair_ghost_cut_off_finds_its_members_on_two_ranks(tmp_path):
    """No 'communicate cutoff' and no atom larger than the cluster's spheres: the ghosts'
    reach beyond a subdomain is then the pair's, (2 r_s + skin) / 2 (LIGGGHTS' granular
    borders) + skin / 2 + the atom's radius, 0.25 um here, less than the 0.4 um by which the
    cluster's far side lies beyond the boundary its anchor is 0.2 um inside of.  Fix
    melt/cluster asks Comm for what its clusters span (extend_cut_ghost): the members are
    found and the motion is the serial one.  (V10 on 2 ranks stopped on a missing member at
    901 um before: clusters stretched to 1.4 um, ghosts reaching 0.87 + 0.14 um.)"""
    runs = []
    for ranks in (1, 2):
        (tmp_path / str(ranks)).mkdir()
        runs.append(free_cluster(tmp_path / str(ranks), ranks=ranks, nsteps=1000, v0=2.0, ghostcut=0.0,
                                 far_radius=1e-7))
    (s1, a1, _), (s2, a2, _) = runs
    assert np.allclose(a2[:, 1:3], a1[:, 1:3], rtol=0, atol=1e-9 * GRAIN_R)
    assert s2[-1, 2] == pytest.approx(s1[-1, 2], rel=1e-9)


@pytest.mark.parametrize("factor, stable", [(0.9, True), (1.1, False)])
def test_the_stability_bound_of_the_springs_is_the_one_liggghts_meets(tmp_path, factor, stable):
    """coupling.melt.stable_timestep's bound, 2 / omega_max of the cluster's stiffness: just
    below it a free cluster (no dashpot) keeps its energy, just above it the energy grows."""
    coef = melt.Coefficients(k=COEF.k, c=0.0, kappa=COEF.kappa)
    pts, r_sphere, cl = melt.build_cluster(1, 1, (0.0, 0.0), GRAIN_R, 2 * GRAIN_R / 5, coef)
    m = GRAIN_M / len(pts)
    bound = 2.0 / math.sqrt(np.linalg.eigvalsh(melt.stiffness_matrix(pts, cl)).max() / m)
    nsteps = 3000 if stable else 12         # an unstable cluster flies apart within tens of steps
    series, atoms, init = free_cluster(tmp_path, coef=coef, dt=factor * bound, nsteps=nsteps, v0=1e-3,
                                       every=1)
    e0 = 0.5 * m * np.sum(init["vx"] ** 2 + init["vy"] ** 2)
    energy = series[:, 1] + series[:, 3] + series[:, 4] + series[:, 10]
    if stable:      # bounded (velocity Verlet's energy error near its bound is large, not growing)
        assert np.max(energy) / e0 < 2.0 and abs(energy[-1] / e0 - 1) < 0.1
    else:
        assert energy[-1] / e0 > 10


def test_a_melt_solid_contact_heats_the_melt_only(tmp_path):
    """SPEC 6: a molten grain's heat is every dissipation of its contacts too, a solid grain's
    the frictional work of its contacts with solids: the damping of a melt-solid collision
    all goes to the melt sphere."""
    cl = melt.Cluster(grain=1, tags=[1, 2], bonds=[(0, 1, 0.5e-6, 10.0, 1e-9)])
    # sphere 2 of a two-sphere cluster runs into a solid grain (atom 3) at rest
    x, y = [2e-6, 2.5e-6], [0.0, 0.0]
    series, atoms = run(tmp_path, x=x + [3.21e-6], y=y + [0.0], radius=[0.1e-6, 0.1e-6, 0.6e-6],
                        mass=[1e-16, 1e-16, 3e-15], clusters=[cl], dt=2e-12, nsteps=6000, every=100,
                        vx=[5.0, 5.0, 0.0], kinds=[atomtypes.MELT, atomtypes.MELT, atomtypes.GRAIN])
    heat = atoms[:, 10]
    assert series[-1, 5] > 0                   # the collision dissipated (restitution < 1)
    assert heat[2] == 0.0                      # the solid grain got none of it
    assert heat[:2].sum() == pytest.approx(series[-1, 5] + series[-1, 2], rel=1e-9)
