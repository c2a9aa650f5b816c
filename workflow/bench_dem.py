"""`make bench-dem`: speed of the shear stage as the pipeline runs it (heat "all", wall
series, grain and contact dumps, restart files) against bare LIGGGHTS (same deck, no fix,
no output) on the same packing and steps, in the same run, serial and with 2 MPI ranks.

Three programs per rank count, interleaved, each run ``--repeat`` times (the best time
counts: the machines are shared):
- ``liggghts``: Debian's liggghts, bare deck (the issue's baseline);
- ``bare``: build/gouge-liggghts, bare deck (the project's compiled pair variant, no fix);
- ``instrumented``: build/gouge-liggghts, the shear stage's deck.
Times are LIGGGHTS' loop times (the steps, not the start-up).  Prints particle-steps per
second and ratio = instrumented / liggghts (and / bare), from the best run of each, and the
same ratio within each round of the three (the programs of a round run minutes apart, so the
machine's drift cancels better: ``ratio_per_round``, ``ratio_median_of_rounds``).

``--instructions N`` (on in `make bench-dem`, N = 200): the same three programs on 1 rank
for N steps under valgrind's callgrind, counting the instructions executed inside
LAMMPS_NS::Verlet::run (the steps, not the set-up or the reading of the data): a count
that does not depend on what else the machine runs, where the timings of shared machines
vary by 25 %.  ``instruction_ratio_1rank`` = liggghts' count / instrumented's (an estimate
of ratio_1rank at equal instructions per cycle: it misses cache effects).

``--clumps-scene/--clumps-packing`` (on in `make bench-dem` when dryc_H45 is packed, issue
14): the instrumented shear deck on the clumped packing of dryc_H45 (fix rigid), the same
steps, interleaved with the rounds above on 1 rank: its particle-steps (spheres) and
grain-steps per second, and ``clumps_to_round_grain_steps`` = clumped / round grain-steps
per second.  With ``--instructions`` too, the clumped run's instructions under callgrind on 1
rank and on 2 (each rank its own count), split by function: ``clumps_instruction_speedup_2ranks``
(the 1-rank count over the larger rank's), the share of fix rigid's per-body work (its loop over
every body, done whole on every rank: ``clumps_rigid_bodies_share_1rank``, and that work on each
rank of 2 over the 1-rank run's, ``clumps_rigid_bodies_per_rank_2ranks``: 1 if every rank does
all of it) and of the MPI libraries on 2 ranks (their polling included:
``clumps_mpi_share_2ranks``): what keeps 2 ranks from halving a clumped run."""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from coupling import dem, geometry as geo, liggghts
from coupling.scene import write_json


def loop_time(log: Path) -> float:
    """LIGGGHTS' own timing of the run's steps ("Loop time of T on N procs"): the steps
    only, without start-up, and to the microsecond (the run's wall-clock is polled)."""
    times = re.findall(r"^Loop time of ([0-9.eE+-]+) on", liggghts.read_log(log), flags=re.M)
    if not times:
        raise SystemExit(f"{log}: no 'Loop time' line (did the run finish?)")
    return sum(float(t) for t in times)


def start_data(scene: dict, packing: Path, out: Path):
    """The packing as a LIGGGHTS data file in ``out`` and the shear deck's variables of the
    scene (no run length, no output folder): (dem.setup, atom count, variables)."""
    s = dem.setup(scene)
    out.mkdir(parents=True, exist_ok=True)
    with h5py.File(packing) as f:
        atoms = {k: f[k][()] for k in ("id", "type", "x", "y", "radius", "mass")}
        attrs = dict(f.attrs)
    data = (out / "start.data").resolve()
    geo.write_liggghts_data(data, x=atoms["x"], y=atoms["y"], radius=atoms["radius"], kind=atoms["type"],
                            mass=atoms["mass"], length=s.length, y_low=attrs["y_low_m"],
                            y_high=attrs["y_wall_top_m"] + 0.5 * attrs["thickness_m"] + 10 * s.d50, depth=s.slab)
    top = atoms["type"] == geo.WALL_TOP
    m = scene["material"]
    base = dem.material_vars(scene, friction=m["friction"], rolling=m["rolling_friction"],
                             wall_atom_mass=float(atoms["mass"][top].mean()))
    base.update(datafile=data, fy_atom=-s.normal_force / top.sum(), V=s.velocity)
    return s, int(atoms["id"].size), base


def clump_start(scene: dict, packing: Path, out: Path):
    """The clumped packing as the shear stage starts it (data file, fix rigid's infile) in
    ``out``: (dem.setup, atom count, grain count, variables)."""
    from coupling import atomtypes, clumps
    from workflow.stages.shear import write_clumps
    s = dem.setup(scene)
    out.mkdir(parents=True, exist_ok=True)
    with h5py.File(packing) as f:
        atoms = {k: f[k][()] for k in ("id", "type", "x", "y", "radius", "mass", "molecule", "weight")}
        bodies = {k: f["clumps"][k][()] for k in ("grain", "radius", "mass", "izz")}
        attrs = dict(f.attrs)
    write_clumps(out, atoms, bodies, s.length)
    data = (out / "start.data").resolve()
    geo.write_liggghts_data(data, ids=atoms["id"], x=atoms["x"], y=atoms["y"], radius=atoms["radius"],
                            kind=atoms["type"], mass=atoms["mass"], length=s.length, y_low=attrs["y_low_m"],
                            y_high=attrs["y_wall_top_m"] + 0.5 * attrs["thickness_m"] + 10 * s.d50, depth=s.slab,
                            atom_style=dem.MELT_ATOM_STYLE, molecule=atoms["molecule"])
    top = atoms["type"] == geo.WALL_TOP
    m = scene["material"]
    base = dem.material_vars(scene, friction=m["friction"], rolling=m["rolling_friction"],
                             wall_atom_mass=float(atoms["mass"][top].mean()), melt=True)
    base.update(datafile=data, fy_atom=-s.normal_force / top.sum(), V=s.velocity,
                **clumps.deck_vars((out / "bodies.txt").resolve()),
                kefactor=repr(clumps.kinetic_energy_factor(bodies["grain"].size)), wallkeep=1)
    return s, int(atoms["id"].size), int(bodies["grain"].size), base


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--samples", type=int, default=2, help="run length in sample intervals")
    p.add_argument("--ranks", default="1,2")
    p.add_argument("--instructions", type=int, default=0, metavar="N",
                   help="also count the instructions of N steps of each program under callgrind (0: off)")
    p.add_argument("--repeat", type=int, default=3, help="runs of each program (the best counts; 3: on shared machines the same run varies by 25 %%)")
    p.add_argument("--clumps-scene", type=Path, help="dem.json of dryc_H45: also the clumped run on 1 rank")
    p.add_argument("--clumps-packing", type=Path)
    args = p.parse_args(argv)
    scene = json.loads(args.scene.read_text())
    s, n, base = start_data(scene, args.packing, args.out)
    nsteps = args.samples * s.nsample
    base["nsteps"] = nsteps
    rows = []
    kinds = {"liggghts": ("shear_bare.in", False), "bare": ("shear_bare.in", True),
             "instrumented": ("shear.in", True)}
    clump = None
    if args.clumps_scene:
        cs, cn, cgrains, cbase = clump_start(json.loads(args.clumps_scene.read_text()), args.clumps_packing,
                                             args.out / "clumps_np1")
        cbase["nsteps"] = nsteps
        clump = {"best": None, "atoms": cn, "grains": cgrains}
    n_grains = int(s.n_grains)
    for ranks in [int(r) for r in args.ranks.split(",")]:
        best = {}
        paired = []                                  # instrumented / liggghts within each round
        for rep in range(args.repeat):
            walls = {}
            for kind, (deck, project) in kinds.items():
                out = args.out / f"{kind}_np{ranks}"
                (out / "restart").mkdir(parents=True, exist_ok=True)
                v = dict(base)
                if kind == "instrumented":
                    v.update(nthermo=s.nthermo, nsample=s.nsample, nrestart=nsteps, outdir=out)
                liggghts.run(deck, v, out / "log.lammps", ranks=ranks, total_steps=nsteps,
                             label=f"bench {kind} np{ranks}", project=project)
                wall = loop_time(out / "log.lammps")
                best[kind] = min(best.get(kind, wall), wall)
                walls[kind] = wall
                print(f"np={ranks} {kind:12s} run {rep + 1}: {n} particles x {nsteps} steps in {wall:7.2f} s "
                      f"= {n * nsteps / wall:.3e} particle-steps/s", flush=True)
            paired.append(walls["liggghts"] / walls["instrumented"])
            if clump is not None and ranks == 1:
                out = args.out / "clumps_np1"
                (out / "restart").mkdir(parents=True, exist_ok=True)
                v = dict(cbase, nthermo=cs.nthermo, nsample=cs.nsample, nrestart=nsteps, outdir=out)
                liggghts.run("shear.in", v, out / "log.lammps", ranks=1, total_steps=nsteps, label="bench clumps np1",
                             project=True, cwd=out)
                wall = loop_time(out / "log.lammps")
                clump["best"] = min(clump["best"] or wall, wall)
                print(f"np=1 clumps       run {rep + 1}: {cn} particles ({cgrains} grains) x {nsteps} steps in "
                      f"{wall:7.2f} s = {cn * nsteps / wall:.3e} particle-steps/s", flush=True)
        res = {k: n * nsteps / t for k, t in best.items()}
        ratio = res["instrumented"] / res["liggghts"]
        print(f"np={ranks} ratio = instrumented / liggghts = {ratio:.3f}; instrumented / bare = "
              f"{res['instrumented'] / res['bare']:.3f}; bare / liggghts = {res['bare'] / res['liggghts']:.3f}; "
              f"per round {', '.join(f'{r:.3f}' for r in paired)} (median {float(np.median(paired)):.3f})",
              flush=True)
        rows.append({"ranks": ranks, "particles": n, "steps": nsteps, "repeats": args.repeat,
                     "liggghts_particle_steps_per_s": round(res["liggghts"]),
                     "bare_particle_steps_per_s": round(res["bare"]),
                     "instrumented_particle_steps_per_s": round(res["instrumented"]),
                     "ratio": round(ratio, 3),
                     "ratio_per_round": [round(r, 3) for r in paired],
                     "ratio_median_of_rounds": round(float(np.median(paired)), 3),
                     "ratio_to_compiled_bare": round(res["instrumented"] / res["bare"], 3),
                     "compiled_bare_to_liggghts": round(res["bare"] / res["liggghts"], 3)})
    if len(rows) > 1:
        print(f"parallel speed-up (liggghts, np={rows[-1]['ranks']} / np={rows[0]['ranks']}) = "
              f"{rows[-1]['liggghts_particle_steps_per_s'] / rows[0]['liggghts_particle_steps_per_s']:.2f}")
    write_json(args.out / "bench_dem.json", {"runs": rows})      # kept if the counts below fail
    counts = instruction_counts(args, base, kinds, s) if args.instructions else {}
    if counts:
        print(f"np=1 instructions in {args.instructions} steps: " + ", ".join(f"{k} {v:.4e}" for k, v in counts.items())
              + f"; liggghts / instrumented = {counts['liggghts'] / counts['instrumented']:.3f}, "
              f"bare / instrumented = {counts['bare'] / counts['instrumented']:.3f}", flush=True)
    write_json(args.out / "bench_dem.json", {"runs": rows, "instructions": counts})
    # the keys the speed issue is checked against: instrumented / bare LIGGGHTS at each rank count
    def key(r, name):
        return f"{name}_{r['ranks']}rank" + ("s" if r["ranks"] > 1 else "")
    clump_keys = {}
    if clump is not None:
        round_1 = next(r for r in rows if r["ranks"] == 1)
        round_grain_rate = round_1["instrumented_particle_steps_per_s"] * n_grains / n
        clump_keys = {"clumps_particle_steps_per_s": round(clump["atoms"] * nsteps / clump["best"]),
                      "clumps_grain_steps_per_s": round(clump["grains"] * nsteps / clump["best"]),
                      "round_grain_steps_per_s": round(round_grain_rate),
                      "round_particle_steps_per_s": round_1["instrumented_particle_steps_per_s"],
                      "clumps_to_round_grain_steps": round(clump["grains"] * nsteps / clump["best"] / round_grain_rate, 3),
                      "clumps_to_round_particle_steps": round(clump["atoms"] * nsteps / clump["best"]
                                                              / round_1["instrumented_particle_steps_per_s"], 3)}
        print("np=1 clumps against round (instrumented): " + ", ".join(f"{k} {v}" for k, v in clump_keys.items()),
              flush=True)
        if args.instructions:
            prof = clump_profile(args, cbase, cs)
            clump_keys.update(prof)
            if prof:
                print("clumps under callgrind: " + ", ".join(f"{k} {v}" for k, v in prof.items()), flush=True)
    write_json(args.out / "summary.json", {
        **clump_keys,
        **{key(r, "ratio"): r["ratio"] for r in rows},
        **{key(r, "ratio_to_compiled_bare"): r["ratio_to_compiled_bare"] for r in rows},
        "particles": n, "steps": nsteps, "runs": rows,
        **({"instruction_ratio_1rank": round(counts["liggghts"] / counts["instrumented"], 3),
            "instruction_ratio_to_compiled_bare_1rank": round(counts["bare"] / counts["instrumented"], 3),
            "instructions_per_particle_step": {k: round(v / (n * args.instructions), 1) for k, v in counts.items()}}
           if counts else {})})
    return 0


#: fix rigid's per-body work (the loops over every body of initial_integrate and
#: final_integrate, and the rotations they call); set_xv and set_v go over the local atoms
RIGID_BODY_FUNCTIONS = ("LAMMPS_NS::FixRigid::initial_integrate(int)", "MathExtra::richardson(",
                        "MathExtra::angmom_to_omega(", "MathExtra::mq_to_omega(", "MathExtra::q_to_exyz(",
                        "MathExtra::quat_to_mat(")
#: the objects of the MPI libraries (Open MPI's, and its transports)
MPI_OBJECTS = ("openmpi", "libopen-pal", "libopen-rte", "libmpi")


def callgrind_functions(path: Path) -> tuple[int, list[tuple[int, str]]]:
    """The total and the per-function self counts (count, 'file:function [object]') of a
    callgrind file, from callgrind_annotate."""
    res = subprocess.run(["callgrind_annotate", "--threshold=100", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"bench-dem: callgrind_annotate {path} failed:\n{res.stderr[-1000:]}")
    rows, total = [], None
    for line in res.stdout.splitlines():
        m = re.match(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*)$", line)
        if not m:
            continue
        count, name = int(m.group(1).replace(",", "")), m.group(2)
        if "PROGRAM TOTALS" in name:
            total = count
        else:
            rows.append((count, name))
    if total is None:
        raise SystemExit(f"bench-dem: {path}: no PROGRAM TOTALS in callgrind_annotate's output")
    return total, rows


def clump_profile(args, cbase: dict, cs) -> dict:
    """The clumped run's instructions over ``args.instructions`` steps on 1 rank and on 2,
    by function (the module docstring's keys)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None or shutil.which("callgrind_annotate") is None:
        print("bench-dem: valgrind or callgrind_annotate not found: no clumped profile", file=sys.stderr)
        return {}
    prof = {}
    for ranks in (1, 2):
        out = (args.out / f"callgrind_clumps_np{ranks}").resolve()
        shutil.rmtree(out, ignore_errors=True)
        (out / "restart").mkdir(parents=True)
        for name in ("bodies.txt", "clumps.json"):
            shutil.copy(args.out / "clumps_np1" / name, out / name)
        v = dict(cbase, nsteps=args.instructions, nthermo=cs.nthermo, nsample=cs.nsample,
                 nrestart=10 * args.instructions, outdir=out, rigidfile=out / "bodies.txt")
        inner = liggghts.prepared_command("shear.in", v, out / "log.lammps", out, project=True)
        cmd = (liggghts.mpirun_prefix(ranks) if ranks > 1 else []) + [
            valgrind, "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=LAMMPS_NS::Verlet::run(int)",
            f"--callgrind-out-file={out / 'callgrind.out.%p'}"] + inner
        print(f"[bench-dem] clumps: {args.instructions} steps under callgrind on {ranks} rank(s)", file=sys.stderr,
              flush=True)
        res = subprocess.run(cmd, cwd=out, capture_output=True, text=True, env=liggghts.clean_env())
        files = sorted(out.glob("callgrind.out.*"))
        if res.returncode != 0 or len(files) != ranks:
            raise SystemExit(f"bench-dem: callgrind run of the clumps on {ranks} rank(s) failed:\n{res.stderr[-2000:]}")
        per_rank = []
        for f in files:
            total, rows = callgrind_functions(f)
            body = sum(c for c, name in rows if any(k in name for k in RIGID_BODY_FUNCTIONS))
            mpi = sum(c for c, name in rows if any(k in name.rsplit("[", 1)[-1] for k in MPI_OBJECTS))
            per_rank.append({"total": total, "rigid_bodies": body, "mpi": mpi})
        prof[ranks] = per_rank
    one, two = prof[1][0], prof[2]
    top = max(two, key=lambda r: r["total"])
    return {"clumps_instructions_1rank": one["total"],
            "clumps_instructions_2ranks_per_rank": [r["total"] for r in two],
            "clumps_instruction_speedup_2ranks": round(one["total"] / top["total"], 3),
            "clumps_rigid_bodies_share_1rank": round(one["rigid_bodies"] / one["total"], 4),
            "clumps_rigid_bodies_per_rank_2ranks": round(top["rigid_bodies"] / one["rigid_bodies"], 3),
            "clumps_mpi_share_2ranks": round(top["mpi"] / top["total"], 4)}


def instruction_counts(args, base: dict, kinds: dict, s) -> dict:
    """Instructions executed inside Verlet::run by each program over ``args.instructions``
    steps on 1 rank (callgrind, collection on only in that function)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        print("bench-dem: valgrind not found (Debian package valgrind): no instruction counts", file=sys.stderr)
        return {}
    counts = {}
    for kind, (deck, project) in kinds.items():
        out = (args.out / f"callgrind_{kind}").resolve()       # the run's cwd is out: absolute paths
        (out / "restart").mkdir(parents=True, exist_ok=True)
        v = dict(base, nsteps=args.instructions)
        if kind == "instrumented":
            v.update(nthermo=s.nthermo, nsample=s.nsample, nrestart=10 * args.instructions, outdir=out)
        cmd = [valgrind, "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=LAMMPS_NS::Verlet::run(int)",
               f"--callgrind-out-file={out / 'callgrind.out'}"] + \
            liggghts.prepared_command(deck, v, out / "log.lammps", out, project=project)
        print(f"[bench-dem] {kind}: {args.instructions} steps under callgrind", file=sys.stderr, flush=True)
        res = subprocess.run(cmd, cwd=out, capture_output=True, text=True, env=liggghts.clean_env())
        found = re.findall(r"Collected : (\d+)", res.stderr)
        if res.returncode != 0 or not found:
            raise SystemExit(f"bench-dem: callgrind run of {kind} failed:\n{res.stderr[-2000:]}")
        counts[kind] = int(found[-1])
    return counts


if __name__ == "__main__":
    sys.exit(main())
