"""`make melt`: the melt campaign of SPEC 6 gathered from its scenes' summaries.

results/melt_phiXX/summary.json (phi_m = 0 .. 100 %) -> results/melt/summary.json (the same
keys as lists over phi_m) and results/melt/figures/: F, F_c, F_v against phi_m with the
linear mixing law (F_c = F_c(0) (1 - phi_m), F_v = F_v(100 %) phi_m) and the Einstein
suspension law (F = F_v(100 %) (1 + 2.5 (1 - phi_m))); the accommodation zone and the
maximum adiabatic temperature against phi_m."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from coupling.scene import write_json

KEYS = ("phi_m", "mu_peak", "mu_steady", "F", "F_c", "F_v", "accommodation_zone_um", "T_adiabatic_max_K",
        "energy_audit_rel_error", "cluster_spheres", "melt_density_scale", "molten_grains", "eta_eq_Pa_s")


def mixing_laws(phi: np.ndarray, f_c0: float, f_v1: float) -> dict:
    """The reference curves of SPEC 6 from the two end members."""
    return {"F_c_linear": f_c0 * (1 - phi), "F_v_linear": f_v1 * phi,
            "F_linear": f_c0 * (1 - phi) + f_v1 * phi, "F_einstein": f_v1 * (1 + 2.5 * (1 - phi))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--summaries", nargs="+", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    runs = sorted((json.loads(s.read_text()) for s in args.summaries), key=lambda r: r["phi_m"])
    out = {k: [r.get(k) for r in runs] for k in KEYS}
    out["scenes"] = [r.get("scene") for r in runs]
    out["shear_wall_clock_s"] = [r.get("wall_clock_s", {}).get("shear") for r in runs]
    phi = np.array(out["phi_m"], dtype=float)
    laws = None
    if phi[0] == 0.0 and phi[-1] == 1.0:
        laws = mixing_laws(phi, out["F_c"][0], out["F_v"][-1])
        out["mixing_laws"] = {k: [round(float(v), 4) for v in vals] for k, vals in laws.items()}
    (args.out / "figures").mkdir(parents=True, exist_ok=True)
    write_json(args.out / "summary.json", out)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    ax = axes[0]
    for key, mark in (("F", "o"), ("F_c", "s"), ("F_v", "^")):
        ax.plot(100 * phi, out[key], mark + "-", label=key)
    if laws:
        ax.plot(100 * phi, laws["F_c_linear"], "--", color="C1", label="F_c(0) (1 - phi_m)")
        ax.plot(100 * phi, laws["F_v_linear"], "--", color="C2", label="F_v(100 %) phi_m")
        ax.plot(100 * phi, laws["F_einstein"], ":", color="k", label="Einstein F_v (1 + 2.5 (1 - phi_m))")
    ax.set_xlabel("molten grains of the central layer phi_m (%)")
    ax.set_ylabel("dissipation / (sigma_n V)")
    ax.legend(fontsize=7)
    axes[1].plot(100 * phi, out["accommodation_zone_um"], "o-")
    axes[1].set_xlabel("phi_m (%)")
    axes[1].set_ylabel("accommodation zone (um)")
    axes[2].plot(100 * phi, out["T_adiabatic_max_K"], "o-", color="C3")
    axes[2].set_xlabel("phi_m (%)")
    axes[2].set_ylabel("maximum adiabatic temperature (K)")
    fig.suptitle("melt campaign (SPEC 6): central 8 um of dry_H45, 300 um of slip")
    fig.tight_layout()
    fig.savefig(args.out / "figures" / "melt_campaign.png", dpi=120)
    print(f"melt campaign: {len(runs)} runs -> {args.out / 'summary.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
