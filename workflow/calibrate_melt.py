"""`make calibrate-melt`: choose the bond damping of the melt clusters (the lattice viscosity
that sets the dashpots, melt.lattice_viscosity_Pa_s) so that the fully molten layer of the
melt_calibration scene has the equivalent viscosity of SPEC 6 (10 Pa s).

Runs the shear, store and analyse stages of that scene for several lattice viscosities
(one LIGGGHTS run per core at a time, over a shorter slip than the scene's), takes each
run's eta_eq (plateau shear stress over the molten grains' mean shear rate), fits
log eta_eq against log lattice viscosity and solves for the target.  Each run resumes from
its restart files when the target is made again.  Writes calibration.json and
calibration.png in --out; the value found goes into the melt scenes by hand (a scene states
its parameters; nothing is rewritten behind the user's back)."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from coupling.scene import write_json
from workflow.jobs import dem_run_command, prepare_run, run_parallel, default_jobs


def job(base: dict, d: Path, packing: Path, *, viscosity: float | None = None, slip_um: float,
        plateau_um: float, velocity: float | None = None, melt: dict | None = None) -> list[str]:
    """Write the run's scene (``base`` with the lattice viscosity, the other ``melt`` keys,
    the slip and the wall velocity given) and return the shell command of its three stages."""
    sc = json.loads(json.dumps(base))
    if viscosity is not None:
        sc["melt"]["lattice_viscosity_Pa_s"] = viscosity
    sc["melt"].update(melt or {})
    sc["loading"]["slip_um"] = slip_um
    if velocity is not None:
        sc["loading"]["velocity_m_per_s"] = velocity
    sc["analysis"]["plateau_from_um"] = plateau_um
    sc["dem"]["ranks"] = 1
    sc["dem"]["sample_every_um"] = min(sc["dem"]["sample_every_um"], slip_um / 20)
    sc["dem"]["restart_every_um"] = min(sc["dem"]["restart_every_um"], slip_um / 4)
    sc["name"] = d.name
    prepare_run(sc, d, "calibrate-melt")
    return dem_run_command(d, packing)


def run_all(jobs: list[tuple[str, Path, list[str]]], parallel: int, name: str = "calibrate-melt") -> None:
    """The runs whose analysis is missing, ``parallel`` at a time."""
    run_parallel(jobs, parallel, lambda d: (d / "analyse.json").exists(), name)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path, help="results/melt_calibration/scene.json")
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--values", default="0.3,1", help="lattice viscosities (Pa s) to run")
    p.add_argument("--slip-um", type=float, default=60.0)
    p.add_argument("--plateau-from-um", type=float, default=30.0)
    p.add_argument("--target", type=float, default=10.0, help="equivalent viscosity aimed at (Pa s)")
    p.add_argument("--jobs", type=int, default=default_jobs())
    p.add_argument("--rates", default="2.5,5,10,20", help="wall velocities (m/s) of the rate check at the "
                   "calibrated value ('' for none)")
    p.add_argument("--rate-slip-um", type=float, default=40.0)
    p.add_argument("--rate-plateau-from-um", type=float, default=15.0)
    p.add_argument("--summary", type=Path, help="also write the calibration's keys here (the melt_calibration "
                   "scene's calibration.json, which its summary takes in)")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="other [melt] keys of every run, e.g. shear_modulus_MPa=10 bulk_modulus_GPa=1")
    args = p.parse_args(argv)
    t0 = time.time()
    base = json.loads(args.scene.read_text())
    suffix = ""
    for item in args.set:
        key, _, value = item.partition("=")
        if key not in base["melt"] or key in ("lattice_viscosity_Pa_s", "fraction") or not value:
            raise SystemExit(f"calibrate-melt: --set {item!r}: expected KEY=VALUE with KEY one of "
                             f"{', '.join(k for k in base['melt'] if k not in ('lattice_viscosity_Pa_s', 'fraction'))}")
        base["melt"][key] = type(base["melt"][key])(float(value)) if not isinstance(base["melt"][key], str) else value
        suffix += f"_{key}_{value}"
    values = [float(v) for v in args.values.split(",")]
    jobs = []
    for v in values:
        d = args.out / f"eta_lattice_{v:g}{suffix}"
        jobs.append((f"lattice viscosity {v:g} Pa s", d,
                     job(base, d, args.packing, viscosity=v, slip_um=args.slip_um, plateau_um=args.plateau_from_um)))
    run_all(jobs, args.jobs)
    rows = []
    for v, (_, d, _) in zip(values, jobs):
        a = json.loads((d / "analyse.json").read_text())
        rows.append({"lattice_viscosity_Pa_s": v, "eta_eq_Pa_s": a["eta_eq_Pa_s"], "mu_steady": a["mu_steady"],
                     "melt_layer_shear_rate_per_s": a["melt_layer_shear_rate_per_s"],
                     "energy_audit_rel_error": a["energy_audit_rel_error"], "shear_wall_clock_s":
                     json.loads((d / "shear.json").read_text())["wall_clock_s"]})
        print(f"lattice viscosity {v:g} Pa s: eta_eq = {a['eta_eq_Pa_s']:.4g} Pa s, mu = {a['mu_steady']:.4f}")
    x = np.log([r["lattice_viscosity_Pa_s"] for r in rows])
    y = np.log([r["eta_eq_Pa_s"] for r in rows])
    slope, icpt = np.polyfit(x, y, 1) if len(rows) > 1 else (1.0, y[0] - x[0])
    print(f"eta_eq = {np.exp(icpt):.4g} x lattice^{slope:.3f}")
    # only inside the range the runs span: the layer's stress need not follow the damping
    # (frictionless clusters sliding under sigma_n carry a rate-independent stress)
    best = None
    if len(rows) > 1 and y.min() <= np.log(args.target) <= y.max() and abs(slope) > 1e-3:
        best = float(np.exp((np.log(args.target) - icpt) / slope))
        print(f"lattice viscosity {best:.4g} Pa s gives {args.target:g} Pa s")
    else:
        side = "below" if y.min() > np.log(args.target) else "above"
        print(f"calibrate-melt: the target {args.target:g} Pa s is {side} every run's eta_eq "
              f"({', '.join(f'{np.exp(v):.3g}' for v in y)} Pa s) and the fit's exponent is {slope:.3f}: "
              "no bond damping in this range reaches it; add values (--values) or change the clusters' "
              "stiffness", file=sys.stderr)
    t_fit = time.time() - t0
    # a liquid's viscosity does not depend on the rate: eta_eq at several wall velocities,
    # at the calibrated lattice viscosity (rounded to 3 digits, the value the scenes take);
    # when no run's range holds the target, at the run nearest to it (what the scenes take
    # then), so that the rate check says what the layer is instead
    reached = best is not None
    chosen = (float(f"{best:.3g}") if reached else
              float(rows[int(np.argmin(np.abs(y - np.log(args.target))))]["lattice_viscosity_Pa_s"]))
    if not reached:
        print(f"calibrate-melt: the run nearest to the target is the lattice viscosity {chosen:g} Pa s; "
              "the rate check is made there", file=sys.stderr)
    by_rate = []
    rates = [float(v) for v in args.rates.split(",") if v.strip()]
    rjobs = []
    for vel in rates:
        d = args.out / f"rate_{vel:g}_eta_lattice_{chosen:g}{suffix}"
        rjobs.append((vel, d, job(base, d, args.packing, viscosity=chosen, slip_um=args.rate_slip_um,
                                  plateau_um=args.rate_plateau_from_um, velocity=vel)))
    run_all([(f"rate {vel:g} m/s", d, cmd) for vel, d, cmd in rjobs], args.jobs)
    for vel, d, _ in rjobs:
        a = json.loads((d / "analyse.json").read_text())
        by_rate.append({"V_m_per_s": vel, "eta_Pa_s": a["eta_eq_Pa_s"],
                        "shear_rate_per_s": a["melt_layer_shear_rate_per_s"], "mu_steady": a["mu_steady"]})
        print(f"V = {vel:g} m/s: eta_eq = {a['eta_eq_Pa_s']:.4g} Pa s at {a['melt_layer_shear_rate_per_s']:.3g} 1/s")
    spread = None
    if by_rate:
        etas = np.array([r["eta_Pa_s"] for r in by_rate])
        spread = float((etas.max() - etas.min()) / etas.mean())
    coef = base["melt"]
    result = {
        "target_eta_eq_Pa_s": args.target, "calibration_slip_um": args.slip_um,
        "calibration_plateau_from_um": args.plateau_from_um, "calibration_runs": rows,
        "calibration_fit": {"exponent": float(slope), "prefactor_Pa_s": float(np.exp(icpt))},
        "lattice_viscosity_at_target_Pa_s": best, "lattice_viscosity_chosen_Pa_s": chosen,
        "target_reached": reached,
        "eta_eq_by_rate": by_rate, "eta_eq_rate_spread": spread,
        "rate_slip_um": args.rate_slip_um, "rate_plateau_from_um": args.rate_plateau_from_um,
        "cluster_parameters": {k: coef[k] for k in ("spheres_across", "shear_modulus_MPa", "bulk_modulus_GPa",
                                                     "youngs_modulus_GPa", "poisson_ratio", "restitution",
                                                     "density_scale", "contact_radius_factor", "lattice_viscosity_Pa_s")},
        "wall_clock_s": {"fit_runs": round(t_fit, 1), "rate_runs": round(time.time() - t0 - t_fit, 1)}}
    result["cluster_parameters"]["lattice_viscosity_Pa_s"] = chosen      # the value the scenes take
    write_json(args.out / "calibration.json", result)
    if args.summary:
        write_json(args.summary, result)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(np.exp(x), np.exp(y), "o", label="runs")
    xx = np.linspace(x.min() - 0.3, x.max() + 0.3, 20)
    ax.loglog(np.exp(xx), np.exp(icpt + slope * xx), "-", label=f"fit, exponent {slope:.2f}")
    ax.axhline(args.target, color="C3", ls="--", label=f"target {args.target:g} Pa s")
    ax.set_xlabel("lattice viscosity of the bond dashpots (Pa s)")
    ax.set_ylabel("equivalent viscosity of the melt layer (Pa s)")
    ax.set_title("melt calibration (phi_m = 100 %)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "calibration.png", dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
