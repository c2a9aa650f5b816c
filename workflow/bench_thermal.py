"""`make bench-thermal`: the second thermal pass over a stored run (all samples, every
velocity of the scene) timed against plain sparse solves of the same size in the same run.

- the pass (coupling.thermal.second_pass): per sample one union pattern, values refilled per
  sub-step, a Cholesky factorisation (PETSc/CHOLMOD) whose symbolic analysis is reused;
- ``ms_per_sample``: its time per sample and velocity (ms), pattern building included;
- ``ratio_to_cholesky``: that time over the time of one Cholesky solve of the same network
  matrix (each sample's matrix solved from scratch with CHOLMOD: ordering, analysis, numeric
  factorisation, solve), measured over every sample in the same run; ``ratio_to_cholesky_
  numeric`` the same against one numeric refactorisation + solve of the pass's own solver
  (the floor of one sub-step: a sample has substeps_per_sample of them);
- the "before" (``--baseline-old``, on by default): the former path (links rebuilt, an
  assembled matrix and a sparse LU per sub-step, second_pass(method="lu")), timed in the
  same run, and the largest difference of its temperatures from the new ones;
- the whole pass with other backends (``--also``, default petsc-natural, the default before
  the native Cholesky), ``ms_per_sample_<backend>``;
- the plain scipy spsolve baseline of the earlier versions (``baseline_spsolve_s``,
  ``ratio_pass_over_baseline``; ``--no-spsolve`` skips it);
- ``--profile``: cProfile of one velocity's pass (where the time goes).
Writes bench_thermal.json and summary.json in --out."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from coupling import material, network, thermal
from coupling.network import CholeskySolver, Links, laplacian
from coupling.scene import write_json
from coupling.store import Store


def cholesky_reference(ns, k_c: float, cp: float, dt: float, backend: str) -> dict:
    """Seconds of one Cholesky solve of each sample's network matrix (C/dt + k_c (L + D) on the
    pattern of samples k, k + 1 at w = 1), averaged over the samples: ``full_s`` from scratch
    with CHOLMOD (a new solver: its AMD ordering and analysis, numeric factorisation, solve),
    ``numeric_s`` a numeric refactorisation + solve of the pass's own solver (``backend``, on the
    pattern in the order the pass uses), i.e. the floor of one sub-step."""
    n = ns.mass.size
    C = ns.mass * cp
    t_full = t_num = 0.0
    count = 0
    rng = np.random.default_rng(0)
    full_backend = "cholmod" if network.default_backend() != "splu" else "splu"
    for k in range(len(ns.slip) - 1):
        b = rng.random(n)
        pat = thermal.pair_pattern_of(ns, k, ordered=network.ordered_backend(backend))
        perm = pat.get("perm", np.arange(n))
        data = k_c * pat["lap1"].astype(float)
        data[pat["diag"]] += (C / dt + k_c * ns.wall_contacts[k + 1])[perm]
        # the same matrix in the grains' own order, for the from-scratch solve
        A = sp.csr_matrix((data, pat["indices"], pat["indptr"]), shape=(n, n))
        inv = np.empty(n, np.int64)
        inv[perm] = np.arange(n)
        A0 = A[inv][:, inv].tocsr()
        A0.sort_indices()
        t0 = time.perf_counter()
        s = CholeskySolver(A0.indptr, A0.indices, A0.data, backend=full_backend)
        s.solve(b, sweeps=0)
        t_full += time.perf_counter() - t0
        s.destroy()
        s = CholeskySolver(pat["indptr"], pat["indices"], data, backend=backend)
        s.solve(b[perm], sweeps=0)
        t0 = time.perf_counter()
        s.refactor()
        s.solve(b[perm], sweeps=0)
        t_num += time.perf_counter() - t0
        s.destroy()
        count += 1
    return {"full_s": t_full / count, "numeric_s": t_num / count, "full_backend": full_backend}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, type=Path, help="scene.json of a thermal scene")
    p.add_argument("--store", required=True, type=Path)
    p.add_argument("--kc", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--backend", default=None, help="native (the default), petsc-natural, cholmod, petsc, splu")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                   help="threads of the native factorisations: the pass is timed with each (the first is the "
                        "summary's ms_per_sample)")
    p.add_argument("--also", nargs="*", default=["petsc-natural"],
                   help="other backends whose whole pass is timed too (patterns rebuilt), as "
                        "ms_per_sample_<backend>: petsc-natural is the default before the native one")
    p.add_argument("--baseline-old", dest="baseline_old", action=argparse.BooleanOptionalAction, default=True,
                   help="also time the former LU path (the 'before')")
    p.add_argument("--spsolve", action=argparse.BooleanOptionalAction, default=True,
                   help="also time the plain spsolve baseline of the earlier versions")
    p.add_argument("--profile", action="store_true", help="cProfile of one velocity's pass (new path)")
    args = p.parse_args(argv)
    scene = json.loads(args.scene.read_text())
    th, mat = scene["thermal"], scene["material"]
    k_c = network.contact_conductance(scene["network"], args.kc)
    cp = material.specific_heat(mat)
    backend = args.backend or network.default_backend()
    t0 = time.perf_counter()
    with Store(args.store) as st:
        ns = thermal.load_samples(st)
    t_load = time.perf_counter() - t0
    n = ns.mass.size
    nsamp = ns.slip.size
    vel = th["velocities_m_per_s"]
    sub = th["substeps_per_sample"]
    per = (nsamp - 1) * len(vel)                     # sample intervals x velocities
    t_threads = {}
    for th_count in args.threads if backend == "native" else [1]:
        ns.pairs.clear()                             # every timing builds its patterns and analyses afresh
        t0 = time.perf_counter()
        new = {V: thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=sub, backend=backend,
                                      threads=th_count) for V in vel}
        t_threads[th_count] = time.perf_counter() - t0
        print(f"[bench-thermal] pass, {th_count} thread(s): {t_threads[th_count] / per * 1e3:.3f} ms per sample",
              file=sys.stderr, flush=True)
    t_pass = t_threads[args.threads[0] if backend == "native" else 1]
    t_also = {}
    for other in args.also:
        if other == backend:
            continue
        ns.pairs.clear()
        t0 = time.perf_counter()
        for V in vel:
            thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=sub, backend=other)
        t_also[other] = time.perf_counter() - t0
        print(f"[bench-thermal] pass with {other}: {t_also[other] / per * 1e3:.3f} ms per sample",
              file=sys.stderr, flush=True)
    ns.pairs.clear()
    rows = {"grains": n, "samples": nsamp, "velocities": len(vel), "implicit_steps": per * sub, "backend": backend,
            "load_s": round(t_load, 3), "pass_s": round(t_pass, 3),
            "pass_per_sample_s": t_pass / per, "pass_per_sample_per_grain_s": t_pass / (per * n)}
    V_mid = vel[len(vel) // 2]
    dt_mid = float(np.median(np.diff(ns.slip))) / V_mid / sub
    ref = cholesky_reference(ns, k_c, cp, dt_mid, backend)
    rows.update({"cholesky_solve_full_s": ref["full_s"], "cholesky_solve_numeric_s": ref["numeric_s"]})
    summary = {"ms_per_sample": t_pass / per * 1e3,
               "ratio_to_cholesky": (t_pass / per) / ref["full_s"],
               "ratio_to_cholesky_numeric": (t_pass / per) / ref["numeric_s"],
               "cholesky_reference_backend": ref["full_backend"],
               "cholesky_solve_ms": ref["full_s"] * 1e3, "cholesky_numeric_solve_ms": ref["numeric_s"] * 1e3,
               "substeps_per_sample": sub, "grains": n, "samples": nsamp, "velocities": len(vel), "backend": backend,
               "energy_rel_error_max": max(abs(r["energy_rel_error"]) for r in new.values()),
               "T_max_K": [float(new[V]["T"].max()) for V in vel],
               "threads": args.threads[0] if backend == "native" else 1,
               "ms_per_sample_by_threads": {str(k): v / per * 1e3 for k, v in t_threads.items()},
               **{f"ms_per_sample_{k.replace('-', '_')}": v / per * 1e3 for k, v in t_also.items()}}
    if args.profile:
        import cProfile
        import pstats
        prof = cProfile.Profile()
        prof.enable()
        thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V_mid, substeps=sub, backend=backend)
        prof.disable()
        print(f"[bench-thermal] profile of the pass at V = {V_mid:g} m/s:", file=sys.stderr)
        pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(12)
    if args.baseline_old:
        t0 = time.perf_counter()
        old = {V: thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=sub, method="lu") for V in vel}
        t_old = time.perf_counter() - t0
        diff = max(float(np.abs(new[V]["T"] - old[V]["T"]).max() / (old[V]["T"].max() - old[V]["T"].min())) for V in vel)
        rows.update({"before_lu_pass_s": round(t_old, 3), "before_lu_pass_per_sample_s": t_old / per})
        summary.update({"before_ms_per_sample": t_old / per * 1e3,
                        "before_ratio_to_cholesky": (t_old / per) / ref["full_s"],
                        "speedup": t_old / t_pass, "max_rel_diff_to_before": diff})
    if args.spsolve:
        # the earlier versions' baseline: as many plain sparse solves of one network matrix of this size
        i, j = ns.links[nsamp // 2]
        A = (sp.diags(ns.mass * cp / 1e-9 + k_c * ns.wall_contacts[nsamp // 2]) + laplacian(Links(i, j, k_c), n)).tocsc()
        b = np.ones(n)
        t0 = time.perf_counter()
        for _ in range(per * sub):
            spla.spsolve(A, b)
        t_base = time.perf_counter() - t0
        rows.update({"baseline_spsolve_s": round(t_base, 3), "ratio_pass_over_baseline": round(t_pass / t_base, 4)})
    for k, v in {**rows, **summary}.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "bench_thermal.json", rows)
    write_json(args.out / "summary.json", summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
