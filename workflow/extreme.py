"""`make extreme`: the stiff and extreme suite (issue 11, part 2), the cases that need no new
DEM run: each runs to its end or is refused before it starts with a message naming the key,
the value and the limit.

Thermal cases, on dry_H45's store (the second pass, walls at the initial temperature):

- ``kc_x1000``, ``kc_x0.001``: the contact conductance 1000 x and 1/1000 x the calibrated one,
  at the slowest and the fastest velocity of the scene (the stiffest and the least stiff
  networks, the largest and the smallest C / (k_c dt));
- ``V_0.01``, ``V_100``, ``V_10000``: the diffusion-dominated and the adiabatic limits.  At
  0.01 m/s nearly all the heat must have left through the walls (stored share -> 0); as V
  grows the grains must approach their adiabatic temperatures (no conduction at all: the
  mean of |T - T_adiabatic| against the rise of the adiabatic mean falls);
- ``isolated_grains``: the run with every contact of the grains of the lowest tenth of the
  gouge's height removed: those grains must follow their own heat exactly.

For each case that runs: the discrete maximum principle at every stored sample (every grain
between the initial temperature and that plus the sum, over the sub-steps so far, of the
largest P_i dt / C_i: what backward Euler on an M-matrix guarantees), the energy balance,
no NaN.  Refusal cases: a DEM step above the stability bound (coupling.scene), a store of
one sample and an interval without slip that carries heat (coupling.thermal.check_samples).
DEM cases (their own scenes, run first by make extreme): ``extreme_sigma1GPa``, the demo gouge
under 1 GPa at the default step (largest overlap / d50, the step and its bounds, the energy
audit within its tolerance of 1e-3); ``extreme_phi100``, its central 4 um fully molten (the
audit, and a second pass over its store under the maximum principle); phi_m = 0 is the demo.
DEM runs made here (``--no-dem-runs`` leaves them out): ``grains_leaving_box`` (a hand-edited
scene.json at 20 x the step bound: the shear stage must fail on LIGGGHTS' lost grains) and
``wall_off_its_load`` (the demo's 200 MPa packing sheared under 0.1 MPa: analyse must refuse
it), each leaving no output; ``killed_and_resumed``: the demo's make process group SIGKILLed
after the shear's first restart, made again, its mu_steady and W_c against the scatter of
three seeds (demo, extreme_seed2, extreme_seed3: within 2 standard deviations of their mean).

    python -m workflow.extreme --scene results/thermal_H45/scene.json --store SRC/store.h5 --kc KC --out results/extreme

writes results/extreme/summary.json: per case ``outcome`` (ran / refused), ``max_principle_ok``,
``energy_rel_error``, ``message`` and the case's own figures."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from dataclasses import replace
import time
from pathlib import Path

import numpy as np

from coupling import material, network, stage, thermal
from coupling.scene import SceneError, read_json, write_json
from coupling.store import Store


def bounded_pass(ns, *, k_c: float, cp: float, velocity: float, substeps: int, t0: float) -> dict:
    """The second pass with the temperatures of every sample, checked against the maximum
    principle of backward Euler on an M-matrix with walls at T0 and signed sources:
    T0 + sum_k min(0, min_i dQ_ik / C_i) <= T <= T0 + sum_k max(0, max_i dQ_ik / C_i) over the
    sample intervals so far (a tolerance of 1e-9 of the span for round-off).  (The stored
    heat of a grain can fall over an interval: the heat fix gives each atom the second half
    kick's correction of its own velocity, which can exceed its share of the interval's
    contact heat.)"""
    reports = list(ns.slip[1:])
    r = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=velocity, substeps=substeps, t0=t0, t_wall=t0,
                            report_slips=reports)
    C = ns.mass * cp
    dq = np.diff(ns.heat, axis=0) / C                       # per interval and grain, K
    rise = np.cumsum(np.maximum(dq.max(axis=1), 0.0))       # the bounds, signed sources
    fall = np.cumsum(np.minimum(dq.min(axis=1), 0.0))
    worst_low, worst_high, finite = 0.0, 0.0, bool(np.all(np.isfinite(r["T"])))
    for k, s in enumerate(ns.slip[1:]):
        T = r["reports"].get(s)
        if T is None:
            continue
        finite = finite and bool(np.all(np.isfinite(T)))
        tol = 1e-9 * (rise[k] - fall[k])
        worst_low = max(worst_low, float(t0 + fall[k] - T.min()) - tol)
        worst_high = max(worst_high, float(T.max() - t0 - rise[k]) - tol)
    r["negative_heat_increments"] = int((dq < 0).sum())
    r["lowest_K"] = float(min(T.min() for T in r["reports"].values()) if r["reports"] else r["T"].min())
    r["max_principle_ok"] = bool(finite and worst_low <= 0 and worst_high <= 0)
    r["below_initial_K"] = max(worst_low, 0.0)
    r["above_bound_K"] = max(worst_high, 0.0)
    r["finite"] = finite
    return r


def _ran(r: dict, **extra) -> dict:
    return {"outcome": "ran", "max_principle_ok": r["max_principle_ok"],
            "energy_rel_error": float(r["energy_rel_error"]), "no_nan": r["finite"], "lowest_K": r["lowest_K"],
            "message": "", **extra}


def thermal_cases(scene: dict, ns, *, k_c: float, cp: float, t0: float) -> dict:
    th = scene["thermal"]
    sub = th["substeps_per_sample"]
    vs = th["velocities_m_per_s"]
    cases = {}
    for factor in (1000.0, 0.001):
        runs = {f"{V:g}": bounded_pass(ns, k_c=k_c * factor, cp=cp, velocity=V, substeps=sub, t0=t0)
                for V in (min(vs), max(vs))}
        worst = max(runs.values(), key=lambda r: abs(r["energy_rel_error"]))
        dt = {V: (ns.slip[1] - ns.slip[0]) / float(V) / sub for V in runs}
        cases[f"kc_x{factor:g}"] = {
            "outcome": "ran", "max_principle_ok": all(r["max_principle_ok"] for r in runs.values()),
            "energy_rel_error": float(worst["energy_rel_error"]), "no_nan": all(r["finite"] for r in runs.values()),
            "message": "", "k_c_W_per_K": k_c * factor, "lowest_K": min(r["lowest_K"] for r in runs.values()),
            "C_over_kc_dt_min": float(np.min(ns.mass * cp) / (k_c * factor * max(dt.values()))),
            "T_max_K": {V: float(r["T"].max()) for V, r in runs.items()}}
    from coupling import energy as en
    t_ad = en.adiabatic_temperature(ns.heat[-1], ns.mass, cp, t0)
    slow = bounded_pass(ns, k_c=k_c, cp=cp, velocity=0.01, substeps=sub, t0=t0)
    stored = slow["stored_J"] / slow["heat_created_J"]
    cases["V_0.01"] = _ran(slow, stored_share=float(stored), T_max_K=float(slow["T"].max()),
                           limit="all the heat conducted to the walls: the stored share -> 0")
    for V in (100.0, 1e4):
        fast = bounded_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=sub, t0=t0)
        dev = float(np.mean(np.abs(fast["T"] - t_ad)) / (t_ad.mean() - t0))
        cases[f"V_{V:g}"] = _ran(fast, mean_abs_deviation_from_adiabatic=dev, T_max_K=float(fast["T"].max()),
                                 T_adiabatic_max_K=float(t_ad.max()),
                                 limit="no conduction: T -> the adiabatic temperatures (the deviation falls as "
                                       "the diffusion length sqrt(alpha slip / V) falls below a grain)")
    # grains of the lowest tenth of the height lose every contact: each follows its own heat
    y0 = ns.y[0]
    low = y0 <= np.quantile(y0, 0.1)
    keep = [~(low[i] | low[j]) for i, j in ns.links]
    iso = replace(ns, links=[(i[k], j[k]) for (i, j), k in zip(ns.links, keep)],
                  wall_contacts=np.where(low[None, :], 0.0, ns.wall_contacts), pairs={})
    r = bounded_pass(iso, k_c=k_c, cp=cp, velocity=1.0, substeps=sub, t0=t0)
    own = t0 + ns.heat[-1, low] / (ns.mass[low] * cp)
    err = float(np.max(np.abs(r["T"][low] - own) / (own - t0 + 1e-300)))
    cases["isolated_grains"] = _ran(r, grains=int(low.sum()), max_rel_error_own_heat=err,
                                    own_heat_ok=bool(err < 1e-12))
    return cases


#: the DEM runs of the suite: scene -> what it stresses (their summaries, run by make extreme)
DEM_CASES = {"extreme_sigma1GPa": "sigma_n = 1 GPa on the demo gouge at the default step"}
#: the energy audit's tolerance (workflow.reference: every dry run within it)
AUDIT_TOLERANCE = 1e-3


def dem_cases(results: Path) -> dict:
    """The DEM cases from their scenes' summaries (results/<scene>/summary.json)."""
    from coupling.scene import load_scene
    from coupling.dem import hertz_time, rayleigh_time
    cases = {}
    for name, what in DEM_CASES.items():
        path = results / name / "summary.json"
        if not path.exists():
            cases[name] = {"outcome": "not run", "message": f"{path} is missing: make scene SCENE={name}"}
            continue
        d = read_json(path)
        sc = load_scene(Path(__file__).parent / "scenes" / f"{name}.toml")
        audit = float(d["energy_audit_rel_error"])
        cases[name] = {"outcome": "ran", "what": what, "energy_audit_rel_error": audit,
                       "audit_ok": abs(audit) <= AUDIT_TOLERANCE, "max_overlap_over_d50": d.get("max_overlap_over_d50"),
                       "timestep_s": sc["dem"]["timestep_s"], "rayleigh_time_s": rayleigh_time(sc),
                       "hertz_time_s": hertz_time(sc)["time_s"], "mu_steady": d.get("mu_steady"),
                       "no_nan": all(np.isfinite(v) for v in (audit, d.get("mu_steady", 0.0))), "message": ""}
    return cases


#: the melt model at its far end (phi_m = 0 is the demo itself: the dry run)
MELT_CASE = "extreme_phi100"


def melt_case(results: Path, *, k_c: float, cp: float, t0: float, substeps: int) -> dict:
    """The fully molten demo layer: its DEM audit, and the second pass over its store at 1 m/s
    (clusters put back as grains) under the maximum principle and the energy balance."""
    path = results / MELT_CASE / "summary.json"
    if not path.exists():
        return {"outcome": "not run", "message": f"{path} is missing: make scene SCENE={MELT_CASE}"}
    d = read_json(path)
    with Store(results / MELT_CASE / "store.h5") as st:
        ns = thermal.load_samples(st)
        molten = int(st.molten.sum())
    r = bounded_pass(ns, k_c=k_c, cp=cp, velocity=1.0, substeps=substeps, t0=t0)
    audit = float(d["energy_audit_rel_error"])
    return _ran(r, what="the demo gouge's central 4 um fully molten (phi_m = 100 % of the layer), 30 um at 2.5e-11 s",
                energy_audit_rel_error=audit, audit_ok=abs(audit) <= AUDIT_TOLERANCE, molten_grains=molten,
                melt_spheres=d.get("melt_spheres"), mu_steady=d.get("mu_steady"), eta_eq_Pa_s=d.get("eta_eq_Pa_s"),
                T_max_K=float(r["T"].max()),
                no_nan=bool(r["finite"] and np.isfinite(audit) and np.isfinite(d.get("mu_steady", np.nan))))


#: the seed scatter: the demo scene and two others of the same parameters but the seed
SEED_SCENES = ("demo", "extreme_seed2", "extreme_seed3")
#: the demo scene again, killed mid-shear and made again
RESUME_SCENE = "extreme_resume"
SCATTER_FIGURES = ("mu_steady", "W_c_J_per_m")


def _make(args: list[str], **kw) -> subprocess.Popen:
    return subprocess.Popen([os.environ.get("MAKE", "make"), "--no-print-directory", *args], **kw)


def killed_and_resumed(results: Path, scene: str = RESUME_SCENE, poll_s: float = 0.2,
                       after_restart_s: float = 2.0) -> dict:
    """`make scene SCENE=<scene>` in its own process group, the whole group SIGKILLed
    ``after_restart_s`` after the shear wrote its first restart file, then `make scene` again:
    the figures of the finished run, the step it resumed from and whether it did.  A run whose
    summary exists is reused when it was killed and resumed (``killed.json``), else redone."""
    import signal
    r = results / scene
    killed = r / "killed.json"
    if (r / "summary.json").exists() and killed.exists():
        info = read_json(killed)
    else:
        import shutil
        for sub in ("shear", "shear.tmp", "shear.failed", "store.h5", "analysis.h5", "summary.json", "killed.json"):
            path = r / sub
            if path.is_dir():
                shutil.rmtree(path)
            elif path.exists():
                path.unlink()
        proc = _make(["scene", f"SCENE={scene}"], start_new_session=True, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL)
        restart, t_seen = None, None
        while proc.poll() is None:
            found = [q for q in (r / "shear.tmp" / "restart").glob("shear.*.restart") if int(q.name.split(".")[1]) > 0]
            if found and t_seen is None:
                restart, t_seen = max(found, key=lambda q: int(q.name.split(".")[1])), time.time()
            if t_seen is not None and time.time() - t_seen >= after_restart_s:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                break
            time.sleep(poll_s)
        if restart is None:
            raise stage.StageError(f"{scene}: the run ended (exit {proc.returncode}) before its first restart "
                                   "file, so it could not be killed after one")
        rows = len((r / "shear.tmp" / "wall.txt").read_text().splitlines()) - 1
        info = {"killed_after_restart_step": int(restart.name.split(".")[1]), "wall_rows_at_kill": rows,
                "signal": "SIGKILL to the make process group"}
        again = _make(["scene", f"SCENE={scene}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        out, _ = again.communicate()
        if again.returncode != 0:
            raise stage.StageError(f"{scene}: make scene after the kill failed:\n{out[-2000:]}")
        info["resume_line"] = next((ln.strip() for ln in out.splitlines() if "resuming the interrupted run" in ln), "")
        write_json(killed, info)
    manifest = read_json(r / "shear" / "manifest.json")
    info["resumed"] = manifest["liggghts_vars"].get("resume") == "1"
    d = read_json(r / "summary.json")
    return {**info, **{k: d[k] for k in SCATTER_FIGURES}, "energy_audit_rel_error": d["energy_audit_rel_error"]}


def resume_case(results: Path) -> dict:
    """The killed-and-resumed demo against the scatter of SEED_SCENES (made by make extreme):
    within it when each figure lies within 2 standard deviations of the seeds' mean."""
    seeds = {}
    for name in SEED_SCENES:
        path = results / name / "summary.json"
        if not path.exists():
            return {"outcome": "not run", "message": f"{path} is missing: make scene SCENE={name}"}
        d = read_json(path)
        seeds[name] = {k: d[k] for k in SCATTER_FIGURES}
    res = killed_and_resumed(results)
    scatter, within = {}, True
    for k in SCATTER_FIGURES:
        v = np.array([s[k] for s in seeds.values()])
        mean, std = float(v.mean()), float(v.std(ddof=1))
        z = abs(res[k] - mean) / std if std > 0 else float("inf")
        scatter[k] = {"seeds": [float(x) for x in v], "mean": mean, "std": std, "resumed": res[k],
                      "uninterrupted": seeds[SEED_SCENES[0]][k],
                      "resumed_minus_uninterrupted": res[k] - seeds[SEED_SCENES[0]][k], "z": z}
        within = within and z <= 2.0
    audit = float(res["energy_audit_rel_error"])
    return {"outcome": "ran", "what": "the demo's make process group SIGKILLed mid-shear, then make scene again",
            "resumed": res["resumed"], "killed_after_restart_step": res["killed_after_restart_step"],
            "energy_audit_rel_error": audit, "audit_ok": abs(audit) <= AUDIT_TOLERANCE,
            "within_seed_scatter": bool(within), "scatter": scatter, "no_nan": bool(np.isfinite(audit)),
            "message": res.get("resume_line", "")}


def failing_dem_cases(results: Path, out: Path) -> dict:
    """DEM runs that must fail with a message, not give a wrong number (run here, in
    ``out``/runs/, from the demo's validated scene and packing):

    - ``grains_leaving_box``: the demo's scene.json edited by hand to a DEM step of 20 x its
      bound (validate refuses it in a scene file; an edited scene.json reaches the stage):
      the contacts blow up and LIGGGHTS stops on lost grains; the shear stage must fail with
      that message and leave no manifest;
    - ``wall_off_its_load``: the demo's packing (made at 200 MPa) sheared under 0.1 MPa, a
      valid scene: the gouge relaxes and pushes the wall far above its load (the wall never
      carries 0.1 MPa, the inverse of a wall that loses contact); friction, the shear stress
      over the imposed normal stress, would be a wrong number; analyse must refuse it."""
    from coupling.scene import timestep_bound
    base = results / "demo"
    if not (base / "scene.json").exists() or not (base / "packing.h5").exists():
        return {n: {"outcome": "not run", "message": f"{base} has no scene.json or packing.h5: make demo"}
                for n in ("grains_leaving_box", "wall_off_its_load")}
    sc0 = read_json(base / "scene.json")
    cases = {}
    edits = {"grains_leaving_box": ({"dem": {"timestep_s": 20 * timestep_bound(sc0), "sample_every_um": 2.0,
                                             "restart_every_um": 10.0},
                                     "loading": {"slip_um": 20.0}, "analysis": {"plateau_from_um": 10.0}},
                                    "shear", "Lost atoms"),
             "wall_off_its_load": ({"loading": {"normal_stress_MPa": 0.1, "velocity_m_per_s": 1.0, "slip_um": 2.0},
                                    "dem": {"sample_every_um": 0.2, "restart_every_um": 1.0},
                                    "analysis": {"plateau_from_um": 1.0}},
                                   "analyse", "not at its normal stress")}
    py = sys.executable
    for name, (edit, failing, expect) in edits.items():
        d = out / "runs" / name
        if d.exists():
            import shutil
            shutil.rmtree(d)
        d.mkdir(parents=True)
        sc = json.loads(json.dumps(sc0))
        for sec, kv in edit.items():
            sc[sec].update(kv)
        sc["name"] = name
        write_json(d / "scene.json", sc)
        stages = [("shear", ["--scene", d / "scene.json", "--packing", base / "packing.h5", "--out", d / "shear"],
                   d / "shear" / "manifest.json"),
                  ("store", ["--scene", d / "scene.json", "--shear", d / "shear", "--out", d / "store.h5"],
                   d / "store.h5"),
                  ("analyse", ["--scene", d / "scene.json", "--store", d / "store.h5", "--out", d / "analysis.h5"],
                   d / "analysis.h5")]
        case = {"outcome": "ran", "message": "every stage passed: a defect", "what": ""}
        for st, argv, output in stages:
            p = subprocess.run([py, "-m", f"workflow.stages.{st}", *map(str, argv)], capture_output=True, text=True)
            if p.returncode != 0:
                line = next((ln for ln in p.stderr.splitlines() if "FAILED" in ln), p.stderr.strip()[-300:])
                case = {"outcome": "failed", "failed_stage": st, "message": line.strip()[:600],
                        "output_left": output.exists()}
                break
        case["expected"] = f"the {failing} stage fails with a message holding {expect!r}, leaving no output"
        case["checks_ok"] = bool(case["outcome"] == "failed" and case.get("failed_stage") == failing
                                 and expect in case["message"] and not case.get("output_left", True))
        cases[name] = case
    return cases


def refusal_cases(ns) -> dict:
    """Inputs that must be refused before any stage, with the message they get."""
    import tempfile
    from coupling.scene import load_scene
    cases = {}
    with tempfile.TemporaryDirectory() as tmp:
        bad = Path(tmp) / "dt_above_bound.toml"
        bad.write_text("[loading]\nslip_um = 50.0\n[analysis]\nplateau_from_um = 20.0\n[dem]\ntimestep_s = 1e-6\n")
        try:
            load_scene(bad)
            cases["dem_step_above_bound"] = {"outcome": "ran", "message": "accepted: a defect"}
        except SceneError as exc:
            cases["dem_step_above_bound"] = {"outcome": "refused", "message": str(exc)}
    one = replace(ns, slip=ns.slip[:1], links=ns.links[:1], wall_contacts=ns.wall_contacts[:1], heat=ns.heat[:1],
                  heat_walls=ns.heat_walls[:1], y=ns.y[:1], pairs={})
    dup = replace(ns, slip=np.r_[ns.slip[:2], ns.slip[1], ns.slip[3:]], pairs={})
    for name, samples in (("store_with_one_sample", one), ("interval_without_slip", dup)):
        try:
            thermal.check_samples(samples, f"{name} (made from the store)")
            cases[name] = {"outcome": "ran", "message": "accepted: a defect"}
        except stage.StageError as exc:
            cases[name] = {"outcome": "refused", "message": str(exc)}
    return cases


def run(args) -> int:
    scene = stage.load(args)
    k_c = network.contact_conductance(scene["network"], args.kc)
    cp = material.specific_heat(scene["material"])
    t0 = scene["material"]["initial_temperature_K"]
    with Store(args.store) as st:
        ns = thermal.load_samples(st)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.time()
    cases = thermal_cases(scene, ns, k_c=k_c, cp=cp, t0=t0)
    cases.update(refusal_cases(ns))
    cases.update(dem_cases(Path(args.results)))
    cases[MELT_CASE] = melt_case(Path(args.results), k_c=k_c, cp=cp, t0=t0,
                                 substeps=scene["thermal"]["substeps_per_sample"])
    if not args.no_dem_runs:
        cases.update(failing_dem_cases(Path(args.results), out))
        cases["killed_and_resumed"] = resume_case(Path(args.results))
    dq = np.diff(ns.heat, axis=0)
    negative = {"count": int((dq < 0).sum()), "of": int(dq.size), "most_negative_J": float(dq.min()),
                "largest_J": float(dq.max())}
    for name, c in cases.items():
        if "checks_ok" in c:                      # the failing DEM cases judge themselves
            ok = c["checks_ok"]
        elif "within_seed_scatter" in c:
            ok = c["resumed"] and c["within_seed_scatter"] and c["audit_ok"] and c["no_nan"]
        elif "audit_ok" in c and "max_principle_ok" in c:
            ok = c["audit_ok"] and c["no_nan"] and c["max_principle_ok"] and abs(c["energy_rel_error"]) < 1e-10
        elif "audit_ok" in c:
            ok = c["audit_ok"] and c["no_nan"]
        else:
            ok = c["outcome"] == "refused" or (c.get("max_principle_ok") and c.get("no_nan")
                                               and abs(c.get("energy_rel_error", 0.0)) < 1e-10)
        c["checks_ok"] = bool(ok)
        if "within_seed_scatter" in c:
            detail = (f", resumed {c['resumed']} after step {c['killed_after_restart_step']}, "
                      + ", ".join(f"{k} {v['resumed']:.4g} (seeds {v['mean']:.4g} +- {v['std']:.2g}, z {v['z']:.2f})"
                                  for k, v in c["scatter"].items()))
        elif c["outcome"] == "failed":
            detail = f" in {c.get('failed_stage')}: {c['message'][:200]}"
        elif "audit_ok" in c and "max_principle_ok" in c:
            detail = (f", audit {c['energy_audit_rel_error']:+.1e}, maximum principle {c['max_principle_ok']}, "
                      f"energy {c['energy_rel_error']:+.1e}")
        elif "audit_ok" in c:
            detail = (f", audit {c['energy_audit_rel_error']:+.1e}, max overlap {c['max_overlap_over_d50']} d50 at "
                      f"dt {c['timestep_s']:g} s")
        elif c["outcome"] == "ran":
            detail = f", maximum principle {c['max_principle_ok']}, energy {c['energy_rel_error']:+.1e}"
        else:
            detail = f": {c['message'][:150]}"
        print(f"[extreme] {name}: {c['outcome']}{detail}", file=sys.stderr, flush=True)
    summary = {"cases": cases, "scene": args.scene.parent.name, "store": str(args.store),
               "negative_grain_heat_increments": negative,
               "wall_clock_s": round(time.time() - t_start, 2), "all_ok": all(c["checks_ok"] for c in cases.values())}
    write_json(out / "summary.json", summary)
    return 0 if summary["all_ok"] else 1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflow.extreme", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, type=Path, help="scene.json of a thermal scene (thermal_H45)")
    p.add_argument("--store", required=True, type=Path, help="store.h5 of its source scene")
    p.add_argument("--kc", required=True, type=Path, help="kc_calibration.json")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--results", type=Path, default=Path("results"), help="where the DEM cases' scenes ran")
    p.add_argument("--no-dem-runs", dest="no_dem_runs", action="store_true",
                   help="leave out the DEM runs made here (the failing cases, the kill and resume)")
    args = p.parse_args(argv)
    try:
        return run(args)
    except (stage.StageError, SceneError, FileNotFoundError, ValueError) as exc:
        print(f"[extreme] FAILED: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
