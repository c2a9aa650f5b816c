"""`make bench-scale`: weak scaling of the shear stage and of the second thermal pass.

The dry_H45 packing (L = 100 um, H = 45 um) is tiled 1, 2 and 4 times along x (it is
periodic in x: the tiles make a valid packing of L = 200 and 400 um, walls included, with 2
and 4 times the grains), sheared by the pipeline's own shear and store stages for a few um
on 1 and 2 LIGGGHTS ranks, and the second pass (scene thermal_H45's sub-steps, one
velocity) runs over each store on 1 and 2 ranks (the 2-rank pass: MUMPS over the ranks,
coupling.network backend "mpi").  Printed and written per L and ranks:
``dem_s_per_grain_step`` (LIGGGHTS' loop time / (grains x steps)) and
``thermal_s_per_grain_sample`` (the pass's time / (grains x samples)), with the parallel
efficiency of 2 ranks, and the projection of a model of L = 1 mm, H = 90 um (20 x the
grains of dry_H45) over 500 um from the largest L measured.

    python -m workflow.bench_scale --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5
        --thermal-scene results/thermal_H45/scene.json --kc results/kc_calibration/kc_calibration.json
        --out results/bench_scale
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import h5py
import numpy as np

from coupling import atomtypes
from coupling.scene import dem_part, read_json, validate, write_json

ROOT = Path(__file__).resolve().parent.parent
UM = 1e-6


def tile_packing(src: Path, dest: Path, copies: int) -> int:
    """``copies`` side-by-side copies of a periodic packing (ids shifted, x + i L); returns the
    number of solid grains."""
    with h5py.File(src) as f:
        atoms = {k: f[k][()] for k in f.keys()}
        attrs = dict(f.attrs)
    L = attrs["length_m"]
    top = int(atoms["id"].max())
    out = {k: np.concatenate([atoms[k]] * copies) for k in atoms}
    out["id"] = np.concatenate([atoms["id"] + i * top for i in range(copies)])
    out["x"] = np.concatenate([atoms["x"] + i * L for i in range(copies)])
    attrs.update(length_m=L * copies, n_grains=int(attrs["n_grains"]) * copies)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(dest, "w") as f:
        for k, v in out.items():
            f.create_dataset(k, data=v)
        f.attrs.update(attrs)
    return int(np.count_nonzero(out["type"] == atomtypes.GRAIN))


def scene_for(base_toml: Path, length_um: float, slip_um: float, ranks: int) -> dict:
    raw = tomllib.loads(base_toml.read_text())
    raw.setdefault("geometry", {})["length_um"] = length_um
    raw.setdefault("loading", {})["slip_um"] = slip_um
    dem = raw.setdefault("dem", {})
    dem.update(sample_every_um=1.0, restart_every_um=slip_um, ranks=ranks)
    raw.setdefault("analysis", {})["plateau_from_um"] = 0.0
    raw["scene"]["stages"] = ["pack", "shear", "store"]
    raw["scene"].pop("packing_scene", None)
    sc = validate(raw, f"{base_toml} (L = {length_um:g} um, {ranks} ranks)")
    sc.pop("cluster", None)
    sc["name"] = f"scale_L{length_um:g}_np{ranks}"
    return sc


def loop_time(log: Path) -> float:
    from workflow.bench_dem import loop_time as lt
    return lt(log)


def thermal_time(store: Path, scene: dict, k_c: float) -> dict:
    """One second pass (the first velocity of the thermal scene) over ``store``: its time."""
    from coupling import material, thermal
    from coupling.network import default_backend, mpi_size
    from coupling.store import Store
    with Store(store) as st:
        ns = thermal.load_samples(st)
    cp = material.specific_heat(scene["material"])
    V = scene["thermal"]["velocities_m_per_s"][0]
    sub = scene["thermal"]["substeps_per_sample"]
    t0 = time.perf_counter()                 # a first pass: the patterns' analyses included, as in the stage
    r = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=sub)
    dt = time.perf_counter() - t0
    return {"seconds": dt, "grains": int(ns.mass.size), "samples": int(ns.slip.size - 1), "substeps": sub,
            "velocity": V, "backend": default_backend(), "ranks": mpi_size(),
            "energy_rel_error": float(r["energy_rel_error"]), "T_final": r["T"].tolist()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd")
    t = sub.add_parser("thermal", help="(internal) one timed pass, for the MPI runs")
    t.add_argument("--store", type=Path, required=True)
    t.add_argument("--thermal-scene", type=Path, required=True)
    t.add_argument("--kc", type=float, required=True)
    t.add_argument("--out", type=Path, required=True)
    p.add_argument("--scene", type=Path, help="dry_H45's scene.json (its TOML gives the base scene)")
    p.add_argument("--packing", type=Path)
    p.add_argument("--thermal-scene", type=Path)
    p.add_argument("--kc", type=Path)
    p.add_argument("--out", type=Path)
    p.add_argument("--copies", default="1,2,4")
    p.add_argument("--ranks", default="1,2")
    p.add_argument("--slip-um", type=float, default=8.0)
    a = p.parse_args(argv)
    if a.cmd == "thermal":
        from coupling.network import mpi_rank
        res = thermal_time(a.store, read_json(a.thermal_scene), a.kc)
        if mpi_rank() == 0:
            write_json(a.out, res)
        return 0
    for name in ("scene", "packing", "thermal_scene", "kc", "out"):
        if getattr(a, name) is None:
            p.error(f"--{name.replace('_', '-')} is required")
    base = ROOT / "workflow" / "scenes" / f"{read_json(a.scene)['name']}.toml"
    k_c = float(read_json(a.kc)["k_c_W_per_K"])
    L0 = float(h5py.File(a.packing).attrs["length_m"]) / UM
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    py = sys.executable
    for copies in [int(c) for c in a.copies.split(",")]:
        L = L0 * copies
        packing = a.out / f"L{L:g}" / "packing.h5"
        grains = tile_packing(a.packing, packing, copies)
        store = None
        for ranks in [int(r) for r in a.ranks.split(",")]:
            sc = scene_for(base, L, a.slip_um, ranks)
            d = a.out / f"L{L:g}" / f"np{ranks}"
            d.mkdir(parents=True, exist_ok=True)
            write_json(d / "dem.json", dem_part(sc))
            if not (d / "shear" / "manifest.json").exists():
                subprocess.run([py, "-m", "workflow.stages.shear", "--scene", str(d / "dem.json"), "--packing",
                                str(packing), "--out", str(d / "shear"), "--no-resume"], cwd=ROOT, check=True)
            steps = int(read_json(d / "shear" / "manifest.json")["dem_steps"])
            dem_s = loop_time(d / "logs" / "shear.log")
            if store is None:
                store = d / "store.h5"
                if not store.exists():
                    subprocess.run([py, "-m", "workflow.stages.store", "--scene", str(d / "dem.json"), "--shear",
                                    str(d / "shear"), "--out", str(store)], cwd=ROOT, check=True)
            tj = d / "thermal.json"
            cmd = [py, "-m", "workflow.bench_scale", "thermal", "--store", str(store), "--thermal-scene",
                   str(a.thermal_scene), "--kc", repr(k_c), "--out", str(tj)]
            if ranks > 1:
                cmd = [py, "-m", "coupling.launch", "-n", str(ranks), "--"] + cmd
            subprocess.run(cmd, cwd=ROOT, check=True)
            th = read_json(tj)
            row = {"L_um": L, "grains": grains, "ranks": ranks, "dem_steps": steps, "dem_loop_s": round(dem_s, 3),
                   "dem_s_per_grain_step": dem_s / (grains * steps),
                   "thermal_s": round(th["seconds"], 3), "thermal_samples": th["samples"],
                   "thermal_substeps": th["substeps"], "thermal_backend": th["backend"],
                   "thermal_s_per_grain_sample": th["seconds"] / (th["grains"] * th["samples"]),
                   "thermal_energy_rel_error": th["energy_rel_error"]}
            rows.append(row)
            print(f"L = {L:5g} um, {grains:6d} grains, {ranks} rank(s): DEM {row['dem_s_per_grain_step']:.3e} s per "
                  f"grain-step ({steps} steps in {dem_s:.1f} s); thermal {row['thermal_s_per_grain_sample']:.3e} s per "
                  f"grain-sample ({th['backend']}, {th['samples']} samples x {th['substeps']} sub-steps in "
                  f"{th['seconds']:.2f} s)", flush=True)
        # the 2-rank pass gives the serial answer over the same store
        T = {r["ranks"]: np.array(read_json(a.out / f"L{L:g}" / f"np{r['ranks']}" / "thermal.json")["T_final"])
             for r in rows if r["L_um"] == L}
        if len(T) > 1:
            rise = T[1].max() - 300.0
            dev = max(float(np.abs(T[k] - T[1]).max()) for k in T) / rise
            for r in rows:
                if r["L_um"] == L:
                    r["thermal_vs_serial_rel"] = dev
    # efficiencies and the projection
    by = {(r["L_um"], r["ranks"]): r for r in rows}
    for r in rows:
        one = by.get((r["L_um"], 1))
        if one and r["ranks"] > 1:
            r["dem_efficiency"] = round(one["dem_s_per_grain_step"] / (r["ranks"] * r["dem_s_per_grain_step"]), 3)
            r["thermal_efficiency"] = round(one["thermal_s_per_grain_sample"] / (r["ranks"] * r["thermal_s_per_grain_sample"]), 3)
    big = max(r["L_um"] for r in rows)
    g45 = by[(L0, 1)]["grains"]
    n_big = 20 * g45                                    # L = 1 mm, H = 90 um
    steps_500 = round(500 * UM / (read_json(a.scene)["dem"]["timestep_s"] * read_json(a.scene)["loading"]["velocity_m_per_s"]))
    proj = {"grains": n_big, "dem_steps_500um": steps_500, "samples_500um": 500}
    for ranks in sorted({r["ranks"] for r in rows}):
        rr = by[(big, ranks)]
        proj[f"dem_core_hours_np{ranks}"] = round(rr["dem_s_per_grain_step"] * ranks * n_big * steps_500 / 3600, 1)
        proj[f"dem_wall_hours_np{ranks}"] = round(rr["dem_s_per_grain_step"] * n_big * steps_500 / 3600, 1)
        proj[f"thermal_wall_s_per_velocity_np{ranks}"] = round(rr["thermal_s_per_grain_sample"] * n_big * 500, 1)
    summary = {"rows": rows, "projection_L1mm_H90um": proj, "from_L_um": big, "slip_um": a.slip_um,
               "dem_s_per_grain_step": {f"L{r['L_um']:g}_np{r['ranks']}": r["dem_s_per_grain_step"] for r in rows},
               "thermal_s_per_grain_sample": {f"L{r['L_um']:g}_np{r['ranks']}": r["thermal_s_per_grain_sample"] for r in rows}}
    write_json(a.out / "summary.json", summary)
    print(json.dumps(proj, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
