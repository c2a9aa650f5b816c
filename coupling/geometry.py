"""Initial geometry of a 2D gouge: polydisperse grains between two rough walls.

Convention used everywhere in the project (``coupling.material``, docs/model.md): the
model is a *quasi-2D slab* - a monolayer of grains in the x-y plane, periodic in x, of
slab thickness ``t = d50``.  A grain is a disc of thickness t (mass rho pi r^2 t);
stresses, works and conductivities are per slab thickness (force / (L * t)); a value
"per unit depth" is obtained by dividing by t.

Grains are type 1, lower wall atoms type 2, upper wall atoms type 3.  Each wall is a
rigid row of overlapping spheres whose centres follow a sinusoid, giving the wall a
roughness of amplitude and wavelength of order d50 (so that the walls do not slip).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: LIGGGHTS atom types of the gouge (the table is coupling.atomtypes)
from .atomtypes import GRAIN, MELT, N_TYPES, WALL_BOTTOM, WALL_TOP  # noqa: E402
#: the wall kinds: a contact of the store has kind CONTACT_GRAINS (grain-grain) or the atom
#: type of the wall it touches (WALL_BOTTOM, WALL_TOP)
WALLS = (WALL_BOTTOM, WALL_TOP)
CONTACT_GRAINS = 0


@dataclass
class Layout:
    """Grain and wall atoms of an uncompacted gouge (SI units)."""

    x: np.ndarray          # (n,) centres
    y: np.ndarray
    radius: np.ndarray
    kind: np.ndarray       # GRAIN / WALL_BOTTOM / WALL_TOP
    length: float          # periodic length L
    y_low: float           # box bounds in y
    y_high: float

    @property
    def n_grains(self) -> int:
        return int(np.count_nonzero(self.kind == GRAIN))


def grain_diameters(n: int, d50: float, ratio: float, rng: np.random.Generator) -> np.ndarray:
    """n diameters uniform on [d_min, d_max] with d_max/d_min = ratio and median d50."""
    d_min = 2.0 * d50 / (1.0 + ratio)
    return rng.uniform(d_min, ratio * d_min, size=n)


def mean_disc_area(d50: float, ratio: float) -> float:
    """Mean of pi d^2 / 4 for the uniform diameter distribution above."""
    a = 2.0 * d50 / (1.0 + ratio)
    b = ratio * a
    mean_d2 = (a * a + a * b + b * b) / 3.0
    return np.pi * mean_d2 / 4.0


def grains_for_thickness(length: float, thickness: float, d50: float, ratio: float,
                         solid_fraction: float = 0.86) -> int:
    """Number of grains that fill L x H at the given solid (area) fraction."""
    return int(round(solid_fraction * length * thickness / mean_disc_area(d50, ratio)))


def wall_row(length: float, diameter: float, spacing: float, amplitude: float,
             wavelength: float, y0: float, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Centres of a periodic row of wall spheres on y = y0 + A sin(2 pi x / lambda + phase)."""
    n = int(round(length / spacing))
    x = (np.arange(n) + 0.5) * (length / n)
    y = y0 + amplitude * np.sin(2.0 * np.pi * x / wavelength + phase)
    return x, y


def random_discs(diam: np.ndarray, length: float, height: float, y0: float,
                 rng: np.random.Generator, max_tries: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Random sequential addition of non-overlapping discs in [0, L) x [y0, y0 + height],
    periodic in x, largest first; raises if a disc finds no room."""
    order = np.argsort(-diam)
    cell = float(diam.max())
    ncx = max(1, int(length // cell))
    cw = length / ncx
    grid: dict[tuple[int, int], list[int]] = {}
    x = np.empty(diam.size)
    y = np.empty(diam.size)
    for i in order:
        r = diam[i] / 2.0
        for _ in range(max_tries):
            xi = rng.uniform(0.0, length)
            yi = rng.uniform(y0 + r, y0 + height - r)
            cx, cy = int(xi // cw) % ncx, int((yi - y0) // cw)
            ok = True
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for j in grid.get(((cx + dx) % ncx, cy + dy), ()):
                        ddx = xi - x[j]
                        ddx -= length * np.rint(ddx / length)
                        if ddx * ddx + (yi - y[j]) ** 2 < (r + diam[j] / 2.0) ** 2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                x[i], y[i] = xi, yi
                grid.setdefault((cx, cy), []).append(i)
                break
        else:
            raise ValueError(f"no room for grain {i} after {max_tries} tries: loosen the start")
    return x, y


def initial_layout(*, n_grains: int, length: float, d50: float, ratio: float,
                   wall_diameter: float, wall_spacing: float, amplitude: float,
                   wavelength: float, seed: int, loose_fraction: float = 0.45,
                   place_scale: np.ndarray | None = None) -> Layout:
    """Grains placed at random without overlap (area fraction ``loose_fraction``) between
    two rough walls; compaction under the normal stress does the rest.  A random start,
    not a lattice, so that compaction gives an amorphous packing.  ``place_scale``: per
    grain, the diameter kept clear around it over its own (clumped grains: their bounding
    circle), for the placement and the height only."""
    if n_grains < 1:
        raise ValueError(f"n_grains must be >= 1, got {n_grains}")
    rng = np.random.default_rng(seed)
    diam = grain_diameters(n_grains, d50, ratio, rng)
    rw = wall_diameter / 2.0
    place = diam if place_scale is None else diam * np.asarray(place_scale, float)
    height = np.sum(np.pi * place ** 2 / 4.0) / (loose_fraction * length)
    y0 = amplitude + rw + 0.05 * d50
    x, y = random_discs(place, length, height, y0, rng)
    y_top = y0 + height + 0.05 * d50 + amplitude + rw
    xb, yb = wall_row(length, wall_diameter, wall_spacing, amplitude, wavelength, 0.0)
    xt, yt = wall_row(length, wall_diameter, wall_spacing, amplitude, wavelength, y_top, np.pi)
    kind = np.concatenate([np.full(n_grains, GRAIN), np.full(xb.size, WALL_BOTTOM),
                           np.full(xt.size, WALL_TOP)])
    return Layout(
        x=np.concatenate([x, xb, xt]), y=np.concatenate([y, yb, yt]),
        radius=np.concatenate([diam / 2.0, np.full(xb.size + xt.size, rw)]), kind=kind,
        length=length, y_low=-amplitude - 3.0 * wall_diameter,
        y_high=y_top + amplitude + 3.0 * wall_diameter)


def write_liggghts_data(path, *, x, y, radius, kind, mass, length, y_low, y_high,
                        depth, vx=None, vy=None, omegaz=None, n_types=N_TYPES, title="gouge",
                        atom_style="granular", molecule=None, ids=None):
    """Write a LIGGGHTS ``read_data`` file (2D, z = 0) whose atoms get the masses ``mass``.

    LIGGGHTS derives an atom's mass from the file's density by a rule of its own, which
    depends on the atom style (``coupling.material.data_file_density``); the density
    written is the one that gives ``mass``.  ``atom_style`` is ``granular`` or
    ``hybrid granular molecular`` (then ``molecule`` gives each atom's molecule id, 0 by
    default).  Velocities are written when given.  ``ids``: the atom ids (default 1..n).
    """
    from .material import data_file_density
    n = x.size
    dens = data_file_density(np.broadcast_to(np.asarray(mass, dtype=float), (n,)), radius, atom_style)
    hybrid = atom_style.startswith("hybrid")
    mol = np.zeros(n, dtype=int) if molecule is None else np.asarray(molecule, dtype=int)
    tag = np.arange(1, n + 1) if ids is None else np.asarray(ids, dtype=np.int64)
    with open(path, "w") as fh:
        fh.write(f"LIGGGHTS data file: {title}\n\n{n} atoms\n{n_types} atom types\n\n")
        fh.write(f"0 {length:.17g} xlo xhi\n{y_low:.17g} {y_high:.17g} ylo yhi\n")
        fh.write(f"{-depth / 2:.17g} {depth / 2:.17g} zlo zhi\n\nAtoms\n\n")
        for i in range(n):
            if hybrid:      # id type x y z, then granular's diameter density, molecular's molecule
                fh.write(f"{tag[i]} {int(kind[i])} {x[i]:.17g} {y[i]:.17g} 0 "
                         f"{2 * radius[i]:.17g} {dens[i]:.17g} {mol[i]}\n")
            else:           # id type diameter density x y z
                fh.write(f"{tag[i]} {int(kind[i])} {2 * radius[i]:.17g} {dens[i]:.17g} "
                         f"{x[i]:.17g} {y[i]:.17g} 0\n")
        if vx is not None:
            fh.write("\nVelocities\n\n")
            for i in range(n):
                fh.write(f"{tag[i]} {vx[i]:.17g} {vy[i]:.17g} 0 0 0 {omegaz[i]:.17g}\n")
