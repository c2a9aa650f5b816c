"""Stage `validate`: check a scene file against the schema before anything runs.
workflow/scenes/<name>.toml -> results/<name>/scene.json and scene.mk (the files the
Makefile must build for this scene's stages)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from coupling.scene import SceneError, load_scene, write_json

#: File each stage leaves, relative to results/<scene>/.
STAGE_FILES = {"pack": "packing.h5", "shear": "shear/manifest.json", "store": "store.h5",
               "analyse": "analysis.h5", "render": "figures/index.json"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("scene_file", type=Path)
    p.add_argument("--outdir", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        scene = load_scene(args.scene_file)
    except SceneError as exc:
        print(f"scene error: {exc}", file=sys.stderr)
        return 2
    args.outdir.mkdir(parents=True, exist_ok=True)
    # rewrite only what changed, so that downstream stages do not rerun for nothing
    target = args.outdir / "scene.json"
    if not target.exists() or json.loads(target.read_text()) != scene:
        write_json(target, scene)
    deps = " ".join(f"{args.outdir}/{STAGE_FILES[s]}" for s in scene["scene"]["stages"])
    mk = f"# written by workflow/stages/validate.py from {args.scene_file}\nSUMMARY_DEPS := {deps}\n"
    mkfile = args.outdir / "scene.mk"
    if not mkfile.exists() or mkfile.read_text() != mk:
        mkfile.write_text(mk)
    print(f"scene {scene['name']}: valid; stages {', '.join(scene['scene']['stages'])}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
