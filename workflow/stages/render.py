"""Stage `render`: PNG figures of a run (off-screen).  store.h5 + analysis.h5 ->
figures/*.png and figures/index.json (written last)."""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import render, stage
from coupling.geometry import GRAIN
from coupling.scene import write_json
from coupling.store import Store


def run(args):
    scene = stage.load(args)
    out = Path(args.out)
    folder = out.parent
    folder.mkdir(parents=True, exist_ok=True)
    name = scene["name"]
    files = []
    with Store(args.store) as st, h5py.File(args.analysis) as an:
        g = st.type == GRAIN
        last = st.steps.size - 1
        smp = st.sample(last, "x", "y")
        walls = (smp["x"][~g], smp["y"][~g], st.radius[~g])
        # the maps' sample (analysis.maps_at_um; analyses of earlier versions: the last one)
        gr = an["grains"]
        k_map = int(gr.attrs.get("map_sample", last))
        mp = st.sample(k_map, "x", "y")
        map_walls = (mp["x"][~g], mp["y"][~g], st.radius[~g])
        disp = (gr["map_displacement_x_m"][()] if "map_displacement_x_m" in gr else gr["displacement_x_m"][()]) / 1e-6
        at = f"at {gr.attrs['map_slip_um']:.0f} um of slip" if "map_slip_um" in gr.attrs else "final"
        files.append(render.grain_map(folder / "grains_displacement.png", mp["x"][g], mp["y"][g],
                                      st.radius[g], disp[g], label="x displacement (um)", walls=map_walls,
                                      cmap="coolwarm", title=f"{name}: horizontal displacement {at}"))
        phi = an["grains/local_solid_fraction"][()]
        files.append(render.grain_map(folder / "grains_solid_fraction.png", smp["x"][g], smp["y"][g],
                                      st.radius[g], phi[g], label="local solid fraction", walls=walls,
                                      clim=(0.6, 1.0), title=f"{name}: local solid fraction (Voronoi)"))
        if "T_adiabatic_K" in an["grains"]:
            t_ad = an["grains/T_adiabatic_K"][()]
            files.append(render.grain_map(folder / "grains_T_adiabatic.png", smp["x"][g], smp["y"][g],
                                          st.radius[g], t_ad[-1], label="adiabatic T (K)", walls=walls,
                                          cmap="inferno", title=f"{name}: adiabatic temperature at the final slip"))
        if st.molten.any():
            # SPEC 6: where the melt is (molten grains 1, solid 0), at the final slip
            files.append(render.grain_map(folder / "grains_molten.png", mp["x"][g], mp["y"][g],
                                          st.radius[g], st.molten[g].astype(float), label="molten (1) / solid (0)",
                                          walls=map_walls, cmap="coolwarm", clim=(0.0, 1.0),
                                          title=f"{name}: molten grains {at} (phi_m = "
                                                f"{scene['melt']['fraction']:.0%} of the central "
                                                f"{scene['melt']['layer_um']:g} um)"))
        fr, pr = an["friction"], an["profiles"]
        mu = fr["mu"][()]
        slip = fr["slip_m"][()]
        plateau_from = scene["analysis"]["plateau_from_um"] * 1e-6
        files.append(render.friction_curves(folder / "friction.png", slip, mu, fr["mu_moving_average"][()],
                                            fr["dilation_m"][()], mu_steady=float(mu[slip >= plateau_from].mean()),
                                            plateau_from=plateau_from, title=name))
        c = pr["centres_m"][()]
        locus, width = an.attrs["band_locus_m"], an.attrs["band_width_m"]
        pa = pr.attrs
        zone = (pa["accommodation_zone_lo_m"], pa["accommodation_zone_hi_m"]) if "accommodation_zone_lo_m" in pa else None
        surf_p = (pa["y_bottom_plateau_m"], pa["y_top_plateau_m"]) if "y_top_plateau_m" in pa else None
        files.append(render.plateau_profiles(folder / "profiles.png", c, pr["vx_plateau_m_per_s"][()],
                                             pr["shear_rate_plateau_per_s"][()], pr["solid_fraction_plateau"][()],
                                             locus - width / 2, locus + width / 2, zone=zone, surfaces=surf_p,
                                             title=name))
        sslip = pr["sample_slip_m"][()]
        surfaces = (sslip, pr["y_bottom_surface_m"][()], pr["y_top_surface_m"][()]) if "y_top_surface_m" in pr else None
        if "shear_rate_displacement_per_s" in pr:
            # the rate of the mean flow between samples (the dump velocities' rate is that of
            # the grains' rattling); the profiles stop at the walls' surfaces
            rate_map = ("shear rate between samples (1/s)",
                        (np.abs(pr["shear_rate_displacement_per_s"][()]), "magma", pr["interval_slip_m"][()]))
        else:
            rate_map = ("shear rate (1/s)", (np.abs(pr["shear_rate_per_s"][()]), "magma"))
        files.append(render.profile_maps(folder / "profiles_vs_slip.png", sslip, c, dict([
            ("vx (m/s)", (pr["vx_m_per_s"][()], "viridis")), rate_map,
            ("solid fraction", (pr["solid_fraction"][()], "cividis"))]), surfaces=surfaces, title=name))
        if "T_adiabatic_K" in pr:
            files.append(render.profile_maps(folder / "T_adiabatic_vs_slip.png", pr["sample_slip_m"][()], c, {
                "adiabatic T, slice mean (K)": (pr["T_adiabatic_K"][()], "inferno")}, surfaces=surfaces, title=name))
    write_json(out, {"figures": [p.name for p in files]})
    return {"figures": len(files)}


def add_args(p):
    p.add_argument("--store", required=True)
    p.add_argument("--analysis", required=True)
    p.add_argument("--out", required=True, help="figures/index.json")


if __name__ == "__main__":
    sys.exit(stage.main("render", run, description=__doc__, add_args=add_args))
