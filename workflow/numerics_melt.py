"""`make numerics`, the melt clusters (issue 11, part 1): the cluster resolution and the bond
stiffness, their error against what they cost.

Each setting is a run of a small melt scene (``--scene``, by default extreme_phi100: the demo
gouge with its central 4 um molten, 30 um of slip at 2.5e-11 s) at phi_m = 100 % and 30 % of
its layer, with one melt key changed:

- ``melt_resolution``: melt.spheres_across (5, 7, 9 by default; the finest the reference); a
  finer lattice is stiffer, so its step is the scene's or validate's bound for it, whichever
  is smaller (as `make melt-convergence`);
- ``melt_bond_stiffness``: melt.shear_modulus_MPa, the lattice's bond springs (25, 50, 100 by
  default; the stiffest the reference: the clusters' elastic relaxation time eta / G is then
  the shortest, the layer the closest to a viscous liquid).

The figures are the layer's equivalent viscosity eta_eq (the plateau's shear stress over the
melt layer's shear rate) and mu_steady; the error of a setting is the largest over the figures
and the two fractions of |figure - reference| / reference.  A small layer is noisy: one more
run per fraction, at the scene's settings with a step 0.1 % longer, measures the run's own
scatter (``scatter``), below which a difference is noise.

    python -m workflow.numerics_melt --scene results/extreme_phi100/scene.json --packing results/extreme_phi100/packing.h5 --out results/numerics

Writes results/numerics/melt_resolution.json, melt_bond_stiffness.json, their work-precision
plots in figures/, and merges both into results/numerics/summary.json.  Runs go to
results/numerics/melt/<run>/; a run whose analysis exists is not redone."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from coupling.melt import rayleigh_time, stable_timestep
from coupling.scene import MELT_RAYLEIGH_SHARE, MELT_STEP_SAFETY, read_json, write_json
from workflow.jobs import dem_run_command, prepare_run, run_outputs, run_parallel, default_jobs
from workflow.numerics import _merge_summary, observed_orders, work_precision
from workflow.numerics_dem import SCATTER_SHIFT

FIGURES = ("eta_eq_Pa_s", "mu_steady")
KNOBS = {
    # knob: (melt key, default settings coarse to fine / soft to stiff, unit)
    "melt_resolution": ("spheres_across", [5, 7, 9], "melt spheres across d50"),
    "melt_bond_stiffness": ("shear_modulus_MPa", [25.0, 50.0, 100.0], "bond shear modulus, MPa"),
}


def step_for(sc: dict) -> float:
    """The scene's step, or validate's bound for its lattice if that is smaller."""
    slab = sc["geometry"]["d50_um"] * 1e-6
    return min(sc["dem"]["timestep_s"], MELT_STEP_SAFETY * stable_timestep(sc, slab),
               MELT_RAYLEIGH_SHARE * rayleigh_time(sc, slab))


def run_scene(base: dict, name: str, melt: dict, *, step_factor: float = 1.0) -> dict:
    sc = json.loads(json.dumps(base))
    sc["melt"].update(melt)
    sc["dem"]["timestep_s"] = float(f"{step_for(sc) * step_factor:.6g}")
    sc["dem"]["ranks"] = 1
    sc["scene"]["stages"] = ["shear", "store", "analyse"]
    sc["name"] = name
    return sc


def result(d: Path) -> dict:
    a, _, _, wall = run_outputs(d)
    return {"figures": {k: a[k] for k in FIGURES}, "energy_audit_rel_error": a["energy_audit_rel_error"],
            "cluster_spheres": a.get("cluster_spheres"), "melt_dashpot_ratio": a.get("melt_dashpot_ratio"),
            "timestep_s": read_json(d / "scene.json")["dem"]["timestep_s"], "wall_clock_s": wall}


def rel(a, b) -> float:
    return abs(a - b) / abs(b) if b else float("inf")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflow.numerics_melt", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, type=Path, help="scene.json of a melt scene (extreme_phi100)")
    p.add_argument("--packing", required=True, type=Path, help="its packing.h5")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--fractions", type=lambda s: [float(v) for v in s.split(",")], default=[1.0, 0.3],
                   help="phi_m of the runs (default 1,0.3)")
    p.add_argument("--knobs", type=lambda s: s.split(","), default=list(KNOBS), help=f"some of {','.join(KNOBS)}")
    p.add_argument("--jobs", type=int, default=default_jobs())
    args = p.parse_args(argv)
    base = read_json(args.scene)
    bad = [k for k in args.knobs if k not in KNOBS]
    if bad or base["melt"]["fraction"] <= 0 or not args.packing.exists():
        print(f"[numerics] FAILED: --knobs {bad} (allowed {', '.join(KNOBS)}), or {args.scene} is no melt scene "
              f"(melt.fraction = {base['melt']['fraction']:g}), or {args.packing} is missing", file=sys.stderr)
        return 1
    mt = base["melt"]
    runs = {}                                            # folder name -> (melt keys, step factor)
    for name in args.knobs:
        key, settings, _ = KNOBS[name]
        if mt[key] not in settings:
            settings.append(mt[key])
            settings.sort()
        for phi in args.fractions:
            for v in settings:
                runs[f"phi{round(100 * phi):03d}_{key}_{v:g}"] = ({"fraction": phi, key: v}, 1.0)
    for phi in args.fractions:
        runs[f"phi{round(100 * phi):03d}_scatter"] = ({"fraction": phi}, 1.0 + SCATTER_SHIFT)
    jobs, seen = [], {}
    melt_dir = args.out / "melt"
    for tag, (keys, factor) in runs.items():
        sc = run_scene(base, tag, keys, step_factor=factor)
        sig = json.dumps({"melt": sc["melt"], "dt": sc["dem"]["timestep_s"]}, sort_keys=True)
        if sig in seen:                                  # the defaults: one run for both knobs
            runs[tag] = seen[sig]
            continue
        d = melt_dir / tag
        seen[sig] = tag
        runs[tag] = tag
        prepare_run(sc, d, "[numerics]")
        cost = sc["melt"]["fraction"] * sc["melt"]["spheres_across"] ** 2 / sc["dem"]["timestep_s"]
        jobs.append((cost, (f"{tag} ({sc['dem']['timestep_s']:.3g} s)", d, dem_run_command(d, args.packing))))
    jobs = [j for _, j in sorted(jobs, key=lambda c: -c[0])]   # the longest first: both cores stay busy
    t_start = time.time()
    run_parallel(jobs, args.jobs, lambda d: (d / "analyse.json").exists(), "numerics melt")
    res = {tag: result(melt_dir / folder) for tag, folder in runs.items()}
    scatter = {f"{phi:g}": {k: rel(res[f"phi{round(100 * phi):03d}_scatter"]["figures"][k],
                                   res[f"phi{round(100 * phi):03d}_{KNOBS[args.knobs[0]][0]}_"
                                       f"{mt[KNOBS[args.knobs[0]][0]]:g}"]["figures"][k]) for k in FIGURES}
               for phi in args.fractions}
    scatter_max = max(v for s in scatter.values() for v in s.values())
    knobs = {}
    for name in args.knobs:
        key, settings, unit = KNOBS[name]
        ref_v = settings[-1]
        rows = []
        for v in settings:
            per, wall, by_phi = {}, 0.0, {}
            for phi in args.fractions:
                r = res[f"phi{round(100 * phi):03d}_{key}_{v:g}"]
                ref = res[f"phi{round(100 * phi):03d}_{key}_{ref_v:g}"]
                by_phi[f"{phi:g}"] = r
                wall += r["wall_clock_s"]
                for k in FIGURES:
                    per[f"{k}@phi{phi:g}"] = rel(r["figures"][k], ref["figures"][k])
            rows.append({"setting": v, "errors": per, "error": max(per.values()), "worst": max(per, key=per.get),
                         "wall_clock_s": round(wall, 1), "runs": by_phi})
        coarse = rows[:-1]
        h = [1.0 / r["setting"] if name == "melt_resolution" else r["setting"] for r in coarse]
        orders = observed_orders(h, [r["error"] for r in coarse])
        k = {"knob": name, "unit": unit, "default": mt[key], "reference": ref_v, "scene": args.scene.parent.name,
             "fractions": args.fractions, "figures": list(FIGURES), "settings": rows,
             "scatter": {f"{k_}@phi{phi}": v_ for phi, s in scatter.items() for k_, v_ in s.items()},
             "observed_order": float(sorted(orders)[len(orders) // 2]) if orders else None,
             "observed_orders": orders,
             "summary": [{"setting": r["setting"], "error": r["error"], "wall_clock_s": r["wall_clock_s"]}
                         for r in coarse],
             "elapsed_s": round(time.time() - t_start, 1)}
        knobs[name] = k
        args.out.mkdir(parents=True, exist_ok=True)
        write_json(args.out / f"{name}.json", k)
        work_precision(args.out / "figures" / f"work_precision_{name}.png", [k], key,
                       ylabel="largest relative error (eta_eq, mu_steady; phi_m 100 and 30 %)",
                       xlabel_time="wall-clock of the setting's runs (s)", floor=scatter_max,
                       floor_label="scatter of the run")
        for r in rows:
            print(f"[numerics] {name} {r['setting']:g}: error {r['error']:.2e} ({r['worst']}), "
                  f"{r['wall_clock_s']:.0f} s; " + ", ".join(
                      f"phi {phi}: eta_eq {x['figures']['eta_eq_Pa_s']:.4g} Pa s, mu {x['figures']['mu_steady']:.4f}, "
                      f"audit {x['energy_audit_rel_error']:+.1e}" for phi, x in r["runs"].items()),
                  file=sys.stderr, flush=True)
    print("[numerics] melt scatter (step x 1.001): " + ", ".join(
        f"phi {phi}: " + ", ".join(f"{k} {v:.2e}" for k, v in s.items()) for phi, s in scatter.items()),
        file=sys.stderr, flush=True)
    _merge_summary(args.out, knobs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
