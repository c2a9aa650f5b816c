"""`make bench-thermal`: the second thermal pass over a stored run (all samples, every
velocity of the scene) timed against a plain sparse solve of the same size in the same run
(scipy spsolve of one assembled network matrix), so that the ratio says what the pass costs
beyond its linear algebra."""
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
from coupling.network import laplacian
from coupling.scene import write_json
from coupling.store import Store


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path, help="scene.json of a thermal scene")
    p.add_argument("--store", required=True, type=Path)
    p.add_argument("--kc", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    args = p.parse_args(argv)
    scene = json.loads(args.scene.read_text())
    th, mat = scene["thermal"], scene["material"]
    k_c = network.contact_conductance(scene["network"], args.kc)
    cp = material.specific_heat(mat)
    t0 = time.perf_counter()
    with Store(args.store) as st:
        ns = thermal.load_samples(st)
    t_load = time.perf_counter() - t0
    n = ns.mass.size
    nsamp = ns.slip.size
    t0 = time.perf_counter()
    for V in th["velocities_m_per_s"]:
        thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=th["substeps_per_sample"])
    t_pass = time.perf_counter() - t0
    solves = (nsamp - 1) * th["substeps_per_sample"] * len(th["velocities_m_per_s"])
    # baseline: the same number of plain sparse solves of one network matrix of this size
    i, j = ns.links[nsamp // 2]
    from coupling.network import Links
    A = (sp.diags(ns.mass * cp / 1e-9 + k_c * ns.wall_contacts[nsamp // 2]) + laplacian(Links(i, j, k_c), n)).tocsc()
    b = np.ones(n)
    t0 = time.perf_counter()
    for _ in range(solves):
        spla.spsolve(A, b)
    t_base = time.perf_counter() - t0
    rows = {"grains": n, "samples": nsamp, "velocities": len(th["velocities_m_per_s"]), "implicit_steps": solves,
            "load_s": round(t_load, 3), "pass_s": round(t_pass, 3), "baseline_spsolve_s": round(t_base, 3),
            "pass_per_sample_s": t_pass / ((nsamp - 1) * len(th["velocities_m_per_s"])),
            "pass_per_sample_per_grain_s": t_pass / ((nsamp - 1) * len(th["velocities_m_per_s"]) * n),
            "ratio_pass_over_baseline": round(t_pass / t_base, 3)}
    for k, v in rows.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "bench_thermal.json", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
