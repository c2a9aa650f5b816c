"""`make numerics`, the DEM time step (issue 11, part 1): its error against what it costs.

Each setting is a short run of the dry scene (its shear, store and analyse stages; on its
packing; ``--slip-um`` of slip, 100 by default, the plateau from ``--plateau-from-um``) at a
step that is a fraction of the largest one validation allows (coupling.scene.timestep_bound:
0.2 x the smallest grain's Rayleigh time, or 0.1 x its Hertz contact time, whichever is
smaller).  Its figures are mu_steady, W_c (the contact work per unit length), the largest
adiabatic temperature rise and the largest overlap / d50; its error against the finest
setting is |figure - reference| / reference (the rise over the initial temperature for the
adiabatic maximum).

A DEM run is chaotic: two steps that differ by 0.1 % give trajectories that part after a
few micrometres, so their figures differ by the run's own scatter, which no step refines
away.  One more run, at the second-finest fraction x (1 + 1e-3), measures that scatter
(``scatter``): an error below it is noise, not the step's.

Past the bound, ``--beyond`` fractions (2, 4, 8, 16 by default, in that order) run until the
first whose run fails (a lost grain, a NaN: the shear stage stops with LIGGGHTS' message);
the larger ones are not run.  A run is unstable when it fails or when a figure lies more than
10 times the run's scatter from the reference (a local blow-up, e.g. one grain's adiabatic
temperature, that the global energy audit does not see); one that ends sane but whose
audit exceeds the extreme suite's 1e-3 is inaccurate.

    python -m workflow.numerics_dem --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/numerics

Writes results/numerics/dem_timestep.json, figures/work_precision_dem_timestep.png and merges
the knob into results/numerics/summary.json.  Runs go to results/numerics/dem/<setting>/ and a
run whose analysis exists is not redone (runs resume from their restart files)."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from coupling.scene import read_json, timestep_bound, write_json
from workflow.jobs import dem_run_command, prepare_run, run_outputs, run_parallel, default_jobs
from workflow.numerics import _merge_summary, observed_orders, work_precision

FIGURES = ("mu_steady", "W_c_J_per_m", "T_adiabatic_max_K", "max_overlap_over_d50")
AUDIT_TOLERANCE = 1e-3          # the extreme suite's, for a DEM run
SCATTER_SHIFT = 1e-3            # the step of the scatter run: a neighbour's x (1 + this)
BLOWUP = 10.0                   # past the bound, a figure this many times the scatter away is a blow-up


def step_of(base: dict, fraction: float, bound: float, default: float) -> float:
    """The step of a fraction of the bound: the scene's own for its own fraction."""
    return base["dem"]["timestep_s"] if fraction == default else float(f"{fraction * bound:.6g}")


def run_scene(base: dict, dt: float, name: str, *, slip_um: float, plateau_um: float,
              sample_every_um: float = 5.0) -> dict:
    """``base`` at the step ``dt``, over ``slip_um`` of slip, on one rank, sampled every
    ``sample_every_um`` (the study's own: the largest overlap is taken at the samples, and a
    change of the base scene's sampling must not make other runs of the study)."""
    sc = json.loads(json.dumps(base))
    sc["dem"]["timestep_s"] = dt
    sc["dem"]["sample_every_um"] = sample_every_um
    sc["dem"]["ranks"] = 1
    sc["dem"]["restart_every_um"] = min(sc["dem"]["restart_every_um"], slip_um / 4)
    sc["loading"]["slip_um"] = slip_um
    sc["analysis"]["plateau_from_um"] = plateau_um
    sc["scene"]["stages"] = ["shear", "store", "analyse"]
    sc["name"] = name
    return sc


def figures_of(d: Path) -> dict:
    """A finished run's figures, audit and wall-clock (its three stages)."""
    a, st, sh, wall = run_outputs(d)
    return {"figures": {k: (st if k == "max_overlap_over_d50" else a)[k] for k in FIGURES},
            "energy_audit_rel_error": a["energy_audit_rel_error"], "wall_clock_s": wall,
            "shear_wall_clock_s": sh["wall_clock_s"], "dem_steps": sh["dem_steps"]}


def relative_errors(f: dict, ref: dict, t0: float) -> dict:
    out = {}
    for k in FIGURES:
        scale = ref[k] - t0 if k == "T_adiabatic_max_K" else ref[k]
        out[k] = abs(f[k] - ref[k]) / abs(scale)
    return out


def tail(d: Path, n: int = 1500) -> str:
    p = d / "run.txt"
    return p.read_text(errors="replace")[-n:] if p.exists() else ""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflow.numerics_dem", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, type=Path, help="scene.json of a dry scene (dry_H45)")
    p.add_argument("--packing", required=True, type=Path, help="its packing.h5")
    p.add_argument("--out", required=True, type=Path)
    fr = lambda s: [float(v) for v in s.split(",") if v]  # noqa: E731
    p.add_argument("--fractions", type=fr, default=[0.25, 0.5, 1.0],
                   help="fractions of the step bound, the smallest the reference (the scene's own step is "
                        "added; default 0.25,0.5,1)")
    p.add_argument("--beyond", type=fr, default=[2.0, 4.0, 8.0, 16.0],
                   help="fractions past the bound, run in order until the first unstable (default 2,4,8,16)")
    p.add_argument("--slip-um", type=float, default=100.0)
    p.add_argument("--plateau-from-um", type=float, default=50.0)
    p.add_argument("--sample-every-um", dest="sample_every_um", type=float, default=5.0,
                   help="the runs' sampling (default 5: the largest overlap is read at the samples)")
    p.add_argument("--jobs", type=int, default=default_jobs())
    args = p.parse_args(argv)
    base = read_json(args.scene)
    if "shear" not in base["scene"]["stages"] or base["melt"]["fraction"] > 0:
        print(f"[numerics] FAILED: {args.scene}: scene.stages must hold 'shear' and melt.fraction be 0 "
              "(the DEM study runs a dry scene)", file=sys.stderr)
        return 1
    if not args.packing.exists():
        print(f"[numerics] FAILED: {args.packing}: no packing (make results/<scene>/packing.h5)", file=sys.stderr)
        return 1
    bound = timestep_bound(base)
    default = round(base["dem"]["timestep_s"] / bound, 4)
    t0 = base["material"]["initial_temperature_K"]
    fractions = sorted(set(args.fractions) | {default})
    if len(fractions) < 2 or any(f <= 0 or f > 1 for f in fractions):
        print(f"[numerics] FAILED: --fractions {args.fractions}: at least one besides the scene's ({default:g}), "
              "each in (0, 1]", file=sys.stderr)
        return 1
    scatter_of = fractions[1] if len(fractions) > 2 else fractions[0]
    runs = {f"{f:g}": f for f in fractions}
    runs[f"{scatter_of:g}+scatter"] = scatter_of * (1 + SCATTER_SHIFT)
    dem_dir = args.out / "dem"
    jobs = []
    for tag, f in sorted(runs.items(), key=lambda kv: kv[1]):           # the finest (longest) first
        d = dem_dir / f"dt_{tag}"
        dt = step_of(base, f, bound, default) if not tag.endswith("scatter") else float(f"{f * bound:.6g}")
        prepare_run(run_scene(base, dt, d.name, slip_um=args.slip_um, plateau_um=args.plateau_from_um,
                          sample_every_um=args.sample_every_um), d, "[numerics]")
        jobs.append((f"step {tag} x bound ({dt:.4g} s)", d, dem_run_command(d, args.packing)))
    t_start = time.time()
    run_parallel(jobs, args.jobs, lambda d: (d / "analyse.json").exists(), "numerics dem")
    rows = {tag: {"setting": f, **figures_of(dem_dir / f"dt_{tag}"),
                  "timestep_s": read_json(dem_dir / f"dt_{tag}" / "scene.json")["dem"]["timestep_s"]}
            for tag, f in runs.items()}
    ref = rows[f"{fractions[0]:g}"]
    for r in rows.values():
        r["errors"] = relative_errors(r["figures"], ref["figures"], t0)
        r["error"] = max(r["errors"].values())
        r["worst"] = max(r["errors"], key=r["errors"].get)
    scatter_row = rows.pop(f"{scatter_of:g}+scatter")
    scatter = relative_errors(scatter_row["figures"], rows[f"{scatter_of:g}"]["figures"], t0)

    # past the bound: in order, until the first unstable
    beyond = []
    for f in sorted(args.beyond):
        if f <= 1:
            continue
        d = dem_dir / f"dt_{f:g}"
        prepare_run(run_scene(base, step_of(base, f, bound, default), d.name, slip_um=args.slip_um,
                          plateau_um=args.plateau_from_um, sample_every_um=args.sample_every_um), d, "[numerics]")
        label = f"step {f:g} x bound ({f * bound:.3g} s)"
        row = {"setting": f, "timestep_s": float(f"{f * bound:.6g}")}
        failed = d / "failed"          # a failure of this same scene (prepare_run moves others aside)
        if not failed.exists():
            try:
                run_parallel([(label, d, dem_run_command(d, args.packing))], 1,
                             lambda d: (d / "analyse.json").exists(), "numerics dem")
            except SystemExit:
                failed.write_text(tail(d, 4000))
        if failed.exists():
            lines = [ln for ln in failed.read_text().splitlines() if "ERROR" in ln or "FAILED" in ln]
            row.update(outcome="unstable", reason="the run failed: " + (lines[-1].strip() if lines else "see run.txt"))
        if "outcome" not in row:
            row.update(figures_of(d))
            row["errors"] = relative_errors(row["figures"], ref["figures"], t0)
            row["error"] = max(row["errors"].values())
            audit = row["energy_audit_rel_error"]
            wild = {k: e for k, e in row["errors"].items() if not e <= BLOWUP * max(scatter[k], 0.01)}
            if wild:
                k = max(wild, key=wild.get)
                row.update(outcome="unstable", reason=f"{k} {row['figures'][k]:.6g}: an error of {wild[k]:.3g}, "
                           f"beyond {BLOWUP:g} x the run's scatter ({scatter[k]:.3g}); the energy audit "
                           f"({audit:+.2e}) does not see it")
            elif abs(audit) > AUDIT_TOLERANCE:
                row.update(outcome="inaccurate", reason=f"energy audit {audit:+.2e} beyond {AUDIT_TOLERANCE:g}")
            else:
                row["outcome"] = "ran"
        beyond.append(row)
        print(f"[numerics] dem step {f:g} x bound: {row['outcome']}"
              + (f" ({row['reason']})" if "reason" in row else ""), file=sys.stderr, flush=True)
        if "figures" not in row:                      # the run failed: larger steps fail too
            break

    settings = [rows[f"{f:g}"] for f in fractions]
    coarse = settings[1:]
    orders = observed_orders([r["setting"] for r in coarse], [r["error"] for r in coarse])
    for r in settings:
        print(f"[numerics] dem step {r['setting']:g} x bound ({r['timestep_s']:.3g} s): error {r['error']:.2e} "
              f"({r['worst']}), audit {r['energy_audit_rel_error']:+.1e}, {r['wall_clock_s']:.0f} s",
              file=sys.stderr, flush=True)
    print(f"[numerics] dem scatter (step x {1 + SCATTER_SHIFT:g} at {scatter_of:g}): "
          + ", ".join(f"{k} {v:.2e}" for k, v in scatter.items()), file=sys.stderr, flush=True)
    first_unstable = next((r for r in beyond if r["outcome"] == "unstable"), None)
    first_inaccurate = next((r for r in beyond if r["outcome"] != "ran"), None)
    k = {"knob": "dem_timestep", "unit": "x step bound", "default": default, "reference": fractions[0],
         "bound_s": bound, "scene": args.scene.parent.name, "packing": str(args.packing),
         "slip_um": args.slip_um, "plateau_from_um": args.plateau_from_um, "figures": list(FIGURES),
         "settings": settings, "scatter": scatter, "scatter_run": scatter_row, "scatter_of": scatter_of,
         "beyond_bound": beyond,
         "first_unstable": None if first_unstable is None else {
             "setting": first_unstable["setting"], "timestep_s": first_unstable["timestep_s"],
             "reason": first_unstable["reason"]},
         "first_inaccurate": None if first_inaccurate is None else {
             "setting": first_inaccurate["setting"], "timestep_s": first_inaccurate["timestep_s"],
             "reason": first_inaccurate["reason"]},
         "observed_order": float(sorted(orders)[len(orders) // 2]) if orders else None, "observed_orders": orders,
         "summary": [{"setting": r["setting"], "error": r["error"], "wall_clock_s": r["wall_clock_s"]}
                     for r in coarse],
         "elapsed_s": round(time.time() - t_start, 1)}
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "dem_timestep.json", k)
    work_precision(args.out / "figures" / "work_precision_dem_timestep.png", [k], "step",
                   ylabel="largest relative error (mu_steady, W_c, T_ad max, max overlap)",
                   xlabel_time="wall-clock of the run: shear, store, analyse (s)", floor=max(scatter.values()), floor_label="scatter of the run")
    _merge_summary(args.out, {"dem_timestep": k})
    return 0


if __name__ == "__main__":
    sys.exit(main())
