"""One figure with the plateau-averaged velocity profiles of several runs (the four dry
thicknesses) and their accommodation zones: height across the gouge (0 at the lower wall's
surface, 1 at the upper one) against vx / V, each zone (5-95 % of V, as `analyse` measures
it) a bar at the side.  Reads the runs' analysis.h5, writes one PNG (matplotlib, Agg).

    .venv/bin/python -m workflow.dry_profiles --analyses results/dry_H*/analysis.h5 --out <png>
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from coupling import render  # noqa: E402
from coupling.stage import atomic_file  # noqa: E402

UM = 1e-6


def curve(path) -> dict:
    """The normalised plateau profile and zone of one analysis.h5."""
    with h5py.File(path) as f:
        p = f["profiles"]
        a = p.attrs
        missing = [k for k in ("y_bottom_plateau_m", "y_top_plateau_m", "velocity_m_per_s",
                               "accommodation_zone_lo_m", "accommodation_zone_hi_m") if k not in a]
        if missing:
            raise ValueError(f"{path}: no {', '.join(missing)} in profiles/ (an analysis.h5 of an older "
                             "analyse stage: run analyse again)")
        yb, yt, v = float(a["y_bottom_plateau_m"]), float(a["y_top_plateau_m"]), float(a["velocity_m_per_s"])
        c = p["centres_m"][()]
        vx = p["vx_plateau_m_per_s"][()]
        ok = np.isfinite(vx)
        h = yt - yb
        label = str(a.get("scene", Path(path).parent.name))
        return {"label": f"{label} (H {h / UM:.1f} um)", "xi": (c[ok] - yb) / h, "u": vx[ok] / v,
                "zone": ((a["accommodation_zone_lo_m"] - yb) / h, (a["accommodation_zone_hi_m"] - yb) / h),
                "zone_um": float(a["accommodation_zone_hi_m"] - a["accommodation_zone_lo_m"]) / UM,
                "thickness_m": h}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--analyses", nargs="+", required=True, type=Path, help="analysis.h5 of each run")
    p.add_argument("--out", required=True, type=Path, help="PNG file")
    p.add_argument("--title", default="")
    args = p.parse_args(argv)
    try:
        curves = sorted((curve(a) for a in args.analyses), key=lambda c: c["thickness_m"])
    except (OSError, ValueError, KeyError) as exc:
        print(f"[dry_profiles] FAILED: {exc}", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out) as tmp:
        render.velocity_profiles(tmp, curves, title=args.title)
    for c in curves:
        print(f"[dry_profiles] {c['label']}: accommodation zone {c['zone_um']:.2f} um "
              f"({c['zone'][0]:.3f}-{c['zone'][1]:.3f} of the thickness)", file=sys.stderr)
    print(f"[dry_profiles] {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
