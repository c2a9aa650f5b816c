"""Benchmark `make bench-rock`: one coupled step of the thermal_rock pass (grain network of a
dry_H45 sample + the two FEM rocks, one monolithic sparse solve) against the bare dolfinx
solve of the same rock mesh (fem.heat.RockHeat: right-hand side assembly + the LU solve of
a matrix factorised once), in the same run; the bare solve serial and on 2 ranks.  Prints
seconds per step and ratios; writes results/bench_rock/bench_rock.json."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyvista  # noqa: F401  (VTK before dolfinx, see workflow/stages/thermal_rock.py)

UM = 1e-6


def bare(size: dict, steps: int, k: float, rho_cp: float) -> dict:
    """Time per step of the dolfinx rock alone (this process's communicator)."""
    from mpi4py import MPI
    from fem.heat import RockHeat
    from fem.mesh import build_rock_mesh
    rock = build_rock_mesh(size["length"], size["depth"], size["h_i"], size["h_far"], grading_depth=size["grading"])
    s = RockHeat(rock, conductivity=k, rho_cp=rho_cp, dt=1e-6, t_far=300.0, t_init=300.0)
    s.step(1e6)                                     # first solve: MUMPS factorisation
    rock.mesh.comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(steps):
        s.step(1e6)
    rock.mesh.comm.Barrier()
    dt = (time.perf_counter() - t0) / steps
    cells = rock.mesh.comm.allreduce(rock.mesh.topology.index_map(2).size_local, op=MPI.SUM)
    return {"s_per_step": dt, "cells": cells, "ranks": rock.mesh.comm.size}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--store", required=True, type=Path)
    p.add_argument("--kc", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--bare-only", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    from coupling.scene import read_json
    from coupling.store import Store
    from fem.rock_pass import rock_size
    scene = read_json(args.scene)
    mat = scene["material"]
    with Store(args.store) as st:
        slab = st.attrs["slab_thickness_m"]
        size = rock_size(scene, length=st.attrs["length_m"], d50=st.attrs["d50_m"],
                         slip=float(st.wall()["slip_m"][-1]))
    k, rho_cp = mat["conductivity_W_per_mK"] * slab, mat["conductivity_W_per_mK"] / mat["diffusivity_m2_per_s"] * slab
    if args.bare_only:
        from mpi4py import MPI
        r = bare(size, args.steps, k, rho_cp)
        if MPI.COMM_WORLD.rank == 0:
            print(json.dumps(r))
        return 0
    from coupling import thermal
    from coupling.liggghts import clean_env, mpirun_prefix
    from fem.coupled import CoupledStep
    from fem.rock_pass import LOWER, UPPER, build_rocks, wall_contacts
    args.out.mkdir(parents=True, exist_ok=True)
    res = {"steps": args.steps, "rock_depth_um": size["depth"] / UM, "h_interface_um": size["h_i"] / UM}
    res["bare_serial"] = bare(size, args.steps, k, rho_cp)
    print(f"[bench-rock] bare dolfinx rock, 1 rank: {res['bare_serial']['s_per_step'] * 1e3:.2f} ms per step "
          f"({res['bare_serial']['cells']} cells)", file=sys.stderr, flush=True)
    env = clean_env()
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    out = subprocess.run(mpirun_prefix(2) + [sys.executable, "-m", "workflow.bench_rock", "--scene", str(args.scene), "--store",
                                str(args.store), "--kc", str(args.kc), "--out", str(args.out), "--steps",
                                str(args.steps), "--bare-only"], env=env, capture_output=True, text=True, check=True)
    res["bare_2_ranks"] = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"[bench-rock] bare dolfinx rock, 2 ranks: {res['bare_2_ranks']['s_per_step'] * 1e3:.2f} ms per step",
          file=sys.stderr, flush=True)
    # the coupled step on a sample of the source run
    k_c = scene["network"]["k_c_W_per_K"] or read_json(args.kc)["k_c_W_per_K"]
    cp = mat["conductivity_W_per_mK"] / (mat["density_kg_m3"] * mat["diffusivity_m2_per_s"])
    with Store(args.store) as st:
        ns = thermal.load_samples(st, points=True)
    kk = len(ns.slip) // 2
    ops, _ = build_rocks(scene, size, slab, ("fem", "chain"))
    C = ns.mass * cp
    links = thermal.interpolated_links(ns, kk, 0.5, k_c)
    contacts = [wall_contacts(ns, kk, w, k_c) for w in (LOWER, UPPER)]
    power = np.full(C.size, 1e-6)
    for name, o in ops.items():
        step = CoupledStep(C, o, o)
        T, T_r = np.full(C.size, 300.0), [np.full(o.K.shape[0], 300.0)] * 2
        T, T_r, _ = step.step(T, T_r, 1e-6, links, k_c, contacts, source=power)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            T, T_r, _ = step.step(T, T_r, 1e-6, links, k_c, contacts, source=power)
        res[f"coupled_{name}"] = {"s_per_step": (time.perf_counter() - t0) / args.steps,
                                  "unknowns": int(C.size + 2 * o.K.shape[0]), "grains": int(C.size)}
        print(f"[bench-rock] coupled step, grains + 2 rocks ({name}): {res[f'coupled_{name}']['s_per_step'] * 1e3:.1f} ms "
              f"({res[f'coupled_{name}']['unknowns']} unknowns)", file=sys.stderr, flush=True)
    b1 = res["bare_serial"]["s_per_step"]
    res["ratio_coupled_fem_over_bare_serial"] = res["coupled_fem"]["s_per_step"] / b1
    res["ratio_coupled_chain_over_bare_serial"] = res["coupled_chain"]["s_per_step"] / b1
    res["ratio_bare_2_ranks_over_serial"] = res["bare_2_ranks"]["s_per_step"] / b1
    print(f"ratio coupled (FEM rocks) / bare dolfinx = {res['ratio_coupled_fem_over_bare_serial']:.2f}; "
          f"coupled (chains) / bare = {res['ratio_coupled_chain_over_bare_serial']:.2f}; "
          f"bare 2 ranks / 1 rank = {res['ratio_bare_2_ranks_over_serial']:.2f}")
    (args.out / "bench_rock.json").write_text(json.dumps(res, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
