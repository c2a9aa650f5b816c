"""What an atom of the quasi-2D slab holds: the one place of the mass convention.

The model is 2D (SPEC 1): a grain of radius r is a disc of the slab thickness t, so its
volume is pi r^2 t, its mass rho pi r^2 t, its heat capacity rho c_p pi r^2 t and its
moment of inertia that of a disc, m r^2 / 2 (which is what LIGGGHTS integrates in
``dimension 2``).  Stresses, heat and conductances are per slab thickness too, so the
slab holds exactly t times the 2D quantities per unit depth.

Stores written before this convention (``mass_convention`` absent or ``"sphere"``) hold
sphere masses, 4/3 pi r^3 rho; every reader takes the masses from the store itself, so
they still read consistently.
"""
from __future__ import annotations

import numpy as np

#: recorded in packing.h5, the store and every summary.json
MASS_CONVENTION = "disc"
MASS_CONVENTION_DOC = ("disc of the slab thickness t = d50: m = rho pi r^2 t, I = m r^2 / 2, "
                       "heat capacity m c_p; stresses = force / (L t)")
#: what stores without the attribute hold
LEGACY_MASS_CONVENTION = "sphere"


def volume(radius, slab: float):
    """Volume of an atom of the slab (m^3): a disc of radius r and thickness t."""
    return np.pi * np.asarray(radius, dtype=float) ** 2 * slab


def mass(radius, slab: float, density):
    """Mass (kg) of an atom of the slab: density x volume."""
    return np.asarray(density, dtype=float) * volume(radius, slab)


def inertia(mass_, radius):
    """Moment of inertia about z of a disc (kg m^2)."""
    return 0.5 * np.asarray(mass_, dtype=float) * np.asarray(radius, dtype=float) ** 2


def specific_heat(material: dict) -> float:
    """c_p (J/kg/K) of the grain material from its conductivity, density and diffusivity:
    c_p = k / (rho alpha) (SPEC 1: 2.9 / (2700 x 1e-6) = 1074 J/kg/K)."""
    return material["conductivity_W_per_mK"] / (material["density_kg_m3"] * material["diffusivity_m2_per_s"])


def heat_capacity(mass_, material: dict):
    """Heat capacity (J/K) of atoms of the given masses: m c_p."""
    return np.asarray(mass_, dtype=float) * specific_heat(material)


def rho_cp(material: dict) -> float:
    """Volumetric heat capacity rho c_p (J/m^3/K) of the bulk material."""
    return material["conductivity_W_per_mK"] / material["diffusivity_m2_per_s"]


#: LIGGGHTS' own rule, in ``read_data``, from the data file's density to an atom's mass:
#: ``atom_style granular`` in ``dimension 2`` makes a disc per unit depth (pi r^2 rho);
#: a ``hybrid`` style (granular molecular, for the melt bonds) makes a sphere whatever the
#: dimension (AtomVecSphere::data_atom_hybrid).
_LIGGGHTS_MASS_PER_DENSITY = {
    "granular": lambda r: np.pi * r ** 2,
    "hybrid": lambda r: 4.0 / 3.0 * np.pi * r ** 3,
}


def data_file_density(mass_, radius, atom_style: str = "granular"):
    """The density to write in a ``read_data`` file so that LIGGGHTS (2D) gives the atom
    the mass ``mass_``."""
    key = "hybrid" if atom_style.startswith("hybrid") else atom_style
    if key not in _LIGGGHTS_MASS_PER_DENSITY:
        raise ValueError(f"atom_style {atom_style!r}: allowed granular, hybrid granular molecular")
    r = np.asarray(radius, dtype=float)
    return np.asarray(mass_, dtype=float) / _LIGGGHTS_MASS_PER_DENSITY[key](r)
