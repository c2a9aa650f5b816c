"""Stage `analyse`: friction (raw, moving average, peak, plateau), dilation, horizontally
averaged profiles of velocity, shear rate and solid fraction over time, shear band,
displacement and local solid fraction of each grain.
scene.json + store.h5 -> analysis.h5 + analyse.json."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import h5py
import numpy as np

from coupling import analysis as an, energy as en, flash, material, melt, stage
from coupling.geometry import CONTACT_GRAINS, GRAIN, WALL_BOTTOM, WALL_TOP
from coupling.store import Store

UM = 1e-6



def _num(v) -> float | None:
    """6 significant digits; None for a value not recorded (NaN), which JSON cannot hold."""
    v = float(v)
    return float(f"{v:.6g}") if np.isfinite(v) else None

#: the plateau's mean normal stress on the upper wall may differ from the imposed one by this
#: share (the dry and extreme scenes: 0.5 % at most); friction is the shear stress over the
#: imposed normal stress, so beyond it mu would be a wrong number
NORMAL_STRESS_TOL = 0.1


def check_normal_stress(w: dict, plateau_rows, sigma: float, plateau_from_um: float, store) -> None:
    """Refuses a run whose upper wall did not carry its load over the plateau: it lost contact
    with the gouge (no contact force over a block of the wall series), or the gouge is not at
    the imposed normal stress (e.g. sheared from a packing made at another stress)."""
    fy = np.asarray(w["normal_stress_Pa"])
    # the block means over every step between two rows of the wall series (a block without
    # any contact force: the wall was off the gouge all through it)
    block = np.asarray(w["fy_on_top_mean_N"]) if "fy_on_top_mean_N" in w else fy
    lost = np.nonzero(block <= 0.0)[0]
    if lost.size:
        raise stage.StageError(
            f"{store}: the upper wall lost contact with the gouge: no contact force on it over "
            f"{lost.size} of {fy.size} blocks of the wall series, the first at slip "
            f"{w['slip_m'][lost[0]] / UM:.3g} um; mu and the profiles would be wrong numbers")
    if not np.any(plateau_rows):
        return
    mean = float(np.mean(fy[plateau_rows]))
    if abs(mean / sigma - 1.0) > NORMAL_STRESS_TOL:
        raise stage.StageError(
            f"{store}: the gouge is not at its normal stress: {mean / 1e6:.4g} MPa on the upper wall over the "
            f"plateau (slip >= analysis.plateau_from_um = {plateau_from_um:g} um), against loading.normal_stress_MPa "
            f"= {sigma / 1e6:.4g}; allowed within {NORMAL_STRESS_TOL:.0%}. mu (the shear stress over the imposed "
            "normal stress) would be a wrong number: run longer, start the plateau later, or pack at this stress")


def run(args):
    scene = stage.load(args)
    A = scene["analysis"]
    with Store(args.store) as st:
        L, t = st.attrs["length_m"], st.attrs["slab_thickness_m"]
        d50, rho = st.attrs["d50_m"], st.attrs["density_kg_m3"]
        sigma = st.attrs["normal_stress_imposed_Pa"]
        w = st.wall()
        slip = w["slip_m"]
        mu = w["shear_stress_Pa"] / sigma
        fr = an.friction_stats(slip, mu, window=A["moving_average_um"] * UM,
                               plateau_from=A["plateau_from_um"] * UM)
        plateau_rows = slip >= A["plateau_from_um"] * UM
        check_normal_stress(w, plateau_rows, sigma, A["plateau_from_um"], args.store)
        g = st.grains
        r = st.radius
        y = st.field("y")
        xu = st.field("xu")
        vx = st.field("vx")
        rw = r[st.type == WALL_BOTTOM].mean()
        y_bot = y[:, st.type == WALL_BOTTOM].mean(axis=1) + rw      # mean surfaces
        y_top = y[:, st.type == WALL_TOP].mean(axis=1) - r[st.type == WALL_TOP].mean()
        dy = A["slice_thickness_d50"] * d50
        nsl = int(np.ceil((y_top.max() - y_bot.min()) / dy))
        edges = y_bot.min() + dy * np.arange(nsl + 1)
        centres = 0.5 * (edges[1:] + edges[:-1])
        ns = st.steps.size
        # profiles stop at the walls' surfaces: a slice outside the gouge of a sample is NaN
        gouge = an.in_gouge(centres, y_bot, y_top)                   # (samples, slices)
        vxp = np.full((ns, nsl), np.nan)
        phip = np.full((ns, nsl), np.nan)
        # molten grains: their spheres' area (each sphere's share of its grain's), not a disc
        # at the cluster's centre (a sheared cluster is no disc)
        spheres = st.f["spheres"] if "spheres" in st.f and "ring_area_m2" in st.f["spheres"] else None
        solid = g & ~st.molten if spheres is not None else g
        if spheres is not None:
            triangles, ring_area = spheres["triangles"][()], spheres["ring_area_m2"][()]
        # coordination: distinct grain pairs in contact per sample (one node per grain: a
        # clump's spheres, a cluster's spheres are their grain's); compacted = the first sample
        coord, n_grains = np.empty(ns), int(g.sum())
        cols, off = st.contact_columns(("id1", "id2", "kind")), st.offsets     # one read per column
        for k in range(ns):
            c = {key: v[off[k]:off[k + 1]] for key, v in cols.items()}
            on = c["kind"] == CONTACT_GRAINS
            coord[k] = an.coordination(c["id1"][on], c["id2"][on], n_grains)
            vxp[k] = np.where(gouge[k], an.slice_mean(y[k, g], vx[k, g], st.mass[g], edges), np.nan)
            phi_k = an.solid_fraction_profile(y[k, solid], r[solid], edges, L)
            if spheres is not None:
                # the molten grains' area: their lattice triangles' (a sheared cluster is no
                # disc, and its spheres overlap where the lattice is compressed)
                ys = spheres["y"][k]
                idx = np.searchsorted(edges, ys, side="right") - 1
                ok = (idx >= 0) & (idx < nsl)
                ring = np.bincount(idx[ok], weights=ring_area[ok], minlength=nsl)
                phi_k = (phi_k + an.triangle_area_profile(spheres["x"][k], ys, triangles, 1.0, edges, L)
                         + ring / (np.diff(edges) * L))
            phip[k] = np.where(gouge[k], phi_k, np.nan)
        rate = np.array([an.shear_rate(centres, v) for v in vxp])
        v_top = st.attrs["velocity_m_per_s"]
        # slip of each sample (the wall series has no row at step 0, where the slip is 0)
        sample_slip = np.interp(st.steps, np.concatenate([[0], w["step"]]), np.concatenate([[0.0], slip]))
        plateau = sample_slip >= A["plateau_from_um"] * UM
        if not plateau.any():
            raise stage.StageError(f"no sample at slip >= analysis.plateau_from_um = {A['plateau_from_um']}")
        y_bot_p, y_top_p = float(y_bot[plateau].mean()), float(y_top[plateau].mean())
        inside = an.in_gouge(centres, y_bot_p, y_top_p)             # gouge of the plateau mean
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # slices empty in every sample
            vx_mean = np.where(inside, np.nanmean(vxp[plateau], axis=0), np.nan)
            phi_mean = np.where(inside, np.nanmean(phip[plateau], axis=0), np.nan)
        rate_mean = an.shear_rate(centres, vx_mean)
        band = an.shear_band(centres, rate_mean, A["shear_band_fraction"])
        inertial = an.inertial_number(band["rate_mean_per_s"], d50, rho, sigma)
        # -- accommodation zone (plateau-mean dump velocities, closed by the walls) ---------
        zone = an.accommodation_zone(centres, vx_mean, v_top, y_bot_p, y_top_p)
        # -- instantaneous band and peak rate: velocity from the displacements between samples
        times = st.steps * st.attrs["timestep_s"]
        vx_disp = an.displacement_velocity_profiles(xu[:, g], y[:, g], st.mass[g], times, edges, y_bot, y_top)
        rate_disp = np.array([an.shear_rate(centres, v) for v in vx_disp]).reshape(vx_disp.shape)
        inst = an.instantaneous_bands(rate_disp, np.diff(edges), A["shear_band_fraction"])
        interval_slip = 0.5 * (sample_slip[1:] + sample_slip[:-1])
        plateau_int = sample_slip[:-1] >= A["plateau_from_um"] * UM      # intervals starting on the plateau
        if not plateau_int.any():
            raise stage.StageError("no interval between two samples on the plateau "
                                   f"(analysis.plateau_from_um = {A['plateau_from_um']})")
        inst_band = float(np.nanmedian(inst["width_m"][plateau_int]))
        inst_peak = float(np.nanmedian(inst["peak_per_s"][plateau_int]))
        # -- grains that did not move with the shear: displacement relative to the lower wall
        bottom, top = st.type == WALL_BOTTOM, st.type == WALL_TOP
        d_bot = float(np.mean(xu[-1, bottom] - xu[0, bottom]))
        slip_samples = float(np.mean(xu[-1, top] - xu[0, top])) - d_bot
        disp = xu[-1] - xu[0]
        undeformed = an.undeformed_fraction(y[-1, g], disp[g] - d_bot, st.mass[g], edges,
                                            float(y_bot[-1]), float(y_top[-1]), slip_samples)
        # the same measure relative to the upper wall: the part of the gouge carried with it
        undeformed_upper = an.undeformed_fraction(y[-1, g], disp[g] - d_bot - slip_samples, st.mass[g], edges,
                                                  float(y_bot[-1]), float(y_top[-1]), slip_samples)
        x_last = st.sample(ns - 1, "x")["x"]
        phi_local = an.local_solid_fraction(x_last, y[-1], r, L, mask=g)
        thickness = y_top - y_bot
        # -- heat created in the DEM run: energy audit and adiabatic temperatures ------------
        mat = scene["material"]
        cp = material.specific_heat(mat)
        dt = st.attrs["timestep_s"]
        k_a, k_b = int(np.argmax(plateau)), ns - 1
        if "contact_elastic_J" in st.f["samples"]:
            # the atoms' own contacts (a melt cluster's spheres included), summed by the store
            e_series = st.f["samples/contact_elastic_J"][()]
            e_el = {k: float(e_series[k]) for k in sorted({0, k_a, k_b})}
        else:
            e_el = {k: en.hertz_elastic_energy(c["fn"], c["overlap"])
                    for k, c in ((k_, st.contacts(k_)) for k_ in sorted({0, k_a, k_b}))}
        # the audit ends at the last sample, whose elastic energy it takes: a run whose last
        # steps follow its last sample (a slip that is no whole number of samples) would
        # otherwise pair the end of the wall series with an earlier elastic energy
        upto = w["step"] <= st.steps[k_b]
        rows = (w["step"] >= st.steps[k_a]) & upto
        requested = mat.get("heat_sources", "coulomb")      # scene.json of the first version: coulomb
        sources = en.heat_sources_of_run(requested, w)
        if sources != requested:
            print("[analyse] the store has no W_dissipated_J (a run of the first version, whose grains "
                  "got the Coulomb heat only): auditing the 'coulomb' heat", file=sys.stderr)
        q_series = en.grain_heat(w, sources)
        aud = en.audit(w, dt, rows, e_el[k_a], e_el[k_b], heat=sources)
        # SPEC 6: the dissipated power over the plateau as friction coefficients, F = (W_c + W_v)
        # / (sigma_n V) = (W_c + W_v) / (sigma_n L t slip); the Coulomb part W_c at the contacts
        # of solid grains, the viscous part W_v in the melt (its dashpots and its contacts)
        rows_idx = np.nonzero(rows)[0]
        work_scale = sigma * L * t * float(slip[rows_idx[-1]] - slip[rows_idx[0]])
        f_c, f_v = aud["W_c_J"] / work_scale, aud["W_v_J"] / work_scale
        # SPEC 6 calibration: the melt layer's equivalent viscosity, the plateau's mean shear
        # stress over the mean shear rate of the molten grains (their velocities between samples
        # against their height)
        eta_eq, melt_rate = None, None
        if st.molten.sum() >= 3:
            melt_rates = an.layer_shear_rate(xu, y, st.mass, times, st.molten, plateau_int)
            melt_rate = float(np.mean(melt_rates))
            eta_eq = float(np.mean(w["shear_stress_Pa"][plateau_rows])) / melt_rate
            re = melt.reynolds_numbers(scene, eta_eq, melt_rate)
        if st.steps[0] == 0:
            # from the start: the store's first sample is step 0 (the compacted packing, at rest)
            s0 = st.sample(0, "vx", "vy", "omegaz")
            md = st.dynamic_mass[g]
            ke0 = float(np.sum(0.5 * md * (s0["vx"][g] ** 2 + s0["vy"][g] ** 2)
                               + 0.5 * material.inertia(md, r[g]) * s0["omegaz"][g] ** 2))
            whole = en.audit_whole_run({k_: np.asarray(v_)[upto] for k_, v_ in w.items()}, dt, e_el[0], e_el[k_b],
                                       heat=sources, ke_start=ke0)
            whole_from = "step 0"
        else:
            print(f"[analyse] the store's first sample is at step {st.steps[0]}, not 0: the whole-run "
                  "audit starts there", file=sys.stderr)
            whole = en.audit(w, dt, (w["step"] >= st.steps[0]) & upto, e_el[0], e_el[k_b], heat=sources)
            whole_from = f"step {int(st.steps[0])}"
        heat = st.field("heat_J")
        t_ad = en.adiabatic_temperature(heat[:, g], st.mass[g], cp, mat["initial_temperature_K"])
        t_prof = np.array([np.where(gouge[k], an.slice_mean(y[k, g], t_ad[k], st.mass[g], edges), np.nan)
                           for k in range(ns)])
        print(f"[analyse] energy audit over the plateau ({sources} heat): heat created Q = {aud['Q_J']:.4e} J "
              f"(sliding {aud['W_slide_J']:.4e}, rolling {aud['W_roll_J']:.4e}, normal damping "
              f"{aud['W_damp_J']:.4e}, other {aud['W_other_J']:.4e}); wall work "
              f"{aud['W_wall_J']:.4e} J, dKE {aud['dKE_J']:.3e}, dE_el {aud['dE_elastic_J']:.3e}; "
              f"relative error {aud['rel_error']:+.4f} (Eq. 1 + rolling alone: "
              f"{aud['rel_error_coulomb']:+.4f}); whole run from {whole_from}: {whole['rel_error']:+.2e}",
              file=sys.stderr)
        print(f"[analyse] accommodation zone {zone['width_m'] / UM:.3f} um, instantaneous band "
              f"{inst_band / UM:.3f} um, peak rate {inst_peak:.3e} 1/s, undeformed fraction {undeformed:.3f}",
              file=sys.stderr)
        with stage.atomic_file(Path(args.out)) as tmp, h5py.File(tmp, "w") as f:
            f.attrs.update(units="SI", mu_definition="shear stress / imposed normal stress on the upper wall")
            fg = f.create_group("friction")
            for k_, v_ in (("slip_m", slip), ("mu", mu), ("mu_moving_average", fr["moving_average"]),
                           ("dilation_m", an.dilation(w["y_top_m"]))):
                fg.create_dataset(k_, data=v_)
            pg = f.create_group("profiles")
            for k_, v_ in (("centres_m", centres), ("edges_m", edges), ("sample_slip_m", sample_slip),
                           ("vx_m_per_s", vxp), ("shear_rate_per_s", rate), ("solid_fraction", phip),
                           ("vx_plateau_m_per_s", vx_mean), ("shear_rate_plateau_per_s", rate_mean),
                           ("solid_fraction_plateau", phi_mean),
                           ("thickness_m", thickness), ("y_bottom_surface_m", y_bot), ("y_top_surface_m", y_top),
                           ("interval_slip_m", interval_slip), ("vx_displacement_m_per_s", vx_disp),
                           ("shear_rate_displacement_per_s", rate_disp),
                           ("instantaneous_band_m", inst["width_m"]),
                           ("instantaneous_peak_rate_per_s", inst["peak_per_s"]),
                           ("interval_on_plateau", plateau_int)):
                pg.create_dataset(k_, data=v_)
            pg.attrs.update(
                slices="horizontal slices of analysis.slice_thickness_d50 x d50; a slice whose centre is not "
                       "strictly between the walls' surfaces (mean centre of each wall's atoms -/+ their mean "
                       "radius) is NaN",
                vx_displacement="per interval between consecutive samples: grains' x displacement / time, "
                                "in the slice of their mean height",
                y_bottom_plateau_m=y_bot_p, y_top_plateau_m=y_top_p, velocity_m_per_s=v_top,
                accommodation_zone_lo_m=zone["lo_m"], accommodation_zone_hi_m=zone["hi_m"],
                accommodation_zone_m=zone["width_m"], instantaneous_band_median_m=inst_band,
                max_shear_rate_median_per_s=inst_peak, undeformed_fraction=undeformed,
                undeformed_fraction_upper=undeformed_upper,
                scene=scene["name"])
            gg = f.create_group("grains")
            gg.create_dataset("displacement_x_m", data=disp)
            # the maps' sample (analysis.maps_at_um, e.g. 200 um for the melt campaign)
            at_um = A.get("maps_at_um", 0.0)        # scene.json of earlier versions: the last sample
            k_map = ns - 1 if at_um <= 0 else int(np.argmin(np.abs(sample_slip - at_um * UM)))
            gg.create_dataset("map_displacement_x_m", data=xu[k_map] - xu[0])
            gg.attrs.update(map_sample=k_map, map_slip_um=float(sample_slip[k_map] / UM))
            gg.create_dataset("local_solid_fraction", data=phi_local)
            gg.create_dataset("is_grain", data=g)
            gg.create_dataset("T_adiabatic_K", data=t_ad, compression="gzip")
            pg.create_dataset("T_adiabatic_K", data=t_prof)
            pg.create_dataset("coordination", data=coord)
            pg["coordination"].attrs["definition"] = ("2 N_pairs / N_grains per sample: distinct grain pairs in "
                                                      "contact, walls left out, rattlers counted")
            eg = f.create_group("energy")
            for k_, v_ in aud.items():
                eg.attrs[k_] = v_
            eg.create_dataset("W_wall_J", data=en.cumulative_wall_work(w["step"], w["P_wall_mean_W"], st.attrs["timestep_s"]))
            eg.create_dataset("Q_J", data=q_series)          # the heat the grains got (heat_sources)
            eg.attrs["heat_sources"] = sources
            eg.create_dataset("slip_m", data=slip)
            f.attrs["c_p_J_per_kgK"] = cp
            f.attrs.update(band_locus_m=band["locus_m"], band_width_m=band["width_m"])
            flash_keys = {}
            if st.attrs.get("melting_on_the_fly"):
                # melting on the fly: melt fraction, temperatures and the heat split against slip
                fs = flash.series(st, scene)
                fg_ = f.create_group("flash")
                for k_, v_ in fs.items():
                    fg_.create_dataset(k_, data=v_, compression="gzip" if np.ndim(v_) > 1 else None)
                fg_.create_dataset("molten_profile", data=np.array(
                    [np.where(gouge[k], an.slice_mean(y[k, g], fs["molten"][k].astype(float), st.mass[g], edges),
                              np.nan) for k in range(ns)]))
                flash_keys = flash.summary(st, scene, fs, slip, mu)
                print(f"[analyse] melting on the fly: first melt at {flash_keys['slip_first_melt_um']} um, melt "
                      f"fraction {flash_keys['melt_fraction_final']:.4f} at the end, T_max {flash_keys['T_max_K']} K",
                      file=sys.stderr)
    return {
        "mu_peak": round(fr["mu_peak"], 4), "slip_at_peak_um": round(fr["slip_at_peak_m"] / UM, 2),
        "mu_steady": round(fr["mu_steady"], 4), "mu_steady_std": round(fr["mu_steady_std"], 4),
        "mu_steady_std_moving_average": round(fr["mu_steady_std_of_moving_average"], 4),
        "weakening_distance_um": round(fr["weakening_distance_m"] / UM, 2),
        "shear_band_width_um": round(band["width_m"] / UM, 3),
        "shear_band_locus_um": round((band["locus_m"] - np.mean(y_bot)) / UM, 3),
        "shear_rate_band_per_s": round(band["rate_mean_per_s"], 1),
        "inertial_number": float(f"{inertial:.4g}"),
        "accommodation_zone_um": round(zone["width_m"] / UM, 3),
        "instantaneous_band_um": round(inst_band / UM, 3),
        "max_shear_rate_per_s": float(f"{inst_peak:.4g}"),
        "undeformed_fraction": round(undeformed, 4),
        "undeformed_fraction_upper": round(undeformed_upper, 4),
        "normal_stress_mean_MPa": round(float(np.mean(w["normal_stress_Pa"][plateau_rows])) / 1e6, 3),
        "dilation_final_um": round(float(an.dilation(w["y_top_m"])[-1]) / UM, 4),
        "thickness_plateau_um": round(float(thickness[plateau].mean()) / UM, 3),
        "wall_velocity_check": round(float(np.nanmax(vx_mean) / v_top), 3),
        "grains": int(g.sum()), "length_um": round(L / UM, 3), "slip_um": round(float(slip[-1]) / UM, 3),
        "heat_sources": sources,
        "energy_audit_rel_error": round(aud["rel_error"], 5),
        "energy_audit_rel_error_coulomb": round(aud["rel_error_coulomb"], 5),
        "energy_audit": {k_: _num(v_) for k_, v_ in aud.items()},
        "energy_audit_whole_run": {k_: _num(v_) for k_, v_ in whole.items()},
        "energy_audit_whole_run_from": whole_from,
        "W_c_J_per_m": float(f"{q_series[-1] / t:.6g}"),
        "W_c_coulomb_J_per_m": float(f"{(w['W_slide_J'][-1] + w['W_roll_J'][-1]) / t:.6g}"),
        "W_c_damping_J_per_m": _num(w["W_damp_J"][-1] / t),
        "W_c_sliding_J_per_m": float(f"{w['W_slide_J'][-1] / t:.6g}"),
        "W_c_rolling_J_per_m": float(f"{w['W_roll_J'][-1] / t:.6g}"),
        "T_adiabatic_max_K": round(float(t_ad[-1].max()), 2),
        "T_adiabatic_mean_K": round(float(t_ad[-1].mean()), 2),
        "T_adiabatic_profile_max_K": round(float(np.nanmax(t_prof[-1])), 2),
        "coordination_compacted": round(float(coord[0]), 3),
        "coordination_sheared": round(float(coord[plateau].mean()), 3),
        "c_p_J_per_kgK": round(cp, 2),
        "phi_m": scene["melt"]["fraction"],
        "molten_grains": int(np.count_nonzero(st.molten)),
        "melt_spheres": int(st.attrs.get("melt_spheres", 0)),
        "cluster_spheres": round(int(st.attrs.get("melt_spheres", 0)) / max(1, int(np.count_nonzero(st.molten))), 2),
        "cluster_spheres_across_d50": scene["melt"]["spheres_across"],
        "melt_density_scale": float(st.attrs.get("melt_density_scale", 1.0)),
        "melt_dashpot_ratio": _num(melt.dashpot_ratio(scene, t)) if st.molten.any() else None,
        "F": round(f_c + f_v, 4), "F_c": round(f_c, 4), "F_v": round(f_v, 4),
        "eta_eq_Pa_s": _num(eta_eq) if eta_eq is not None else None,
        "melt_layer_shear_rate_per_s": _num(melt_rate) if melt_rate is not None else None,
        **({"melt_reynolds_grain": _num(re["grain"]), "melt_reynolds_layer": _num(re["layer"])}
           if eta_eq else {}),
        **flash_keys,
    }


def add_args(p):
    p.add_argument("--store", required=True)
    p.add_argument("--out", required=True)


if __name__ == "__main__":
    sys.exit(stage.main("analyse", run, description=__doc__, add_args=add_args))
