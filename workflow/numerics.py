"""`make numerics`: the error of each approximation against what it costs (issue 11, part 1).

This module holds the knobs of the second thermal pass (SPEC 4) over a stored DEM run:

- ``substeps``: implicit sub-steps per network sample (1 .. 64), the sampling interval fixed,
  with the network of each sub-step taken at its end (the default rule) and, as
  ``substeps_mid``, at its middle (coupling.thermal.substep_weight);
- ``sample_interval``: the slip between the network samples the pass interpolates between:
  every s-th sample of a store (``--interval-store``, default ``--store``: `make numerics` uses
  dry_H45's, stored every 1 um), which is what a run dumping s times less often stores (the
  trajectory does not depend on the dump interval, only on the restart steps: LIGGGHTS
  reneighbours there); the sub-step the same for every interval
  (sub-steps per sample x s).  ``interval`` runs this knob alone on a store sampled more finely
  still (numerics_H45_fine: dry_H45's first 100 um every 0.25 um).

For each knob, every setting runs the pass at every velocity of the scene; its figures are the
final grain temperatures' maximum, 99.9th percentile, mean and slice-corrected standard
deviation (workflow.stages.thermal.temperature_figures), and its error is the largest over
figures and velocities of |figure - reference| / reference rise (the rise over the initial
temperature; for the standard deviation, the reference standard deviation itself).  The
reference is the finest setting.  ``observed_order`` is log(e_i / e_i+1) / log(h_i / h_i+1)
between consecutive settings (h: the sub-step, or the sampling interval).  Wall-clock: the
passes of that setting at every velocity, their patterns built afresh.

    python -m workflow.numerics thermal --scene S/scene.json --store SRC/store.h5 --kc KC --out results/numerics

and those of the FEM rock in the coupled pass (fem.rock_pass, the FEM rock on both sides;
velocities 0.1 and 10 m/s; the grains' figures and the share of the heat that went into the
rock): its mesh size at the interface and far from it, its depth, and its time step (the
coupled pass's steps per sample):

    python -m workflow.numerics rock --scene S/scene.json --store SRC/store.h5 --kc KC --out results/numerics

Each writes results/numerics/<knob>.json (setting, error per figure and velocity, wall-clock),
figures/work_precision_<knob>.png (error against wall-clock, log-log, the scene's default
ringed) and merges each knob into results/numerics/summary.json."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from coupling import material, network, stage, thermal
from coupling.scene import read_json, write_json
from coupling.store import Store

UM = 1e-6
FIGURES = ("T_max", "T_p999", "T_mean", "T_std")


def run_setting(ns, *, k_c: float, cp: float, velocities, substeps: int, t0: float, y, edges,
                rule: str = "end") -> dict:
    """The pass at every velocity with ``substeps`` per sample of ``ns``: figures per velocity,
    the energy balance, and the wall-clock of all of them (patterns built afresh)."""
    from workflow.stages.thermal import temperature_figures
    ns.pairs.clear()
    out, t_start = {}, time.perf_counter()
    for V in velocities:
        res = thermal.second_pass(ns, k_c=k_c, cp=cp, velocity=V, substeps=substeps, t0=t0, t_wall=t0, rule=rule)
        out[f"{V:g}"] = {**temperature_figures(res["T"], y, edges), "energy_rel_error": float(res["energy_rel_error"])}
    ns.pairs.clear()
    return {"figures": out, "wall_clock_s": time.perf_counter() - t_start}


def errors_against(rows: list, ref: dict, t0: float) -> None:
    """Adds to each row its error per figure and velocity and the largest (``error``)."""
    for r in rows:
        per = {}
        for V, f_ref in ref["figures"].items():
            f = r["figures"][V]
            for name in FIGURES + (("rock_share",) if "rock_share" in f_ref else ()):
                scale = f_ref[name] if name in ("T_std", "rock_share") else f_ref[name] - t0
                per[f"{name}@{V}"] = abs(f[name] - f_ref[name]) / scale if scale > 0 else 0.0
        r["errors"] = per
        r["error"] = max(per.values())
        r["worst"] = max(per, key=per.get)


def observed_orders(h: list, e: list) -> list:
    """log(e_i / e_i+1) / log(h_i / h_i+1) for consecutive settings of non-zero error."""
    out = []
    for i in range(len(h) - 1):
        if e[i] > 0 and e[i + 1] > 0 and h[i] != h[i + 1]:
            out.append(float(np.log(e[i] / e[i + 1]) / np.log(h[i] / h[i + 1])))
    return out


def study(name: str, settings: list, run, h_of, default, t0: float, unit: str) -> dict:
    """Runs every setting (the last is the reference), their errors and orders."""
    rows = []
    for i, s in enumerate(settings):
        t1 = time.time()
        r = {"setting": s, **run(s)}
        rows.append(r)
        left = (time.time() - t1) * (len(settings) - i - 1)
        print(f"[numerics] {name} = {s} {unit}: {r['wall_clock_s']:.1f} s ({i + 1}/{len(settings)}; "
              f"about {left:.0f} s left at that rate)", file=sys.stderr, flush=True)
    ref = rows[-1]
    errors_against(rows, ref, t0)
    runs = rows[:-1]
    orders = observed_orders([h_of(r["setting"]) for r in runs], [r["error"] for r in runs])
    for r in rows:
        print(f"[numerics] {name} {r['setting']:>6}: error {r['error']:.2e} ({r['worst']}), "
              f"{r['wall_clock_s']:.1f} s", file=sys.stderr, flush=True)
    return {"knob": name, "unit": unit, "default": default, "reference": ref["setting"],
            "settings": rows, "observed_order": float(np.median(orders)) if orders else None,
            "observed_orders": orders,
            "summary": [{"setting": r["setting"], "error": r["error"], "wall_clock_s": round(r["wall_clock_s"], 3)}
                        for r in runs]}


def work_precision(path: Path, knobs: list, xlabel: str, *,
                   ylabel: str = "largest relative error (T_max, p99.9, mean, std)",
                   xlabel_time: str = "wall-clock of the setting's passes, all velocities (s)",
                   floor: float | None = None, floor_label: str = "") -> None:
    """Error against wall-clock (log-log), one point per setting, each knob of ``knobs`` a line
    (variants of one knob side by side), the default ringed; ``floor``: a level drawn across
    (the scatter of a chaotic run, below which an error is noise)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for c, knob in enumerate(knobs):
        rows = [r for r in knob["settings"] if r["setting"] != knob["reference"]]
        x = [r["wall_clock_s"] for r in rows]
        y = [max(r["error"], 1e-16) for r in rows]
        ax.loglog(x, y, "o-", color=f"C{c}", label=knob["unit"])
        for r, xi, yi in zip(rows, x, y):
            ax.annotate(f"{r['setting']:g}", (xi, yi), textcoords="offset points", xytext=(5, 4), fontsize=8)
            if r["setting"] == knob["default"]:
                ax.plot([xi], [yi], "o", ms=14, mfc="none", mec="C3",
                        label=f"default ({xlabel} {r['setting']:g})" if c == 0 else None)
    ax.axhline(0.01, color="0.5", ls=":", label="1 % of the rise")
    if floor:
        ax.axhline(floor, color="C2", ls="--", label=floor_label)
    ax.set_xlabel(xlabel_time)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{knobs[0]['knob']}: against {knobs[0]['reference']:g} {knobs[0]['unit']}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _merge_summary(out: Path, knobs: dict) -> None:
    """Merge knobs into out/summary.json under a lock: the studies of one campaign may finish
    at the same time (make -j), and none may lose another's knobs."""
    import fcntl
    path = out / "summary.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(out / ".summary.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        summary = read_json(path) if path.exists() else {}
        for name, k in knobs.items():
            summary[name] = {"default": k["default"], "reference": k["reference"], "unit": k["unit"],
                             "observed_order": k["observed_order"], "settings": k["summary"],
                             **{key: k[key] for key in ("scatter", "first_unstable", "first_inaccurate", "bound_s") if key in k}}
        write_json(path, summary)


def interval_study(name: str, ns_i, strides, ref_sub: int, default, common: dict, t0: float, source: str) -> dict:
    """The sampling-interval knob: every s-th sample of ``ns_i`` (a store sampled s times more
    often than a run dumping every s-th), at ``ref_sub`` sub-steps per stored interval for all
    (the same sub-step), the smallest stride the reference."""
    ds = float(np.median(np.diff(ns_i.slip)))
    strides = sorted(set(strides), reverse=True)
    n_int = len(ns_i.slip) - 1
    bad = [s for s in strides if n_int % s]
    if bad:
        raise ValueError(f"--strides {bad}: a stride must divide the {n_int} sample intervals of {source}")
    k = study(name, [round(s * ds / UM, 6) for s in strides],
              lambda um: run_setting(thermal.subsampled(ns_i, int(round(um * UM / ds))),
                                     substeps=ref_sub * int(round(um * UM / ds)), **common),
              lambda um: um, default, t0, "um of slip")
    k.update(substeps_per_stored_interval=ref_sub, interval_store=source)
    return k


def _thermal_inputs(args):
    """A thermal study's scene, its thermal section, k_c, c_p, T0, the store's samples and slices."""
    from workflow.stages.thermal import slice_edges
    scene = stage.load(args)
    th, mat = scene["thermal"], scene["material"]
    k_c = network.contact_conductance(scene["network"], args.kc)
    cp = material.specific_heat(mat)
    with Store(args.store) as st:
        ns = thermal.load_samples(st)
        edges = slice_edges(st, scene)
    return scene, th, k_c, cp, mat["initial_temperature_K"], ns, edges


def run_interval(args) -> int:
    """The sampling-interval knob alone, on one store (``--store``), as knob ``--name``."""
    scene, th, k_c, cp, t0, ns, edges = _thermal_inputs(args)
    velocities = args.velocities or th["velocities_m_per_s"]
    common = dict(k_c=k_c, cp=cp, velocities=velocities, t0=t0, y=ns.y[-1], edges=edges)
    k = interval_study(args.name, ns, args.strides, args.interval_substeps, args.default_um, common, t0,
                       str(args.store))
    k.update({"scene": args.scene.parent.name, "store": str(args.store), "slip_um": float(ns.slip[-1] / UM),
              "velocities_m_per_s": list(velocities), "figures": list(FIGURES)})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{args.name}.json", k)
    work_precision(out / "figures" / f"work_precision_{args.name}.png", [k], "interval (um)")
    _merge_summary(out, {args.name: k})
    return 0


def run_thermal(args) -> int:
    scene, th, k_c, cp, t0, ns, edges = _thermal_inputs(args)
    y = ns.y[-1]
    velocities = args.velocities or th["velocities_m_per_s"]
    default_sub = th["substeps_per_sample"]
    out = Path(args.out)
    knobs, t_all = {}, time.time()
    common = dict(k_c=k_c, cp=cp, velocities=velocities, t0=t0, y=y, edges=edges)
    subs = sorted(set(args.substeps))
    knobs["thermal_substeps"] = study(
        "thermal_substeps", subs, lambda n: run_setting(ns, substeps=n, **common), lambda n: 1.0 / n,
        default_sub, t0, "sub-steps per sample, network at sub-step end")
    # the same knob with the network taken at each sub-step's middle (thermal.substep_weight)
    knobs["thermal_substeps_mid"] = study(
        "thermal_substeps_mid", subs, lambda n: run_setting(ns, substeps=n, rule="mid", **common), lambda n: 1.0 / n,
        default_sub, t0, "sub-steps per sample, network at mid-sub-step")
    ns_i, y_i, edges_i = ns, y, edges
    if args.interval_store and Path(args.interval_store) != Path(args.store):
        with Store(args.interval_store) as st:
            ns_i = thermal.load_samples(st)
            edges_i = slice_edges(st, scene)
        y_i = ns_i.y[-1]
        if abs(ns_i.slip[-1] - ns.slip[-1]) > 1e-3 * ns.slip[-1]:
            raise ValueError(f"--interval-store {args.interval_store}: {ns_i.slip[-1] / UM:g} um of slip, "
                             f"not the {ns.slip[-1] / UM:g} um of {args.store}")
    knobs["thermal_sample_interval"] = interval_study(
        "thermal_sample_interval", ns_i, args.strides, args.interval_substeps or default_sub,
        round(float(np.median(np.diff(ns.slip))) / UM, 6), dict(common, y=y_i, edges=edges_i), t0,
        str(args.interval_store or args.store))
    out.mkdir(parents=True, exist_ok=True)
    for name, k in knobs.items():
        k.update({"scene": args.scene.parent.name, "store": str(args.store),
                  "velocities_m_per_s": list(velocities), "figures": list(FIGURES)})
        write_json(out / f"{name}.json", k)
    figs = out / "figures"
    work_precision(figs / "work_precision_thermal_substeps.png",
                   [knobs["thermal_substeps"], knobs["thermal_substeps_mid"]], "sub-steps")
    work_precision(figs / "work_precision_thermal_sample_interval.png", [knobs["thermal_sample_interval"]],
                   "interval (um)")
    _merge_summary(out, knobs)
    print(f"[numerics] thermal knobs done in {time.time() - t_all:.0f} s -> {out}", file=sys.stderr, flush=True)
    return 0


ROCK_KNOBS = {
    # knob: (section, key, settings coarse to fine (the last the reference), unit); the order's h
    # is the setting itself, or its inverse for the counts (ROCK_INVERSE)
    "rock_h_interface": ("rock", "h_interface_d50", [1.0, 0.5, 0.25, 0.125], "mesh size at the interface, d50"),
    "rock_h_far": ("rock", "h_far_um", [80.0, 40.0, 20.0, 10.0], "mesh size far from the interface, um"),
    "rock_depth": ("rock", "depth_factor", [2.5, 5.0, 7.5, 10.0], "rock depth, diffusion lengths of 0.1 m/s"),
    "rock_substeps": ("thermal", "substeps_per_sample", [1, 2, 4, 8, 16, 64], "FEM steps per sample"),
}


ROCK_INVERSE = ("rock_depth", "rock_substeps")


def run_rock_setting(scene: dict, ns, dims: dict, *, k_c: float, velocities, y, edges) -> dict:
    """The coupled pass with the FEM rock on both sides at every velocity: the grains' figures,
    the share of the heat that went into the rock, the energy balance, the rock's size."""
    from coupling.material import specific_heat
    from fem.rock_pass import build_rocks, rock_pass, rock_size
    from workflow.stages.thermal import temperature_figures
    t_start = time.perf_counter()
    t0 = scene["material"]["initial_temperature_K"]
    size = rock_size(scene, length=dims["length"], d50=dims["d50"], slip=float(ns.slip[-1]))
    ops, _ = build_rocks(scene, size, dims["slab"], ["fem"])
    o = ops["fem"]
    out = {}
    for V in velocities:
        res = rock_pass(ns, o, o, k_c=k_c, cp=specific_heat(scene["material"]), velocity=V,
                        substeps=scene["thermal"]["substeps_per_sample"], t0=t0)
        out[f"{V:g}"] = {**temperature_figures(res["T"], y, edges), "rock_share": float(res["rock_heat_fraction"]),
                         "energy_rel_error": float(res["energy_rel_error"])}
    return {"figures": out, "wall_clock_s": time.perf_counter() - t_start, "rock_dofs": int(o.K.shape[0] + o.n_far),
            "rock_depth_um": size["depth"] / UM}


def run_rock(args) -> int:
    import copy
    from workflow.stages.thermal import slice_edges
    from workflow.stages.thermal_rock import _k_c, _load_samples
    scene = stage.load(args)
    k_c = _k_c(scene, args.kc)
    t0 = scene["material"]["initial_temperature_K"]
    ns, dims = _load_samples(args.store)
    with Store(args.store) as st:
        edges = slice_edges(st, scene)
    y = ns.y[-1]
    velocities = args.velocities
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    done, knobs = {}, {}
    names = args.knobs or list(ROCK_KNOBS)
    for name in names:
        section, key, settings, unit = ROCK_KNOBS[name]

        def run(value, section=section, key=key):
            sc = copy.deepcopy(scene)
            sc[section][key] = value
            if key == "depth_factor":
                sc["rock"]["depth_um"] = 0.0
            tag = json_key(sc)
            if tag not in done:                         # a setting shared by two knobs (the defaults) runs once
                done[tag] = run_rock_setting(sc, ns, dims, k_c=k_c, velocities=velocities, y=y, edges=edges)
            return done[tag]
        default = scene[section][key] if not (key == "depth_factor" and scene["rock"]["depth_um"]) else None
        k = study(name, settings, run, (lambda v: 1.0 / v) if name in ROCK_INVERSE else float, default, t0, unit)
        k.update({"scene": args.scene.parent.name, "store": str(args.store), "velocities_m_per_s": list(velocities),
                  "figures": list(FIGURES) + ["rock_share"]})
        knobs[name] = k
        write_json(out / f"{name}.json", k)
        work_precision(out / "figures" / f"work_precision_{name}.png", [k], key)
    _merge_summary(out, knobs)
    return 0


def json_key(scene: dict) -> str:
    return json.dumps({"rock": scene["rock"], "thermal": scene["thermal"]}, sort_keys=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflow.numerics", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("thermal", help="the second thermal pass's sub-steps and sampling interval")
    t.add_argument("--scene", required=True, type=Path, help="scene.json of a thermal scene (thermal_H45)")
    t.add_argument("--store", required=True, type=Path, help="store.h5 of its source scene")
    t.add_argument("--kc", required=True, type=Path, help="kc_calibration.json")
    t.add_argument("--out", required=True, type=Path)
    t.add_argument("--velocities", type=lambda s: [float(v) for v in s.split(",")], default=None,
                   help="comma-separated velocities (m/s); default: the scene's")
    t.add_argument("--substeps", type=lambda s: [int(v) for v in s.split(",")], default=[1, 2, 4, 8, 16, 64],
                   help="sub-steps per sample to try, the largest the reference (default 1,2,4,8,16,64)")
    t.add_argument("--interval-store", dest="interval_store", type=Path, default=None,
                   help="store of the same run sampled more often, for the sample-interval knob (default --store)")
    t.add_argument("--strides", type=lambda s: [int(v) for v in s.split(",")], default=[1, 2, 4, 10],
                   help="sampling strides (every s-th sample of the interval store; the smallest the reference)")
    t.add_argument("--interval-substeps", dest="interval_substeps", type=int, default=16,
                   help="sub-steps per interval of the interval store in the sample-interval study (x the "
                        "stride: the same sub-step for every interval; default 16)")
    i = sub.add_parser("interval", help="the sampling interval alone, on one finely sampled store")
    i.add_argument("--scene", required=True, type=Path, help="scene.json of a thermal scene (thermal_H45)")
    i.add_argument("--store", required=True, type=Path, help="a store sampled finely (numerics_H45_fine)")
    i.add_argument("--kc", required=True, type=Path, help="kc_calibration.json")
    i.add_argument("--out", required=True, type=Path)
    i.add_argument("--name", default="thermal_sample_interval_fine", help="the knob's name in the summary")
    i.add_argument("--velocities", type=lambda s: [float(v) for v in s.split(",")], default=None,
                   help="comma-separated velocities (m/s); default: the scene's")
    i.add_argument("--strides", type=lambda s: [int(v) for v in s.split(",")], default=[1, 2, 4, 8, 20, 40],
                   help="every s-th sample (the smallest the reference; default 1,2,4,8,20,40)")
    i.add_argument("--interval-substeps", dest="interval_substeps", type=int, default=1,
                   help="sub-steps per stored interval, for all strides (default 1)")
    i.add_argument("--default-um", dest="default_um", type=float, default=5.0,
                   help="the interval the scenes use, ringed in the plot (default 5)")
    r = sub.add_parser("rock", help="the FEM rock's mesh sizes, depth and time step in the coupled pass")
    r.add_argument("--scene", required=True, type=Path, help="scene.json of a rock scene (thermal_rock)")
    r.add_argument("--store", required=True, type=Path, help="store.h5 of its source scene")
    r.add_argument("--kc", required=True, type=Path, help="kc_calibration.json")
    r.add_argument("--out", required=True, type=Path)
    r.add_argument("--velocities", type=lambda s: [float(v) for v in s.split(",")], default=[0.1, 10.0],
                   help="comma-separated velocities (m/s); default 0.1,10")
    r.add_argument("--knobs", type=lambda s: s.split(","), default=None,
                   help=f"some of {','.join(ROCK_KNOBS)} (default: all)")
    args = p.parse_args(argv)
    try:
        if args.what == "interval":
            return run_interval(args)
        if args.what == "rock":
            bad = [k for k in (args.knobs or []) if k not in ROCK_KNOBS]
            if bad:
                raise ValueError(f"--knobs {bad}: allowed {', '.join(ROCK_KNOBS)}")
            return run_rock(args)
        return run_thermal(args)
    except (stage.StageError, FileNotFoundError, ValueError) as exc:
        print(f"[numerics] FAILED: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
