"""`make proxy-comparison`: round grains with rolling resistance (the angularity proxy)
against clumped grains, output by output (issue 14), on the same packing seed, loading and
slip: results/proxy_comparison/summary.json and the README's table.

For each model (``round``: dry_H45, dry_H90, kc_calibration, thermal_H45; ``clumps``:
dryc_H45, dryc_H90, thermalc_H45, whose k_c is calibrated on its own networks) the figures
under the key names of the dry, kc_calibration and thermal summaries, plus:
- ``coordination_compacted``: the mean number of grains a grain touches, 2 N_pairs / N_grains
  (distinct grain pairs in contact, walls left out, rattlers counted), at the store's first
  sample (the compacted gouge);
- ``coordination_sheared``: the same, averaged over the samples of the plateau
  (analysis.plateau_from_um);
- ``T_adiabatic_profile_max_K``: the largest slice mean of the adiabatic temperature at the
  end of the run (analysis.h5 profiles/T_adiabatic_K);
- ``heat_share_sliding``, ``heat_share_rolling``: W_c_sliding_J_per_m and W_c_rolling_J_per_m
  over W_c_J_per_m;
- the thermal pass's T_max_K and T_std_K (slice-corrected) at 0.1 and 10 m/s.

``--scatter`` (thermal_H45_seed2, thermal_H45_seed3: each a k_c calibration and the thermal
pass over its own dry_H45_seed<n>, the summary's source_scene): more trajectories of the round
grains' H45 protocol, other grain sizes and positions.  ``round_scatter`` gives, per H45
figure, its values over the round trajectories (thermal_H45's first), their mean and sample
standard deviation, and ``clumps_minus_round_in_sd``: the clumps' value less the round one of
the comparison (the same seed), in those standard deviations: whether a difference the table
shows is beyond what another packing of the same round grains gives.

    python -m workflow.proxy_comparison --round results/dry_H45 results/dry_H90 results/kc_calibration \
        results/thermal_H45 --clumps results/dryc_H45 results/dryc_H90 results/thermalc_H45 --out results/proxy_comparison
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coupling.scene import write_json
from workflow.flash_study import run_summary
from workflow.reference import REFERENCE

DRY_KEYS = ("mu_peak", "mu_steady", "mu_steady_std", "mu_steady_std_moving_average", "dilation_final_um",
            "accommodation_zone_um", "undeformed_fraction", "T_adiabatic_max_K", "W_c_J_per_m",
            "W_c_sliding_J_per_m", "W_c_rolling_J_per_m", "solid_fraction_compacted")
#: the analyse stage's figures for this comparison (coordination: 2 N_pairs / N_grains, distinct
#: grain pairs, at the first sample and over the plateau's samples; the adiabatic profile's
#: largest slice mean at the end)
DRY_EXTRA = ("coordination_compacted", "coordination_sheared", "T_adiabatic_profile_max_K")
H90_KEYS = ("accommodation_zone_um", "undeformed_fraction")
KC_KEYS = ("k_eff_kc1_W_per_mK", "k_c_W_per_K", "conductivity_ratio_sheared")
VELOCITIES = (0.1, 10.0)


def summary_of(folder: Path, saved: Path | None, used: list, missing: list | None = None) -> dict:
    """The run's summary.json; with ``saved`` (reference/), a run whose results are not here
    (another session's machine) counts by its saved summary <saved>/<run>/summary.json, and is
    added to ``used``.  With ``missing`` (a list), a run found nowhere is added to it and its
    figures are None."""
    try:
        s = run_summary(folder, saved, names=("summary.json",))
    except FileNotFoundError as e:
        if missing is None:
            raise SystemExit(f"proxy-comparison: {e}")
        missing.append(folder.name)
        return {}
    if not (folder / "summary.json").exists():
        used.append(folder.name)
    return s


def need(s: dict, keys, where: str) -> None:
    """A summary of an older analyse stage lacks the figures the comparison needs: say which."""
    missing = [k for k in keys if k not in s]
    if missing:
        raise SystemExit(f"proxy-comparison: {where} has no {', '.join(missing)}: it comes from an older analyse "
                         "stage; remove its analysis.h5 and run the scene again (make scene SCENE=<scene>)")


def model_figures(dry45: Path, dry90: Path, kc_dir: Path, thermal_dir: Path, saved: Path | None = None,
                  used: list | None = None, missing: list | None = None) -> dict:
    """One model's figures; with ``missing`` (a list: a partial comparison), a run found
    nowhere leaves its figures None and is listed there."""
    used = [] if used is None else used
    s45 = summary_of(dry45, saved, used, missing)
    s90 = summary_of(dry90, saved, used, missing) if dry90 is not None else {}
    kc, thermal = summary_of(kc_dir, saved, used, missing), summary_of(thermal_dir, saved, used, missing)
    if s45:
        need(s45, DRY_KEYS + DRY_EXTRA, f"{dry45.name}'s summary")
    if s90:
        need(s90, H90_KEYS, f"{dry90.name}'s summary")
    out = {k: s45.get(k) for k in DRY_KEYS + DRY_EXTRA}
    out.update({f"{k}_H90": s90.get(k) for k in H90_KEYS})
    out.update({k: kc.get(k) for k in KC_KEYS})
    w = s45.get("W_c_J_per_m")
    out["heat_share_sliding"] = round(s45["W_c_sliding_J_per_m"] / w, 4) if w else None
    out["heat_share_rolling"] = round(s45["W_c_rolling_J_per_m"] / w, 4) if w else None
    V = list(thermal.get("V_m_per_s", []))
    for v in VELOCITIES:
        if thermal and v not in V:
            raise SystemExit(f"proxy-comparison: {thermal_dir.name}'s summary has V_m_per_s {V}, not {list(VELOCITIES)}")
        out[f"T_max_K_V{v:g}"] = thermal["T_max_K"][V.index(v)] if thermal else None
        out[f"T_std_K_V{v:g}"] = thermal["T_std_K"][V.index(v)] if thermal else None
    out["wall_clock_s"] = {"dry_H45": s45.get("wall_clock_s", {}), "dry_H90": s90.get("wall_clock_s", {}),
                           "kc_calibration": kc.get("wall_clock_s"), "thermal": thermal.get("wall_clock_s")}
    out["scenes"] = [s45.get("scene", dry45.name), s90.get("scene", dry90.name if dry90 else None),
                     kc.get("scene", kc_dir.name), thermal.get("scene", thermal_dir.name)]
    return out


def scatter(round_: dict, clumps: dict, others: list[dict], names: list[str]) -> dict:
    """The round trajectories' spread per H45 figure (the module docstring's round_scatter)."""
    import statistics
    out = {"runs": names, "n": len(names)}
    for key, _, _ in ROWS:
        if key.endswith("_H90"):
            continue
        vals = [round_.get(key)] + [o.get(key) for o in others]
        if any(v is None for v in vals) or len(vals) < 2:
            continue
        sd = statistics.stdev(vals)
        row = {"values": vals, "mean": statistics.fmean(vals), "sd": sd}
        c = clumps.get(key)
        row["clumps_minus_round_in_sd"] = round((c - vals[0]) / sd, 2) if c is not None and sd > 0 else None
        out[key] = row
    return out


ROWS = (("mu_peak", "mu_peak", "{:.3f}"), ("mu_steady", "mu_steady", "{:.3f}"),
        ("mu_steady_std", "its fluctuation (std)", "{:.3f}"), ("dilation_final_um", "dilation (um)", "{:.2f}"),
        ("coordination_compacted", "coordination, compacted", "{:.2f}"),
        ("coordination_sheared", "coordination, sheared", "{:.2f}"),
        ("accommodation_zone_um", "accommodation zone H45 (um)", "{:.1f}"),
        ("accommodation_zone_um_H90", "accommodation zone H90 (um)", "{:.1f}"),
        ("undeformed_fraction", "undeformed fraction H45", "{:.3f}"),
        ("undeformed_fraction_H90", "undeformed fraction H90", "{:.3f}"),
        ("k_eff_kc1_W_per_mK", "k_eff (k_c = 1) (W/m/K)", "{:.4g}"), ("k_c_W_per_K", "k_c (W/K)", "{:.4g}"),
        ("conductivity_ratio_sheared", "sheared / compacted conductivity", "{:.3f}"),
        ("T_max_K_V0.1", "T_max at 0.1 m/s (K)", "{:.1f}"), ("T_std_K_V0.1", "T std at 0.1 m/s (K)", "{:.1f}"),
        ("T_max_K_V10", "T_max at 10 m/s (K)", "{:.1f}"), ("T_std_K_V10", "T std at 10 m/s (K)", "{:.1f}"),
        ("T_adiabatic_profile_max_K", "adiabatic profile maximum (K)", "{:.1f}"),
        ("heat_share_sliding", "heat from sliding", "{:.3f}"), ("heat_share_rolling", "heat from rolling resistance", "{:.3f}"))


def table(summary: dict) -> str:
    """The README's table (markdown)."""
    fmt = lambda f, v: "n/a" if v is None else f.format(v)
    sc = summary.get("round_scatter")
    if sc:
        lines = [f"| output | round + rolling resistance | clumps | round: sd over {sc['n']} packings | "
                 "clumps - round, in sd |", "|---|---|---|---|---|"]
    else:
        lines = ["| output | round + rolling resistance | clumps |", "|---|---|---|"]
    for key, label, f in ROWS:
        row = f"| {label} | {fmt(f, summary['round'].get(key))} | {fmt(f, summary['clumps'].get(key))} |"
        if sc:
            r = sc.get(key)
            row += (f" {fmt(f, r['sd'])} | {fmt('{:+.1f}', r['clumps_minus_round_in_sd'])} |" if r else " | |")
        lines.append(row)
    # the wall-clock of each run: the DEM runs' shear stage, the network stages in all
    clock = {"shear stage of H45 (s)": lambda wc: wc["dry_H45"].get("shear"),
             "shear stage of H90 (s)": lambda wc: wc["dry_H90"].get("shear"),
             "k_c calibration (s)": lambda wc: (wc["kc_calibration"] or {}).get("kc_calibration"),
             "thermal pass (s)": lambda wc: (wc["thermal"] or {}).get("thermal")}
    for label, get in clock.items():
        vals = [get(summary[m]["wall_clock_s"]) for m in ("round", "clumps")]
        lines.append(f"| {label} | " + " | ".join("n/a" if v is None else f"{v:.0f}" for v in vals) + " |"
                     + (" | |" if sc else ""))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--round", nargs=4, type=Path, required=True, metavar=("DRY_H45", "DRY_H90", "KC", "THERMAL"))
    p.add_argument("--clumps", nargs=3, type=Path, required=True, metavar=("DRYC_H45", "DRYC_H90", "THERMALC"))
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--saved", nargs="?", const=str(REFERENCE), default=None, metavar="DIR",
                   help="a run without results here counts by its saved summary DIR/<run>/summary.json "
                        f"(default {REFERENCE})")
    p.add_argument("--scatter", nargs="*", type=Path, default=[], metavar="THERMAL",
                   help="more round trajectories: thermal scenes with their own k_c calibration over a dry_H45 "
                        "of another seed (its summary's source_scene, beside them)")
    p.add_argument("--partial", action="store_true",
                   help="a run found nowhere leaves its figures n/a (listed under 'missing') instead of an error")
    a = p.parse_args(argv)
    saved = Path(a.saved) if a.saved else None
    r45, r90, rkc, rth = a.round
    c45, c90, cth = a.clumps
    used: list = []
    missing = [] if a.partial else None
    summary = {"round": model_figures(r45, r90, rkc, rth, saved, used, missing),
               "clumps": model_figures(c45, c90, cth, cth, saved, used, missing)}
    if a.scatter:
        others, names = [], [summary["round"]["scenes"][0]]
        for th in a.scatter:
            try:
                src = run_summary(th, saved, names=("summary.json",))
            except FileNotFoundError:
                if not a.partial:
                    raise SystemExit(f"proxy-comparison: no summary for {th} (make proxy-scatter runs it)")
                missing.append(th.name)
                continue
            dry = th.parent / src["source_scene"]
            others.append(model_figures(dry, None, th, th, saved, used, missing))
            names.append(src["source_scene"])
        if others:
            summary["round_scatter"] = scatter(summary["round"], summary["clumps"], others, names)
    summary["from_saved_summary"] = sorted(set(used))
    if a.partial:
        summary["missing"] = sorted(set(missing))
        if missing:
            print(f"proxy-comparison: partial, without {', '.join(sorted(set(missing)))} (n/a in the table)",
                  file=sys.stderr)
    text = table(summary)
    a.out.mkdir(parents=True, exist_ok=True)
    write_json(a.out / "summary.json", summary)
    (a.out / "table.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
