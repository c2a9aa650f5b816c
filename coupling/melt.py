"""Molten grains as soft bonded clusters (SPEC 6): the lattice, its coefficients and the
topology file that ``fix melt/cluster`` (liggghts_ext/) reads.

A molten grain is replaced by a triangular lattice of small spheres of spacing s (the same for
every grain: d50 / melt.spheres_across) filling its disc (radius R): every lattice site within R - s/2 of the centre, so that the spheres
(radius s/2) stay inside the grain's outline.  The spheres share the grain's mass equally
(same mass, heat capacity, centre of mass and velocity as the solid grain).  Neighbours at
distance s are bonded; each triangle of three mutually bonded spheres gets an area term.

Coefficients (slab thickness t; a perfect triangular lattice, MELT.md, checked in
tests/test_melt_cluster.py):
- bond spring k and dashpot c: shear modulus G = sqrt(3) k / (4 t), shear viscosity
  eta = sqrt(3) c / (4 t), independent of s; the springs give a 2D bulk modulus 2 G;
- area term kappa per triangle (energy kappa (A - A0)^2 / (2 A0)): adds kappa / t to the
  bulk modulus, so kappa = (K - 2 G) t for a bulk modulus K.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SQRT3 = math.sqrt(3.0)


@dataclass
class Cluster:
    """One molten grain: member atom tags (the first is the anchor), bonds (member indices
    a, b, rest length, spring, dashpot) and triangles (a, b, c counter-clockwise, rest area,
    area stiffness)."""
    grain: int
    tags: list
    bonds: list = field(default_factory=list)
    triangles: list = field(default_factory=list)
    radius: float = 0.0          # of the grain it replaces (m)


@dataclass(frozen=True)
class Coefficients:
    k: float          # bond spring (N/m)
    c: float          # bond dashpot (N s/m)
    kappa: float      # area stiffness per triangle (N/m)


def coefficients(*, shear_modulus: float, bulk_modulus: float, viscosity: float, slab: float) -> Coefficients:
    """Bond and area coefficients of a triangular lattice of the given moduli (Pa) and shear
    viscosity (Pa s), for a slab of thickness ``slab`` (m)."""
    if bulk_modulus < 2.0 * shear_modulus:
        raise ValueError(f"bulk modulus {bulk_modulus:g} Pa below the springs' own 2 G = {2 * shear_modulus:g} Pa")
    return Coefficients(k=4.0 * shear_modulus * slab / SQRT3, c=4.0 * viscosity * slab / SQRT3,
                        kappa=(bulk_modulus - 2.0 * shear_modulus) * slab)


def lattice_in_disc(radius: float, spacing: float, inset: float | None = None, discs=None):
    """Sites of a triangular lattice of spacing s centred on the origin within radius - inset
    (default s/2: spheres of radius s/2 stay inside the disc), its bonds (i, j) at distance
    s and its triangles (i, j, k), counter-clockwise.  ``discs``: (centre x, centre y,
    radius) rows about the origin: the sites within radius - inset of any of them instead
    (a clumped grain's outline)."""
    inset = 0.5 * spacing if inset is None else inset
    if spacing <= 0 or spacing > 2 * radius:
        raise ValueError(f"lattice spacing {spacing:g} m must be in (0, grain diameter {2 * radius:g} m]")
    discs = None if discs is None else np.asarray(discs, dtype=float).reshape(-1, 3)
    extent = radius if discs is None else float(np.max(np.hypot(discs[:, 0], discs[:, 1]) + discs[:, 2]))
    n = int(math.ceil(extent / spacing)) + 1
    tol = 1e-12 * spacing
    if discs is None:
        inside = lambda x, y: math.hypot(x, y) <= radius - inset + tol
    else:
        inside = lambda x, y: bool(np.any(np.hypot(x - discs[:, 0], y - discs[:, 1]) <= discs[:, 2] - inset + tol))
    pts = []
    for j in range(-n, n + 1):
        for i in range(-n - abs(j), n + abs(j) + 1):
            x, y = (i + 0.5 * j) * spacing, j * spacing * SQRT3 / 2
            if inside(x, y):
                pts.append((x, y))
    pts = np.array(sorted(set(pts), key=lambda p: (round(p[1] / spacing, 6), round(p[0] / spacing, 6))))
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    near = np.abs(d - spacing) < 1e-6 * spacing
    bonds = [(i, j) for i in range(len(pts)) for j in range(i + 1, len(pts)) if near[i, j]]
    tris = []
    for i, j in bonds:
        for k in np.nonzero(near[i] & near[j])[0]:
            if k > j:
                a, b, c = pts[i], pts[j], pts[k]
                cross = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
                tris.append((i, j, int(k)) if cross > 0 else (i, int(k), j))
    return pts, bonds, tris


def build_cluster(grain: int, first_tag: int, centre, radius: float, spacing: float,
                  coef: Coefficients, contact_radius_factor: float = 1.0, discs=None):
    """The cluster that replaces a grain of radius ``radius`` at ``centre``, on a lattice of
    spacing ``spacing``: positions of its spheres, their radius, and the Cluster (tags from
    ``first_tag``).  The spheres' contact radius is ``contact_radius_factor`` x s/2 (above 1
    neighbours overlap, which the run never counts as contacts: the cluster's outline is
    smoother), and they stay inside the grain's disc (``discs``: inside its clump's outline,
    ``lattice_in_disc``)."""
    r_sphere = 0.5 * spacing * contact_radius_factor
    pts, bonds, tris = lattice_in_disc(radius, spacing, inset=r_sphere, discs=discs)
    if discs is not None:
        pts = pts - pts.mean(axis=0)         # the spheres' centre of mass at the clump's centroid
    area0 = SQRT3 / 4 * spacing ** 2
    cl = Cluster(grain=grain, tags=list(range(first_tag, first_tag + len(pts))), radius=radius,
                 bonds=[(a, b, spacing, coef.k, coef.c) for a, b in bonds],
                 triangles=[(a, b, c, area0, coef.kappa) for a, b, c in tris])
    return pts + np.asarray(centre, dtype=float), r_sphere, cl


def read_topology(path) -> list:
    """The clusters of a topology file (``write_topology``'s format); radius unknown (0)."""
    words = [w for line in Path(path).read_text().splitlines() if not line.startswith("#") for w in line.split()]
    if words[:3] != ["melt/cluster", "topology", "1"] or words[3] != "clusters":
        raise ValueError(f"{path}: not a melt/cluster topology file of version 1")
    pos, out = 5, []
    for _ in range(int(words[4])):
        _, grain, nm, nb, nt = words[pos:pos + 5]
        nm, nb, nt = int(nm), int(nb), int(nt)
        pos += 5
        tags = [int(w) for w in words[pos:pos + nm]]
        pos += nm
        bonds = [(int(words[pos + 5 * i]), int(words[pos + 5 * i + 1]), *map(float, words[pos + 5 * i + 2:pos + 5 * i + 5]))
                 for i in range(nb)]
        pos += 5 * nb
        tris = [(int(words[pos + 5 * i]), int(words[pos + 5 * i + 1]), int(words[pos + 5 * i + 2]),
                 float(words[pos + 5 * i + 3]), float(words[pos + 5 * i + 4])) for i in range(nt)]
        pos += 5 * nt
        out.append(Cluster(grain=int(grain), tags=tags, bonds=bonds, triangles=tris))
    return out


def write_topology(path, clusters) -> None:
    """The file ``fix melt/cluster file <path>`` reads (format: liggghts_ext/fix_melt_cluster.cpp)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write("# gouge-melt: molten grains as bonded clusters (coupling/melt.py)\n")
        fh.write(f"melt/cluster topology 1\nclusters {len(clusters)}\n")
        for cl in clusters:
            fh.write(f"cluster {cl.grain} {len(cl.tags)} {len(cl.bonds)} {len(cl.triangles)}\n")
            fh.write(" ".join(str(t) for t in cl.tags) + "\n")
            for a, b, r0, k, c in cl.bonds:
                fh.write(f"{a} {b} {r0!r} {k!r} {c!r}\n")
            for a, b, c, area0, kappa in cl.triangles:
                fh.write(f"{a} {b} {c} {area0!r} {kappa!r}\n")
    tmp.replace(path)


def scene_coefficients(scene: dict, slab: float) -> Coefficients:
    """The bond and area coefficients of a scene's ``[melt]`` section."""
    mt = scene["melt"]
    return coefficients(shear_modulus=mt["shear_modulus_MPa"] * 1e6, bulk_modulus=mt["bulk_modulus_GPa"] * 1e9,
                        viscosity=mt["lattice_viscosity_Pa_s"], slab=slab)


def lattice_spacing(scene: dict) -> float:
    """One lattice spacing for every cluster: d50 / melt.spheres_across (a grain of the median
    size has that many spheres across; all melt spheres have the same size and mass scale,
    so the smallest grains do not set a smaller time step)."""
    return scene["geometry"]["d50_um"] * 1e-6 / scene["melt"]["spheres_across"]


def choose_molten(atoms: dict, y_centre: float, scene: dict) -> np.ndarray:
    """Ids of the grains to melt: ``melt.fraction`` of the grains whose centre lies in the
    central layer |y - y_centre| <= melt.layer_um / 2, picked at random (``melt.seed``)."""
    from .atomtypes import GRAIN
    mt = scene["melt"]
    half = 0.5 * mt["layer_um"] * 1e-6
    layer = np.nonzero((atoms["type"] == GRAIN) & (np.abs(atoms["y"] - y_centre) <= half))[0]
    n = int(round(mt["fraction"] * layer.size))
    rng = np.random.default_rng(mt["seed"])
    return np.sort(atoms["id"][rng.choice(layer, size=n, replace=False)]) if n else np.zeros(0, dtype=np.int64)


def melt_packing(atoms: dict, molten_ids, scene: dict, slab: float, first_tag: int | None = None,
                 shapes: dict | None = None):
    """The packing with each molten grain replaced by its cluster.

    ``atoms``: id, type, x, y, radius, mass (the packing's).  Returns (atoms, clusters):
    the new atoms (the others keep their ids; the spheres get ids after the largest, type
    MELT, each the grain's mass / its number of spheres), and one Cluster per molten grain
    (``grain`` = the grain's id).  The spheres' masses are scaled by ``melt.density_scale``
    (their inertia only: the store gives the grain back its own mass and heat capacity).
    ``first_tag``: the first id of the spheres (default: after the largest of ``atoms``);
    ``shapes``: per grain id, the discs of its outline (``lattice_in_disc``), for clumps."""
    from .atomtypes import MELT
    coef = scene_coefficients(scene, slab)
    scale = float(scene["melt"]["density_scale"])
    spacing = lattice_spacing(scene)
    molten = np.isin(atoms["id"], molten_ids)
    keep = {k: np.asarray(v)[~molten] for k, v in atoms.items()}
    next_tag = int(np.max(atoms["id"])) + 1 if first_tag is None else int(first_tag)
    add = {k: [] for k in atoms}
    clusters = []
    for i in np.nonzero(molten)[0]:
        pts, r_sphere, cl = build_cluster(int(atoms["id"][i]), next_tag, (atoms["x"][i], atoms["y"][i]),
                                          float(atoms["radius"][i]), spacing, coef,
                                          scene["melt"]["contact_radius_factor"],
                                          discs=None if shapes is None else shapes[int(atoms["id"][i])])
        n = len(pts)
        add["id"].append(np.arange(next_tag, next_tag + n))
        add["type"].append(np.full(n, MELT))
        add["x"].append(pts[:, 0])
        add["y"].append(pts[:, 1])
        add["radius"].append(np.full(n, r_sphere))
        add["mass"].append(np.full(n, scale * atoms["mass"][i] / n))
        clusters.append(cl)
        next_tag += n
    out = {k: np.concatenate([keep[k]] + [np.asarray(a, dtype=keep[k].dtype) for a in add[k]]) for k in atoms}
    return out, clusters


def molecule_ids(atoms: dict, clusters) -> np.ndarray:
    """Molecule id of every atom of a melted packing (``melt_packing``'s atoms): a melt
    sphere has its grain's id, every other atom its own (the packing's ids, so all are
    distinct).  The shear deck leaves pairs of one molecule among the melt spheres out of
    the neighbour lists: a cluster's spheres never touch each other."""
    grain_of = {t: cl.grain for cl in clusters for t in cl.tags}
    return np.array([grain_of.get(int(i), int(i)) for i in atoms["id"]], dtype=np.int64)


def cluster_table(clusters, density_scale: float = 1.0) -> dict:
    """What the store needs to put a cluster back together as its grain: per sphere its id
    and the id of its grain; per molten grain its radius; the spheres' mass scaling."""
    tags = [t for cl in clusters for t in cl.tags]
    grains = [cl.grain for cl in clusters for _ in cl.tags]
    return {"sphere_id": tags, "grain_id": grains, "molten_grains": [cl.grain for cl in clusters],
            "grain_radius_m": [cl.radius for cl in clusters], "density_scale": float(density_scale)}


def stiffness_matrix(pts: np.ndarray, cl: Cluster) -> np.ndarray:
    """Hessian of the cluster's elastic energy (bond springs and area terms) at rest, (2n, 2n)."""
    n = len(pts)
    H = np.zeros((2 * n, 2 * n))
    for a, b, r0, k, c in cl.bonds:
        d = pts[a] - pts[b]
        e = d / np.linalg.norm(d)
        K = k * np.outer(e, e)
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            H[2 * i:2 * i + 2, 2 * j:2 * j + 2] += sign * K
    for a, b, c, area0, kappa in cl.triangles:
        xa, xb, xc = pts[a], pts[b], pts[c]
        grad = {a: 0.5 * np.array([xb[1] - xc[1], xc[0] - xb[0]]),
                b: 0.5 * np.array([xc[1] - xa[1], xa[0] - xc[0]]),
                c: 0.5 * np.array([xa[1] - xb[1], xb[0] - xa[0]])}
        for i in (a, b, c):
            for j in (a, b, c):
                H[2 * i:2 * i + 2, 2 * j:2 * j + 2] += kappa / area0 * np.outer(grad[i], grad[j])
    return H


def stable_timestep(scene: dict, slab: float) -> float:
    """Velocity Verlet's bound 2 / omega_max for the springs and area terms of a cluster of
    the median grain (the dashpots are integrated exactly and set no bound)."""
    g = scene["geometry"]
    radius = 0.5 * g["d50_um"] * 1e-6
    pts, _, cl = build_cluster(0, 1, (0.0, 0.0), radius, lattice_spacing(scene), scene_coefficients(scene, slab),
                               scene["melt"]["contact_radius_factor"])
    m = median_sphere_mass(scene, slab, len(pts))
    return 2.0 / math.sqrt(np.linalg.eigvalsh(stiffness_matrix(pts, cl)).max() / m)


def median_sphere_mass(scene: dict, slab: float, n: int | None = None) -> float:
    """Mass of one melt sphere of a cluster of the median grain (``n`` spheres), density
    scaling included: what the spheres' dynamics see."""
    radius = 0.5 * scene["geometry"]["d50_um"] * 1e-6
    if n is None:
        s = lattice_spacing(scene)
        n = len(lattice_in_disc(radius, s, inset=0.5 * s * scene["melt"]["contact_radius_factor"])[0])
    return (scene["melt"]["density_scale"] * scene["material"]["density_kg_m3"] * math.pi * radius ** 2 * slab / n)


def rayleigh_time(scene: dict, slab: float) -> float:
    """Rayleigh wave time of a melt sphere of the median cluster (s): its contact radius
    f s / 2, the density that gives its (scaled) mass in that sphere's volume, the melt's
    E and nu; the usual bound on the DEM step, as coupling.dem.rayleigh_time for grains."""
    mt = scene["melt"]
    r = 0.5 * lattice_spacing(scene) * mt["contact_radius_factor"]
    rho = median_sphere_mass(scene, slab) / (4.0 / 3.0 * math.pi * r ** 3)
    nu = mt["poisson_ratio"]
    shear_mod = mt["youngs_modulus_GPa"] * 1e9 / (2.0 * (1.0 + nu))
    return math.pi * r * math.sqrt(rho / shear_mod) / (0.1631 * nu + 0.8766)


def dashpot_ratio(scene: dict, slab: float) -> float:
    """c dt / m of a bond of the median cluster: the DEM step over the dashpot's relaxation
    time of one sphere.  Far above 1, each split update stops the pair's relative motion
    and the bonds act as rigid whatever their damping; density scaling lowers it."""
    coef = scene_coefficients(scene, slab)
    return coef.c * scene["dem"]["timestep_s"] / median_sphere_mass(scene, slab)


def reynolds_numbers(scene: dict, eta: float, shear_rate: float) -> dict:
    """The melt's Reynolds numbers with the scaled density: of a grain (rho gamma_dot d50^2
    / eta, the particle Stokes number of suspension rheology) and of the layer (rho
    gamma_dot H_m^2 / eta)."""
    rho = scene["melt"]["density_scale"] * scene["material"]["density_kg_m3"]
    d, h = scene["geometry"]["d50_um"] * 1e-6, scene["melt"]["layer_um"] * 1e-6
    return {"grain": rho * shear_rate * d * d / eta, "layer": rho * shear_rate * h * h / eta}
