"""Reference results that travel with the code: reference/<scene>/summary.json.

    python -m workflow.reference check --scene dry_H45     # a fresh run against its reference
    python -m workflow.reference save --scene dry_H45      # adopt a fresh run as the reference
    python -m workflow.reference tables --readme README.md # README's result tables from reference/

``check`` compares results/<scene>/summary.json with reference/<scene>/summary.json key by
key with the tolerances of ``TOLERANCES`` (DEM runs are chaotic: another machine, rank
count or compiler gives another trajectory with the same statistics, so the mechanics get
statistical tolerances, the network and rock passes over one store tight ones), and checks
the ``BOUNDS`` every run must meet whatever the reference (energy audits).  It prints one
row per key and exits 1 if any fails.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "reference"
RESULTS = ROOT / "results"

#: key -> ("abs" | "rel", tolerance, why).  Lists are compared item by item.
TOLERANCES = {
    "grains": ("abs", 0, "set by the scene"),
    "mass_convention": ("equal", None, "the convention of the run"),
    "solid_fraction_compacted": ("abs", 0.01, "packing of another random trajectory"),
    "mu_peak": ("abs", 0.08, "the peak is one event of a fluctuating series"),
    "mu_steady": ("abs", 0.02, "plateau mean; its raw std is 0.04-0.05 over ~400 uncorrelated um"),
    "mu_steady_std": ("abs", 0.01, "fluctuation of the plateau"),
    "shear_band_width_um": ("abs", 6.0, "slices of 1 d50 over a band that wanders"),
    "accommodation_zone_um": ("rel", 0.3, "plateau-averaged profile"),
    "instantaneous_band_um": ("rel", 0.3, "median over the plateau samples"),
    "max_shear_rate_per_s": ("rel", 0.3, "median over the plateau samples"),
    "undeformed_fraction": ("abs", 0.1, "final displacement field"),
    "undeformed_fraction_upper": ("abs", 0.15, "final displacement field; the band wanders over the run"),
    "inertial_number": ("rel", 0.3, "from the band's mean rate"),
    "max_overlap_over_d50": ("rel", 0.25, "the largest overlap of the run is one event"),
    "normal_stress_mean_MPa": ("abs", 1.0, "imposed 200 MPa"),
    "W_c_J_per_m": ("rel", 0.05, "total heat = friction x sigma_n x slip"),
    "T_adiabatic_max_K": ("rel", 0.15, "one grain's extreme"),
    "T_adiabatic_mean_K": ("rel", 0.05, "mean over the gouge"),
    "k_eff_kc1_W_per_mK": ("rel", 0.02, "network of the compacted packing"),
    "k_c_W_per_K": ("rel", 0.02, "follows k_eff"),
    "conductivity_ratio_sheared": ("abs", 0.05, "network after 500 um"),
    "T_max_K": ("rel", 0.1, "hottest grain at each velocity"),
    "T_std_K": ("rel", 0.15, "slice-corrected spread"),
    "T_max_K_chain": ("rel", 0.1, "hottest grain, 1D chain rock"),
    "T_max_K_fixed": ("rel", 0.1, "hottest grain, walls at T0"),
    "rock_heat_fraction": ("abs", 0.03, "share of the heat into the rock"),
    "erf_L2_rate_h": ("abs", 0.1, "verification of the rock operators, deterministic"),
    "erf_L2_rate_dt": ("abs", 0.05, "verification of the rock operators, deterministic"),
}

#: key -> (lo, hi): every run must meet these, whatever its reference says.
BOUNDS = {
    "energy_audit_rel_error": (-1e-3, 1e-3),
    "thermal_energy_rel_error": (-1e-10, 1e-10),
    "coupled_energy_rel_error": (-1e-10, 1e-10),
}


def _items(v):
    return v if isinstance(v, list) else [v]


def compare(fresh: dict, ref: dict) -> list[tuple[str, str, str, bool, str]]:
    """Rows (key, fresh, reference, ok, rule) for every key with a tolerance or bound."""
    rows = []
    for key, (kind, tol, why) in TOLERANCES.items():
        if key not in ref and key not in fresh:
            continue
        a, b = fresh.get(key), ref.get(key)
        if a is None or b is None:
            rows.append((key, str(a), str(b), a is None and b is None, "missing in one of them"))
            continue
        if kind == "equal":
            rows.append((key, str(a), str(b), a == b, "equal"))
            continue
        xa, xb = _items(a), _items(b)
        ok = len(xa) == len(xb) and all(
            (abs(p - q) <= tol) if kind == "abs" else (abs(p - q) <= tol * abs(q))
            for p, q in zip(xa, xb) if p is not None and q is not None)
        rows.append((key, json.dumps(a), json.dumps(b), ok, f"{kind} {tol:g}: {why}"))
    for key, (lo, hi) in BOUNDS.items():
        if key in fresh and fresh[key] is not None:
            ok = all(lo <= x <= hi for x in _items(fresh[key]) if x is not None)
            rows.append((key, json.dumps(fresh[key]), "-", ok, f"within [{lo:g}, {hi:g}] in every run"))
    return rows


def check(scene: str) -> int:
    fresh_p, ref_p = RESULTS / scene / "summary.json", REFERENCE / scene / "summary.json"
    for p in (fresh_p, ref_p):
        if not p.exists():
            print(f"check-reference: {p} is missing (run `make scene SCENE={scene}` first)", file=sys.stderr)
            return 2
    rows = compare(json.loads(fresh_p.read_text()), json.loads(ref_p.read_text()))
    w = max(len(r[0]) for r in rows)
    bad = 0
    for key, a, b, ok, rule in rows:
        bad += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {key:<{w}}  run {a[:60]:<60}  reference {b[:60]:<60}  ({rule})")
    print(f"check-reference {scene}: {len(rows) - bad} of {len(rows)} within tolerance")
    return 1 if bad else 0


def save(scene: str) -> int:
    src = RESULTS / scene / "summary.json"
    if not src.exists():
        print(f"save-reference: {src} is missing", file=sys.stderr)
        return 2
    (REFERENCE / scene).mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, REFERENCE / scene / "summary.json")
    print(f"reference/{scene}/summary.json <- {src}")
    return 0


# --- README tables ------------------------------------------------------------------------------
BEGIN, END = "<!-- reference-tables:begin (make reference-tables) -->", "<!-- reference-tables:end -->"


def _load(scene: str) -> dict | None:
    p = REFERENCE / scene / "summary.json"
    return json.loads(p.read_text()) if p.exists() else None


def _f(v, fmt="{:.3g}"):
    return "-" if v is None else fmt.format(v)


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _shear_clock(run: dict) -> str:
    """A run's shear wall-clock (s); for a run resumed before the stage kept its clock over
    its invocations, the total its summary estimates from the logs, marked so."""
    est = run.get("wall_clock_shear_all_invocations_estimate_s")
    if est is not None:
        return f"about {est:.0f}"
    return _f(run.get("wall_clock_s", {}).get("shear"), "{:.0f}")


def _dry_table(names, title) -> list:
    """The dry scenes' table (those of ``names`` with a reference summary)."""
    out = []
    dry = [(s, _load(s)) for s in names]
    dry = [(s, d) for s, d in dry if d]
    if dry:
        out += [title + ", ".join(sorted({d.get('mass_convention', 'sphere') for _, d in dry})) + ".", "",
                _row(["scene", "grains", "H compacted / sheared (um)", "solid fraction", "mu_peak", "mu_steady",
                      "std raw / moving avg", "band width (um)", "accommodation zone (um)",
                      "instantaneous band (um)", "max shear rate (1/s)", "undeformed fraction (lower / upper wall)", "inertial number",
                      "max overlap / d50", "energy audit", "shear wall-clock (s)"]),
                _row(["---"] * 16)]
        for s, d in dry:
            out.append(_row([s, d.get("grains"), f"{_f(d.get('thickness_um'), '{:.1f}')} / "
                             f"{_f(d.get('thickness_plateau_um'), '{:.1f}')}",
                             _f(d.get("solid_fraction_compacted"), "{:.3f}"), _f(d.get("mu_peak"), "{:.3f}"),
                             _f(d.get("mu_steady"), "{:.3f}"),
                             f"{_f(d.get('mu_steady_std'), '{:.3f}')} / {_f(d.get('mu_steady_std_moving_average'), '{:.3f}')}",
                             _f(d.get("shear_band_width_um"), "{:.1f}"), _f(d.get("accommodation_zone_um"), "{:.1f}"),
                             _f(d.get("instantaneous_band_um"), "{:.1f}"), _f(d.get("max_shear_rate_per_s"), "{:.2e}"),
                             f"{_f(d.get('undeformed_fraction'), '{:.2f}')} / {_f(d.get('undeformed_fraction_upper'), '{:.2f}')}",
                             _f(d.get("inertial_number"), "{:.2e}"),
                             _f(d.get("max_overlap_over_d50"), "{:.2f}"),
                             _f(d.get("energy_audit_rel_error"), "{:+.1e}"),
                             _f(d.get("wall_clock_s", {}).get("shear"), "{:.0f}")]))
        out.append("")
    return out


def tables() -> str:
    out = []
    for names, title in ((("dry_H9", "dry_H22", "dry_H45", "dry_H90"),
                          "Dry gouge (`reference/dry_*/summary.json`): L = 100 um, 200 MPa, V = 10 m/s, 500 um of slip, "
                          "grain friction 0.8, epsd2 rolling resistance; mass convention "),
                         (("dryc_H9", "dryc_H22", "dryc_H45", "dryc_H90"),
                          "Dry gouge of clumped grains (`reference/dryc_*/summary.json`, issue 14): the same loading, "
                          "each grain a rigid clump of 3 spheres (bent chains), no rolling resistance; mass convention ")):
        out += _dry_table(names, title)
    pc = _load("proxy_comparison")
    if pc:
        from workflow.proxy_comparison import table as proxy_table
        gone, saved = pc.get("missing") or [], pc.get("from_saved_summary") or []
        runs = lambda model: ", ".join(dict.fromkeys(pc[model]["scenes"]))
        out += ["Round grains with rolling resistance against clumps (`reference/proxy_comparison/summary.json`, "
                "`make proxy-gather`, issue 14): the same packing seed, loading and slip; the round runs "
                + runs("round") + ", the clumped " + runs("clumps")
                + (f"; taken from their saved summaries (run on an earlier machine): {', '.join(saved)}" if saved else "")
                + (f"; not yet run: {', '.join(gone)} (n/a)" if gone else "")
                + (f"; the round grains' spread: the sample standard deviation over {pc['round_scatter']['n']} "
                   f"packings ({', '.join(pc['round_scatter']['runs'])}, `make proxy-scatter`), and the clumps' "
                   "difference from the round value in it" if pc.get("round_scatter") else "") + ".", "",
                proxy_table(pc).rstrip("\n"), ""]
    kc = _load("kc_calibration")
    if kc:
        out += [f"k_c calibration (`reference/kc_calibration`): k_eff(k_c = 1 W/K) = {_f(kc.get('k_eff_kc1_W_per_mK'), '{:.4g}')} "
                f"W/m/K, so k_c = 0.7 x 2.9 / k_eff = {_f(kc.get('k_c_W_per_K'), '{:.4g}')} W/K per contact of the slab; "
                f"after 500 um the network conducts {_f(kc.get('conductivity_ratio_sheared'), '{:.3f}')} of the compacted one.", ""]
    th, rk = _load("thermal_H45"), _load("thermal_rock")
    if th or rk:
        vs = (th or rk)["V_m_per_s"]
        out += [_row(["second pass over dry_H45, after 500 um"] + [f"V = {v:g} m/s" for v in vs]), _row(["---"] * (len(vs) + 1))]
        if th:
            out.append(_row(["T_max, walls at 300 K (K)"] + [_f(v, "{:.1f}") for v in th["T_max_K"]]))
            if th.get("T_p999_K"):
                out.append(_row(["99.9th percentile, walls at 300 K (K)"] + [_f(v, "{:.1f}") for v in th["T_p999_K"]]))
            out.append(_row(["slice-corrected std, walls at 300 K (K)"] + [_f(v, "{:.1f}") for v in th["T_std_K"]]))
        if rk:
            for b, label in (("", rk.get("rock_boundary", "fem").upper() + " rock"), ("_chain", "1D chain")):
                if f"T_max_K{b}" in rk:
                    out.append(_row([f"T_max, {label} (K)"] + [_f(v, "{:.1f}") for v in rk[f"T_max_K{b}"]]))
                    if rk.get(f"T_p999_K{b}"):
                        out.append(_row([f"99.9th percentile, {label} (K)"] + [_f(v, "{:.1f}") for v in rk[f"T_p999_K{b}"]]))
                    out.append(_row([f"slice-corrected std, {label} (K)"] + [_f(v, "{:.1f}") for v in rk[f"T_std_K{b}"]]))
                    if rk.get(f"rock_heat_fraction{b}"):
                        out.append(_row([f"share of the heat into the rock, {label}"]
                                        + [_f(v, "{:.3f}") for v in rk[f"rock_heat_fraction{b}"]]))
        out.append("")
        if rk:
            out.append(f"Rock operators against erf (`make verify-rock`): L2 rate {_f(rk.get('erf_L2_rate_h'), '{:.2f}')} in h, "
                       f"{_f(rk.get('erf_L2_rate_dt'), '{:.2f}')} in dt; energy balance of the coupled passes within "
                       f"{_f(rk.get('coupled_energy_rel_error'), '{:.1e}')}.")
            out.append("")
    fl = _load("flash_H45")
    if fl:
        inrun = dict(zip(fl.get("inrun_vs_second_pass_V_m_per_s", []), fl.get("inrun_vs_second_pass_rel_error", [])))
        out += ["Melting on the fly (`reference/flash_H45/summary.json`, `make flash` / `make flash-gather`): dry_H45's "
                "packing sheared to 1 mm with heat conducted in the run into the rock chain, grains turned into melt "
                "clusters as they take their latent heat (T_m 1473 K); the melting-off check (in-run against the "
                "second pass, largest grain difference over the rise) at the velocities it was measured at.", "",
                _row(["V (m/s)", "slip at the first melt (um)", "molten grains", "melt fraction", "mu_steady before melt",
                      "mu at 1 mm", "T_max (K)", "energy audit", "melting-off check", "shear wall-clock (s)"]),
                _row(["---"] * 10)]
        n = len(fl["V_m_per_s"])
        col = lambda key: fl.get(key) or [None] * n
        for k, (v, first, scene) in enumerate(zip(fl["V_m_per_s"], col("slip_first_melt_um"), col("scenes"))):
            run = (_load(scene) if scene else None) or {}
            out.append(_row([f"{v:g}", "no melt" if first is None else _f(first, "{:.1f}"),
                             _f(col("grains_molten_final")[k], "{:d}"),
                             _f(fl["melt_fraction_final"][k], "{:.3f}"), _f(fl["mu_steady_before_melt"][k], "{:.3f}"),
                             _f(fl["mu_final"][k], "{:.3f}"), _f(fl["T_max_K"][k], "{:.1f}"),
                             _f(fl["energy_audit_rel_error"][k], "{:+.1e}"), _f(inrun.get(v), "{:.1e}"),
                             _shear_clock(run)]))
        out.append("")
    fm = _load("flash_minerals")
    if fm:
        out += ["The gouge's minerals at 10 m/s (`reference/flash_minerals/summary.json`, `make flash-minerals` / "
                "`make flash-gather`): quartz only against a granite's four minerals, each grain melting at its own "
                "mineral's point (no eutectic), the same packing, loading and slip; the melt fraction by mass, of "
                "the gouge and of each mineral's grains; the heat by the run's end.", "",
                _row(["run", "slip at the first melt (um)", "molten grains", "melt fraction", "by mineral",
                      "mu_steady before melt", "mu at the end", "T_max (K)", "latent heat (J)", "heat into the rock (J)",
                      "energy audit", "shear wall-clock (s)"]),
                _row(["---"] * 12)]
        n = len(fm["scenes"])
        col = lambda key: fm.get(key) or [None] * n
        for k, scene in enumerate(fm["scenes"]):
            run = _load(scene) or {}
            first, by = col("slip_first_melt_um")[k], col("melt_fraction_final_by_mineral")[k] or {}
            out.append(_row([scene, "no melt" if first is None else _f(first, "{:.1f}"),
                             _f(col("grains_molten_final")[k], "{:d}"), _f(col("melt_fraction_final")[k], "{:.3f}"),
                             ", ".join(f"{m} {f:.3f}" for m, f in by.items()) or "-",
                             _f(col("mu_steady_before_melt")[k], "{:.3f}"), _f(col("mu_final")[k], "{:.3f}"),
                             _f(col("T_max_K")[k], "{:.1f}"), _f(run.get("heat_latent_final_J"), "{:.2e}"),
                             _f(run.get("heat_rock_final_J"), "{:.2e}"), _f(col("energy_audit_rel_error")[k], "{:+.1e}"),
                             _shear_clock(run)]))
        out.append("")
    num = _load("numerics")
    if num:
        out += ["Numerics (`reference/numerics/summary.json`, `make numerics`): the largest error of each setting "
                "over the figures (T_max, 99.9th percentile, mean, slice-corrected std; and the rock's heat share "
                "for the rock knobs) and the velocities, against the finest setting (the reference), in % of the "
                "reference's rise (of itself for the std and the share); for dem_timestep, over mu_steady, W_c, the "
                "largest adiabatic rise and the largest overlap, relative, with the scatter of the run itself (a "
                "step 0.1 % longer) and the first unstable step after the table; for the melt knobs, over eta_eq and "
                "mu_steady at phi_m = 100 and 30 %, relative; the default in bold.", "",
                _row(["knob", "settings: error (%)", "reference", "observed order", "wall-clock per setting (s)"]),
                _row(["---"] * 5)]
        for name, k in num.items():
            cells = []
            for r in k["settings"]:
                e = f"{r['setting']:g}: {100 * r['error']:.2f}"
                cells.append(f"**{e}**" if r["setting"] == k.get("default") else e)
            order = k.get("observed_order")
            out.append(_row([f"{name} ({k.get('unit', '')})", ", ".join(cells), f"{k['reference']:g}",
                             "" if order is None else f"{order:.2f}",
                             ", ".join(f"{r['wall_clock_s']:.0f}" for r in k["settings"])]))
        out.append("")
        dem = num.get("dem_timestep")
        if dem and "scatter" in dem:
            un = dem.get("first_unstable")
            out += [f"dem_timestep: the bound is {dem['bound_s']:.3g} s; the run's own scatter "
                    + ", ".join(f"{k_} {100 * v_:.2f} %" for k_, v_ in dem["scatter"].items()) + "; "
                    + (f"first unstable step {un['setting']:g} x the bound ({un['timestep_s']:.3g} s): {un['reason']}."
                       if un else "no step past the bound that was run is unstable."), ""]
    return "\n".join(out).rstrip() + "\n"


def write_tables(readme: Path) -> int:
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        print(f"{readme}: no markers {BEGIN} ... {END}", file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(head + BEGIN + "\n" + tables() + END + tail)
    print(f"{readme}: result tables rewritten from reference/")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("check", "save"):
        q = sub.add_parser(name)
        q.add_argument("--scene", required=True)
    q = sub.add_parser("tables")
    q.add_argument("--readme", type=Path, default=ROOT / "README.md")
    a = p.parse_args(argv)
    if a.cmd == "check":
        return check(a.scene)
    if a.cmd == "save":
        return save(a.scene)
    return write_tables(a.readme)


if __name__ == "__main__":
    sys.exit(main())
