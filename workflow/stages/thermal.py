"""Stage `thermal` (SPEC 4, second pass): conduction through the contact network of each
instant of the source scene's DEM run, with its frictional heat as source, for several
physical velocities; grains on the walls exchange heat with walls held at 300 K.
scene.json + <source>/store.h5 + kc_calibration.json -> thermal.h5 + thermal.json + figures/."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import h5py
import numpy as np

from coupling import energy as en, material, network, stage, thermal
from coupling.geometry import WALL_BOTTOM, WALL_TOP
from coupling.scene import write_json
from coupling.store import Store

UM = 1e-6


def slice_edges(st: Store, scene: dict) -> np.ndarray:
    """Edges of the horizontal slices of the slice-corrected statistics (SPEC 4): from the
    lower wall's surface up, analysis.slice_thickness_d50 x d50 thick, to the upper wall's
    surface at the end of the run."""
    y_all = st.field("y")
    r = st.radius
    y_bot = float(y_all[:, st.type == WALL_BOTTOM].mean() + r[st.type == WALL_BOTTOM].mean())
    y_top = float(y_all[-1, st.type == WALL_TOP].mean() - r[st.type == WALL_TOP].mean())
    dy = scene["analysis"]["slice_thickness_d50"] * st.attrs["d50_m"]
    return y_bot + dy * np.arange(int(np.ceil((y_top - y_bot) / dy)) + 1)


def temperature_figures(T: np.ndarray, y: np.ndarray, edges: np.ndarray) -> dict:
    """The figures a pass reports of final grain temperatures: maximum, 99.9th percentile (the
    robust one: a maximum is one grain's), mean and slice-corrected standard deviation (K)."""
    return {"T_max": float(T.max()), "T_p999": float(np.percentile(T, 99.9)), "T_mean": float(T.mean()),
            "T_std": float(thermal.slice_corrected(T, y, edges).std())}


def run(args):
    scene = stage.load(args)
    net, th, mat = scene["network"], scene["thermal"], scene["material"]
    k_c = network.contact_conductance(net, args.kc)
    cp = material.specific_heat(mat)
    t0 = mat["initial_temperature_K"]
    out = Path(args.out)
    figs = out.parent / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    with Store(args.store) as st:
        ns = thermal.load_samples(st)
        edges = slice_edges(st, scene)
    report = [s * UM for s in th["report_slips_um"] if s * UM <= ns.slip[-1] + 1e-12]
    t_ad = {s: en.adiabatic_temperature(np.array([np.interp(s, ns.slip, ns.heat[:, i]) for i in range(ns.mass.size)]),
                                        ns.mass, cp, t0) for s in report}
    k_rep = {s: int(np.argmin(np.abs(ns.slip - s))) for s in report}
    results, rows = {}, []
    t_start = time.time()
    for iv, V in enumerate(th["velocities_m_per_s"]):
        t1 = time.time()
        res = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=th["substeps_per_sample"],
                                  t0=t0, t_wall=t0, report_slips=report)
        results[V] = res
        rows.append({"V": V, **temperature_figures(res["T"], ns.y[-1], edges),
                     "energy_rel_error": float(res["energy_rel_error"]), "wall_clock_s": time.time() - t1})
        done = iv + 1
        rate = (time.time() - t_start) / done
        print(f"[thermal] V = {V:g} m/s: T_max = {rows[-1]['T_max']:.1f} K (99.9 % below "
              f"{rows[-1]['T_p999']:.1f} K), slice-corrected std = "
              f"{rows[-1]['T_std']:.1f} K, energy balance {res['energy_rel_error']:+.1e} "
              f"({done}/{len(th['velocities_m_per_s'])}, {rate * (len(th['velocities_m_per_s']) - done):.0f} s left)",
              file=sys.stderr, flush=True)
    from coupling.network import mpi_rank, mpi_size
    if mpi_rank() != 0:                      # under mpirun: the solves were shared, rank 0 writes
        return None
    t_ad_final = en.adiabatic_temperature(ns.heat[-1], ns.mass, cp, t0)
    with stage.atomic_file(out) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(k_c_W_per_K=k_c, c_p=cp, source_scene=net["source_scene"])
        f.create_dataset("edges_m", data=edges)
        f.create_dataset("slip_m", data=ns.slip)
        f.create_dataset("T_adiabatic_final_K", data=t_ad_final)
        for V, res in results.items():
            gv = f.create_group(f"V_{V:g}")
            gv.create_dataset("T_final_K", data=res["T"])
            for s, T in res["reports"].items():
                gv.create_dataset(f"T_at_{s / UM:g}um", data=T)
    # -- figures ------------------------------------------------------------------------
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    centres = 0.5 * (edges[1:] + edges[:-1]) / UM
    fig, axs = plt.subplots(1, len(report), figsize=(4.5 * len(report), 5), sharey=True, squeeze=False)
    for ax, s in zip(axs[0], report):
        yk = ns.y[k_rep[s]]
        m, sd = thermal.slice_stats(t_ad[s], yk, edges)
        ax.plot(m, centres, "k--", label="adiabatic")
        for V, res in results.items():
            if s in res["reports"]:
                m, sd = thermal.slice_stats(res["reports"][s], yk, edges)
                ax.plot(m, centres, label=f"V = {V:g} m/s")
                ax.fill_betweenx(centres, m - sd, m + sd, alpha=0.15)
        ax.set_title(f"slip {s / UM:g} um")
        ax.set_xlabel("temperature (K): slice mean +- 1 std")
    axs[0][0].set_ylabel("height (um)")
    axs[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figs / "thermal_profiles.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    bins = 60
    ax.hist(thermal.slice_corrected(t_ad_final, ns.y[-1], edges), bins=bins, histtype="step", color="k",
            label="adiabatic", density=True)
    for V, res in results.items():
        ax.hist(thermal.slice_corrected(res["T"], ns.y[-1], edges), bins=bins, histtype="step", density=True,
                label=f"V = {V:g} m/s")
    ax.set_xlabel("T - slice mean (K), final slip")
    ax.set_ylabel("probability density")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figs / "thermal_distributions.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    vs = [r_["V"] for r_ in rows]
    ax.semilogx(vs, [r_["T_max"] for r_ in rows], "o-", label="T_max")
    ax.semilogx(vs, [r_["T_std"] for r_ in rows], "s-", label="slice-corrected std")
    ax.axhline(t_ad_final.max(), color="k", ls="--", label="adiabatic T_max")
    ax.set_xlabel("sliding velocity (m/s)")
    ax.set_ylabel("K")
    ax.legend()
    fig.tight_layout()
    fig.savefig(figs / "thermal_vs_velocity.png", dpi=110)
    plt.close(fig)
    write_json(figs / "index.json", {"figures": ["thermal_profiles.png", "thermal_distributions.png",
                                                 "thermal_vs_velocity.png"]})
    summary = {"source_scene": net["source_scene"], "k_c_W_per_K": k_c,
               "V_m_per_s": vs, "T_max_K": [round(r_["T_max"], 2) for r_ in rows],
               "T_p999_K": [round(r_["T_p999"], 2) for r_ in rows],
               "T_std_K": [round(r_["T_std"], 2) for r_ in rows],
               "T_adiabatic_max_K": round(float(t_ad_final.max()), 2),
               "thermal_ranks": mpi_size(),
               "thermal_energy_rel_error": [float(f"{r_['energy_rel_error']:.3g}") for r_ in rows],
               "thermal_samples": int(ns.slip.size), "thermal_substeps_per_sample": th["substeps_per_sample"],
               "sample_interval_um": round(float(np.median(np.diff(ns.slip))) / UM, 4),
               "slip_um": round(float(ns.slip[-1]) / UM, 3)}
    write_json(out.with_suffix(".json"), summary)
    return summary


def add_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--kc", required=True, help="kc_calibration.json (k_c, unless the scene sets it)")
    p.add_argument("--out", required=True, help="thermal.h5")


if __name__ == "__main__":
    sys.exit(stage.main("thermal", run, description=__doc__, add_args=add_args))
