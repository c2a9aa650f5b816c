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


def level_label(interval_um: float) -> str:
    """'0.25um', '1um', '0.01um': a sampling interval as the summary's keys name it."""
    return f"{interval_um:.6g}um"


def check(store: Path, substeps: int, strides=(1, 4)) -> dict:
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
    sample_um = float(np.median(np.diff(ns.slip))) / 1e-6
    base = max(1, int(round(substeps * sample_um / 0.25)))      # implicit steps per stored sample
    out["levels"] = [level_label(s * sample_um) for s in strides]
    for stride in strides:
        label, sub = level_label(stride * sample_um), stride * base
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
    p.add_argument("--substeps", type=int, default=2, help="implicit steps per 0.25 um of slip (default 2: 8 per um; "
                   "at least one per stored sample)")
    p.add_argument("--strides", default="1,4", help="the passes: over every n-th stored sample, for each n (the first "
                   "the check's: inrun_vs_second_pass_rel_error)")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    strides = [int(s) for s in a.strides.split(",")]
    rows = [check(s, a.substeps, strides) for s in a.stores]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, len(rows), figsize=(5 * len(rows), 4.5), squeeze=False)
    for ax, r in zip(axs[0], rows):
        for j, lab in enumerate(r["levels"]):
            ax.plot(r[f"_T_{lab}"], r["_T_in"], ".", ms=2, alpha=1.0 if j == 0 else 0.5,
                    label=f"pass over {lab[:-2]} um samples")
        coarse = r[f"_T_{r['levels'][-1]}"]
        lo, hi = min(r["_T_in"].min(), coarse.min()), max(r["_T_in"].max(), coarse.max())
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.set(xlabel="second pass, grain temperature (K)", ylabel="in-run, grain temperature (K)",
               title=f"V = {r['V_m_per_s']:g} m/s, {r['slip_um']:.0f} um")
        ax.legend(fontsize=8)
    fig.tight_layout()
    (a.out / "figures").mkdir(exist_ok=True)
    fig.savefig(a.out / "figures" / "inrun_vs_second_pass.png", dpi=110)
    plt.close(fig)
    first = rows[0]["levels"][0]
    summary = {"V_m_per_s": [r["V_m_per_s"] for r in rows],
               "sample_interval_um": float(first[:-2]),
               "inrun_vs_second_pass_rel_error": [r[f"pass_{first}"]["max_rel"] for r in rows],
               "inrun_vs_second_pass_mean_rel_error": [r[f"pass_{first}"]["mean_rel"] for r in rows],
               **{f"inrun_vs_second_pass_{lab}_rel_error": [r[f"pass_{lab}"]["max_rel"] for r in rows]
                  for lab in rows[0]["levels"][1:]},
               "runs": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]}
    write_json(a.out / "summary.json", summary)
    print(f"[inrun-check] {a.out / 'summary.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
