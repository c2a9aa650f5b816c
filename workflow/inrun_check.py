"""`make inrun-check`: the temperatures conducted inside the DEM run (scenes inrun_H45_V10,
_V1, _V01: dry_H45's first 100 um at a physical velocity of 10, 1 and 0.1 m/s, stored every
0.25 um) against the second pass over the same run, with the same boundary (the walls' spheres
at 300 K) and the same k_c, grain by grain.

For each velocity: the in-run temperature of each grain, T0 + (heat created + heat conducted)
/ (m c_p), at the last sample; the second pass over every stored sample (0.25 um) and over
every 4th (1 um, the reference scenes' sampling), with ``--substeps`` implicit steps per
0.25 um; the largest and the mean grain difference in % of the pass's rise T_max - 300 K.
Writes results/inrun_check/summary.json (``inrun_vs_second_pass_rel_error``: the largest
grain difference against the 0.25 um pass, per velocity) and a figure.

    python -m workflow.inrun_check --stores results/inrun_H45_V10/store.h5 ... --out results/inrun_check
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from coupling import material, thermal
from coupling.scene import read_json, write_json
from coupling.store import Store


def check(store: Path, substeps: int) -> dict:
    sc = read_json(store.parent / "scene.json")
    ir = sc["inrun"]
    V, k_c = ir["velocity_m_per_s"] or sc["loading"]["velocity_m_per_s"], ir["k_c_W_per_K"]
    cp = material.specific_heat(sc["material"])
    t0 = sc["material"]["initial_temperature_K"]
    with Store(store) as st:
        g = st.grains
        heat, cond = st.f["samples/heat_J"][-1][g], st.f["samples/conducted_J"][-1][g]
        T_in = t0 + (heat + cond) / (st.mass[g] * cp)
        ns = thermal.load_samples(st)
    out = {"scene": sc["name"], "V_m_per_s": V, "k_c_W_per_K": k_c, "grains": int(g.sum()),
           "slip_um": float(ns.slip[-1] / 1e-6), "T_max_inrun_K": float(T_in.max()),
           "T_min_inrun_K": float(T_in.min())}
    for label, stride, sub in (("0.25um", 1, substeps), ("1um", 4, 4 * substeps)):
        t1 = time.time()
        sub_ns = thermal.subsampled(ns, stride) if stride > 1 else ns
        r = thermal.second_pass(sub_ns, k_c=k_c, cp=cp, velocity=V, substeps=sub, t0=t0, t_wall=t0)
        rise = r["T"].max() - t0
        d = np.abs(T_in - r["T"]) / rise
        out[f"pass_{label}"] = {"T_max_K": float(r["T"].max()), "max_rel": float(d.max()), "mean_rel": float(d.mean()),
                                "p99_rel": float(np.percentile(d, 99)), "T_max_diff_rel": float((T_in.max() - r["T"].max()) / rise),
                                "energy_rel_error": float(r["energy_rel_error"]), "wall_clock_s": round(time.time() - t1, 1)}
        print(f"[inrun-check] V = {V:g} m/s, pass over {label} samples: T_max {r['T'].max():.2f} K (in-run "
              f"{T_in.max():.2f} K); grain difference max {100 * d.max():.2f} %, mean {100 * d.mean():.3f} %, "
              f"99th percentile {100 * np.percentile(d, 99):.2f} % of the rise", file=sys.stderr, flush=True)
        out[f"_T_{label}"] = r["T"]
    out["_T_in"] = T_in
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stores", nargs="+", type=Path, required=True)
    p.add_argument("--substeps", type=int, default=2, help="implicit steps per 0.25 um sample (default 2: 8 per um)")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    rows = [check(s, a.substeps) for s in a.stores]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, len(rows), figsize=(5 * len(rows), 4.5), squeeze=False)
    for ax, r in zip(axs[0], rows):
        ax.plot(r["_T_0.25um"], r["_T_in"], ".", ms=2, label="pass over 0.25 um samples")
        ax.plot(r["_T_1um"], r["_T_in"], ".", ms=2, alpha=0.5, label="pass over 1 um samples")
        lo, hi = min(r["_T_in"].min(), r["_T_1um"].min()), max(r["_T_in"].max(), r["_T_1um"].max())
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.set(xlabel="second pass, grain temperature (K)", ylabel="in-run, grain temperature (K)",
               title=f"V = {r['V_m_per_s']:g} m/s, {r['slip_um']:.0f} um")
        ax.legend(fontsize=8)
    fig.tight_layout()
    (a.out / "figures").mkdir(exist_ok=True)
    fig.savefig(a.out / "figures" / "inrun_vs_second_pass.png", dpi=110)
    plt.close(fig)
    summary = {"V_m_per_s": [r["V_m_per_s"] for r in rows],
               "inrun_vs_second_pass_rel_error": [r["pass_0.25um"]["max_rel"] for r in rows],
               "inrun_vs_second_pass_mean_rel_error": [r["pass_0.25um"]["mean_rel"] for r in rows],
               "inrun_vs_second_pass_1um_rel_error": [r["pass_1um"]["max_rel"] for r in rows],
               "runs": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]}
    write_json(a.out / "summary.json", summary)
    print(f"[inrun-check] {a.out / 'summary.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
