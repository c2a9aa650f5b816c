"""`make melt-convergence`: the melt clusters' numerics (SPEC 6 checks, issue "molten grains").

1. Resolution: eta_eq and mu_steady at phi_m = 100 % and 30 % for three cluster resolutions
   (melt.spheres_across), everything else at the scene's values; each against the finest,
   the default must be within 5 %.
2. The time-step remedy halved (phi_m = 100 %, default resolution): melt.density_scale at
   half the scene's value, or, with no density scaling (1), the DEM step halved (the exact
   split dashpots at half the step: c dt / m halved either way); eta_eq and mu_steady must
   move by less than 3 %.

Each run is the shear, store and analyse stages of the melt_calibration scene (its packing,
dry_H45's) over a shorter slip than the scene's, one per core at a time; a run resumes
from its restart files when the target is made again.  Writes summary.json and
convergence.png in --out, with the wall-clock of every run."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from coupling.melt import rayleigh_time, stable_timestep
from workflow.jobs import default_jobs
from coupling.scene import MELT_RAYLEIGH_SHARE, MELT_STEP_SAFETY, write_json
from workflow.calibrate_melt import job, run_all

#: what the issue allows
RESOLUTION_TOL = 0.05
REMEDY_TOL = 0.03


def slab_of(scene: dict) -> float:
    """The slab thickness of a scene's runs (d50, coupling.dem.setup)."""
    return scene["geometry"]["d50_um"] * 1e-6


def rel(a, b):
    return None if a is None or b is None or b == 0 else float(abs(a - b) / abs(b))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path, help="results/melt_calibration/scene.json")
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--levels", default="5,7,9", help="melt.spheres_across of the resolution study")
    p.add_argument("--fractions", default="1.0,0.3", help="phi_m of the resolution study")
    p.add_argument("--slip-um", type=float, default=60.0, help="as make calibrate-melt's runs")
    p.add_argument("--plateau-from-um", type=float, default=30.0)
    p.add_argument("--jobs", type=int, default=default_jobs())
    args = p.parse_args(argv)
    t0 = time.time()
    base = json.loads(args.scene.read_text())
    mt = base["melt"]
    levels = sorted(int(v) for v in args.levels.split(","))
    fractions = [float(v) for v in args.fractions.split(",")]
    if mt["spheres_across"] not in levels:
        raise SystemExit(f"melt-convergence: --levels {args.levels} must include the scene's "
                         f"melt.spheres_across = {mt['spheres_across']}")
    runs = []                    # (kind, keys, folder)
    for phi in fractions:
        for lv in levels:
            runs.append(("resolution", {"fraction": phi, "spheres_across": lv},
                         args.out / f"phi{round(100 * phi):03d}_across{lv}"))
    remedy_ok = True
    if mt["density_scale"] >= 2.0:
        remedy = ("density_scale", 0.5 * mt["density_scale"])
        runs.append(("remedy", {"fraction": 1.0, "density_scale": remedy[1]},
                     args.out / f"phi100_across{mt['spheres_across']}_density_scale_{remedy[1]:g}"))
    else:
        remedy = ("timestep_s", 0.5 * base["dem"]["timestep_s"])
        runs.append(("remedy", {"fraction": 1.0},
                     args.out / f"phi100_across{mt['spheres_across']}_timestep_{remedy[1]:g}"))
    jobs, steps = [], {}
    # the longest runs first (finest lattice, most melt, smallest step): two cores stay busy
    order = sorted(runs, key=lambda r: (r[0] != "remedy", -r[1]["fraction"], -r[1].get("spheres_across", 0)))
    for kind, keys, d in order:
        label = ", ".join(f"{k} {v:g}" for k, v in keys.items())
        b = json.loads(json.dumps(base))
        b["melt"].update(keys)
        # a finer lattice is stiffer: its step stays within validate's share of its bound
        b["dem"]["timestep_s"] = min(b["dem"]["timestep_s"], MELT_STEP_SAFETY * stable_timestep(b, slab_of(b)),
                                     MELT_RAYLEIGH_SHARE * rayleigh_time(b, slab_of(b)))
        if kind == "remedy" and remedy[0] == "timestep_s":
            b["dem"]["timestep_s"] = remedy[1]
        steps[d] = b["dem"]["timestep_s"]
        label += f", step {b['dem']['timestep_s']:.3g} s"
        jobs.append((label, d, job(b, d, args.packing, slip_um=args.slip_um, plateau_um=args.plateau_from_um,
                                   melt=keys)))
    run_all(jobs, args.jobs, "melt-convergence")

    def result(d: Path) -> dict:
        a = json.loads((d / "analyse.json").read_text())
        return {"eta_eq_Pa_s": a["eta_eq_Pa_s"], "mu_steady": a["mu_steady"], "cluster_spheres": a["cluster_spheres"],
                "melt_dashpot_ratio": a.get("melt_dashpot_ratio"), "energy_audit_rel_error": a["energy_audit_rel_error"],
                "timestep_s": steps[d],
                "shear_wall_clock_s": json.loads((d / "shear.json").read_text())["wall_clock_s"]}

    table = []
    for kind, keys, d in runs:
        if kind == "resolution":
            table.append({"phi_m": keys["fraction"], "spheres_across": keys["spheres_across"], **result(d)})
    for row in table:
        finest = next(r for r in table if r["phi_m"] == row["phi_m"] and r["spheres_across"] == levels[-1])
        row["eta_rel_diff_to_finest"] = rel(row["eta_eq_Pa_s"], finest["eta_eq_Pa_s"])
        row["mu_rel_diff_to_finest"] = rel(row["mu_steady"], finest["mu_steady"])
    default_rows = [r for r in table if r["spheres_across"] == mt["spheres_across"]]
    default_within = all((r["eta_rel_diff_to_finest"] or 0) <= RESOLUTION_TOL and
                         (r["mu_rel_diff_to_finest"] or 0) <= RESOLUTION_TOL for r in default_rows)
    out = {"slip_um": args.slip_um, "plateau_from_um": args.plateau_from_um, "levels_spheres_across": levels,
           "default_spheres_across": mt["spheres_across"], "resolution": table,
           "default_within_5pct_of_finest": default_within}
    if remedy_ok:
        ref = next(r for r in table if r["phi_m"] == 1.0 and r["spheres_across"] == mt["spheres_across"])
        half = result(next(d for kind, _, d in runs if kind == "remedy"))
        out["remedy"] = {"halved": remedy[0], "value": mt["density_scale"] if remedy[0] == "density_scale"
                         else base["dem"]["timestep_s"], "value_halved": remedy[1],
                         "default": {k: ref[k] for k in ("eta_eq_Pa_s", "mu_steady", "melt_dashpot_ratio")},
                         "at_half": half,
                         "eta_rel_change": rel(half["eta_eq_Pa_s"], ref["eta_eq_Pa_s"]),
                         "mu_rel_change": rel(half["mu_steady"], ref["mu_steady"])}
        out["remedy"]["within_3pct"] = bool(out["remedy"]["eta_rel_change"] is not None
                                            and out["remedy"]["eta_rel_change"] < REMEDY_TOL
                                            and out["remedy"]["mu_rel_change"] < REMEDY_TOL)
    out["wall_clock_s"] = round(time.time() - t0, 1)
    for r in table:
        print(f"phi_m {r['phi_m']:.0%}, {r['spheres_across']} across ({r['cluster_spheres']} per grain): "
              f"eta_eq {r['eta_eq_Pa_s']:.4g} Pa s, mu {r['mu_steady']:.4f} "
              f"({r['shear_wall_clock_s']:.0f} s)")
    write_json(args.out / "summary.json", out)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for phi in fractions:
        rows = [r for r in table if r["phi_m"] == phi]
        for ax, key in zip(axes, ("eta_eq_Pa_s", "mu_steady")):
            ax.plot([r["spheres_across"] for r in rows], [r[key] for r in rows], "o-", label=f"phi_m {phi:.0%}")
    for ax, lab in zip(axes, ("equivalent viscosity of the melt layer (Pa s)", "steady friction")):
        ax.axvline(mt["spheres_across"], color="0.6", ls=":", label="default")
        ax.set_xlabel("melt spheres across d50")
        ax.set_ylabel(lab)
        ax.legend(fontsize=8)
    fig.suptitle("melt cluster resolution")
    fig.tight_layout()
    fig.savefig(args.out / "convergence.png", dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
