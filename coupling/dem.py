"""From a validated scene to the SI numbers the LIGGGHTS decks take, and back from
LIGGGHTS text dumps to arrays."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import atomtypes, geometry as geo

UM = 1e-6


@dataclass(frozen=True)
class DemSetup:
    length: float
    d50: float
    slab: float              # slab thickness t (m): the quasi-2D convention
    n_grains: int
    density: float
    dt: float
    velocity: float
    normal_stress: float
    slip: float
    nsteps: int              # shear steps
    nsample: int             # steps between samples
    nrestart: int
    nthermo: int

    @property
    def normal_force(self) -> float:
        """Total normal force on the upper wall (N) = sigma_n * L * t."""
        return self.normal_stress * self.length * self.slab


def setup(scene: dict) -> DemSetup:
    g, m, lo, dem = scene["geometry"], scene["material"], scene["loading"], scene["dem"]
    L, d50 = g["length_um"] * UM, g["d50_um"] * UM
    dt, V = dem["timestep_s"], lo["velocity_m_per_s"]
    step_slip = V * dt
    nsample = max(1, int(round(dem["sample_every_um"] * UM / step_slip)))
    # a whole number of samples: the run ends at a sample (the audit's last elastic energy)
    nsteps = nsample * max(1, int(round(lo["slip_um"] * UM / (step_slip * nsample))))
    nrestart = max(1, int(round(dem["restart_every_um"] * UM / step_slip)))
    nthermo = min(dem["thermo_every_steps"], nsample)
    return DemSetup(
        length=L, d50=d50, slab=d50,
        n_grains=geo.grains_for_thickness(L, g["thickness_um"] * UM, d50, g["dmax_over_dmin"]),
        density=m["density_kg_m3"], dt=dt, velocity=V,
        normal_stress=lo["normal_stress_MPa"] * 1e6, slip=lo["slip_um"] * UM,
        nsteps=nsteps, nsample=nsample, nrestart=nrestart, nthermo=nthermo)


@dataclass(frozen=True)
class StepMap:
    """The steps of a run that went at ``factor`` x its step up to its step ``upto`` (as
    LIGGGHTS counted them: flash.timestep_before_melt_s, then dem.timestep_s from there, the
    count reset to ``factor x upto``), in steps of dem.timestep_s.  The identity by default."""
    factor: int = 1
    upto: int = -1

    def __call__(self, steps):
        s = np.asarray(steps, dtype=np.int64)
        out = np.where(s <= self.upto, s * self.factor, s) if self.factor > 1 else s
        return int(out) if out.ndim == 0 else out

    def record(self) -> dict:
        return {"factor": self.factor, "upto_step": self.upto}

    @classmethod
    def of(cls, record: dict | None) -> "StepMap":
        return cls(int(record["factor"]), int(record["upto_step"])) if record else cls()


#: the atom style of runs with melt clusters: granular plus molecule ids (one per cluster)
MELT_ATOM_STYLE = "hybrid granular molecular"


def material_vars(scene: dict, *, friction: float, rolling: float, wall_atom_mass: float,
                  melt: bool = False) -> dict:
    """The deck variables of the model: ``atomstyle`` (granular, or with ``melt`` hybrid
    granular molecular, whose molecule ids let the melt clusters' own spheres out of the
    neighbour lists: one command-line value with spaces), ``materials`` (the generated
    include of atom types and contact coefficients, ``coupling.atomtypes``), damping, heat
    mode, step, skin."""
    m, dem, g = scene["material"], scene["dem"], scene["geometry"]
    tau = dem["wall_damping_time_s"]
    from .liggghts import Include
    return {"atomstyle": MELT_ATOM_STYLE if melt else "granular",
            "materials": Include("materials.in", atomtypes.deck(scene, friction=friction, rolling=rolling)),
            "gamma_wall": wall_atom_mass / tau if tau > 0 else 0.0,
            "damp_t": "on" if m["tangential_damping"] else "off", "heat": m["heat_sources"],
            "dt": dem["timestep_s"], "skin": dem["neighbor_skin_d50"] * g["d50_um"] * UM}


def _smallest_grain(scene: dict) -> tuple[float, float]:
    """Radius (m) and mass (kg, a disc of the slab's thickness d50) of the smallest grain."""
    g, m = scene["geometry"], scene["material"]
    r_min = g["d50_um"] * UM / (1.0 + g["dmax_over_dmin"])
    return r_min, m["density_kg_m3"] * math.pi * r_min ** 2 * g["d50_um"] * UM


def rayleigh_time(scene: dict) -> float:
    """Rayleigh wave time of the smallest grain (s), the usual bound on the DEM step."""
    m = scene["material"]
    r_min, _ = _smallest_grain(scene)
    nu = m["poisson_ratio"]
    shear_mod = m["youngs_modulus_GPa"] * 1e9 / (2.0 * (1.0 + nu))
    return math.pi * r_min * math.sqrt(m["density_kg_m3"] / shear_mod) / (0.1631 * nu + 0.8766)


def hertz_time(scene: dict) -> dict:
    """The Hertz contact of two smallest grains under the expected contact force sigma_n d50
    t (t = d50, the slab): its overlap delta = (3 F / (4 E* sqrt(R*)))^(2/3), its stiffness
    k_n = dF/d(delta) = 2 E* sqrt(R* delta) and its oscillation time pi sqrt(m* / k_n) (s),
    the half period of the contact spring that the DEM step must resolve."""
    g, m, lo = scene["geometry"], scene["material"], scene["loading"]
    r_min, mass = _smallest_grain(scene)
    nu = m["poisson_ratio"]
    e_star = m["youngs_modulus_GPa"] * 1e9 / (2.0 * (1.0 - nu ** 2))
    r_star, m_star = 0.5 * r_min, 0.5 * mass
    force = lo["normal_stress_MPa"] * 1e6 * (g["d50_um"] * UM) ** 2
    delta = (3.0 * force / (4.0 * e_star * math.sqrt(r_star))) ** (2.0 / 3.0)
    k_n = 2.0 * e_star * math.sqrt(r_star * delta)
    return {"time_s": math.pi * math.sqrt(m_star / k_n), "overlap_m": delta, "force_N": force}


def read_text_dump(path) -> tuple[int, list[str], np.ndarray]:
    """Read one LIGGGHTS ``dump custom`` / ``dump local`` / ``write_dump`` file.

    Returns (timestep, column names, array of shape (rows, columns)).
    """
    text = Path(path).read_text()
    head, _, body = text.partition("ITEM: ATOMS" if "ITEM: ATOMS" in text else "ITEM: ENTRIES")
    lines = head.splitlines()
    step = int(lines[lines.index("ITEM: TIMESTEP") + 1])
    header, _, rows = body.partition("\n")
    cols = header.split()
    data = np.array(rows.split(), dtype=float)
    ncol = len(cols)
    if data.size % ncol:
        raise ValueError(f"{path}: {data.size} values do not fill {ncol} columns")
    return step, cols, data.reshape(-1, ncol)
