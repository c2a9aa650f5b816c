"""Clumped angular grains (issue 14, SPEC 1's grains with a shape): each grain a rigid clump
of a few overlapping spheres whose outline approximates an angular grain.

This module holds the clumps' geometry: the exact area, centroid and polar moment of a union
of discs (the clump's outline in the plane), and the clump that stands for a grain of radius
R: n spheres centred on the vertices of a random convex polygon inscribed in a circle of
radius spread x R, all of one radius, the whole scaled so that the union's area is the
disc's, pi R^2.  A clump's mass is the disc's and its inertia that of the union of uniform
density (what LIGGGHTS' fix rigid takes from its infile).

Union moments by Green's theorem on the union's boundary: the arcs of each circle outside
every other disc, each integrated by Gauss-Legendre quadrature (smooth trigonometric
integrands: 24 points give machine precision on an arc):
    A = 1/2 \\oint (x dy - y dx),  S_x = \\oint x^2/2 dy,  S_y = -\\oint y^2/2 dx,
    J_0 = \\oint (x^3/3 dy - y^3/3 dx)   (the polar moment about the origin).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomtypes import GRAIN, MELT

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def _outside_arcs(i: int, centres: np.ndarray, radii: np.ndarray) -> list[tuple[float, float]]:
    """Angular intervals [a, b] (b > a, within [0, 2 pi)) of circle i outside every other disc."""
    cx, cy = centres[i]
    r = radii[i]
    cuts = [0.0, 2 * math.pi]
    for j in range(len(radii)):
        if j == i:
            continue
        dx, dy = centres[j] - centres[i]
        d = math.hypot(dx, dy)
        if d >= r + radii[j] or d + r <= radii[j] or d + radii[j] <= r:
            continue                              # apart, i inside j, or j inside i: no crossing
        phi = math.atan2(dy, dx)
        half = math.acos(max(-1.0, min(1.0, (r * r + d * d - radii[j] ** 2) / (2 * r * d))))
        cuts += [(phi - half) % (2 * math.pi), (phi + half) % (2 * math.pi)]
    cuts = sorted(cuts)
    arcs = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a <= 1e-15:
            continue
        t = 0.5 * (a + b)
        p = np.array([cx + r * math.cos(t), cy + r * math.sin(t)])
        inside = any(np.hypot(*(p - centres[j])) < radii[j] for j in range(len(radii)) if j != i)
        if not inside:
            arcs.append((a, b))
    return arcs


def union_moments(centres, radii) -> dict:
    """Area, centroid and polar moment about the centroid (per unit areal density) of the
    union of discs."""
    centres = np.asarray(centres, float).reshape(-1, 2)
    radii = np.asarray(radii, float).ravel()
    area = sx = sy = j0 = 0.0
    for i in range(len(radii)):
        cx, cy = centres[i]
        r = radii[i]
        for a, b in _outside_arcs(i, centres, radii):
            t = 0.5 * (b - a) * _GL_X + 0.5 * (b + a)
            w = 0.5 * (b - a) * _GL_W
            x, y = cx + r * np.cos(t), cy + r * np.sin(t)
            dxdt, dydt = -r * np.sin(t), r * np.cos(t)
            area += 0.5 * np.sum(w * (x * dydt - y * dxdt))
            sx += np.sum(w * 0.5 * x * x * dydt)
            sy += -np.sum(w * 0.5 * y * y * dxdt)
            j0 += np.sum(w * (x ** 3 / 3 * dydt - y ** 3 / 3 * dxdt))
    xc, yc = sx / area, sy / area
    return {"area": float(area), "centroid": (float(xc), float(yc)),
            "polar_moment": float(j0 - area * (xc * xc + yc * yc))}


@dataclass(frozen=True)
class Clump:
    offsets: np.ndarray       # (n, 2) sphere centres relative to the clump's centroid (m)
    radius: float             # of every sphere (m)
    mass: float               # the disc's (kg)
    inertia: float            # about the centroid, z axis (kg m^2): the union of uniform density


LAYOUTS = ("polygon", "chain")


def make_clump(rng: np.random.Generator, grain_radius: float, mass: float, *, spheres: int, spread: float,
               sphere_ratio: float, aspect: float = 1.0, layout: str = "polygon", bend_deg: float = 0.0) -> Clump:
    """The clump standing for a grain of radius R and mass m: ``spheres`` spheres on the
    vertices of a random convex polygon (sorted random angles) inscribed in a circle of
    radius spread x R, each of radius sphere_ratio x R, scaled so that the union's area is
    pi R^2; centred on its centroid.  ``aspect`` > 1: the polygon is inscribed instead in
    the ellipse of the circle's area whose axes are in that ratio (semi-axes spread R
    sqrt(aspect) and spread R / sqrt(aspect)), turned by a random angle drawn after the
    vertices' (so aspect 1 gives the clumps of a circle, the same draws).

    ``layout = "chain"``: the spheres in a row instead (rods, elongated beyond what a polygon
    whose every two spheres overlap can be), each spread x R from the one before, the row
    turned at random and each link turned from the one before by a random angle within
    +-``bend_deg`` (``_draw_chain``); only consecutive spheres need to overlap (spread below
    twice the sphere ratio), and ``aspect`` must be 1."""
    if not (2 <= spheres <= 8 and 0.0 < spread < 2.0 and 0.0 < sphere_ratio <= 1.0 and 1.0 <= aspect <= 4.0
            and layout in LAYOUTS and 0.0 <= bend_deg <= 90.0 and (layout == "polygon" or aspect == 1.0)):
        raise ValueError(f"clump: spheres {spheres} (2..8), spread {spread} (0..2), sphere_ratio "
                         f"{sphere_ratio} (0..1], aspect {aspect} [1..4, 1 with a chain], layout {layout!r} "
                         f"{LAYOUTS}, bend_deg {bend_deg} [0..90]")
    if layout == "chain":
        return _clump_of(chain(_draw_chain(rng, spheres, bend_deg), spread * grain_radius), grain_radius, mass,
                         sphere_ratio=sphere_ratio)
    angles, turn = _draw(rng, spheres, aspect)
    return _clump_on(angles, grain_radius, mass, spread=spread, sphere_ratio=sphere_ratio, aspect=aspect, turn=turn)


def _draw(rng: np.random.Generator, spheres: int, aspect: float) -> tuple[np.ndarray, float]:
    """One clump's random draws, in order: its vertices' sorted angles, then (aspect > 1 only)
    the turn of its ellipse."""
    angles = np.sort(rng.uniform(0.0, 2 * math.pi, spheres))
    return angles, (rng.uniform(0.0, 2 * math.pi) if aspect != 1.0 else 0.0)


def _draw_chain(rng: np.random.Generator, spheres: int, bend_deg: float) -> np.ndarray:
    """A chain's random draws: the direction of each of its spheres - 1 links (radians), the
    first uniform, each next one the one before turned by a uniform angle in +-bend_deg."""
    first = rng.uniform(0.0, 2 * math.pi)
    turns = rng.uniform(-1.0, 1.0, spheres - 2) * math.radians(bend_deg) if spheres > 2 else np.zeros(0)
    return first + np.concatenate([[0.0], np.cumsum(turns)])


def chain(directions, spacing: float) -> np.ndarray:
    """The centres of a chain of spheres whose links, ``spacing`` long, point in these
    directions (radians), the first at the origin."""
    d = np.asarray(directions, dtype=float)
    steps = spacing * np.c_[np.cos(d), np.sin(d)]
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


def polygon(angles, radius: float, aspect: float = 1.0, turn: float = 0.0) -> np.ndarray:
    """The vertices at these angles on the circle of this radius (aspect 1) or on the ellipse
    of its area with axes in the ratio ``aspect``, its long axis at angle ``turn``."""
    a = math.sqrt(aspect)
    u = radius * np.c_[a * np.cos(angles), np.sin(angles) / a]
    c, s = math.cos(turn), math.sin(turn)
    return u if turn == 0.0 else np.c_[c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]]


def _clump_on(angles, grain_radius: float, mass: float, *, spread: float, sphere_ratio: float,
              aspect: float = 1.0, turn: float = 0.0) -> Clump:
    """Spheres at these angles on the circle of radius spread x R (or its ellipse, ``polygon``),
    each of radius sphere_ratio x R, scaled so that the union's area is pi R^2; centred on
    its centroid."""
    return _clump_of(polygon(angles, spread * grain_radius, aspect, turn), grain_radius, mass,
                     sphere_ratio=sphere_ratio)


def _clump_of(pts: np.ndarray, grain_radius: float, mass: float, *, sphere_ratio: float) -> Clump:
    """Spheres of radius sphere_ratio x R at these centres, scaled so that the union's area
    is pi R^2; centred on its centroid."""
    r = sphere_ratio * grain_radius
    m = union_moments(pts, np.full(len(pts), r))
    scale = math.sqrt(math.pi * grain_radius ** 2 / m["area"])
    pts, r = pts * scale, r * scale
    m = union_moments(pts, np.full(len(pts), r))
    offsets = pts - np.array(m["centroid"])
    return Clump(offsets=offsets, radius=r, mass=mass, inertia=mass / m["area"] * m["polar_moment"])


def unit_clumps(n: int, *, spheres: int, spread: float, sphere_ratio: float, seed: int, aspect: float = 1.0,
                layout: str = "polygon", bend_deg: float = 0.0) -> list:
    """n clumps of a grain of radius 1 and mass 1 (``make_clump``, one random generator of
    ``seed`` in order): a clump of radius R and mass m is one of these scaled
    (``scaled``), as the shape does not depend on the size."""
    rng = np.random.default_rng(seed)
    return [make_clump(rng, 1.0, 1.0, spheres=spheres, spread=spread, sphere_ratio=sphere_ratio, aspect=aspect,
                       layout=layout, bend_deg=bend_deg) for _ in range(n)]


def scaled(unit: Clump, radius: float, mass: float) -> Clump:
    """``unit`` (radius 1, mass 1) for a grain of this radius and mass."""
    return Clump(offsets=unit.offsets * radius, radius=unit.radius * radius, mass=mass,
                 inertia=unit.inertia * mass * radius ** 2)


@functools.lru_cache(maxsize=64)
def step_factors(*, spheres: int, spread: float, sphere_ratio: float, seed: int, sample: int = 256,
                 aspect: float = 1.0, layout: str = "polygon", bend_deg: float = 0.0) -> dict:
    """How much shorter a clump's contact times are than its grain's disc (the DEM step's
    bounds, coupling.scene.timestep_bounds): the clumps of a scene's shape (its first
    ``sample`` clumps of ``seed`` and the regular polygon, whose spheres are the smallest on a
    circle; on an ellipse, the smallest found by ``_smallest_on_ellipse``; of a chain, the
    straight one, whose spheres overlap least, so are the smallest after the area scaling).

    - ``radius``: the smallest sphere's radius / its grain's: the Rayleigh time of the
      spheres the DEM integrates scales with it;
    - ``mass``: the smallest effective mass at a contact / the grain's mass.  A contact on
      sphere j (centre c_j from the centroid, normal n) moves the body's point there with
      1/m_eff = 1/M + (c_j x n)^2 / I, at most |c_j|^2 / I;
    - ``hertz``: the Hertz contact time's factor sqrt(mass) x radius^(-1/6) (the time
      sqrt(m* / k_n), k_n growing as R*^(1/3) at a given force)."""
    units = unit_clumps(sample, spheres=spheres, spread=spread, sphere_ratio=sphere_ratio, seed=seed, aspect=aspect,
                        layout=layout, bend_deg=bend_deg)
    if layout == "chain":
        extremes = [_clump_of(chain(np.zeros(spheres - 1), spread), 1.0, 1.0, sphere_ratio=sphere_ratio)]
        return _factors(units, extremes)
    regular = _clump_on(2 * math.pi * np.arange(spheres) / spheres, 1.0, 1.0, spread=spread, sphere_ratio=sphere_ratio,
                        aspect=aspect)
    extremes = [regular]
    if aspect != 1.0:
        extremes += _smallest_on_ellipse(spheres, spread=spread, sphere_ratio=sphere_ratio, aspect=aspect, seed=seed,
                                         sample=sample)
    return _factors(units, extremes)


def _factors(units: list, extremes: list) -> dict:
    radius = min(min(u.radius for u in units), min(u.radius for u in extremes))
    mass = min(1.0 / (1.0 + u.mass * float(np.max(np.sum(u.offsets ** 2, axis=1))) / u.inertia)
               for u in units + extremes)
    return {"radius": radius, "mass": mass, "hertz": math.sqrt(mass) * radius ** (-1.0 / 6.0)}


def _smallest_on_ellipse(spheres: int, *, spread: float, sphere_ratio: float, aspect: float, seed: int,
                         sample: int, starts: int = 4) -> list:
    """The clumps of smallest spheres on an ellipse (aspect > 1), where the regular polygon is
    not the extreme: the vertex angles that maximise the union's area (so minimise the
    spheres after the area scaling), by Nelder-Mead from the best ``starts`` of the scene's
    sample and of the regular polygon turned along the ellipse (the turn of the whole does
    not change a shape, so it is left at 0)."""
    from scipy.optimize import minimize
    radius = lambda angles: _clump_on(np.sort(np.mod(angles, 2 * math.pi)), 1.0, 1.0, spread=spread,
                                      sphere_ratio=sphere_ratio, aspect=aspect).radius
    rng = np.random.default_rng(seed)
    candidates = [_draw(rng, spheres, aspect)[0] for _ in range(sample)]      # the sample's angles
    candidates += [2 * math.pi * np.arange(spheres) / spheres + ph for ph in np.linspace(0, 2 * math.pi / spheres, 33)]
    best = sorted(candidates, key=radius)[:starts]
    out = []
    for a0 in best:
        res = minimize(radius, a0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 4000})
        out.append(_clump_on(np.sort(np.mod(res.x, 2 * math.pi)), 1.0, 1.0, spread=spread, sphere_ratio=sphere_ratio,
                             aspect=aspect))
    return out


def bounding_radius(c: Clump) -> float:
    """The radius of the smallest circle about the centroid that holds the clump."""
    return float(np.max(np.hypot(*c.offsets.T)) + c.radius)


def clump_packing(atoms: dict, *, units: list):
    """A layout's or packing's grains (type GRAIN, in their order) each replaced by its clump
    (``units[k]`` for the k-th grain, scaled to the grain), centred on the grain's centre;
    the walls' atoms kept.  ``atoms``: id, type, x, y, radius, mass.  Returns (atoms,
    bodies): the new atoms keep the walls' ids, the spheres get ids after the largest, each
    a clump's mass / its number of spheres, with the grain's id as ``molecule`` (every other
    atom its own id) and its centroid ``weight`` (``centroid_weights``; walls 1);
    ``bodies``: per clump its grain id, radius, mass, centre, inertia (izz), for fix rigid's
    infile (``infile_text``) and the store.  Sphere centres are not wrapped into the box."""
    grain = np.asarray(atoms["type"]) == GRAIN
    if grain.sum() != len(units):
        raise ValueError(f"clump_packing: {grain.sum()} grains but {len(units)} clumps")
    keep = {k: np.asarray(v)[~grain] for k, v in atoms.items()}
    keep["molecule"] = keep["id"].copy()
    keep["weight"] = np.ones(keep["id"].size)
    next_id = int(np.max(atoms["id"])) + 1
    add = {k: [] for k in keep}
    bodies = []
    for u, i in zip(units, np.nonzero(grain)[0]):
        c = scaled(u, float(atoms["radius"][i]), float(atoms["mass"][i]))
        n = len(c.offsets)
        add["id"].append(np.arange(next_id, next_id + n))
        add["type"].append(np.full(n, GRAIN))
        add["x"].append(atoms["x"][i] + c.offsets[:, 0])
        add["y"].append(atoms["y"][i] + c.offsets[:, 1])
        add["radius"].append(np.full(n, c.radius))
        add["mass"].append(np.full(n, c.mass / n))
        add["molecule"].append(np.full(n, int(atoms["id"][i])))
        add["weight"].append(centroid_weights(c.offsets))
        bodies.append({"grain": int(atoms["id"][i]), "radius": float(atoms["radius"][i]), "mass": c.mass,
                       "x": float(atoms["x"][i]), "y": float(atoms["y"][i]), "izz": c.inertia})
        next_id += n
    out = {k: np.concatenate([keep[k]] + [np.asarray(a, dtype=keep[k].dtype) for a in add[k]]) for k in keep}
    return out, bodies


def body_centres(x, y, molecule, weight, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each body's centroid (sum of its spheres' centres by their centroid weights), its
    spheres taken across the periodic x boundary by the minimum image from its first sphere:
    (molecule ids sorted, x, y); x not wrapped into the box."""
    mol = np.asarray(molecule, dtype=np.int64)
    ids, first, inv = np.unique(mol, return_index=True, return_inverse=True)
    dx = np.asarray(x, float) - np.asarray(x, float)[first][inv]
    dx -= length * np.rint(dx / length)
    cx = np.bincount(inv, weights=weight * dx) + np.asarray(x, float)[first]
    cy = np.bincount(inv, weights=weight * np.asarray(y, float))
    return ids, cx, cy


def grain_view(atoms: dict, bodies: dict, length: float) -> dict:
    """A clumped packing seen as round grains: the walls' atoms, and one row per grain (its
    id, type GRAIN, its centroid, disc radius and mass), for what picks or replaces whole
    grains (the melt's choice and clusters, coupling.melt)."""
    grain = atoms["type"] == GRAIN
    ids, cx, cy = body_centres(atoms["x"][grain], atoms["y"][grain], atoms["molecule"][grain],
                               atoms["weight"][grain], length)
    order = np.argsort(bodies["grain"])
    if not np.array_equal(ids, bodies["grain"][order]):
        raise ValueError("grain_view: the packing's clumps and its spheres' molecule ids disagree")
    walls = ~grain
    cat = lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)])
    return {"id": cat(atoms["id"][walls], ids), "type": cat(atoms["type"][walls], np.full(ids.size, GRAIN)),
            "x": cat(atoms["x"][walls], cx - length * np.floor(cx / length)), "y": cat(atoms["y"][walls], cy),
            "radius": cat(atoms["radius"][walls], bodies["radius"][order]),
            "mass": cat(atoms["mass"][walls], bodies["mass"][order])}


def about_centres(atoms: dict, length: float):
    """The grains' spheres about their bodies' centroids (``body_centres``): (body ids, their
    centroids cx and cy, the rows of the grains' spheres in ``atoms``, each sphere's body
    index, and each sphere's x taken to its centroid's side of the periodic boundary)."""
    rows = np.nonzero(atoms["type"] == GRAIN)[0]
    ids, cx, cy = body_centres(atoms["x"][rows], atoms["y"][rows], atoms["molecule"][rows],
                               atoms["weight"][rows], length)
    k = np.searchsorted(ids, atoms["molecule"][rows])
    dx = atoms["x"][rows] - cx[k]
    return ids, cx, cy, rows, k, cx[k] + dx - length * np.rint(dx / length)


def outlines(atoms: dict, grain_ids, length: float) -> dict:
    """Per grain id, the discs of its clump about its centroid as the packing holds it
    ((x, y, r) rows, the periodic boundary taken by the minimum image): the outline a molten
    grain's cluster fills (coupling.melt.lattice_in_disc)."""
    ids, cx, cy, rows, k, x = about_centres(atoms, length)
    out = {}
    for gid in np.asarray(grain_ids, dtype=np.int64):
        s = ids[k] == gid
        b = int(np.searchsorted(ids, gid))
        out[int(gid)] = np.c_[x[s] - cx[b], atoms["y"][rows[s]] - cy[b], atoms["radius"][rows[s]]]
    return out


def replace_molten(atoms: dict, bodies: dict, melted: dict, clusters) -> tuple[dict, dict]:
    """The clumped packing with each molten grain's clump replaced by its cluster (``melted``:
    ``grain_view`` after coupling.melt.melt_packing, whose MELT rows are the clusters'
    spheres; ``clusters``: its clusters).  The spheres carry their grain's id as molecule id;
    the bodies of the molten grains are dropped."""
    molten = np.array([cl.grain for cl in clusters], dtype=np.int64)
    keep = ~np.isin(atoms["molecule"], molten) | (atoms["type"] != GRAIN)
    sph = melted["type"] == MELT
    grain_of = {t: cl.grain for cl in clusters for t in cl.tags}
    add = {k: melted[k][sph] for k in ("id", "type", "x", "y", "radius", "mass")}
    add["molecule"] = np.array([grain_of[int(t)] for t in add["id"]], dtype=np.int64)
    add["weight"] = np.ones(add["id"].size)
    out = {k: np.concatenate([np.asarray(atoms[k])[keep], np.asarray(add[k], dtype=np.asarray(atoms[k]).dtype)])
           for k in atoms}
    left = ~np.isin(bodies["grain"], molten)
    return out, {k: np.asarray(v)[left] for k, v in bodies.items()}


class ClumpMap:
    """One node per clumped grain for the store (SPEC's grain network: a clump's spheres are
    one grain), from the run's clumps.json (sphere_id, grain_id, weight, grain_radius_m,
    grain_mass_kg of ``clump_packing``).

    A clump's node: the grain's id, radius (of the disc of the clump's area) and mass; its
    position and velocity the centroid's (the spheres' by their centroid weights: exact for
    a rigid motion), its unwrapped position followed from sample to sample by the minimum
    image (fix rigid keeps a body's spheres in the central box, their image flags follow the
    body), spin the spheres' (one per body), force and heat their sums.  Walls: their own
    rows.  Contacts: every sphere contact kept, with its grains' ids (two spheres of two
    clumps touching at two places are two contacts: their conductances add)."""

    def __init__(self, table: dict, ids: np.ndarray, kinds: np.ndarray, length: float):
        sphere = np.asarray(table["sphere_id"], dtype=np.int64)
        grain = np.asarray(table["grain_id"], dtype=np.int64)
        row = np.searchsorted(ids, sphere)
        if np.any(row >= ids.size) or not np.array_equal(ids[np.minimum(row, ids.size - 1)], sphere):
            raise ValueError("clumps.json: spheres that the dumps do not hold")
        owner = ids.copy()
        owner[row] = grain
        self.node_ids = np.unique(owner)
        self.n = self.node_ids.size
        self.node = np.searchsorted(self.node_ids, owner)
        self.length = length
        self.weight = np.ones(ids.size)
        self.weight[row] = np.asarray(table["weight"], dtype=float)
        self.is_sphere = np.zeros(ids.size, dtype=bool)
        self.is_sphere[row] = True
        self.type = np.zeros(self.n, dtype=np.int32)
        self.type[self.node] = kinds
        gi = np.searchsorted(self.node_ids, np.asarray(table["body_grain_id"], dtype=np.int64))
        self.radius = np.zeros(self.n)
        self.mass = np.zeros(self.n)
        self.first = np.full(self.n, -1, dtype=np.int64)
        self.first[self.node[::-1]] = np.arange(ids.size)[::-1]
        self._solo = np.ones(self.n, dtype=bool)
        self._solo[gi] = False
        self.radius[gi] = np.asarray(table["grain_radius_m"], dtype=float)
        self.mass[gi] = np.asarray(table["grain_mass_kg"], dtype=float)
        self._prev = None

    def constants(self, radius: np.ndarray, mass: np.ndarray) -> None:
        """The walls' radius and mass from the first dump's rows."""
        self.radius[self._solo] = radius[self.first[self._solo]]
        self.mass[self._solo] = mass[self.first[self._solo]]

    def fields(self, g: np.ndarray, col: dict) -> dict:
        node, w, n = self.node, self.weight, self.n
        total = lambda a: np.bincount(node, weights=a, minlength=n)
        x = g[:, col["x"]]
        dx = x - x[self.first][node]
        dx -= self.length * np.rint(dx / self.length)
        out = {"x": total(w * dx) + x[self.first], "y": total(w * g[:, col["y"]]),
               "vx": total(w * g[:, col["vx"]]), "vy": total(w * g[:, col["vy"]]),
               "omegaz": g[self.first, col["omegaz"]], "fx": total(g[:, col["fx"]]), "fy": total(g[:, col["fy"]]),
               "heat_J": total(g[:, col["f_frictionHeat"]])}
        out["x"] -= self.length * np.floor(out["x"] / self.length)
        if self._prev is None:              # the first sample: the spheres' own unwrapping
            xu = g[:, col["xu"]]
            du = xu - xu[self.first][node]
            out["xu"] = total(w * du) + xu[self.first]
        else:
            step = out["x"] - self._prev[0]
            out["xu"] = self._prev[1] + step - self.length * np.rint(step / self.length)
        out["yu"] = out["y"].copy()
        solo = self._solo
        for c in ("x", "y", "xu", "yu", "vx", "vy", "omegaz", "fx", "fy"):
            out[c][solo] = g[self.first[solo], col[c]]
        self._prev = (out["x"].copy(), out["xu"].copy())
        return out

    def contacts(self, index_of: np.ndarray, cc: np.ndarray) -> np.ndarray:
        out = cc.copy()
        out[:, 0] = self.node_ids[self.node[index_of[cc[:, 0].astype(np.int64)]]]
        out[:, 1] = self.node_ids[self.node[index_of[cc[:, 1].astype(np.int64)]]]
        return out[out[:, 0] != out[:, 1]]


def infile_text(bodies: list) -> str:
    """fix rigid's infile: a count, then one line per body: its molecule id (fix rigid
    molecule reads the first column as the molecule id: the grain's id here), mass, centre,
    and the inertia in the plane (izz; ixx = iyy = izz / 2, a plate's: never used with
    torque * off off on), no products of inertia."""
    rows = [f"{b['grain']} {b['mass']!r} {b['x']!r} {b['y']!r} 0 {0.5 * b['izz']!r} {0.5 * b['izz']!r} "
            f"{b['izz']!r} 0 0 0" for b in bodies]
    return f"{len(rows)}\n" + "\n".join(rows) + "\n"


def deck_vars(rigid_file) -> dict:
    """The deck variables of clumped grains (common.in): fix rigid molecule integrates the
    solid grains (type ``graintype``), its infile ``rigid_file`` (mass, centroid, inertia of
    each body)."""
    return {"clumps": 1, "rigidfile": rigid_file, "graintype": GRAIN}


def centroid_weights(offsets) -> np.ndarray:
    """Weights w (sum 1) with sum w_i d_i = 0 for the sphere offsets d_i about the clump's
    centroid, of least norm: the centroid is then sum w_i x_i for the spheres' centres x_i
    in any rigid motion of the clump (an affine combination), and its velocity sum w_i v_i."""
    d = np.asarray(offsets, float).reshape(-1, 2)
    a = np.vstack([np.ones(len(d)), d.T])
    return np.linalg.pinv(a) @ np.array([1.0, 0.0, 0.0])


def rigid_file_bodies(path) -> int:
    """The count of bodies of a fix rigid infile (or of the .rigid file a restart wrote): its
    first line that is not blank or a comment."""
    for line in Path(path).read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            return int(line.split()[0])
    raise ValueError(f"{path}: no body count (not a fix rigid file)")


def kinetic_energy_factor(n_bodies: int) -> float:
    """The bodies' kinetic energy 1/2 sum (M V^2 + I w^2) (J) per unit of fix rigid's scalar
    (a temperature: sum (M V^2 + I w^2) mvv2e / (ndof k_B)), in the plane (force * on on off
    torque * off off on: ndof = 3 per body), LIGGGHTS' si units (k_B = 1.3806504e-23 J/K,
    mvv2e = 1)."""
    return 0.5 * 3 * n_bodies * LIGGGHTS_BOLTZ_SI


#: Boltzmann's constant of LIGGGHTS' si units (src/update.cpp), to invert fix rigid's scalar
LIGGGHTS_BOLTZ_SI = 1.3806504e-23
