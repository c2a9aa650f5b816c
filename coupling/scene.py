"""Scene files: TOML, checked against a schema before any stage runs.

A scene names the stages it needs and the parameters of each.  ``load_scene`` returns
the validated scene (defaults filled in) or raises :class:`SceneError` whose message
names the file, the key, the value and what is allowed.
"""
from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .pipeline import MECHANICS, NAMES as STAGES, NETWORK

#: Stages a scene may ask for (``STAGES``, in pipeline order), from the table of stages.
#: The mechanical chain (pack to render) works on the scene's own run; the network stages
#: read the store of another scene (``network.source_scene``), so that one DEM run serves
#: many thermal passes.
#: The sections the DEM runs (pack, shear) and the store read.  ``validate`` writes them
#: apart (``dem.json``) so that these costly stages depend on them only: a change of an
#: analysis or thermal key, or a new key of the schema there, does not rerun the DEM.
DEM_SECTIONS = ("geometry", "material", "loading", "dem", "melt")
#: the DEM step of a melt scene stays below this share of the clusters' stability bound
#: (stretched lattices are stiffer than at rest)
MELT_STEP_SAFETY = 1.0 / 3.0
#: the largest Reynolds number of the melt layer density scaling may give (SPEC 6: viscous)
MELT_REYNOLDS_MAX = 0.5
#: the DEM step of a melt scene stays below this share of a melt sphere's Rayleigh time
#: (phi_m = 30 %: at 0.145 the melt contacts created energy, at 0.072 the audit closes to 1e-5)
MELT_RAYLEIGH_SHARE = 0.1
#: the DEM step stays below these shares of the smallest grain's Rayleigh time and of the
#: oscillation time of its Hertz contact under the expected force (coupling.dem): 0.2 is
#: LIGGGHTS' own warning level for the Rayleigh time (fix check/timestep/gran), 0.1 of a
#: contact's time the usual resolution of a collision
RAYLEIGH_SHARE = 0.2
HERTZ_SHARE = 0.1
#: SPEC 6's melt viscosity, the reference of that Reynolds number
MELT_VISCOSITY_PA_S = 10.0


class SceneError(ValueError):
    """A scene file that does not satisfy the schema."""


@dataclass(frozen=True)
class Param:
    kind: type                       # float, int, str, bool, list
    default: object
    lo: float | None = None          # inclusive bounds for numbers
    hi: float | None = None
    doc: str = ""
    choices: tuple | None = None     # allowed values (str) or list items


F, I, S, B, L = float, int, str, bool, list

SCHEMA: dict[str, dict[str, Param]] = {
    "scene": {
        "description": Param(S, "", doc="free text"),
        "stages": Param(L, list(MECHANICS), choices=STAGES, doc="stages to build, any of " + ", ".join(STAGES)),
        "packing_scene": Param(S, "", doc="shear the packing of this scene (same geometry) instead of packing "
                               "anew; then the scene has no pack stage"),
    },
    "geometry": {
        "length_um": Param(F, 100.0, 5.0, 2000.0, "periodic length L"),
        "thickness_um": Param(F, 45.0, 2.0, 500.0, "target gouge thickness after compaction (sets the grain count)"),
        "d50_um": Param(F, 1.0, 0.01, 1000.0, "median grain diameter"),
        "dmax_over_dmin": Param(F, 2.0, 1.0, 10.0, "size ratio of the uniform diameter distribution"),
        "wall_amplitude_um": Param(F, 0.5, 0.0, 10.0, "amplitude of the sinusoidal wall roughness"),
        "wall_wavelength_um": Param(F, 2.0, 0.5, 100.0, "wavelength of the wall roughness (must divide length_um)"),
        "wall_grain_diameter_um": Param(F, 1.0, 0.1, 10.0, "diameter of the wall spheres"),
        "wall_spacing_um": Param(F, 0.5, 0.05, 10.0, "spacing of the wall spheres along x (< their diameter)"),
        "seed": Param(I, 1, 0, 2**31 - 1, "random seed of the grain sizes and positions"),
    },
    "material": {
        "density_kg_m3": Param(F, 2700.0, 100.0, 20000.0, "grain density"),
        "youngs_modulus_GPa": Param(F, 70.0, 1.0, 1000.0, "Young's modulus (LIGGGHTS hard_particles)"),
        "poisson_ratio": Param(F, 0.25, 0.0, 0.49, "Poisson ratio"),
        "restitution": Param(F, 0.9, 0.05, 1.0, "normal coefficient of restitution (Hertz damping)"),
        "tangential_damping": Param(B, False, doc="viscous damping of sticking contacts (LIGGGHTS tangential_damping)"),
        "heat_sources": Param(S, "all", doc="heat given to the grains: 'coulomb' = SPEC Eq. 1 at sliding contacts "
                              "(+ rolling resistance at its limit) only; 'all' = every dissipation of the contact "
                              "model (Eq. 1, rolling, normal damping, dropped spring energy)", choices=("all", "coulomb")),
        "friction": Param(F, 0.8, 0.0, 5.0, "grain-grain and grain-wall Coulomb friction while shearing"),
        "rolling_friction": Param(F, 0.0, 0.0, 2.0, "epsd2 rolling-resistance coefficient (angularity proxy)"),
        "conductivity_W_per_mK": Param(F, 2.9, 0.01, 1000.0, "bulk thermal conductivity of the grain material"),
        "diffusivity_m2_per_s": Param(F, 1e-6, 1e-9, 1e-2, "bulk thermal diffusivity (c_p = k / (rho alpha))"),
        "initial_temperature_K": Param(F, 300.0, 0.0, 5000.0, "temperature of grains and rock at the start"),
    },
    "loading": {
        "normal_stress_MPa": Param(F, 200.0, 0.1, 5000.0, "normal stress on the upper wall"),
        "velocity_m_per_s": Param(F, 10.0, 1e-4, 1000.0, "sliding velocity of the upper wall in the DEM run"),
        "slip_um": Param(F, 500.0, 0.01, 1e5, "sliding distance of the upper wall"),
    },
    "dem": {
        "timestep_s": Param(F, 5e-11, 1e-15, 1e-6, "DEM time step (at most 0.2 x the smallest grain's Rayleigh time "
                            "and 0.1 x the time of its Hertz contact under the expected force: coupling.dem)"),
        "pack_damping_time_s": Param(F, 1e-8, 1e-12, 1e-3, "relaxation time of the viscous damping during compaction"),
        "pack_chunk_steps": Param(I, 2000, 10, 10**7, "steps between two convergence checks of the compaction"),
        "pack_max_chunks": Param(I, 200, 1, 10**5, "compaction gives up after this many chunks"),
        "pack_strain_rate_tol_per_s": Param(F, 200.0, 1e-6, 1e8, "compaction has converged when |v_y| of the upper wall / thickness is below this"),
        "sample_every_um": Param(F, 5.0, 1e-4, 1e4, "slip between two samples of grains and contacts"),
        "thermo_every_steps": Param(I, 200, 1, 10**7, "steps between two rows of the wall force series"),
        "restart_every_um": Param(F, 100.0, 1e-3, 1e5, "slip between two restart files"),
        "wall_mass_ratio": Param(F, 1.0, 1e-3, 1e3, "mass of each wall / mass of all grains"),
        "wall_damping_time_s": Param(F, 5e-9, 0.0, 1.0, "relaxation time of a viscous damping of the upper wall's vertical motion (0 = none)"),
        "neighbor_skin_d50": Param(F, 0.2, 0.01, 2.0, "neighbour-list skin in units of d50"),
        "ranks": Param(I, 2, 1, 4096, "MPI ranks of the LIGGGHTS runs"),
    },
    "melt": {
        "fraction": Param(F, 0.0, 0.0, 1.0, "phi_m: share of the grains of the central layer that are molten (SPEC 6)"),
        "layer_um": Param(F, 8.0, 0.0, 1e4, "thickness H_m of the central layer, centred between the walls"),
        "seed": Param(I, 1, 0, 2**31 - 1, "random seed of the choice of molten grains"),
        "spheres_across": Param(I, 7, 2, 40, "cluster resolution: lattice spheres across the diameter d50 (one spacing for all clusters)"),
        "lattice_viscosity_Pa_s": Param(F, 0.3, 1e-6, 1e9, "viscosity that sets the bond dashpots through the "
                                        "lattice formula eta = sqrt(3) c / (4 t); the layer's equivalent "
                                        "viscosity is measured (melt_calibration)"),
        "shear_modulus_MPa": Param(F, 50.0, 1e-3, 1e6, "shear modulus of the cluster lattice (bond springs, "
                                   "G = sqrt(3) k / (4 t))"),
        "bulk_modulus_GPa": Param(F, 5.0, 1e-3, 1e4, "bulk modulus of the clusters (springs 2 G plus the "
                                  "area term of each lattice triangle)"),
        "youngs_modulus_GPa": Param(F, 50.0, 0.01, 1000.0, "Young's modulus of the melt spheres' contacts (Hertz, "
                                    "combined per pair: a contact with melt is as soft as the melt)"),
        "poisson_ratio": Param(F, 0.45, 0.0, 0.49, "Poisson ratio of the melt spheres' contacts"),
        "restitution": Param(F, 0.9, 0.05, 1.0, "restitution of every contact with melt (frictionless, no rolling "
                             "resistance)"),
        "contact_radius_factor": Param(F, 2.0, 1.0, 2.0, "contact radius of the melt spheres over half the "
                                       "lattice spacing: 1 = neighbours just touch; above, they overlap "
                                       "(a cluster's own spheres are never in contact) and the outline "
                                       "of a cluster is smoother"),
        "density_scale": Param(F, 1.0, 1.0, 1e4, "mass scaling of the melt spheres only (their inertia; the "
                               "heat capacity stays the grain's): resolves the bond dashpots' time m / c "
                               "at the DEM step (README, 'Melt: density scaling')"),
    },
    "network": {
        "source_scene": Param(S, "", doc="scene whose store the network stages read (e.g. dry_H45)"),
        "k_c_W_per_K": Param(F, 0.0, 0.0, 1e6, "contact conductance; 0 = take it from results/kc_calibration"),
        "calibration_gap_um": Param(F, 30.0, 1.0, 1000.0, "distance between the hot and cold fixed grains (SPEC 4)"),
        "calibration_t_hot_K": Param(F, 1300.0, 0.0, 1e5, "temperature of the hot fixed grains"),
        "calibration_t_cold_K": Param(F, 300.0, 0.0, 1e5, "temperature of the cold fixed grains"),
        "diffusivity_factor": Param(F, 0.7, 0.01, 10.0, "gouge conductivity / bulk conductivity aimed at (SPEC 4 step 3)"),
    },
    "rock": {
        "boundary": Param(S, "fem", doc="wall rock of the thermal_rock pass: 'fem' (2D gmsh + dolfinx rock) or "
                          "'chain' (the reference study's 1D chain of bulk-rock nodes)", choices=("fem", "chain")),
        "compare": Param(L, ["fixed", "chain"], doc="other boundaries run on the same samples for comparison: "
                         "'fixed' (walls held at the initial temperature), 'chain', 'fem'", choices=("fixed", "chain", "fem")),
        "depth_um": Param(F, 0.0, 0.0, 1e6, "rock depth on each side; 0 = depth_factor x sqrt(alpha t_run) of the slowest velocity"),
        "depth_factor": Param(F, 5.0, 1.0, 100.0, "rock depth in diffusion lengths of the slowest velocity (when depth_um = 0)"),
        "h_interface_d50": Param(F, 0.25, 0.01, 10.0, "mesh size at the interface, in d50"),
        "h_far_um": Param(F, 20.0, 0.01, 1e5, "mesh size far from the interface"),
        "grading_fraction": Param(F, 0.5, 0.01, 1.0, "share of the depth over which the size grows from h_interface to h_far"),
        "chain_growth": Param(F, 1.2, 1.0, 3.0, "ratio of two successive spacings of the 1D chain"),
        "xdmf": Param(B, True, doc="write the final rock fields as XDMF (ParaView)"),
        "verify_h_divisions": Param(L, [20, 40, 80], doc="erf half-space check: mesh divisions of the depth (h study)", choices=None),
        "verify_dt_steps": Param(L, [4, 8, 16], doc="erf half-space check: time steps (dt study)", choices=None),
    },
    "thermal": {
        "velocities_m_per_s": Param(L, [0.1, 0.3, 1.0, 3.0, 10.0], doc="physical sliding velocities of the second pass", choices=None),
        "substeps_per_sample": Param(I, 16, 1, 10000, "implicit thermal steps between two network samples "
                                     "(16: within 1 % of 64 on dry_H45, make numerics)"),
        "report_slips_um": Param(L, [100.0, 250.0, 500.0], doc="slips at which profiles and distributions are reported", choices=None),
    },
    "analysis": {
        "slice_thickness_d50": Param(F, 1.0, 0.1, 100.0, "thickness of the horizontal slices of the profiles"),
        "moving_average_um": Param(F, 10.0, 0.0, 1e4, "window of the moving average of friction (slip)"),
        "plateau_from_um": Param(F, 100.0, 0.0, 1e5, "steady state is averaged from this slip to the end"),
        "shear_band_fraction": Param(F, 0.5, 0.01, 0.99, "band = slices whose shear rate exceeds this fraction of the maximum"),
        "maps_at_um": Param(F, 0.0, 0.0, 1e5, "slip of the displacement and melt maps (the sample nearest to it); "
                            "0 = the last sample"),
    },
    # heat conducted inside the DEM run (issue 13; fix heat/friction 'conduct'): through every
    # contact each step, k_c (T_j - T_i), the wall spheres held at the initial temperature.
    # A scene without this section has none of it (its dem.json and scene.json unchanged).
    "inrun": {
        "conduction": Param(B, False, doc="conduct heat through the contacts during the DEM run (SPEC 4 Eq. 2)"),
        "velocity_m_per_s": Param(F, 0.0, 0.0, 1e4, "the physical velocity the run stands for: conduction time "
                                  "= DEM time x loading.velocity / this (heat per unit slip unchanged); 0 = the "
                                  "DEM velocity"),
        "k_c_W_per_K": Param(F, 0.0, 0.0, 1.0, "contact conductance per contact of the slab; 0 = the kc_calibration "
                             "scene's calibrated value (the shear stage then waits for it)"),
        "rock": Param(S, "fixed", doc="the walls in the run: 'fixed' (their spheres held at the initial temperature) "
                      "or 'chain' (the second pass's 1D rock chain under each wall, inside the fix: [rock] "
                      "depth_factor, h_interface_d50, h_far_um, chain_growth; depth from the run's physical "
                      "duration)", choices=("fixed", "chain")),
    },
    # the grains' shape (issue 14): round grains with rolling resistance (the proxy), or clumps
    "grains": {
        "model": Param(S, "round", doc="'round' (discs, the rolling resistance material.rolling_friction standing "
                       "for angularity) or 'clumps' (each grain a rigid clump of overlapping spheres on a random "
                       "convex polygon, the disc's area and mass, no rolling resistance: LIGGGHTS' fix rigid)",
                       choices=("round", "clumps")),
        "clump_spheres": Param(I, 3, 2, 8, "spheres per clump (the polygon's vertices)"),
        "clump_spread": Param(F, 0.5, 0.05, 1.9, "radius of the polygon's circle / the grain's radius (before "
                              "the clump is scaled to the disc's area); of a chain, the distance between "
                              "consecutive spheres / the grain's radius"),
        "clump_sphere_ratio": Param(F, 0.6, 0.1, 1.0, "radius of the spheres / the grain's radius (likewise)"),
        "clump_aspect": Param(F, 1.0, 1.0, 4.0, "the polygon inscribed in an ellipse of the circle's area whose axes "
                              "are in this ratio, turned at random (1: the circle): elongated grains"),
        "clump_layout": Param(S, "polygon", doc="'polygon' (the spheres on a random convex polygon, every two "
                              "overlapping) or 'chain' (the spheres in a row, each clump_spread x R from the one before, "
                              "consecutive ones overlapping: rods, bent at random by up to clump_bend_deg per link)",
                              choices=("polygon", "chain")),
        "clump_bend_deg": Param(F, 0.0, 0.0, 90.0, "chain: each link turned from the one before by a random angle "
                                "within +- this"),
        "clump_seed": Param(I, 1, 0, 2**31 - 1, "random seed of the clumps' shapes"),
    },
    # melting on the fly (SPEC 7), with [inrun] conduction
    "flash": {
        "melting": Param(B, False, doc="melting on the fly (SPEC 7): a grain whose temperature reaches its melting "
                         "point holds there while it takes its latent heat (enthalpy method), then becomes a melt "
                         "cluster of the [melt] model in the run (needs conduction, melt.density_scale = 1)"),
        "melting_point_K": Param(F, 1473.0, 300.0, 5000.0, "melting temperature of the grains"),
        "latent_heat_J_per_kg": Param(F, 3.0e5, 0.0, 1e7, "latent heat of fusion of the grains"),
        "viscosity": Param(S, "vft", doc="the melt's viscosity: 'vft' (the cluster's dashpots follow "
                           "10^(A + B / (T - C)) of its temperature) or 'constant' (melt.lattice_viscosity_Pa_s)",
                           choices=("vft", "constant")),
        # defaults: Hess & Dingwell (1996, Am. Mineral. 81, 1297) for a leucogranitic melt with
        # 1 wt% water: A = -3.545 + 0.833 ln w, B = 9601 - 2368 ln w, C = 195.7 + 32.25 ln w
        "vft_A": Param(F, -3.545, -20.0, 20.0, "VFT law log10 eta = A + B / (T - C), eta in Pa s: A"),
        "vft_B_K": Param(F, 9601.0, 1.0, 1e6, "VFT law: B (K)"),
        "vft_C_K": Param(F, 195.7, 0.0, 3000.0, "VFT law: C (K), below the melting point"),
        "vft_reference_Pa_s": Param(F, 10.0, 1e-6, 1e12, "the viscosity at which the clusters' dashpots are "
                                    "melt.lattice_viscosity_Pa_s (the melt-cluster calibration's 10 Pa s point): "
                                    "dashpot = lattice dashpot x eta(T) / this"),
        "convert_every_steps": Param(I, 1, 1, 10**6, "steps between two checks for grains that have melted"),
        "timestep_before_melt_s": Param(F, 0.0, 0.0, 1e-6, "the DEM step until the first grain has taken all its "
                                        "latent heat (0: dem.timestep_s throughout): a whole multiple of "
                                        "dem.timestep_s within the solid grains' bounds.  The run goes at it in "
                                        "chunks of dem.restart_every_um; the chunk in which a grain becomes ready "
                                        "to melt is run again from its start at dem.timestep_s, which the melt "
                                        "clusters need, and the run goes on at it"),
        "minerals": Param(L, [], doc="the gouge's minerals, names of the mineral table (e.g. quartz, plagioclase, "
                          "k-feldspar, biotite); empty: one material (melting_point_K, latent_heat_J_per_kg, "
                          "[material])", choices=()),
        "mineral_fractions": Param(L, [], doc="the share of the grains of each mineral (by number), summing to 1"),
        "mineral_seed": Param(I, 1, 0, 2**31 - 1, "random seed of the grains' minerals"),
        "mineral_table": Param(S, "", doc="TOML table of the minerals' properties (empty: workflow/minerals.toml, "
                               "every value with its source)"),
    },
    # how the stages run, not what they compute: the ranks of the thermal stage, what a SLURM
    # batch job of each stage asks for (make campaign SCHEDULER=slurm; the ranks of the DEM
    # stages are [dem] ranks, which do change the trajectory).  Not part of scene.json: a
    # change here reruns nothing.
    "cluster": {
        "partition": Param(S, "", doc="SLURM partition of the jobs (empty: the cluster's default)"),
        "account": Param(S, "", doc="SLURM account charged (empty: the user's default)"),
        "time_minutes": Param(I, 240, 1, 10 ** 6, "wall-clock limit of a DEM stage's job (pack, shear)"),
        "other_time_minutes": Param(I, 60, 1, 10 ** 6, "wall-clock limit of every other stage's job"),
        "memory_mb": Param(I, 4000, 100, 10 ** 8, "memory per job (all its ranks)"),
        "study_cpus": Param(I, 2, 1, 4096, "CPUs of a study's job (its runs side by side: numerics-dem, the melt knobs)"),
        "thermal_ranks": Param(I, 1, 1, 4096, "MPI ranks of the thermal stage (the network solved by MUMPS over the "
                               "ranks, the same answer as serial to round-off; 1: the serial native Cholesky)"),
    },
}
#: sections that stay out of scene.json (they change how a stage is run, not what it computes)
RUN_ONLY_SECTIONS = ("cluster",)
#: sections a scene has only when its file gives them (so that the scenes written before them
#: keep their scene.json and dem.json, and their runs stay up to date)
OPTIONAL_SECTIONS = ("inrun", "flash", "grains")


def timestep_bounds(s: dict) -> list[tuple[float, float, str]]:
    """The DEM step's bounds of a scene (a complete one): (share, time, what), the step at
    most share x time: the Rayleigh time of the smallest grain, and the Hertz contact time."""
    from .dem import hertz_time, rayleigh_time
    g = s["geometry"]
    t_r, hz = rayleigh_time(s), hertz_time(s)
    gr = s.get("grains", {})
    if gr.get("model") == "clumps":
        # a clump's spheres are smaller than its grain, and a contact off its centroid's line
        # moves less mass (grains.clump_spheres, clump_spread, clump_sphere_ratio, clump_seed)
        from .clumps import step_factors
        f = step_factors(spheres=gr["clump_spheres"], spread=gr["clump_spread"], sphere_ratio=gr["clump_sphere_ratio"],
                         seed=gr["clump_seed"], aspect=gr.get("clump_aspect", 1.0),
                         layout=gr.get("clump_layout", "polygon"), bend_deg=gr.get("clump_bend_deg", 0.0))
        return [(RAYLEIGH_SHARE, t_r * f["radius"], "the Rayleigh time of the smallest clump's spheres (radius "
                 f"{f['radius']:.3g} x the smallest grain's)"),
                (HERTZ_SHARE, hz["time_s"] * f["hertz"], "the oscillation time of two smallest clumps' Hertz contact "
                 f"(the grains' x {f['hertz']:.3g}: spheres of {f['radius']:.3g} x the grain's radius, effective mass "
                 f"down to {f['mass']:.3g} x the grain's at a contact off the centroid)")]
    return [(RAYLEIGH_SHARE, t_r, "the Rayleigh time of the smallest grain"),
            (HERTZ_SHARE, hz["time_s"], "the oscillation time pi sqrt(m*/k_n) of two smallest grains' Hertz "
             f"contact at the expected overlap {hz['overlap_m'] / (g['d50_um'] * 1e-6):.3g} d50 (force sigma_n "
             f"d50^2 = {hz['force_N']:.3g} N)")]


def timestep_bound(s: dict) -> float:
    """The largest DEM step a scene's validation allows (s): the smallest of its bounds."""
    return min(share * t for share, t, _ in timestep_bounds(s))


def step_factor(s: dict) -> int:
    """How many steps of dem.timestep_s one step before the first melt is (flash.timestep_before_melt_s;
    1 without it): validated to be a whole number."""
    t1 = s.get("flash", {}).get("timestep_before_melt_s", 0.0)
    return int(round(t1 / s["dem"]["timestep_s"])) if t1 > 0 else 1


def _check_step_before_melt(s: dict, path: str) -> None:
    """flash.timestep_before_melt_s: with melting on the fly, a whole multiple k >= 2 of the step,
    within the solid grains' bounds, every output interval a whole number of its steps."""
    from .dem import setup
    fl, dem = s["flash"], s["dem"]
    t1, key = fl["timestep_before_melt_s"], "flash.timestep_before_melt_s"
    if not fl["melting"]:
        _fail(path, key, t1, "needs flash.melting = true (it is the step until the first grain melts)")
    k = t1 / dem["timestep_s"]
    if round(k) < 2 or abs(k - round(k)) > 1e-9 * k:
        _fail(path, key, t1, f"must be a whole multiple (2 or more) of dem.timestep_s = {dem['timestep_s']:g}")
    for share, t, what in timestep_bounds(s):
        if t1 > share * t:
            _fail(path, key, t1, f"must be at most {share:g} x {t:.3g} s = {share * t:.3g} s, {what}: the solid "
                  "grains' step")
    k, d = int(round(k)), setup(s)
    for name, n, scene_key in (("sample", d.nsample, "dem.sample_every_um"), ("restart", d.nrestart, "dem.restart_every_um"),
                               ("wall series", d.nthermo, "dem.thermo_every_steps")):
        if n % k:
            _fail(path, key, t1, f"gives {k} steps of dem.timestep_s per step, which must divide the {name} interval "
                  f"({n} steps, {scene_key}): choose that interval as a multiple of {k} steps")


def _fail(path, key, value, allowed):
    raise SceneError(f"{path}: key '{key}' = {value!r}: {allowed}")


def _check_value(path, key, p: Param, value):
    if p.kind is F:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, key, value, "must be a number")
        value = float(value)
        if not math.isfinite(value):
            _fail(path, key, value, "must be finite")
    elif p.kind is I:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(path, key, value, "must be an integer")
    elif p.kind is S:
        if not isinstance(value, str):
            _fail(path, key, value, "must be a string")
    elif p.kind is B:
        if not isinstance(value, bool):
            _fail(path, key, value, "must be true or false")
    elif p.kind is L and value == [] and p.default == []:
        return []                            # an optional list, left empty
    elif p.kind is L and p.choices == ():
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            _fail(path, key, value, "must be a list of names")
    elif p.kind is L and p.choices is None:
        if (not isinstance(value, list) or not value
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in value)):
            _fail(path, key, value, "must be a non-empty list of positive numbers")
        value = [float(v) for v in value]
    elif p.kind is L:
        if not isinstance(value, list) or not value:
            _fail(path, key, value, f"must be a non-empty list of {', '.join(p.choices)}")
        bad = [v for v in value if v not in p.choices]
        if bad:
            _fail(path, key, value, f"unknown item(s) {bad}; allowed: {', '.join(p.choices)}")
    if p.kind in (F, I):
        if (p.lo is not None and value < p.lo) or (p.hi is not None and value > p.hi):
            _fail(path, key, value, f"must be in [{p.lo:g}, {p.hi:g}] ({p.doc})")
    return value


def validate(raw: dict, path: str) -> dict:
    """Return the scene with defaults, or raise SceneError."""
    out: dict[str, dict] = {}
    for section in raw:
        if section not in SCHEMA:
            _fail(path, section, "[section]", f"unknown section; allowed: {', '.join(SCHEMA)}")
        if not isinstance(raw[section], dict):
            _fail(path, section, raw[section], "must be a [section] table")
    for section, params in SCHEMA.items():
        given = raw.get(section, {})
        for key in given:
            if key not in params:
                _fail(path, f"{section}.{key}", given[key],
                      f"unknown key; allowed in [{section}]: {', '.join(params)}")
        out[section] = {}
        for key, p in params.items():
            value = given.get(key, p.default)
            out[section][key] = _check_value(path, f"{section}.{key}", p, value)
    _cross_checks(out, path)
    return out


def _cross_checks(s: dict, path: str) -> None:
    g, lo, dem, an = s["geometry"], s["loading"], s["dem"], s["analysis"]
    ir, fl = s["inrun"], s["flash"]
    if ir["conduction"] and (s["melt"]["fraction"] > 0 or fl["melting"]) and s["melt"]["density_scale"] != 1.0:
        _fail(path, "melt.density_scale", s["melt"]["density_scale"], "must be 1 with in-run conduction and melt "
              "(inrun.conduction): the melt spheres' masses are their heat capacity m c_p")
    gr = s["grains"]
    if gr["model"] == "clumps":
        if s["material"]["rolling_friction"] != 0.0:
            _fail(path, "material.rolling_friction", s["material"]["rolling_friction"],
                  "must be 0 with grains.model = 'clumps' (a clump resists rolling by its shape)")
        if gr["clump_layout"] == "chain":
            if gr["clump_aspect"] != 1.0:
                _fail(path, "grains.clump_aspect", gr["clump_aspect"], "must be 1 with grains.clump_layout = 'chain' "
                      "(a chain's elongation is its spheres' count and spacing)")
            if not gr["clump_spread"] < 2 * gr["clump_sphere_ratio"]:
                _fail(path, "grains.clump_spread", gr["clump_spread"], f"must be below 2 x grains.clump_sphere_ratio = "
                      f"{2 * gr['clump_sphere_ratio']:g} with grains.clump_layout = 'chain', so that consecutive "
                      "spheres overlap: a clump is one piece")
        elif not gr["clump_spread"] * math.sqrt(gr["clump_aspect"]) < gr["clump_sphere_ratio"]:
            _fail(path, "grains.clump_spread", gr["clump_spread"], f"must be below grains.clump_sphere_ratio = "
                  f"{gr['clump_sphere_ratio']:g} / sqrt(grains.clump_aspect = {gr['clump_aspect']:g}), so that every "
                  "two spheres of a clump overlap (the polygon's vertices are at most 2 x spread x sqrt(aspect) "
                  "apart): a clump is one piece")
        if fl["melting"] and fl["minerals"]:
            _fail(path, "flash.minerals", fl["minerals"], "must be empty with grains.model = 'clumps' (a clump melts "
                  "whole, as one thermal node of the material's c_p, melting point and latent heat; minerals are "
                  "given sphere by sphere)")
    if fl["minerals"]:
        from .minerals import load_table
        try:
            table = load_table(fl["mineral_table"] or None)
        except ValueError as e:
            _fail(path, "flash.mineral_table", fl["mineral_table"], str(e))
        bad = [m for m in fl["minerals"] if m not in table]
        if bad:
            _fail(path, "flash.minerals", fl["minerals"], f"unknown mineral(s) {bad}; the table has: {', '.join(table)}")
        if len(fl["mineral_fractions"]) != len(fl["minerals"]) or abs(sum(fl["mineral_fractions"]) - 1.0) > 1e-9:
            _fail(path, "flash.mineral_fractions", fl["mineral_fractions"],
                  f"must give one positive share per mineral of flash.minerals ({len(fl['minerals'])}), summing to 1")
        if fl["viscosity"] == "vft" and fl["vft_C_K"] + 10.0 >= min(table[m]["melting_point_K"] for m in fl["minerals"]):
            _fail(path, "flash.vft_C_K", fl["vft_C_K"], "must be more than 10 K below every mineral's melting point")
    if fl["melting"]:
        if not ir["conduction"]:
            _fail(path, "flash.melting", True, "needs inrun.conduction = true (the temperatures are the run's)")
        if fl["viscosity"] == "vft" and fl["vft_C_K"] + 10.0 >= fl["melting_point_K"]:
            _fail(path, "flash.vft_C_K", fl["vft_C_K"], f"must be more than 10 K below flash.melting_point_K = "
                  f"{fl['melting_point_K']:g} (the law diverges at C)")
        if s["material"]["heat_sources"] != "all":
            _fail(path, "material.heat_sources", s["material"]["heat_sources"],
                  "must be 'all' with flash.melting: a molten grain's heat is every dissipation of its cluster")
    if fl["timestep_before_melt_s"] > 0:
        _check_step_before_melt(s, path)
    waves = g["length_um"] / g["wall_wavelength_um"]
    if abs(waves - round(waves)) > 1e-9:
        _fail(path, "geometry.wall_wavelength_um", g["wall_wavelength_um"],
              f"must divide geometry.length_um = {g['length_um']:g} a whole number of times")
    if g["wall_spacing_um"] >= g["wall_grain_diameter_um"]:
        _fail(path, "geometry.wall_spacing_um", g["wall_spacing_um"],
              f"must be below geometry.wall_grain_diameter_um = {g['wall_grain_diameter_um']:g} so the wall is closed")
    if g["thickness_um"] < 2 * g["d50_um"]:
        _fail(path, "geometry.thickness_um", g["thickness_um"], "must be at least 2 d50")
    if an["plateau_from_um"] >= lo["slip_um"] and "analyse" in s["scene"]["stages"]:
        _fail(path, "analysis.plateau_from_um", an["plateau_from_um"],
              f"must be below loading.slip_um = {lo['slip_um']:g}")
    if dem["sample_every_um"] > lo["slip_um"]:
        _fail(path, "dem.sample_every_um", dem["sample_every_um"],
              f"must not exceed loading.slip_um = {lo['slip_um']:g}")
    for share, t, what in timestep_bounds(s):
        if dem["timestep_s"] > share * t:
            _fail(path, "dem.timestep_s", dem["timestep_s"],
                  f"must be at most {share:g} x {t:.3g} s = {share * t:.3g} s, {what} (geometry.d50_um, "
                  "geometry.dmax_over_dmin, material.density_kg_m3, material.youngs_modulus_GPa, "
                  "material.poisson_ratio, loading.normal_stress_MPa"
                  + (", grains.clump_spheres, clump_spread, clump_sphere_ratio" if s["grains"]["model"] == "clumps" else "")
                  + "): the step would not resolve it")
    from .dem import setup as dem_setup
    d = dem_setup(s)
    if d.nrestart % d.nthermo and d.nrestart < d.nsteps:
        _fail(path, "dem.restart_every_um", dem["restart_every_um"],
              f"gives {d.nrestart} steps of dem.timestep_s = {dem['timestep_s']:g} s, not a whole number of the wall "
              f"series' {d.nthermo} (dem.thermo_every_steps): a run resumed from a restart needs the wall row there")
    mt = s["melt"]
    if mt["fraction"] > 0 or fl["melting"]:
        if mt["fraction"] > 0 and s["material"]["heat_sources"] != "all":
            _fail(path, "material.heat_sources", s["material"]["heat_sources"],
                  f"must be 'all' with melt.fraction = {mt['fraction']:g}: a molten grain's heat is every "
                  "dissipation of its cluster")
        if mt["fraction"] > 0 and (mt["layer_um"] <= 0 or mt["layer_um"] > g["thickness_um"]):
            _fail(path, "melt.layer_um", mt["layer_um"],
                  f"must be in (0, geometry.thickness_um = {g['thickness_um']:g}] with melt.fraction > 0")
        if mt["bulk_modulus_GPa"] * 1e3 < 2 * mt["shear_modulus_MPa"]:
            _fail(path, "melt.bulk_modulus_GPa", mt["bulk_modulus_GPa"],
                  f"must be at least 2 x melt.shear_modulus_MPa = {2 * mt['shear_modulus_MPa'] / 1e3:g} GPa "
                  "(the springs' own bulk modulus)")
        # density scaling must leave the melt layer viscous: its Reynolds number with the
        # scaled density, the wall's velocity across the layer and SPEC 6's melt viscosity
        re = (mt["density_scale"] * s["material"]["density_kg_m3"] * lo["velocity_m_per_s"]
              * mt["layer_um"] * 1e-6 / MELT_VISCOSITY_PA_S)
        if re > MELT_REYNOLDS_MAX:
            _fail(path, "melt.density_scale", mt["density_scale"],
                  f"gives the melt layer a Reynolds number rho V H_m / eta = {re:.3g} (scaled density, "
                  f"loading.velocity_m_per_s = {lo['velocity_m_per_s']:g}, melt.layer_um = {mt['layer_um']:g}, "
                  f"eta = {MELT_VISCOSITY_PA_S:g} Pa s, SPEC 6's melt): it must stay at most "
                  f"{MELT_REYNOLDS_MAX:g} (a viscous layer); lower the scaling")
        from .melt import stable_timestep
        bound = stable_timestep(s, g["d50_um"] * 1e-6)
        if dem["timestep_s"] > MELT_STEP_SAFETY * bound:
            _fail(path, "dem.timestep_s", dem["timestep_s"],
                  f"must be at most {MELT_STEP_SAFETY:g} x {bound:.3g} s, the stability bound of the melt clusters' "
                  f"springs and area terms (melt.bulk_modulus_GPa = {mt['bulk_modulus_GPa']:g}, "
                  f"melt.spheres_across = {mt['spheres_across']}): lower the step or the bulk modulus")
        from .melt import rayleigh_time
        t_r = rayleigh_time(s, g["d50_um"] * 1e-6)
        if dem["timestep_s"] > MELT_RAYLEIGH_SHARE * t_r:
            _fail(path, "dem.timestep_s", dem["timestep_s"],
                  f"must be at most {MELT_RAYLEIGH_SHARE:g} x {t_r:.3g} s, the Rayleigh time of a melt sphere "
                  f"(melt.youngs_modulus_GPa = {mt['youngs_modulus_GPa']:g}, melt.spheres_across = "
                  f"{mt['spheres_across']}, melt.density_scale = {mt['density_scale']:g}): at 0.145 x a partly "
                  "molten layer created energy at its melt contacts; lower the step or scale the density")
    stages = s["scene"]["stages"]
    order = [st for st in STAGES if st in stages]
    if order != stages:
        _fail(path, "scene.stages", stages, f"must be in pipeline order {', '.join(STAGES)}")
    pk = s["scene"]["packing_scene"]
    if pk:
        if "pack" in stages:
            _fail(path, "scene.stages", stages, f"must not list 'pack' with scene.packing_scene = {pk!r}")
        other = Path(path).parent / f"{pk}.toml"
        if not other.exists():
            _fail(path, "scene.packing_scene", pk, f"no scene file {other}")
        theirs = load_scene(other)
        if theirs["geometry"] != g or theirs["scene"]["packing_scene"]:
            _fail(path, "scene.packing_scene", pk, f"must be a scene that packs the same [geometry] (see {other})")
    for st in stages:
        if st in MECHANICS:
            need = [n for n in MECHANICS[:MECHANICS.index(st)] if not (pk and n == "pack")]
            missing = [n for n in need if n not in stages]
            if missing:
                _fail(path, "scene.stages", stages, f"stage '{st}' needs {', '.join(missing)}")
    if any(st in NETWORK for st in stages):
        src = s["network"]["source_scene"]
        if not src:
            _fail(path, "network.source_scene", src, "a scene with network stages must name the scene whose store it reads")
        if not (Path(path).parent / f"{src}.toml").exists():
            _fail(path, "network.source_scene", src, f"no scene file {Path(path).parent / (src + '.toml')}")


def load_scene(path) -> dict:
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    scene = validate(raw, str(path))
    for section in RUN_ONLY_SECTIONS:
        scene.pop(section)
    for section in OPTIONAL_SECTIONS:
        if section not in raw:
            scene.pop(section)
    scene["name"] = path.stem
    return scene


def load_cluster(path) -> dict:
    """The scene's [cluster] section (defaults filled in), validated with the whole scene."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except (FileNotFoundError, tomllib.TOMLDecodeError):
        load_scene(path)                      # raises the SceneError that names the problem
        raise
    return validate(raw, str(path))["cluster"]


def dem_part(scene: dict) -> dict:
    """The part of a validated scene the DEM stages read (``DEM_SECTIONS``, and [inrun] when
    the scene has it)."""
    part = {"name": scene["name"], **{k: scene[k] for k in DEM_SECTIONS + OPTIONAL_SECTIONS if k in scene}}
    if scene.get("inrun", {}).get("rock") == "chain":
        part["rock"] = scene["rock"]           # the rock chain inside the run (inrun.rock)
    return part


def write_json(path, data) -> None:
    """Write JSON atomically (temporary name, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    tmp.replace(path)


def read_json(path) -> dict:
    return json.loads(Path(path).read_text())
