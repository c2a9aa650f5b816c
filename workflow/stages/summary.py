"""Stage `summary`: gather the metrics of every stage a scene ran into summary.json, with
the wall-clock time of each stage.  results/<scene>/*.json -> results/<scene>/summary.json."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coupling import material, pipeline
from coupling.scene import read_json, write_json


def mass_convention(folder: Path, scene: dict) -> str:
    """The mass convention of the DEM run this scene's numbers come from: its own store's,
    or (network scenes) the source scene's; stores without the attribute hold spheres."""
    import h5py
    name = scene["name"] if "store" in scene["scene"]["stages"] else scene["network"]["source_scene"]
    store = folder.parent / name / "store.h5"
    if not store.exists():
        return material.MASS_CONVENTION
    with h5py.File(store) as f:
        return str(f.attrs.get("mass_convention", material.LEGACY_MASS_CONVENTION))


def code_version() -> str:
    """The commit of the code that ran (short hash, ``-dirty`` if the code folders had changes
    not committed), or "unknown" outside a git checkout."""
    import subprocess
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=10", "HEAD"], capture_output=True,
                              text=True, check=True, timeout=20).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "coupling", "fem", "workflow",
                                "liggghts_inputs", "liggghts_ext"], capture_output=True, text=True, check=True,
                               timeout=20).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def collect(folder: Path, stages) -> dict:
    scene = read_json(folder / "scene.json")
    out = {"scene": scene["name"], "units": "SI; quasi-2D slab of thickness d50 (stresses = force / (L d50); "
           "energies and heat per slab, J per metre of depth = value / d50)",
           "mass_convention": mass_convention(folder, scene), "wall_clock_s": {}}
    for st in stages:
        m = read_json(folder / f"{st}.json")
        out["wall_clock_s"][st] = m.pop("wall_clock_s")
        # a stage made of several file targets (thermal_rock: passes, verify, gather) says
        # the time of its other parts; with make -j they overlap, so the total is CPU time
        for part, sec in (m.pop("wall_clock_parts_s", None) or {}).items():
            if sec is not None:
                out["wall_clock_s"][f"{st}_{part}"] = sec
        for k, v in m.items():
            out.setdefault(k, v)
    # a calibration a heavier target wrote beside the scene (make calibrate-melt:
    # calibration.json) joins the summary under its own keys
    cal = folder / "calibration.json"
    if cal.exists():
        c = read_json(cal)
        for part, sec in (c.pop("wall_clock_s", None) or {}).items():
            out["wall_clock_s"][f"calibration_{part}"] = sec
        for k, v in c.items():
            out.setdefault(k, v)
    out["wall_clock_s"]["total"] = round(sum(out["wall_clock_s"].values()), 2)
    # which code made these numbers, and when (the report's table of targets cites both)
    import time
    out["run_commit"] = code_version()
    out["run_date"] = time.strftime("%Y-%m-%d", time.gmtime(max((folder / f"{st}.json").stat().st_mtime
                                                                for st in stages))) if stages else None
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    args = p.parse_args(argv)
    folder = args.scene.parent
    stages = read_json(args.scene)["scene"]["stages"]
    try:
        data = collect(folder, [s for s in pipeline.NAMES if s in stages])
    except FileNotFoundError as exc:
        print(f"[summary] FAILED: missing stage metrics {exc.filename}", file=sys.stderr)
        return 1
    write_json(args.out, data)
    print(f"[summary] {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
