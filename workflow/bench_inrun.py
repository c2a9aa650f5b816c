"""`make bench-inrun`: the cost of conducting heat inside the DEM run (fix heat/friction
'conduct') against the same fix without it, on the same packing and steps, in the same run.

The shear stage's deck on dry_H45's packing, ``--steps`` steps, each program run ``--repeat``
times interleaved (the best loop time counts: the machines are shared); then the
instructions of ``--instructions`` steps of each under callgrind (a count the machine's load
does not move).  ``ratio`` = loop time with conduction / without; ``instruction_ratio``
likewise.  Writes results/bench_inrun/summary.json.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

from coupling import liggghts, material
from coupling.scene import write_json
from workflow.bench_dem import loop_time, start_data


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--k-c", type=float, default=1.55958e-6, help="contact conductance (W/K per contact of the slab)")
    p.add_argument("--velocity", type=float, default=1.0, help="the physical velocity the conduction stands for (m/s)")
    p.add_argument("--steps", type=int, default=8000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--instructions", type=int, default=200, help="steps under callgrind (0: off)")
    a = p.parse_args(argv)
    scene = json.loads(a.scene.read_text())
    s, n, base = start_data(scene, a.packing, a.out)
    m = scene["material"]
    base.update(nthermo=s.nthermo, nsample=s.nsample, nrestart=10 ** 9)
    conduct = {"kc": a.k_c, "cpv": material.specific_heat(m), "t0v": m["initial_temperature_K"],
               "tscale": s.velocity / a.velocity}
    kinds = {"fix": {}, "fix+conduction": conduct}
    best, rounds = {}, []
    for rep in range(a.repeat):
        walls = {}
        for kind, extra in kinds.items():
            out = (a.out / kind.replace("+", "_")).resolve()
            (out / "restart").mkdir(parents=True, exist_ok=True)
            v = dict(base, nsteps=a.steps, outdir=out, **extra)
            liggghts.run("shear.in", v, out / "log.lammps", total_steps=a.steps, label=f"bench-inrun {kind}",
                         project=True)
            walls[kind] = loop_time(out / "log.lammps")
            best[kind] = min(best.get(kind, walls[kind]), walls[kind])
            print(f"{kind:16s} run {rep + 1}: {n} particles x {a.steps} steps in {walls[kind]:.2f} s", flush=True)
        rounds.append(walls["fix+conduction"] / walls["fix"])
    counts = {}
    valgrind = shutil.which("valgrind")
    if a.instructions and valgrind:
        for kind, extra in kinds.items():
            out = (a.out / f"callgrind_{kind.replace('+', '_')}").resolve()
            (out / "restart").mkdir(parents=True, exist_ok=True)
            v = dict(base, nsteps=a.instructions, outdir=out, **extra)
            cmd = [valgrind, "--tool=callgrind", "--collect-atstart=no",
                   "--toggle-collect=LAMMPS_NS::Verlet::run(int)", f"--callgrind-out-file={out / 'callgrind.out'}"] + \
                liggghts.prepared_command("shear.in", v, out / "log.lammps", out, project=True)
            res = subprocess.run(cmd, cwd=out, capture_output=True, text=True, env=liggghts.clean_env())
            found = re.findall(r"Collected : (\d+)", res.stderr)
            if res.returncode != 0 or not found:
                raise SystemExit(f"bench-inrun: callgrind run of {kind} failed:\n{res.stderr[-2000:]}")
            counts[kind] = int(found[-1])
    summary = {"particles": n, "steps": a.steps, "repeats": a.repeat, "k_c_W_per_K": a.k_c,
               "velocity_m_per_s": a.velocity, "loop_s": {k: round(v, 3) for k, v in best.items()},
               "ratio": round(best["fix+conduction"] / best["fix"], 4), "ratio_per_round": [round(r, 4) for r in rounds]}
    if counts:
        summary.update(instructions=counts, instruction_ratio=round(counts["fix+conduction"] / counts["fix"], 4),
                       instructions_per_particle_step={k: round(c / (n * a.instructions), 1) for k, c in counts.items()})
    write_json(a.out / "summary.json", summary)
    print(f"ratio (conduction / fix alone) = {summary['ratio']}" +
          (f"; instructions {summary['instruction_ratio']}" if counts else ""), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
