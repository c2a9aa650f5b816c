"""`make bench-melt`: the step rate of a fully molten central layer (phi_m = 100 %) against
the dry gouge on the same packing (dry_H45's), measured in the same run.

Runs the shear stage of the melt_calibration scene over a short slip with melt.fraction 1
and 0, interleaved, best of --repeat, timed by LIGGGHTS' own "Loop time".  Reports steps
per second, particle-steps and grain-steps per second (a molten grain's spheres are one
grain) and their ratios; the time step is the same (the dashpots are integrated exactly,
so the melt sets no smaller step), so the step-rate ratio is the cost ratio of a run."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from coupling.scene import write_json
from workflow.bench_dem import loop_time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path, help="results/melt_calibration/scene.json")
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--slip-um", type=float, default=2.0)
    p.add_argument("--repeat", type=int, default=2)
    args = p.parse_args(argv)
    import subprocess
    base = json.loads(args.scene.read_text())
    best, info = {}, {}
    for rep in range(args.repeat):
        for label, fraction in (("dry", 0.0), ("melt", 1.0)):
            d = args.out / label
            d.mkdir(parents=True, exist_ok=True)
            sc = json.loads(json.dumps(base))
            sc["melt"]["fraction"] = fraction
            sc["loading"]["slip_um"] = args.slip_um
            sc["dem"].update(ranks=1, sample_every_um=args.slip_um, restart_every_um=args.slip_um)
            sc["name"] = f"bench_melt_{label}"
            write_json(d / "scene.json", sc)
            subprocess.run([sys.executable, "-m", "workflow.stages.shear", "--scene", str(d / "scene.json"),
                            "--packing", str(args.packing), "--out", str(d / "shear"), "--no-resume"],
                           check=True, stdout=subprocess.DEVNULL)
            wall = loop_time(d / "logs" / "shear.log")
            man = json.loads((d / "shear" / "manifest.json").read_text())
            atoms = _atoms(d / "shear" / "start.data")
            info[label] = {"atoms": atoms, "steps": man["dem_steps"]}
            best[label] = min(best.get(label, wall), wall)
            print(f"{label}: run {rep + 1}: {atoms} atoms x {man['dem_steps']} steps in {wall:.2f} s", flush=True)
    grains = _atoms(args.out / "dry" / "shear" / "start.data")
    rows = {}
    for label in best:
        steps = info[label]["steps"]
        rows[label] = {"atoms": info[label]["atoms"], "steps_per_s": round(steps / best[label], 1),
                       "particle_steps_per_s": round(info[label]["atoms"] * steps / best[label]),
                       "grain_steps_per_s": round(grains * steps / best[label])}
    out = {"runs": rows, "ratio_step_rate_melt_to_dry": round(rows["melt"]["steps_per_s"] / rows["dry"]["steps_per_s"], 3),
           "ratio_particle_rate_melt_to_dry": round(rows["melt"]["particle_steps_per_s"]
                                                    / rows["dry"]["particle_steps_per_s"], 3),
           "slip_um": args.slip_um, "repeats": args.repeat, "date": time.strftime("%Y-%m-%d")}
    write_json(args.out / "summary.json", out)
    print(json.dumps(out, indent=2))
    return 0


def _atoms(data: Path) -> int:
    with open(data) as fh:
        for line in fh:
            if line.strip().endswith("atoms"):
                return int(line.split()[0])
    raise SystemExit(f"{data}: no atom count")


if __name__ == "__main__":
    sys.exit(main())
