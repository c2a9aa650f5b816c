"""Stage `validate`: check a scene file against the schema before anything runs.
workflow/scenes/<name>.toml -> results/<name>/scene.json and scene.mk (the files the
Makefile must build for this scene's stages)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from coupling.scene import SceneError, dem_part, load_scene, write_json

#: File each stage leaves, relative to results/<scene>/.
STAGE_FILES = {"pack": "packing.h5", "shear": "shear/manifest.json", "store": "store.h5",
               "analyse": "analysis.h5", "render": "figures/index.json",
               "kc_calibration": "kc_calibration.json", "thermal": "thermal.h5",
               "thermal_rock": "thermal_rock.h5"}
KC_SCENE = "kc_calibration"      # the scene whose k_c the thermal passes use by default


def network_rules(scene: dict, scene_file: Path, outdir: Path) -> str:
    """Make lines tying the network stages to the store they read (another scene's)."""
    stages = scene["scene"]["stages"]
    passes = [st for st in ("thermal", "thermal_rock") if st in stages]
    if not any(st in ("kc_calibration", "thermal", "thermal_rock") for st in stages):
        return ""
    src = scene["network"]["source_scene"]
    res = outdir.parent
    lines = [f"SOURCE_{scene['name']} := {src}"]
    if "kc_calibration" in stages:
        lines.append(f"{outdir}/kc_calibration.json: {res}/{src}/store.h5")
    if passes:
        deps = [f"{res}/{src}/store.h5"]
        if "kc_calibration" in stages:           # calibrated in this very scene
            deps.append(f"{outdir}/kc_calibration.json")
            lines.append(f"KC_{scene['name']} := {outdir}/kc_calibration.json")
        elif scene["network"]["k_c_W_per_K"] == 0.0:
            kc = load_scene(scene_file.parent / f"{KC_SCENE}.toml")
            kc_src = kc["network"]["source_scene"]
            deps.append(f"{res}/{KC_SCENE}/kc_calibration.json")
            lines += [f"SOURCE_{KC_SCENE} := {kc_src}", f"KC_{scene['name']} := {res}/{KC_SCENE}/kc_calibration.json",
                      f"{res}/{KC_SCENE}/kc_calibration.json: {res}/{kc_src}/store.h5"]
        for st in passes:
            lines.append(f"{outdir}/{STAGE_FILES[st]}: {' '.join(deps)}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("scene_file", type=Path)
    p.add_argument("--outdir", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        scene = load_scene(args.scene_file)
        rules = network_rules(scene, args.scene_file, args.outdir)
    except SceneError as exc:
        print(f"scene error: {exc}", file=sys.stderr)
        return 2
    (args.outdir / "logs").mkdir(parents=True, exist_ok=True)
    # rewrite only what changed, so that downstream stages do not rerun for nothing
    for target, data in ((args.outdir / "scene.json", scene), (args.outdir / "dem.json", dem_part(scene))):
        if not target.exists() or json.loads(target.read_text()) != data:
            write_json(target, data)
    deps = " ".join(f"{args.outdir}/{STAGE_FILES[s]}" for s in scene["scene"]["stages"])
    mk = f"# written by workflow/stages/validate.py from {args.scene_file}\nSUMMARY_DEPS := {deps}\n"
    mk += rules
    mkfile = args.outdir / "scene.mk"
    if not mkfile.exists() or mkfile.read_text() != mk:
        mkfile.write_text(mk)
    print(f"scene {scene['name']}: valid; stages {', '.join(scene['scene']['stages'])}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
