"""`make calibrate-clumps`: choose the clumps' shape (grains.clump_spread, the polygon's size
relative to the grain, at grains.clump_spheres spheres) so that the clumped reference gouge
dryc_H45 reaches the SPEC steady friction 0.46 with grain friction 0.8 and no rolling
resistance (issue 14).

A clump's shape is part of its packing, so each value packs anew (the pack stage, the
scene's seed) and shears over a shorter slip than the reference run (the shear stage),
one LIGGGHTS run per core at a time; both stages resume.  The plateau mean of tau / sigma_n
of each run is interpolated at the target.  Writes calibration.json and calibration.png in
--out.  The value found goes into the dryc scene files by hand (a scene states its
parameters)."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from coupling.scene import SCHEMA, SceneError, validate, write_json
from workflow.calibrate_angularity import at_target, plot, run_and_measure
from workflow.jobs import default_jobs


def one(folder: Path) -> int:
    """Pack and shear one value's scene (folder/dem.json), each stage skipped when done."""
    stage = lambda *a: subprocess.run([sys.executable, "-m", *a], check=True)
    if not (folder / "packing.h5").exists():
        stage("workflow.stages.pack", "--scene", str(folder / "dem.json"), "--out", str(folder / "packing.h5"))
    if not (folder / "shear" / "manifest.json").exists():
        stage("workflow.stages.shear", "--scene", str(folder / "dem.json"), "--packing", str(folder / "packing.h5"),
              "--out", str(folder / "shear"))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", type=Path, help="dem.json of dryc_H45 (validate's)")
    p.add_argument("--out", type=Path)
    p.add_argument("--values", default="0.2,0.3,0.4,0.55", help="clump_spread values to run (each below the "
                   "sphere ratio: a clump in one piece)")
    p.add_argument("--spheres", type=int, help="spheres per clump (default: the scene's)")
    p.add_argument("--sphere-ratio", type=float, help="clump_sphere_ratio (default: the scene's)")
    p.add_argument("--aspect", type=float, help="clump_aspect, the polygon's ellipse (default: the scene's)")
    p.add_argument("--layout", choices=("polygon", "chain"), help="clump_layout (default: the scene's)")
    p.add_argument("--bend", type=float, help="clump_bend_deg of a chain (default: the scene's)")
    p.add_argument("--slip-um", type=float, default=150.0)
    p.add_argument("--plateau-from-um", type=float, default=50.0)
    p.add_argument("--target", type=float, default=0.46)
    p.add_argument("--jobs", type=int, default=default_jobs())
    p.add_argument("--one", type=Path, help=argparse.SUPPRESS)      # one value's stages (a job)
    args = p.parse_args(argv)
    if args.one:
        return one(args.one)
    if args.scene is None or args.out is None:
        p.error("--scene and --out are required")
    base = json.loads(args.scene.read_text())
    if base.get("grains", {}).get("model") != "clumps":
        print(f"{args.scene}: grains.model is not 'clumps'", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    spheres = args.spheres or base["grains"]["clump_spheres"]
    ratio = args.sphere_ratio or base["grains"]["clump_sphere_ratio"]
    aspect = args.aspect or base["grains"].get("clump_aspect", 1.0)
    layout = args.layout or base["grains"].get("clump_layout", "polygon")
    bend = args.bend if args.bend is not None else base["grains"].get("clump_bend_deg", 0.0)
    shape = (f"n{spheres}_r{ratio:g}" + (f"_a{aspect:g}" if aspect != 1.0 else "")
             + (f"_chain_b{bend:g}" if layout == "chain" else ""))
    values = [float(v) for v in args.values.split(",")]
    scenes = {}
    for sp in values:
        sc = json.loads(json.dumps(base))
        sc["grains"].update(clump_spread=sp, clump_spheres=spheres, clump_sphere_ratio=ratio, clump_aspect=aspect,
                            clump_layout=layout, clump_bend_deg=bend)
        sc["loading"]["slip_um"] = args.slip_um
        sc.setdefault("analysis", {})["plateau_from_um"] = args.plateau_from_um
        sc["dem"]["ranks"] = 1
        sc["dem"]["sample_every_um"] = args.slip_um / 3
        sc["dem"]["restart_every_um"] = 25.0
        sc["name"] = f"{base['name']}_{shape}_spread_{sp:g}"
        # a shape has its own step bound (its smallest spheres, its lightest contact), a spread
        # must stay below the ratio (one piece), the shorter slip has its own intervals: every
        # value's scene passes validate before any runs
        try:
            validate({k: sc[k] for k in SCHEMA if k in sc},
                     f"{args.scene} with --spheres {spheres} --sphere-ratio {ratio:g} --aspect {aspect:g} "
                     f"--layout {layout} --bend {bend:g} --values {sp:g} "
                     f"--slip-um {args.slip_um:g}")
        except SceneError as e:
            print(f"calibrate-clumps: {e}", file=sys.stderr)
            return 2
        scenes[sp] = sc
    jobs, done = [], {}
    for sp, sc in scenes.items():
        d = args.out / f"{shape}_spread_{sp:g}"
        d.mkdir(exist_ok=True)
        write_json(d / "dem.json", sc)
        jobs.append((f"clump_spread = {sp:g}", d, [sys.executable, "-m", "workflow.calibrate_clumps", "--one", str(d)]))
        done[sp] = d
    plateaus = run_and_measure(jobs, done, base, args.jobs, args.plateau_from_um)
    rows = []
    for sp in sorted(done):
        m, sd = plateaus[sp]
        pk = json.loads((done[sp] / "pack.json").read_text()) if (done[sp] / "pack.json").exists() else {}
        rows.append({"clump_spread": sp, "clump_spheres": spheres, "clump_sphere_ratio": ratio, "clump_aspect": aspect,
                     "clump_layout": layout, "clump_bend_deg": bend,
                     "mu_steady": round(m, 4), "mu_std": round(sd, 4),
                     "solid_fraction_compacted": pk.get("solid_fraction_compacted")})
        print(f"clump_spread = {sp:5.3f}: plateau mu = {m:.4f} +- {sd:.4f}")
    x = np.array([r["clump_spread"] for r in rows])
    best = at_target(x, np.array([r["mu_steady"] for r in rows]), args.target, "clump_spread")
    write_json(args.out / "calibration.json", {"target_mu": args.target, "slip_um": args.slip_um,
                                               "plateau_from_um": args.plateau_from_um, "clump_spheres": spheres,
                                               "clump_sphere_ratio": ratio, "clump_aspect": aspect,
                                               "clump_layout": layout, "clump_bend_deg": bend,
                                               "runs": rows, "clump_spread_at_target": best})
    plot(rows, "clump_spread", args.target, ("chain spacing" if layout == "chain" else "clump spread")
         + f" ({spheres} spheres of {ratio:g} R" + (f", aspect {aspect:g}" if aspect != 1.0 else "")
         + (f", bends up to {bend:g} deg)" if layout == "chain" else ")"),
         args.out / "calibration.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
