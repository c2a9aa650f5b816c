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

from coupling import analysis as an, energy as en, stage
from coupling.geometry import GRAIN, WALL_BOTTOM, WALL_TOP
from coupling.store import Store

UM = 1e-6



def _num(v) -> float | None:
    """6 significant digits; None for a value not recorded (NaN), which JSON cannot hold."""
    v = float(v)
    return float(f"{v:.6g}") if np.isfinite(v) else None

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
        vxp = np.full((ns, nsl), np.nan)
        phip = np.zeros((ns, nsl))
        for k in range(ns):
            vxp[k] = an.slice_mean(y[k, g], vx[k, g], st.mass[g], edges)
            phip[k] = an.solid_fraction_profile(y[k, g], r[g], edges, L)
        rate = np.array([an.shear_rate(centres, np.nan_to_num(v, nan=0.0)) for v in vxp])
        v_top = st.attrs["velocity_m_per_s"]
        sample_slip = np.interp(st.steps, w["step"], slip)
        plateau = sample_slip >= A["plateau_from_um"] * UM
        if not plateau.any():
            raise stage.StageError(f"no sample at slip >= analysis.plateau_from_um = {A['plateau_from_um']}")
        inside = (centres > np.mean(y_bot) + 0.5 * dy) & (centres < np.mean(y_top) - 0.5 * dy)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # slices empty in every sample
            vx_mean = np.nanmean(vxp[plateau], axis=0)
        rate_mean = np.where(inside, an.shear_rate(centres, np.nan_to_num(vx_mean)), 0.0)
        band = an.shear_band(centres, rate_mean, A["shear_band_fraction"])
        inertial = an.inertial_number(band["rate_mean_per_s"], d50, rho, sigma)
        disp = xu[-1] - xu[0]
        x_last = st.sample(ns - 1, "x")["x"]
        phi_local = an.local_solid_fraction(x_last, y[-1], r, L, mask=g)
        thickness = y_top - y_bot
        # -- heat created in the DEM run: energy audit and adiabatic temperatures ------------
        mat = scene["material"]
        cp = mat["conductivity_W_per_mK"] / (mat["density_kg_m3"] * mat["diffusivity_m2_per_s"])
        k_a, k_b = int(np.argmax(plateau)), ns - 1
        e_el = [en.hertz_elastic_energy(c["fn"], c["overlap"]) for c in (st.contacts(k_a), st.contacts(k_b))]
        rows = w["step"] >= st.steps[k_a]
        sources = mat.get("heat_sources", "coulomb")      # scene.json of the first version: coulomb
        if sources == "all" and not np.isfinite(np.asarray(w["W_dissipated_J"])).all():
            print("[analyse] the store has no W_dissipated_J (a run of the first version, whose grains "
                  "got the Coulomb heat only): auditing the 'coulomb' heat", file=sys.stderr)
            sources = "coulomb"
        aud = en.audit(w, st.attrs["timestep_s"], rows, e_el[0], e_el[1], heat=sources)
        whole = en.audit(w, st.attrs["timestep_s"], np.ones_like(rows), heat=sources)
        heat = st.field("heat_J")
        t_ad = en.adiabatic_temperature(heat[:, g], st.mass[g], cp, mat["initial_temperature_K"])
        t_prof = np.array([an.slice_mean(y[k, g], t_ad[k], st.mass[g], edges) for k in range(ns)])
        print(f"[analyse] energy audit over the plateau ({sources} heat): heat created Q = {aud['Q_J']:.4e} J "
              f"(sliding {aud['W_slide_J']:.4e}, rolling {aud['W_roll_J']:.4e}, normal damping "
              f"{aud['W_damp_J']:.4e}, other {aud['W_other_J']:.4e}); wall work "
              f"{aud['W_wall_J']:.4e} J, dKE {aud['dKE_J']:.3e}, dE_el {aud['dE_elastic_J']:.3e}; "
              f"relative error {aud['rel_error']:+.4f} (Eq. 1 + rolling alone: "
              f"{aud['rel_error_coulomb']:+.4f})", file=sys.stderr)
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
                           ("solid_fraction_plateau", phip[plateau].mean(axis=0)),
                           ("thickness_m", thickness)):
                pg.create_dataset(k_, data=v_)
            gg = f.create_group("grains")
            gg.create_dataset("displacement_x_m", data=disp)
            gg.create_dataset("local_solid_fraction", data=phi_local)
            gg.create_dataset("is_grain", data=g)
            gg.create_dataset("T_adiabatic_K", data=t_ad, compression="gzip")
            pg.create_dataset("T_adiabatic_K", data=t_prof)
            eg = f.create_group("energy")
            for k_, v_ in aud.items():
                eg.attrs[k_] = v_
            eg.create_dataset("W_wall_J", data=en.cumulative_wall_work(w["step"], w["P_wall_mean_W"], st.attrs["timestep_s"]))
            eg.create_dataset("Q_J", data=w["W_slide_J"] + w["W_roll_J"])
            eg.create_dataset("slip_m", data=slip)
            f.attrs["c_p_J_per_kgK"] = cp
            f.attrs.update(band_locus_m=band["locus_m"], band_width_m=band["width_m"])
    return {
        "mu_peak": round(fr["mu_peak"], 4), "slip_at_peak_um": round(fr["slip_at_peak_m"] / UM, 2),
        "mu_steady": round(fr["mu_steady"], 4), "mu_steady_std": round(fr["mu_steady_std"], 4),
        "mu_steady_std_moving_average": round(fr["mu_steady_std_of_moving_average"], 4),
        "weakening_distance_um": round(fr["weakening_distance_m"] / UM, 2),
        "shear_band_width_um": round(band["width_m"] / UM, 3),
        "shear_band_locus_um": round((band["locus_m"] - np.mean(y_bot)) / UM, 3),
        "shear_rate_band_per_s": round(band["rate_mean_per_s"], 1),
        "inertial_number": float(f"{inertial:.4g}"),
        "normal_stress_mean_MPa": round(float(np.mean(w["normal_stress_Pa"][plateau_rows])) / 1e6, 3),
        "dilation_final_um": round(float(an.dilation(w["y_top_m"])[-1]) / UM, 4),
        "thickness_plateau_um": round(float(thickness[plateau].mean()) / UM, 3),
        "wall_velocity_check": round(float(np.nanmax(vxp[plateau][:, inside].mean(axis=0)) / v_top), 3),
        "grains": int(g.sum()), "length_um": round(L / UM, 3), "slip_um": round(float(slip[-1]) / UM, 3),
        "heat_sources": sources,
        "energy_audit_rel_error": round(aud["rel_error"], 5),
        "energy_audit_rel_error_coulomb": round(aud["rel_error_coulomb"], 5),
        "energy_audit": {k_: _num(v_) for k_, v_ in aud.items()},
        "energy_audit_whole_run": {k_: _num(v_) for k_, v_ in whole.items()},
        "W_c_J_per_m": float(f"{(w['W_dissipated_J'][-1] if sources == 'all' else w['W_slide_J'][-1] + w['W_roll_J'][-1]) / t:.6g}"),
        "W_c_coulomb_J_per_m": float(f"{(w['W_slide_J'][-1] + w['W_roll_J'][-1]) / t:.6g}"),
        "W_c_damping_J_per_m": _num(w["W_damp_J"][-1] / t),
        "W_c_sliding_J_per_m": float(f"{w['W_slide_J'][-1] / t:.6g}"),
        "W_c_rolling_J_per_m": float(f"{w['W_roll_J'][-1] / t:.6g}"),
        "T_adiabatic_max_K": round(float(t_ad[-1].max()), 2),
        "T_adiabatic_mean_K": round(float(t_ad[-1].mean()), 2),
        "c_p_J_per_kgK": round(cp, 2),
    }


def add_args(p):
    p.add_argument("--store", required=True)
    p.add_argument("--out", required=True)


if __name__ == "__main__":
    sys.exit(stage.main("analyse", run, description=__doc__, add_args=add_args))
