"""`make bench-dem`: speed of the shear stage as the pipeline runs it (wall series, grain
and contact dumps, restart files) against bare LIGGGHTS (same deck, no output) on the same
packing and steps, in the same run, serial and with 2 MPI ranks.  Prints particle-steps
per second of each and ratio = instrumented / bare."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import dem, geometry as geo, liggghts
from coupling.scene import write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--samples", type=int, default=2, help="run length in sample intervals")
    p.add_argument("--ranks", default="1,2")
    args = p.parse_args(argv)
    scene = json.loads(args.scene.read_text())
    s = dem.setup(scene)
    args.out.mkdir(parents=True, exist_ok=True)
    with h5py.File(args.packing) as f:
        atoms = {k: f[k][()] for k in ("id", "type", "x", "y", "radius", "mass")}
        attrs = dict(f.attrs)
    data = args.out / "start.data"
    geo.write_liggghts_data(data, x=atoms["x"], y=atoms["y"], radius=atoms["radius"], kind=atoms["type"],
                            mass=atoms["mass"], length=s.length, y_low=attrs["y_low_m"],
                            y_high=attrs["y_wall_top_m"] + 0.5 * attrs["thickness_m"] + 10 * s.d50, depth=s.slab)
    top = atoms["type"] == geo.WALL_TOP
    m = scene["material"]
    base = dem.material_vars(scene, friction=m["friction"], rolling=m["rolling_friction"],
                             wall_atom_mass=float(atoms["mass"][top].mean()))
    nsteps = args.samples * s.nsample
    base.update(datafile=data, fy_atom=-s.normal_force / top.sum(), V=s.velocity, nsteps=nsteps)
    n = atoms["id"].size
    rows = []
    for ranks in [int(r) for r in args.ranks.split(",")]:
        res = {}
        for kind in ("bare", "instrumented"):
            out = args.out / f"{kind}_np{ranks}"
            (out / "restart").mkdir(parents=True, exist_ok=True)
            v = dict(base)
            deck = "shear_bare.in"
            if kind == "instrumented":
                deck = "shear.in"
                v.update(nthermo=s.nthermo, nsample=s.nsample, nrestart=nsteps, outdir=out)
            wall = liggghts.run(deck, v, out / "log.lammps", ranks=ranks, total_steps=nsteps,
                                label=f"bench {kind} np{ranks}", project=True)
            res[kind] = n * nsteps / wall
            print(f"np={ranks} {kind:12s}: {n} particles x {nsteps} steps in {wall:7.2f} s = "
                  f"{res[kind]:.3e} particle-steps/s", flush=True)
        ratio = res["instrumented"] / res["bare"]
        print(f"np={ranks} ratio = instrumented / bare = {ratio:.3f}", flush=True)
        rows.append({"ranks": ranks, "particles": n, "steps": nsteps,
                     "bare_particle_steps_per_s": round(res["bare"]),
                     "instrumented_particle_steps_per_s": round(res["instrumented"]), "ratio": round(ratio, 3)})
    if len(rows) > 1:
        print(f"parallel speed-up (bare, np={rows[-1]['ranks']} / np={rows[0]['ranks']}) = "
              f"{rows[-1]['bare_particle_steps_per_s'] / rows[0]['bare_particle_steps_per_s']:.2f}")
    write_json(args.out / "bench_dem.json", {"runs": rows})
    # the keys the speed issue is checked against: instrumented / bare at each rank count
    write_json(args.out / "summary.json", {
        **{f"ratio_{r['ranks']}rank" + ("s" if r["ranks"] > 1 else ""): r["ratio"] for r in rows},
        "particles": n, "steps": nsteps, "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
