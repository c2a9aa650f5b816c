"""coupling.clumps: the exact moments of a union of discs, and clumps with the disc's area."""
import math

import numpy as np
import pytest

from coupling import clumps


def lens(r1, r2, d):
    """Area of the intersection of two discs at distance d (the classical formula)."""
    a = r1 * r1 * math.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
    b = r2 * r2 * math.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
    return a + b - 0.5 * math.sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2))


def test_one_disc():
    m = clumps.union_moments([[0.3, -0.2]], [1.5])
    assert m["area"] == pytest.approx(math.pi * 1.5 ** 2, rel=1e-14)
    assert m["centroid"] == pytest.approx((0.3, -0.2), abs=1e-14)
    assert m["polar_moment"] == pytest.approx(math.pi * 1.5 ** 4 / 2, rel=1e-13)


def test_two_overlapping_discs_against_the_lens_formula():
    r1, r2, d = 1.0, 0.7, 1.2
    m = clumps.union_moments([[0, 0], [d, 0]], [r1, r2])
    assert m["area"] == pytest.approx(math.pi * (r1 ** 2 + r2 ** 2) - lens(r1, r2, d), rel=1e-13)
    assert m["centroid"][1] == pytest.approx(0.0, abs=1e-14)


def test_apart_inside_and_symmetric_unions():
    m = clumps.union_moments([[0, 0], [5, 0]], [1, 1])            # apart: the sum, parallel axes
    assert m["area"] == pytest.approx(2 * math.pi, rel=1e-14)
    assert m["polar_moment"] == pytest.approx(2 * (math.pi / 2 + math.pi * 2.5 ** 2), rel=1e-13)
    m = clumps.union_moments([[0, 0], [0.2, 0.1]], [1, 0.5])      # one inside the other
    assert m["area"] == pytest.approx(math.pi, rel=1e-14)
    # three equal discs on a triangle: the centroid at the triangle's centre
    c = [[math.cos(a), math.sin(a)] for a in (0.3, 0.3 + 2 * math.pi / 3, 0.3 + 4 * math.pi / 3)]
    m = clumps.union_moments(c, [0.8] * 3)
    assert np.hypot(*m["centroid"]) < 1e-13


def test_a_clump_has_the_discs_area_and_mass_and_a_smaller_polar_moment_than_apart():
    rng = np.random.default_rng(4)
    for n in (2, 3, 4):
        c = clumps.make_clump(rng, 2.5e-6, 1e-13, spheres=n, spread=0.5, sphere_ratio=0.6)
        m = clumps.union_moments(c.offsets, np.full(n, c.radius))
        assert m["area"] == pytest.approx(math.pi * 2.5e-6 ** 2, rel=1e-12)
        assert np.hypot(*m["centroid"]) < 1e-12 * 2.5e-6
        assert c.inertia == pytest.approx(1e-13 / m["area"] * m["polar_moment"], rel=1e-12)
        assert c.inertia > 0.5 * 1e-13 * 2.5e-6 ** 2 * 0.9        # elongated: about a disc's or more
    with pytest.raises(ValueError, match="spheres"):
        clumps.make_clump(rng, 1.0, 1.0, spheres=1, spread=0.5, sphere_ratio=0.6)


def test_an_elongated_clump_lies_on_its_ellipse_with_the_discs_area():
    """grains.clump_aspect: the polygon on the ellipse of the circle's area, axes in the ratio
    aspect, turned by the angle drawn after the vertices; aspect 1 draws nothing more."""
    # the regular square on the ellipse: second moments of its vertices in the ratio aspect^2,
    # its principal axis at the turn
    for aspect, turn in ((2.0, 0.0), (3.0, 0.7)):
        pts = clumps.polygon(0.5 * math.pi * np.arange(4), 0.5, aspect, turn)
        c, s_ = math.cos(turn), math.sin(turn)
        along, across = pts @ np.array([c, s_]), pts @ np.array([-s_, c])
        assert np.sum(along ** 2) / np.sum(across ** 2) == pytest.approx(aspect ** 2, rel=1e-12)
        assert np.sum(along * across) == pytest.approx(0.0, abs=1e-15)
        # on the ellipse (x/a)^2 + (y/b)^2 = 1 with a b = spread^2: the circle's area
        a_, b_ = 0.5 * math.sqrt(aspect), 0.5 / math.sqrt(aspect)
        assert np.allclose((along / a_) ** 2 + (across / b_) ** 2, 1.0, rtol=1e-13)
    rng = np.random.default_rng(6)
    for n in (2, 3, 4):
        c = clumps.make_clump(rng, 2.5e-6, 1e-13, spheres=n, spread=0.4, sphere_ratio=0.6, aspect=2.0)
        m = clumps.union_moments(c.offsets, np.full(n, c.radius))
        assert m["area"] == pytest.approx(math.pi * 2.5e-6 ** 2, rel=1e-12)
        assert np.hypot(*m["centroid"]) < 1e-12 * 2.5e-6
        assert c.inertia == pytest.approx(1e-13 / m["area"] * m["polar_moment"], rel=1e-12)
        d = np.hypot(*(c.offsets[:, None, :] - c.offsets[None, :, :]).transpose(2, 0, 1))
        assert d.max() < 2 * c.radius                    # every two spheres overlap: one piece
    # aspect 1: the clumps of the circle, draw for draw
    one = clumps.unit_clumps(20, spheres=3, spread=0.5, sphere_ratio=0.6, seed=9, aspect=1.0)
    old = clumps.unit_clumps(20, spheres=3, spread=0.5, sphere_ratio=0.6, seed=9)
    assert all(np.array_equal(u.offsets, v.offsets) and u.inertia == v.inertia for u, v in zip(one, old))
    # elongated clumps are elongated: their spheres' second moments, largest over smallest
    def elongation(units):
        out = []
        for u in units:
            w = np.linalg.eigvalsh(u.offsets.T @ u.offsets)
            out.append(w[1] / w[0])
        return float(np.median(out))
    long_ = clumps.unit_clumps(200, spheres=4, spread=0.35, sphere_ratio=0.6, seed=9, aspect=2.5)
    round_ = clumps.unit_clumps(200, spheres=4, spread=0.35, sphere_ratio=0.6, seed=9)
    assert elongation(long_) > 1.5 * elongation(round_)
    with pytest.raises(ValueError, match="aspect"):
        clumps.make_clump(rng, 1.0, 1.0, spheres=3, spread=0.3, sphere_ratio=0.6, aspect=0.5)


def test_validate_refuses_an_elongated_clump_in_pieces(tmp_path):
    from conftest import ROOT
    from coupling.scene import SceneError, load_scene
    text = (ROOT / "tests/scenes/tiny_clumps.toml").read_text()
    (tmp_path / "apart.toml").write_text(text + "clump_spread = 0.5\nclump_sphere_ratio = 0.6\nclump_aspect = 2.0\n")
    with pytest.raises(SceneError, match="grains.clump_spread.*0.5.*clump_aspect = 2.*one piece"):
        load_scene(tmp_path / "apart.toml")
    (tmp_path / "ok.toml").write_text(text + "clump_spread = 0.4\nclump_sphere_ratio = 0.6\nclump_aspect = 2.0\n")
    assert load_scene(tmp_path / "ok.toml")["grains"]["clump_aspect"] == 2.0


def test_a_chain_clump_is_a_row_of_overlapping_spheres_with_the_discs_area():
    """grains.clump_layout = 'chain': the spheres in a row, each link spread x R (before the
    area scaling) long and turned from the one before by at most clump_bend_deg; only
    consecutive spheres overlap; the straight chain is as long as its formula."""
    rng = np.random.default_rng(4)
    R, m = 2.0e-6, 3e-13
    for n, spread, ratio, bend in ((2, 0.9, 0.6, 0.0), (3, 0.8, 0.5, 0.0), (3, 0.8, 0.5, 25.0), (5, 0.6, 0.4, 40.0)):
        for _ in range(20):
            c = clumps.make_clump(rng, R, m, spheres=n, spread=spread, sphere_ratio=ratio, layout="chain", bend_deg=bend)
            u = clumps.union_moments(c.offsets, np.full(n, c.radius))
            assert u["area"] == pytest.approx(math.pi * R ** 2, rel=1e-12)
            assert np.hypot(*u["centroid"]) < 1e-12 * R
            assert c.inertia == pytest.approx(m / u["area"] * u["polar_moment"], rel=1e-12)
            links = np.diff(c.offsets, axis=0)
            length = np.hypot(links[:, 0], links[:, 1])
            scale = c.radius / (ratio * R)                       # the area scaling of both
            assert np.allclose(length, spread * R * scale, rtol=1e-12)
            assert np.all(length < 2 * c.radius)                 # consecutive spheres overlap: one piece
            turns = np.diff(np.unwrap(np.arctan2(links[:, 1], links[:, 0])))
            assert np.all(np.abs(turns) <= math.radians(bend) + 1e-12)
        if bend == 0.0:                                          # straight: along one line, its length
            along = c.offsets @ (links[0] / length[0])
            assert np.ptp(along) + 2 * c.radius == pytest.approx((n - 1) * spread * R * scale + 2 * c.radius, rel=1e-12)
            across = c.offsets @ np.array([-links[0][1], links[0][0]]) / length[0]
            assert np.ptp(across) < 1e-12 * R
    # bent chains are shorter on average, and not all turned alike
    def span(units):
        return np.median([np.ptp(np.hypot(*(u.offsets - u.offsets[0]).T)) / u.radius for u in units])
    straight = clumps.unit_clumps(200, spheres=4, spread=0.8, sphere_ratio=0.5, seed=5, layout="chain")
    bent = clumps.unit_clumps(200, spheres=4, spread=0.8, sphere_ratio=0.5, seed=5, layout="chain", bend_deg=45.0)
    assert span(bent) < span(straight)
    with pytest.raises(ValueError, match="layout"):
        clumps.make_clump(rng, 1.0, 1.0, spheres=3, spread=0.8, sphere_ratio=0.5, layout="chain", aspect=2.0)


def test_validate_refuses_a_chain_in_pieces_or_elongated_twice(tmp_path):
    from conftest import ROOT
    from coupling.scene import SceneError, load_scene
    text = (ROOT / "tests/scenes/tiny_clumps.toml").read_text() + 'clump_layout = "chain"\nclump_sphere_ratio = 0.5\n'
    (tmp_path / "apart.toml").write_text(text + "clump_spread = 1.0\n")
    with pytest.raises(SceneError, match="grains.clump_spread.*1.*2 x grains.clump_sphere_ratio = 1.*one piece"):
        load_scene(tmp_path / "apart.toml")
    (tmp_path / "twice.toml").write_text(text + "clump_spread = 0.8\nclump_aspect = 2.0\n")
    with pytest.raises(SceneError, match="grains.clump_aspect.*must be 1 with grains.clump_layout = 'chain'"):
        load_scene(tmp_path / "twice.toml")
    (tmp_path / "ok.toml").write_text(text + "clump_spread = 0.8\nclump_bend_deg = 20.0\n")
    g = load_scene(tmp_path / "ok.toml")["grains"]
    assert (g["clump_layout"], g["clump_spread"], g["clump_bend_deg"]) == ("chain", 0.8, 20.0)


# --- clumps as LIGGGHTS rigid bodies (fix rigid, infile) with the heat fix ------------------

def run_clumps(tmp_path, bodies, nsteps, every, dt=5e-11, nrestart=0, resume=None, keep=True):
    """bodies: list of (Clump, centre, velocity, spin); returns (heat series, dumps by step).
    ``resume``: a restart file of an earlier run of the same bodies to continue from (with
    fix clump/resume unless not ``keep``)."""
    import os
    import subprocess
    from conftest import ROOT
    from coupling import geometry as geo
    from coupling.liggghts import clean_env
    exe = os.environ.get("GOUGE_LIGGGHTS", str(ROOT / "build" / "gouge-liggghts"))
    tmp_path.mkdir(parents=True, exist_ok=True)
    x, y, rad, mass, mol, vx, vy, wz = ([] for _ in range(8))
    rows = []
    for k, (c, centre, v, w) in enumerate(bodies, start=1):
        n = len(c.offsets)
        for o in c.offsets:
            x.append(centre[0] + o[0]); y.append(centre[1] + o[1]); rad.append(c.radius)
            mass.append(c.mass / n); mol.append(k)
            vx.append(v[0] - w * o[1]); vy.append(v[1] + w * o[0]); wz.append(w)
        rows.append({"grain": k, "mass": c.mass, "x": centre[0], "y": centre[1], "izz": c.inertia})
    n = len(x)
    geo.write_liggghts_data(tmp_path / "c.data", x=np.array(x), y=np.array(y), radius=np.array(rad),
                            kind=np.ones(n, int), mass=np.array(mass), length=40e-6, y_low=0.0, y_high=40e-6,
                            depth=5e-6, vx=np.array(vx), vy=np.array(vy), omegaz=np.array(wz), n_types=1,
                            atom_style="hybrid granular molecular", molecule=np.array(mol))
    (tmp_path / "bodies.txt").write_text(clumps.infile_text(rows))
    out = tmp_path / "out.txt"
    var = {"datafile": tmp_path / "c.data", "infile": tmp_path / "bodies.txt", "nsteps": nsteps, "every": every,
           "outfile": out, "dt": repr(dt), "nrestart": nrestart}
    if resume is not None:
        var.update(resume=1, restartfile=resume, infile=f"{resume}.rigid", keep=int(keep))
    cmd = [exe, "-in", str(ROOT / "tests/decks/clumps_rigid.in"), "-log", str(tmp_path / "log"), "-screen", "none"]
    for k, val in var.items():
        cmd += ["-var", k, str(val)]
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=clean_env())
    assert r.returncode == 0, (tmp_path / "log").read_text()[-2000:]
    cols = ("id", "mol", "x", "y", "vx", "vy", "omegaz", "mass", "radius")
    dump = lambda s: dict(zip(cols, np.loadtxt(f"{out}.{s}.dump", skiprows=9, ndmin=2).T))
    return np.loadtxt(out, ndmin=2), dump


def random_bodies(seed, centres, speeds, spins):
    rng = np.random.default_rng(seed)
    mass = 2700 * math.pi * 2.5e-6 ** 2 * 5e-6
    out = []
    for k, (c, v, w) in enumerate(zip(centres, speeds, spins)):
        cl = clumps.make_clump(rng, 2.5e-6, mass, spheres=3 + k % 2, spread=0.5, sphere_ratio=0.6)
        out.append((cl, c, v, w))
    return out


def centred(a, cl, k):
    """Body k's centre and velocity (the union's centroid: the spheres' centroid weights),
    its spin, and its spheres' positions, from a dump."""
    s = a["mol"] == k
    wts = clumps.centroid_weights(cl.offsets)
    xy, v = np.c_[a["x"][s], a["y"][s]], np.c_[a["vx"][s], a["vy"][s]]
    return wts @ xy, wts @ v, a["omegaz"][s], xy


@pytest.mark.slow
def test_irregular_clumps_in_free_motion_keep_their_shape_momentum_and_angular_momentum(tmp_path):
    bodies = random_bodies(7, [(10e-6, 12e-6), (28e-6, 26e-6)], [(3.0, -1.0), (-2.0, 0.5)], [4e5, -7e5])
    heat, dump = run_clumps(tmp_path, bodies, nsteps=20000, every=10000)
    cl = [b[0] for b in bodies]

    def totals(d):
        p, L, ke, spins = np.zeros(2), 0.0, 0.0, []
        for k, c in enumerate(cl, start=1):
            x, v, w, _ = centred(d, c, k)
            assert np.ptp(w) == 0.0                       # every sphere spins with its body
            p += c.mass * v
            L += c.mass * (x[0] * v[1] - x[1] * v[0]) + c.inertia * w[0]
            ke += 0.5 * c.mass * v @ v + 0.5 * c.inertia * w[0] ** 2
            spins.append(w[0])
        return p, L, ke, spins
    p0, L0, ke0, w0 = totals(dump(0))
    p1, L1, ke1, w1 = totals(dump(20000))
    assert np.abs(p1 - p0).max() <= 1e-12 * np.abs(p0).max()
    assert abs(L1 - L0) <= 1e-10 * abs(L0)
    assert np.allclose(w1, w0, rtol=1e-12)                # free bodies: each spin kept
    # fix rigid's scalar, turned into joules, is the bodies' kinetic energy with the union's inertia
    assert heat[0, 2] * clumps.kinetic_energy_factor(2) == pytest.approx(ke0, rel=1e-12)
    assert heat[-1, 2] * clumps.kinetic_energy_factor(2) == pytest.approx(ke1, rel=1e-12)
    assert heat[-1, 1] == 0.0                             # no contact, no heat
    # the shape: each sphere at its offset from the centroid, turned by the body's rotation
    d1 = dump(20000)
    for k, c in enumerate(cl, start=1):
        x, _, w, xy = centred(d1, c, k)
        turn = w[0] * 20000 * 5e-11
        rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
        assert np.abs(xy - x - c.offsets @ rot.T).max() <= 1e-9 * c.radius


@pytest.mark.slow
def test_a_resumed_clump_run_moves_on_as_the_uninterrupted_one(tmp_path):
    # two irregular clumps that collide after the restart, a third spinning alone
    bodies = random_bodies(3, [(14e-6, 20.3e-6), (21e-6, 20e-6), (30e-6, 8e-6)],
                           [(1.5, 0.0), (-1.5, 0.2), (0.0, 1.0)], [3e5, -2e5, 6e5])
    cl = [b[0] for b in bodies]
    _, whole = run_clumps(tmp_path / "whole", bodies, nsteps=40000, every=10000, nrestart=10000)
    restart = tmp_path / "whole" / "out.txt.10000.restart"
    heat, resumed = run_clumps(tmp_path / "resumed", bodies, nsteps=30000, every=10000, resume=restart)
    for k, c in enumerate(cl, start=1):
        x0, v0, w0, _ = centred(whole(10000), c, k)
        x1, v1, w1, _ = centred(resumed(10000), c, k)
        assert np.allclose(x1, x0, rtol=0, atol=1e-15)
        assert np.allclose(v1, v0, rtol=1e-12, atol=1e-12)
        assert np.allclose(w1, w0, rtol=1e-12)
    # they touched: the heat; and the end agrees (the restart rebuilds the neighbour lists)
    assert heat[-1, 1] > 0
    for k, c in enumerate(cl, start=1):
        x0, v0, w0, _ = centred(whole(40000), c, k)
        x1, v1, w1, _ = centred(resumed(40000), c, k)
        assert np.abs(x1 - x0).max() <= 1e-9 * c.radius
        assert np.allclose(w1, w0, rtol=1e-7)
    # without fix clump/resume, fix rigid would find other motions (the spheres' inertia)
    _, bare = run_clumps(tmp_path / "bare", bodies, nsteps=30000, every=10000, resume=restart, keep=False)
    off = max(abs(centred(bare(10000), c, k)[2][0] / centred(whole(10000), c, k)[2][0] - 1)
              for k, c in enumerate(cl, start=1))
    assert off > 0.05


def body_state(a, clumps_):
    """Per body: mass, centre, velocity, spin (the atoms' mass-weighted mean, their omega)."""
    out = []
    for k, c in enumerate(clumps_, start=1):
        s = a["mol"] == k
        m = a["mass"][s]
        out.append((m.sum(), np.array([np.sum(m * a["x"][s]), np.sum(m * a["y"][s])]) / m.sum(),
                    np.array([np.sum(m * a["vx"][s]), np.sum(m * a["vy"][s])]) / m.sum(), a["omegaz"][s][0], c.inertia))
    return out


@pytest.mark.slow
def test_two_clumps_colliding_keep_momentum_angular_momentum_and_energy_with_the_heat(tmp_path):
    # regular clumps (a triangle, a dumbbell): their spheres' mean is the union's centroid, so
    # the bodies' centres of mass (fix rigid's, from the infile) are the atoms' mean too
    def regular(n, angle0):
        ang = angle0 + 2 * math.pi * np.arange(n) / n
        pts, r = 0.5 * 2.5e-6 * np.c_[np.cos(ang), np.sin(ang)], 0.6 * 2.5e-6
        m = clumps.union_moments(pts, np.full(n, r))
        k = math.sqrt(math.pi * 2.5e-6 ** 2 / m["area"])
        m = clumps.union_moments(k * pts, np.full(n, k * r))
        mass = 2700 * math.pi * 2.5e-6 ** 2 * 5e-6
        return clumps.Clump(offsets=k * pts, radius=k * r, mass=mass, inertia=mass / m["area"] * m["polar_moment"])
    a, b = regular(3, 0.3), regular(2, 1.0)
    bodies = [(a, (14e-6, 20.3e-6), (2.0, 0.0), 0.0), (b, (26e-6, 20e-6), (-2.0, 0.0), 0.0)]
    heat, dump = run_clumps(tmp_path, bodies, nsteps=60000, every=60000)

    def totals(d):
        p, L, ke = np.zeros(2), 0.0, 0.0
        for m, x, v, w, inertia in body_state(d, [a, b]):
            p += m * v
            L += m * (x[0] * v[1] - x[1] * v[0]) + inertia * w
            ke += 0.5 * m * v @ v + 0.5 * inertia * w * w
        return p, L, ke
    p0, L0, ke0 = totals(dump(0))
    p1, L1, ke1 = totals(dump(60000))
    q = heat[-1, 1]
    assert q > 0.05 * ke0                                        # they collided, and lost energy to heat
    scale = a.mass * 2.0
    assert np.abs(p1 - p0).max() <= 1e-9 * scale
    assert abs(L1 - L0) <= 1e-9 * abs(L0)                        # with the infile's inertia
    # the heat fix's 'all' under fix rigid: the balance closes at second order in the step
    # (fix rigid's rotation is not velocity Verlet's; seen -8.6e-6, -2.0e-6, -5.1e-7 at 5, 2.5,
    # 1.25e-11 s)
    err = (ke1 + q - ke0) / ke0
    assert abs(err) <= 2e-5
    (tmp_path / "half").mkdir()
    heat2, dump2 = run_clumps(tmp_path / "half", bodies, nsteps=120000, every=120000, dt=2.5e-11)
    err2 = (totals(dump2(120000))[2] + heat2[-1, 1] - totals(dump2(0))[2]) / totals(dump2(0))[2]
    assert abs(err2) <= abs(err) / 3.0
    # the clumps kept their shape: each sphere at its offset from the centre, rotated
    d = dump(60000)
    for k, c in enumerate((a, b), start=1):
        s = d["mol"] == k
        xy = np.c_[d["x"][s], d["y"][s]]
        centre = xy.mean(axis=0)
        dist = np.sort(np.hypot(*(xy - centre).T))
        assert np.allclose(dist, np.sort(np.hypot(*(c.offsets - c.offsets.mean(axis=0)).T)), rtol=1e-9, atol=1e-15)


def test_a_packing_of_clumps_keeps_each_grains_mass_and_centre():
    from coupling import atomtypes
    rng = np.random.default_rng(2)
    n = 30
    atoms = {"id": np.arange(1, n + 3), "type": np.r_[np.full(n, atomtypes.GRAIN), atomtypes.WALL_BOTTOM, atomtypes.WALL_TOP],
             "x": rng.uniform(0, 1e-4, n + 2), "y": rng.uniform(0, 4e-5, n + 2),
             "radius": np.r_[rng.uniform(1e-6, 3e-6, n), 1e-6, 1e-6], "mass": rng.uniform(1e-14, 5e-14, n + 2)}
    units = clumps.unit_clumps(n, spheres=3, spread=0.5, sphere_ratio=0.6, seed=5)
    out, bodies = clumps.clump_packing(atoms, units=units)
    assert len(bodies) == n
    walls = out["type"] != atomtypes.GRAIN
    assert np.array_equal(out["id"][walls], atoms["id"][n:]) and np.array_equal(out["molecule"][walls], atoms["id"][n:])
    assert len(np.unique(out["id"])) == len(out["id"])
    for b in bodies:
        s = out["molecule"] == b["grain"]
        i = b["grain"] - 1
        assert s.sum() == 3 and np.sum(out["mass"][s]) == pytest.approx(atoms["mass"][i], rel=1e-14)
        # the union's centroid at the grain's centre, and its area the grain's disc
        m = clumps.union_moments(np.c_[out["x"][s], out["y"][s]], out["radius"][s])
        assert np.hypot(m["centroid"][0] - atoms["x"][i], m["centroid"][1] - atoms["y"][i]) < 1e-12 * atoms["radius"][i]
        assert m["area"] == pytest.approx(math.pi * atoms["radius"][i] ** 2, rel=1e-12)
        assert b["izz"] == pytest.approx(atoms["mass"][i] / m["area"] * m["polar_moment"], rel=1e-9)
        # the centroid weights give the centre back; the bounding circle holds every sphere
        assert np.allclose(out["weight"][s] @ np.c_[out["x"][s], out["y"][s]], [atoms["x"][i], atoms["y"][i]],
                           rtol=0, atol=1e-12 * atoms["radius"][i])
        reach = np.hypot(out["x"][s] - atoms["x"][i], out["y"][s] - atoms["y"][i]) + out["radius"][s]
        assert reach.max() == pytest.approx(clumps.bounding_radius(units[i]) * atoms["radius"][i], rel=1e-12)
    lines = clumps.infile_text(bodies).splitlines()
    # fix rigid molecule reads each line's first column as the molecule id: the grain's
    assert lines[0] == str(n) and len(lines) == n + 1
    assert [int(ln.split()[0]) for ln in lines[1:]] == [b["grain"] for b in bodies]
    assert float(lines[1].split()[7]) == bodies[0]["izz"]


def test_centroid_weights_give_the_centroid_of_a_moved_clump():
    rng = np.random.default_rng(8)
    for n in (2, 3, 4, 5):
        c = clumps.make_clump(rng, 1.0, 1.0, spheres=n, spread=0.5, sphere_ratio=0.6)
        w = clumps.centroid_weights(c.offsets)
        assert w.sum() == pytest.approx(1.0, abs=1e-14)
        t = 1.234
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        moved = c.offsets @ rot.T + np.array([3.0, -2.0])
        assert np.allclose(w @ moved, [3.0, -2.0], atol=1e-13)


@pytest.mark.slow
def test_a_clump_sliding_on_a_wall_heats_at_mu_f_v(tmp_path):
    """A dumbbell clump pressed onto a flat wall by F, its velocity held at v, not rotating:
    both contacts slide, and the heat (fix heat/friction, Coulomb) grows at mu F v."""
    import os
    import subprocess
    from conftest import ROOT
    from coupling import geometry as geo
    from coupling.liggghts import clean_env
    exe = os.environ.get("GOUGE_LIGGGHTS", str(ROOT / "build" / "gouge-liggghts"))
    # the wall: a sphere of 4 mm, whose top the clump passes in the middle of the measured
    # window (a slope theta would take mu theta of the load off the contacts: 1e-4 at its ends)
    r, big, v, mu = 1e-6, 4e-3, 2.0, 0.4
    mass = 2700 * math.pi * r ** 2 * 2e-6
    load = -2.0e-3                                   # N per sphere (addforce: on each atom)
    y_wall = -big                                    # the wall's top at y = 0
    gap = 0.999 * r                                  # the spheres start slightly into it
    top = 1e-2 + v * 30000 * 5e-11                    # passed at step 30000
    x = np.array([1e-2 - 1e-6, 1e-2 + 1e-6, top])
    y = np.array([gap, gap, y_wall])
    geo.write_liggghts_data(tmp_path / "s.data", x=x, y=y, radius=np.array([r, r, big]), kind=np.ones(3, int),
                            mass=np.array([mass / 2, mass / 2, 1.0]), length=2e-2, y_low=-1e-2, y_high=1e-2,
                            depth=2e-6, vx=np.array([v, v, 0.0]), vy=np.zeros(3), omegaz=np.zeros(3), n_types=1,
                            atom_style="hybrid granular molecular", molecule=np.array([1, 1, 3]))
    (tmp_path / "body.txt").write_text(clumps.infile_text(
        [{"grain": 1, "mass": mass, "x": 1e-2, "y": gap, "izz": mass * r ** 2}]))
    cmd = [exe, "-in", str(ROOT / "tests/decks/clump_slide.in"), "-log", str(tmp_path / "log"), "-screen", "none",
           "-var", "datafile", str(tmp_path / "s.data"), "-var", "infile", str(tmp_path / "body.txt"),
           "-var", "nsteps", "40000", "-var", "every", "1000", "-var", "outfile", str(tmp_path / "q.txt"),
           "-var", "load", repr(load)]
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=clean_env())
    assert p.returncode == 0, (tmp_path / "log").read_text()[-2000:]
    q = np.loadtxt(tmp_path / "q.txt", ndmin=2)
    late = q[:, 0] >= 20000                          # the normal bounce damped by then
    f_n = 2 * abs(load)
    assert np.allclose(-q[late, 2], f_n, rtol=1e-6)   # the wall carries the load
    rate = np.diff(q[late, 1]) / (np.diff(q[late, 0]) * 5e-11)
    assert np.allclose(rate, mu * f_n * v, rtol=2e-4)
    mean = (q[late, 1][-1] - q[late, 1][0]) / ((q[late, 0][-1] - q[late, 0][0]) * 5e-11)
    assert mean == pytest.approx(mu * f_n * v, rel=1e-5)


@pytest.mark.slow
def test_a_collision_across_the_periodic_boundary_is_the_one_in_the_middle(tmp_path):
    """Two dumbbells of masses M and 2 M collide head on, in the middle of the box and across
    its periodic boundary (there, each sees the other as a ghost): the same rebound and
    momentum kept.  LIGGGHTS 3.8 sends the ghosts' body masses truncated to an int, so
    without fix heat/friction's repair the boundary contact damps with the spheres' masses
    (seen: restitution 0.563 for 0.500, momentum off by 2e-4)."""
    def dumbbell(mass):
        pts, r = 0.5 * 2.5e-6 * np.array([[1.0, 0.0], [-1.0, 0.0]]), 0.6 * 2.5e-6
        m = clumps.union_moments(pts, [r, r])
        return clumps.Clump(offsets=pts, radius=r, mass=mass, inertia=mass / m["area"] * m["polar_moment"])
    mass = 2700 * math.pi * 2.5e-6 ** 2 * 5e-6
    a, b = dumbbell(mass), dumbbell(2 * mass)
    after = {}
    for name, xc in (("middle", 20e-6), ("boundary", 0.0)):
        bodies = [(a, ((xc - 4.1e-6) % 40e-6, 20e-6), (2.0, 0.0), 0.0), (b, ((xc + 4.1e-6) % 40e-6, 20e-6), (-1.0, 0.0), 0.0)]
        heat, dump = run_clumps(tmp_path / name, bodies, nsteps=40000, every=40000)
        d = dump(40000)
        after[name] = [float(np.mean(d["vx"][d["mol"] == k])) for k in (1, 2)]
        assert heat[-1, 1] > 0                                    # they collided
    # the momentum (zero) kept: exactly in the middle; across the boundary the pair is computed
    # on each side (newton off), in another order: seen 1.3e-9 of A's, 2e-4 without the repair
    for name, (va, vb) in after.items():
        assert abs(a.mass * va + b.mass * vb) <= 1e-8 * a.mass * 2.0, name
    e = {name: (vb - va) / 3.0 for name, (va, vb) in after.items()}
    assert e["boundary"] == pytest.approx(e["middle"], rel=1e-7)
    assert e["middle"] == pytest.approx(0.5, abs=1e-3)             # the pair's restitution


@pytest.mark.slow
def test_two_clumps_conduct_as_two_thermal_nodes(tmp_path):
    """Two held dumbbells touching by one sphere each, the heat given to the far sphere of
    the second: with 'bodies all' each clump is one node (its heat shared by mass every
    step), so the first clump's heat follows the two-node recurrence exactly and the total
    is kept; without it the far sphere keeps its heat (it touches nothing)."""
    from conftest import ROOT
    from test_conduction_fix import CP as cp, DT as dt, KC as kc, Q0 as q0, run as run_deck
    scale, nsteps = 100.0, 2000
    # spheres of radius 0.5 um, 0.8 um apart in a clump; the clumps 0.99 um apart at 2 and 3
    data = """two clumps

4 atoms
2 atom types

-5e-6 5e-6 xlo xhi
-5e-6 5e-6 ylo yhi
-5e-7 5e-7 zlo zhi

Atoms

1 1 -2.29e-6 0 0 1e-6 2700 1
2 1 -1.49e-6 0 0 1e-6 2700 1
3 2 -0.5e-6 0 0 1e-6 2700 2
4 2 0.3e-6 0 0 1e-6 2700 2
"""

    def run(extra, out):
        return run_deck(out, scale=scale, nsteps=nsteps, extra=extra, data=data,
                        deck=ROOT / "tests/decks/clumps_conducting.in")
    series, mass = run("bodies all", tmp_path / "bodies")
    step, heat_a, heat_b = series[:, 0], series[:, 1] + series[:, 2], series[:, 3] + series[:, 4]
    ca, cb = (mass[0] + mass[1]) * cp, (mass[2] + mass[3]) * cp
    x = kc * dt * scale * (1.0 / ca + 1.0 / cb)
    # the heat given at step 0 is shared at the first step's start: the recurrence from there
    exact = ca * q0 / (ca + cb) * -np.expm1(step * np.log1p(-x))
    assert np.abs(heat_a - exact).max() <= 1e-12 * np.abs(exact).max()
    assert np.abs(heat_a + heat_b - q0).max() <= 1e-14 * q0
    # each clump at one temperature: its spheres' shares by mass (the last row, after a step's
    # conduction, is shared again at the next step's start)
    bare, _ = run("", tmp_path / "bare")
    assert np.abs(bare[:, 1] + bare[:, 2]).max() == 0.0 and np.all(bare[:, 4] == q0)


@pytest.mark.parametrize("spheres, spread, ratio, aspect, shape", [
    (2, 0.55, 0.6, 1.0, {}), (3, 0.5, 0.6, 1.0, {}), (4, 0.45, 0.5, 1.0, {}), (3, 0.4, 0.6, 2.0, {}),
    (3, 0.8, 0.5, 1.0, {"layout": "chain", "bend_deg": 20.0}), (4, 0.6, 0.5, 1.0, {"layout": "chain", "bend_deg": 90.0})])
def test_the_step_bounds_of_clumps_are_their_smallest_spheres_and_lightest_contacts(spheres, spread, ratio, aspect,
                                                                                     shape):
    """validate's DEM step bounds for clumps (clumps.step_factors): the smallest sphere of any
    clump of the shape (the regular polygon's), and the lightest contact: a unit impulse along
    the normal n at a point of sphere j moves that point by 1/M + (c_j x n)^2 / I."""
    f = clumps.step_factors(spheres=spheres, spread=spread, sphere_ratio=ratio, seed=3, aspect=aspect, **shape)
    others = clumps.unit_clumps(2000, spheres=spheres, spread=spread, sphere_ratio=ratio, seed=11, aspect=aspect, **shape)
    assert min(u.radius for u in others) >= f["radius"] - 1e-12
    assert f["radius"] < min(u.radius for u in clumps.unit_clumps(256, spheres=spheres, spread=spread,
                                                                   sphere_ratio=ratio, seed=3, aspect=aspect, **shape)) + 0.02
    theta = np.linspace(0.0, 2 * math.pi, 3601)
    normals = np.c_[np.cos(theta), np.sin(theta)]
    worst = 1.0
    for u in clumps.unit_clumps(256, spheres=spheres, spread=spread, sphere_ratio=ratio, seed=3, aspect=aspect, **shape):
        for c in u.offsets:
            point = c + u.radius * normals                          # on sphere j, normal n outwards
            arm = point[:, 0] * normals[:, 1] - point[:, 1] * normals[:, 0]
            worst = min(worst, float(np.min(1.0 / (1.0 / u.mass + arm ** 2 / u.inertia))) / u.mass)
    assert worst >= f["mass"] - 1e-9 and worst == pytest.approx(f["mass"], abs=2e-3)
    assert f["hertz"] == pytest.approx(math.sqrt(f["mass"]) * f["radius"] ** (-1 / 6), rel=1e-14)
    if shape.get("layout") == "chain" and spread >= ratio:
        # the straight chain's spheres, from the lens formula (no two but consecutive ones
        # overlap): scaled by s so that s^2 (n pi r^2 - (n - 1) lens) = pi
        s = math.sqrt(math.pi / (spheres * math.pi * ratio ** 2 - (spheres - 1) * lens(ratio, ratio, spread)))
        assert f["radius"] == pytest.approx(s * ratio, rel=1e-12)


def test_validate_refuses_a_step_that_the_clumps_spheres_do_not_resolve(tmp_path):
    from conftest import ROOT, run_stage
    text = (ROOT / "tests/scenes/tiny_clumps.toml").read_text()
    assert "timestep_s = 4e-11" in text
    (tmp_path / "coarse.toml").write_text(text.replace("timestep_s = 4e-11", "timestep_s = 5e-11"))
    proc = run_stage("validate", tmp_path / "coarse.toml", "--outdir", tmp_path / "coarse", check=False)
    assert proc.returncode != 0 and "dem.timestep_s" in proc.stderr and "clump's spheres" in proc.stderr
    assert "grains.clump_spheres" in proc.stderr
    # the same step on round grains of the same sizes is within their bound
    round_text = text.replace("timestep_s = 4e-11", "timestep_s = 5e-11").replace('model = "clumps"', 'model = "round"')
    (tmp_path / "round.toml").write_text(round_text)
    assert run_stage("validate", tmp_path / "round.toml", "--outdir", tmp_path / "round", check=False).returncode == 0
