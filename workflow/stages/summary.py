"""Stage `summary`: gather the metrics of every stage a scene ran into summary.json, with
the wall-clock time of each stage.  results/<scene>/*.json -> results/<scene>/summary.json."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coupling.scene import read_json, write_json

STAGE_ORDER = ("pack", "shear", "store", "analyse", "render", "kc_calibration", "thermal", "thermal_rock")


def collect(folder: Path, stages) -> dict:
    scene = read_json(folder / "scene.json")
    out = {"scene": scene["name"], "units": "SI; quasi-2D slab of spheres, thickness d50 "
           "(stresses = force / (L d50), masses of the spheres)", "wall_clock_s": {}}
    for st in stages:
        m = read_json(folder / f"{st}.json")
        out["wall_clock_s"][st] = m.pop("wall_clock_s")
        for k, v in m.items():
            out.setdefault(k, v)
    out["wall_clock_s"]["total"] = round(sum(out["wall_clock_s"].values()), 2)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    args = p.parse_args(argv)
    folder = args.scene.parent
    stages = read_json(args.scene)["scene"]["stages"]
    try:
        data = collect(folder, [s for s in STAGE_ORDER if s in stages])
    except FileNotFoundError as exc:
        print(f"[summary] FAILED: missing stage metrics {exc.filename}", file=sys.stderr)
        return 1
    write_json(args.out, data)
    print(f"[summary] {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
