"""Stage `kc_calibration` (SPEC 4 steps 1-4): contact conductance k_c of the gouge from the
compacted network of the source scene, and the conductivity of the network after shearing.
scene.json + <source>/store.h5 -> kc_calibration.json (+ figures/)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from coupling import render, stage
from coupling.geometry import WALL_BOTTOM, WALL_TOP
from coupling.network import effective_conductivity, grain_links
from coupling.scene import write_json
from coupling.store import Store
from coupling.thermal import index_of_grains

UM = 1e-6


def conductivity_of_sample(st: Store, k: int, net: dict) -> dict:
    """k_eff (k_c = 1) of sample k: hot and cold grain sets ``gap`` apart, centred on the gouge."""
    g = st.grains
    y_all = st.sample(k, "y")["y"]
    r = st.radius
    y_bot = y_all[st.type == WALL_BOTTOM].mean() + r[st.type == WALL_BOTTOM].mean()
    y_top = y_all[st.type == WALL_TOP].mean() - r[st.type == WALL_TOP].mean()
    mid, half = 0.5 * (y_bot + y_top), 0.5 * net["calibration_gap_um"] * UM
    if 2 * half >= y_top - y_bot:
        raise stage.StageError(f"network.calibration_gap_um = {net['calibration_gap_um']:g} does not fit in "
                               f"the gouge of thickness {(y_top - y_bot) / UM:.2f} um")
    c = st.contacts(k)
    links, _ = grain_links(c["id1"], c["id2"], c["kind"], index_of_grains(st), 1.0)
    res = effective_conductivity(links, int(g.sum()), y_all[g], y_low=mid - half, y_high=mid + half,
                                 t_low=net["calibration_t_cold_K"], t_high=net["calibration_t_hot_K"],
                                 length=st.attrs["length_m"], slab=st.attrs["slab_thickness_m"])
    res["links"] = links
    res["y"] = y_all
    return res


def run(args):
    scene = stage.load(args)
    net = scene["network"]
    out = Path(args.out)
    figs = out.parent / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    with Store(args.store) as st:
        k_last = st.steps.size - 1
        comp = conductivity_of_sample(st, 0, net)
        shear = conductivity_of_sample(st, k_last, net)
        k_bulk = scene["material"]["conductivity_W_per_mK"]
        k_c = net["diffusivity_factor"] * k_bulk / comp["k_eff"]
        t = st.attrs["slab_thickness_m"]
        w = st.wall()
        slip_last = float(np.interp(st.steps[k_last], w["step"], w["slip_m"]))
        g = st.grains
        files = []
        for name, res, k in (("compacted", comp, 0), ("sheared", shear, k_last)):
            smp = st.sample(k, "x", "y")
            files.append(render.grain_map(figs / f"steady_T_{name}.png", smp["x"][g], smp["y"][g], st.radius[g],
                                          res["T"], label="T (K)", cmap="inferno",
                                          walls=(smp["x"][~g], smp["y"][~g], st.radius[~g]),
                                          title=f"{scene['name']}: steady conduction, {name} network (k_c = 1)"))
            c = st.contacts(k)
            pos = {int(a): n for n, a in enumerate(st.ids)}
            walls = c["kind"] > 0
            a = np.array([pos[int(v)] for v in c["id1"][walls]], dtype=int)
            b = np.array([pos[int(v)] for v in c["id2"][walls]], dtype=int)
            grain_end = np.where(st.grains[a], a, b)
            wall_end = np.where(st.grains[a], b, a)
            files.append(render.network_map(figs / f"network_{name}.png", smp["x"][g], smp["y"][g], st.radius[g],
                                            st.mass[g], res["links"].i, res["links"].j, st.attrs["length_m"],
                                            wall_links=(smp["x"][grain_end], smp["y"][grain_end],
                                                        smp["x"][wall_end], smp["y"][wall_end]),
                                            title=f"{scene['name']}: contact network, {name} "
                                                  "(red: grain-grain, blue: grain-wall)"))
    write_json(figs / "index.json", {"figures": [p.name for p in files]})
    out_data = {
        "source_scene": net["source_scene"],
        "k_eff_kc1_W_per_mK": float(f"{comp['k_eff']:.6g}"),
        "k_c_W_per_K": float(f"{k_c:.6g}"),
        "k_c_W_per_K_per_m_depth": float(f"{k_c / t:.6g}"),
        "k_eff_gouge_W_per_mK": float(f"{k_c * comp['k_eff']:.6g}"),
        "k_eff_sheared_W_per_mK": float(f"{k_c * shear['k_eff']:.6g}"),
        "conductivity_ratio_sheared": round(shear["k_eff"] / comp["k_eff"], 5),
        "sheared_slip_um": round(slip_last / UM, 3),
        "flux_balance_rel": float(f"{(comp['heat_in_W'] - comp['heat_out_W']) / comp['heat_in_W']:.3g}"),
        "grains_unconnected_compacted": comp["free_nodes_unconnected"],
        "grains_unconnected_sheared": shear["free_nodes_unconnected"],
        "contacts_compacted": int(comp["links"].i.size), "contacts_sheared": int(shear["links"].i.size),
        "units": "k_c per contact of the slab (thickness d50); conductivities in W/m/K",
    }
    write_json(out, out_data)
    print(f"[kc_calibration] k_eff(k_c=1) = {comp['k_eff']:.4g} W/m/K, k_c = {k_c:.4g} W/K, "
          f"sheared/compacted = {out_data['conductivity_ratio_sheared']}", file=sys.stderr)
    return dict(out_data)


def add_args(p):
    p.add_argument("--store", required=True, help="store.h5 of the source scene")
    p.add_argument("--out", required=True, help="kc_calibration.json")


if __name__ == "__main__":
    sys.exit(stage.main("kc_calibration", run, description=__doc__, add_args=add_args))
