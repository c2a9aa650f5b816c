"""Melting on the fly (SPEC 7): the flash_H45 runs at several physical velocities gathered
into results/flash_H45/summary.json and its figures.

Inputs: each run's folder (summary.json or analyse.json, analysis.h5 with its ``flash``
group, store.h5), and the melting-off checks (results/inrun_check*/summary.json: the in-run
temperatures against the second pass over the same run, grain by grain).

Keys (lists over the runs, by velocity): V_m_per_s, slip_first_melt_um, time_first_melt_s,
melt_fraction_final, mu_steady_before_melt, mu_final, T_max_K, energy_audit_rel_error;
inrun_vs_second_pass_rel_error (the melting-off check's, per its velocity:
inrun_vs_second_pass_V_m_per_s, at the finest sampling of the checks given,
inrun_vs_second_pass_sample_um).
Figures: friction, melt fraction, T_max and the heat split (Coulomb, viscous, latent, rock)
against slip; the molten fraction's profile across the gouge against slip; maps of grains
coloured by temperature with the molten ones outlined at several slips.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import h5py
import numpy as np

from coupling.scene import read_json, write_json

KEYS = ("V_m_per_s", "slip_first_melt_um", "time_first_melt_s", "melt_fraction_final", "mu_steady_before_melt",
        "mu_final", "T_max_K", "energy_audit_rel_error", "grains_molten_final", "log10_eta_mean_final",
        "melt_fraction_final_by_mineral")


#: where a run's saved summary is kept (make save-reference SCENE=<run>)
REFERENCE = Path(__file__).resolve().parent.parent / "reference"


def run_summary(folder: Path, saved: Path | None = None, names=("summary.json", "analyse.json")) -> dict:
    """The run's summary.json (or analyse.json: the first of ``names`` it has); with ``saved``
    (a folder of saved summaries, e.g. reference/), when the run's folder has none of them,
    its saved summary <saved>/<run>/summary.json."""
    for name in names:
        if (folder / name).exists():
            return read_json(folder / name)
    if saved is not None and (saved / folder.name / "summary.json").exists():
        return read_json(saved / folder.name / "summary.json")
    raise FileNotFoundError(f"{folder}: no {' or '.join(names)} (run its stages first)"
                            + ("" if saved is None else f", and no saved {saved / folder.name / 'summary.json'}"))


def present(runs: list[Path]) -> list[Path]:
    """The runs whose results are here (analysis.h5, store.h5): the figures' runs."""
    return [r for r in runs if (r / "analysis.h5").exists() and (r / "store.h5").exists()]


def gather(runs: list[Path], inrun_check=None, saved: Path | None = None) -> dict:
    rows = sorted(((run_summary(r, saved), r) for r in runs), key=lambda x: x[0]["V_m_per_s"])
    for s, r in rows:
        if "slip_first_melt_um" not in s:
            raise ValueError(f"{r}: not a run melting on the fly (no slip_first_melt_um: scene without [flash])")
    out = {k: [s.get(k) for s, _ in rows] for k in KEYS}
    out["runs"] = [str(r) for _, r in rows]
    out["scenes"] = [r.name for _, r in rows]
    # a run whose results are not here (another session's machine) counts by its saved summary
    here = set(present(runs))
    out["from_saved_summary"] = [r.name for _, r in rows if r not in here]
    out["slip_um"] = [s.get("slip_um") for s, _ in rows]
    out.update(melting_off_check(inrun_check, saved))
    return out


def melting_off_check(checks, saved: Path | None = None) -> dict:
    """The melting-off check (the in-run temperatures against the second pass over the same
    run, grain by grain) from one or more inrun_check summaries: per velocity of the checks, the
    largest grain difference of the finest-sampled pass, and that pass's sampling interval.
    A summary not here is taken from ``saved`` (reference/<check>/summary.json) when given."""
    if checks is None:
        checks = []
    elif isinstance(checks, (str, Path)):
        checks = [checks]
    best = {}                            # V -> (sample interval um, max rel, source)
    for c in map(Path, checks):
        if not c.exists() and saved is not None:
            c = saved / c.parent.name / c.name                                 # its saved summary
        if not c.exists():
            continue
        chk = read_json(c)
        for v, err, dx in zip(chk["V_m_per_s"], chk["inrun_vs_second_pass_rel_error"],
                              [r["levels"][0] for r in chk["runs"]]):
            dx = float(dx[:-2])
            if v not in best or dx < best[v][0]:
                best[v] = (dx, err, c.parent.name)
    if not best:
        return {"inrun_vs_second_pass_rel_error": None}
    vs = sorted(best, reverse=True)
    return {"inrun_vs_second_pass_V_m_per_s": vs,
            "inrun_vs_second_pass_rel_error": [best[v][1] for v in vs],
            "inrun_vs_second_pass_sample_um": [best[v][0] for v in vs],
            "inrun_vs_second_pass_from": [best[v][2] for v in vs]}


def figures(runs: list[Path], outdir: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    made = []
    data = []
    for r in runs:
        s = run_summary(r)
        with h5py.File(r / "analysis.h5") as f:
            fl = {k: f["flash"][k][()] for k in ("slip_m", "melt_fraction", "T_max_K", "heat_coulomb_J",
                                                  "heat_viscous_J", "heat_latent_J", "heat_rock_J", "molten_profile")}
            fl["mu_slip"], fl["mu"] = f["friction/slip_m"][()], f["friction/mu_moving_average"][()]
            fl["centres"] = f["profiles/centres_m"][()]
        fl["label"] = f"{r.name}, {s['V_m_per_s']:g} m/s"
        data.append((s["V_m_per_s"], fl))
    data.sort(key=lambda x: x[0])
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    for v, fl in data:
        lab = fl["label"]
        ax[0, 0].plot(fl["mu_slip"] * 1e6, fl["mu"], label=lab)
        ax[0, 1].plot(fl["slip_m"] * 1e6, fl["melt_fraction"], label=lab)
        ax[1, 0].plot(fl["slip_m"] * 1e6, fl["T_max_K"], label=lab)
    for v, fl in data[-1:]:
        for key, lab in (("heat_coulomb_J", "Coulomb (solid contacts)"), ("heat_viscous_J", "viscous (melt)"),
                         ("heat_latent_J", "latent"), ("heat_rock_J", "into the rock")):
            ax[1, 1].plot(fl["slip_m"] * 1e6, fl[key], label=lab)
        ax[1, 1].set_title(f"heat split at {v:g} m/s (J per slab)")
    ax[0, 0].set(xlabel="slip (um)", ylabel="friction (moving average)")
    ax[0, 1].set(xlabel="slip (um)", ylabel="melt fraction (mass)")
    ax[1, 0].set(xlabel="slip (um)", ylabel="T_max (K)")
    ax[1, 1].set(xlabel="slip (um)", ylabel="heat (J)")
    for a in ax.flat:
        a.legend(fontsize=8)
    fig.savefig(outdir / "flash_series.png", dpi=120)
    plt.close(fig)
    made.append("flash_series.png")
    fig, axes = plt.subplots(1, len(data), figsize=(4.5 * len(data), 4), constrained_layout=True, squeeze=False)
    for a, (v, fl) in zip(axes[0], data):
        prof = np.nan_to_num(fl["molten_profile"], nan=0.0)
        a.imshow(prof.T, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="inferno",
                 extent=[fl["slip_m"][0] * 1e6, fl["slip_m"][-1] * 1e6, fl["centres"][0] * 1e6, fl["centres"][-1] * 1e6])
        a.set(title=f"molten fraction, {fl['label']}", xlabel="slip (um)", ylabel="height (um)")
    fig.savefig(outdir / "flash_melt_profile.png", dpi=120)
    plt.close(fig)
    made.append("flash_melt_profile.png")
    return made


def _frame(pv, st, k, temp, molten, clim, title, bounds=None):
    """One picture of sample k: grains coloured by their in-run temperature, the molten ones
    ringed in cyan, the walls grey; returns (image array, bounds)."""
    from coupling import render
    UM = 1e-6
    g = st.grains
    smp = st.sample(k, "x", "y")
    p = pv.Plotter(off_screen=True, window_size=[900, 520])
    disc = pv.Disc(inner=0.0, outer=1.0, r_res=1, c_res=16)
    ring = pv.Disc(inner=0.8, outer=1.0, r_res=1, c_res=16)
    pts = pv.PolyData(np.c_[smp["x"][g] / UM, smp["y"][g] / UM, np.zeros(g.sum())])
    pts["radius"] = st.radius[g] / UM
    pts["T (K)"] = temp
    p.add_mesh(pts.glyph(geom=disc, scale="radius", orient=False), scalars="T (K)", cmap="inferno", clim=clim,
               scalar_bar_args=render._bar("T (K)"))
    if molten.any():
        mp = pv.PolyData(np.c_[smp["x"][g][molten] / UM, smp["y"][g][molten] / UM, np.full(molten.sum(), 0.01)])
        mp["radius"] = st.radius[g][molten] / UM
        p.add_mesh(mp.glyph(geom=ring, scale="radius", orient=False), color="cyan")
    wp = pv.PolyData(np.c_[smp["x"][~g] / UM, smp["y"][~g] / UM, np.zeros((~g).sum())])
    wp["radius"] = st.radius[~g] / UM
    p.add_mesh(wp.glyph(geom=disc, scale="radius", orient=False), color="dimgrey")
    bounds = bounds or p.bounds
    render.frame(p, bounds, title_band=0.1, bottom_band=0.02, left_band=0.02)
    p.add_text(title, position="upper_edge", font_size=10)
    img = p.screenshot(return_img=True)
    p.close()
    return img, bounds


def maps_and_animation(run: Path, outdir: Path, *, maps: int = 4, frames: int = 60) -> list[str]:
    """The run's grains coloured by temperature, molten ones ringed: PNG maps at ``maps`` slips
    and a GIF of ``frames`` frames over the run, on one colour scale (off-screen pyvista)."""
    from PIL import Image
    from coupling import render
    from coupling.store import Store
    pv = render._pyvista()
    made = []
    s = run_summary(run)
    with Store(run / "store.h5") as st, h5py.File(run / "analysis.h5") as f:
        temp, molten, slip = f["flash/temperature_K"][()], f["flash/molten"][()].astype(bool), f["flash/slip_m"][()]
        clim = (float(temp.min()), float(np.percentile(temp, 99.9)))
        n = slip.size
        bounds = None
        for j, k in enumerate(np.unique(np.linspace(0, n - 1, maps + 1).round().astype(int))[1:]):
            img, bounds = _frame(pv, st, k, temp[k], molten[k], clim, f"V = {s['V_m_per_s']:g} m/s, slip "
                                 f"{slip[k] * 1e6:.0f} um, molten {molten[k].sum()} grains (cyan)", bounds)
            name = f"flash_map_V{s['V_m_per_s']:g}_{j + 1}.png"
            Image.fromarray(img).save(outdir / name)
            made.append(name)
        images = []
        for k in np.unique(np.linspace(0, n - 1, frames).round().astype(int)):
            img, bounds = _frame(pv, st, k, temp[k], molten[k], clim, f"V = {s['V_m_per_s']:g} m/s, slip "
                                 f"{slip[k] * 1e6:5.0f} um", bounds)
            images.append(Image.fromarray(img).convert("P", palette=Image.ADAPTIVE, colors=128))
    name = f"flash_V{s['V_m_per_s']:g}.gif"
    images[0].save(outdir / name, save_all=True, append_images=images[1:], duration=120, loop=0, optimize=True)
    made.append(name)
    return made


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", nargs="+", required=True, help="the runs' results folders")
    p.add_argument("--inrun-check", nargs="+", help="results/inrun_check*/summary.json (the melting-off check; per "
                   "velocity, the finest-sampled of them counts)")
    p.add_argument("--out", required=True, help="folder of summary.json and the figures")
    p.add_argument("--maps", type=int, default=4, help="maps of the fastest run at this many slips")
    p.add_argument("--frames", type=int, default=60, help="frames of its animation")
    p.add_argument("--saved", nargs="?", const=str(REFERENCE), default=None, metavar="DIR",
                   help="a run without results here counts by its saved summary DIR/<run>/summary.json (default "
                   "DIR: reference/, make save-reference SCENE=<run>); the figures show the runs that are here")
    a = p.parse_args(argv)
    t0 = time.time()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        runs = [Path(r) for r in a.runs]
        saved = Path(a.saved) if a.saved else None
        summary = gather(runs, a.inrun_check, saved=saved)
        drawn = present(runs) if a.saved else runs
        summary["figures"] = figures(drawn, out) if drawn else []
        # maps and the animation of the fastest run here (the most melt)
        if drawn:
            fastest = max(drawn, key=lambda r: run_summary(r)["V_m_per_s"])
            summary["figures"] += maps_and_animation(fastest, out, maps=a.maps, frames=a.frames)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"[flash] FAILED: {e}", file=sys.stderr)
        return 1
    summary["wall_clock_s"] = round(time.time() - t0, 1)
    write_json(out / "summary.json", summary)
    print(f"[flash] {len(runs)} runs -> {out / 'summary.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
