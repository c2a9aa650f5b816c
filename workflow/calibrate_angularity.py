"""`make calibrate-angularity`: choose the epsd2 rolling-resistance coefficient mu_r (the
angularity proxy) so that the reference gouge reaches the SPEC steady friction.

Runs the shear stage of the reference packing for several mu_r (one LIGGGHTS run per
core at a time, over a shorter slip than the reference run), takes the plateau mean of
tau / sigma_n of each, and interpolates mu_r at the target.  Writes calibration.json and
calibration.png in --out.  The value found goes into the scene files by hand (a scene
states its parameters; nothing is rewritten behind the user's back)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from coupling.scene import write_json
from workflow.jobs import run_parallel, default_jobs


def plateau_mu(shear_dir: Path, normal_force: float, plateau_from_steps: int) -> tuple[float, float]:
    w = np.loadtxt(shear_dir / "wall.txt", ndmin=2)
    sel = w[:, 0] >= plateau_from_steps
    mu = -w[sel, 4] / normal_force
    return float(mu.mean()), float(mu.std())


def run_and_measure(jobs: list, done: dict, base: dict, parallel: int, plateau_from_um: float) -> dict:
    """Run the sweep's jobs (those not done yet), then each value's plateau friction (mean,
    std) from its shear folder (``done``: value -> folder)."""
    run_parallel(jobs, parallel, lambda d: (d / "shear" / "manifest.json").exists(), "calibration")
    v = base["loading"]["velocity_m_per_s"] * base["dem"]["timestep_s"]
    g = base["geometry"]
    nf = base["loading"]["normal_stress_MPa"] * 1e6 * g["length_um"] * 1e-6 * g["d50_um"] * 1e-6
    return {k: plateau_mu(d / "shear", nf, int(plateau_from_um * 1e-6 / v)) for k, d in done.items()}


def at_target(x: np.ndarray, y: np.ndarray, target: float, name: str) -> float | None:
    """The parameter x at which the plateau friction y reaches the target (linear
    interpolation; y rising or falling with x), or None (printed) when the runs do not
    bracket it monotonically."""
    rising, falling = np.all(np.diff(y) > 0), np.all(np.diff(y) < 0)
    if y.min() <= target <= y.max() and (rising or falling):
        best = float(np.interp(target, y, x) if rising else np.interp(target, y[::-1], x[::-1]))
        print(f"{name} for plateau mu = {target}: {best:.3f} (linear interpolation)")
        return best
    print(f"target {target} not bracketed monotonically by {y}; add values", file=sys.stderr)
    return None


def plot(rows: list, key: str, target: float, xlabel: str, path: Path) -> None:
    """Plateau friction (and its std) against the swept parameter ``key`` of each row."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.errorbar([r[key] for r in rows], [r["mu_steady"] for r in rows], yerr=[r["mu_std"] for r in rows], fmt="o-")
    ax.axhline(target, color="C3", ls="--")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("steady friction tau / sigma_n")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--packing", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--values", default="0.1,0.3,0.5,0.8", help="mu_r values to run")
    p.add_argument("--slip-um", type=float, default=150.0)
    p.add_argument("--plateau-from-um", type=float, default=50.0)
    p.add_argument("--target", type=float, default=0.46)
    p.add_argument("--jobs", type=int, default=default_jobs())
    args = p.parse_args(argv)
    base = json.loads(args.scene.read_text())
    args.out.mkdir(parents=True, exist_ok=True)
    jobs, done = [], {}
    for mr in [float(v) for v in args.values.split(",")]:
        d = args.out / f"mu_r_{mr:g}"
        d.mkdir(exist_ok=True)
        sc = json.loads(json.dumps(base))
        sc["material"]["rolling_friction"] = mr
        sc["loading"]["slip_um"] = args.slip_um
        sc["dem"]["ranks"] = 1
        sc["dem"]["sample_every_um"] = args.slip_um / 3
        sc["name"] = f"{base['name']}_mu_r_{mr:g}"
        write_json(d / "scene.json", sc)
        jobs.append((f"mu_r = {mr:g}", d, [sys.executable, "-m", "workflow.stages.shear", "--scene",
                                           str(d / "scene.json"), "--packing", str(args.packing),
                                           "--out", str(d / "shear")]))
        done[mr] = d
    plateaus = run_and_measure(jobs, done, base, args.jobs, args.plateau_from_um)
    rows = []
    for mr in sorted(done):
        m, sd = plateaus[mr]
        rows.append({"rolling_friction": mr, "mu_steady": round(m, 4), "mu_std": round(sd, 4)})
        print(f"mu_r = {mr:5.3f}: plateau mu = {m:.4f} +- {sd:.4f}")
    x = np.array([r["rolling_friction"] for r in rows])
    best = at_target(x, np.array([r["mu_steady"] for r in rows]), args.target, "mu_r")
    write_json(args.out / "calibration.json", {"target_mu": args.target, "slip_um": args.slip_um,
                                               "plateau_from_um": args.plateau_from_um, "runs": rows,
                                               "rolling_friction_at_target": best})
    plot(rows, "rolling_friction", args.target, "epsd2 rolling friction mu_r", args.out / "calibration.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
