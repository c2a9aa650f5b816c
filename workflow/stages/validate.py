"""Stage `validate`: check a scene file against the schema before anything runs.
workflow/scenes/<name>.toml -> results/<name>/scene.json, dem.json and scene.mk (the Make
rules of this scene's stages, written from the table of stages, coupling/pipeline.py)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from coupling import pipeline
from coupling.scene import SceneError, dem_part, load_cluster, load_scene, write_json

KC_SCENE = "kc_calibration"      # the scene whose k_c the thermal passes use by default


def _sources(scene: dict, scene_file: Path, res: str) -> tuple[list[str], str | None]:
    """(scenes whose rules this scene's rules need, the k_c file of its thermal passes or None)."""
    stages = scene["scene"]["stages"]
    ir = scene.get("inrun")
    if ir and ir["conduction"] and ir["k_c_W_per_K"] == 0.0 and "shear" in stages:
        # conduction in the run with the calibrated k_c: the shear stage reads the kc scene's file
        load_scene(scene_file.parent / f"{KC_SCENE}.toml")
        return [KC_SCENE], f"{res}/{KC_SCENE}/kc_calibration.json"
    if not any(st in pipeline.NETWORK for st in stages):
        return [], None
    others = [scene["network"]["source_scene"]]
    passes = [st for st in stages if st in ("thermal", "thermal_rock")]
    kc = None
    if passes:
        if "kc_calibration" in stages:                  # calibrated in this very scene
            kc = f"{res}/{scene['name']}/kc_calibration.json"
        elif scene["network"]["k_c_W_per_K"] == 0.0:    # the kc_calibration scene's
            load_scene(scene_file.parent / f"{KC_SCENE}.toml")
            kc = f"{res}/{KC_SCENE}/kc_calibration.json"
            others.append(KC_SCENE)
    return others, kc                                   # kc None: k_c given, no file needed


def _launch(scene: dict) -> str:
    """The launcher prefix of a thermal stage's (or rock pass's) command: [cluster] thermal_ranks."""
    n = scene.get("_cluster", {}).get("thermal_ranks", 1)
    return f"$(PY) -m coupling.launch -n {n} -- " if n > 1 else ""


def _rule(target: str, prereqs: list[str], recipe: list[str]) -> str:
    return f"{target}: {' '.join(prereqs)}\n" + "".join(f"\t{line}\n" for line in recipe)


def _stage_rules(st: pipeline.Stage, scene: dict, r: str, src: str, kc: str | None, pk: str) -> str:
    """Make rules of one stage of the scene whose results folder is ``r`` (``pk``: the
    folder of the packing it shears)."""
    sc = f"{r}/{st.scene_file}"
    fmt = {"r": r, "src": src, "kc": kc or "none", "pk": pk}
    # the binary and the decks by what they do (their behaviour stamps), not when they were edited
    inputs = [dep for i in st.inputs if kc is not None or "{kc}" not in i
              for dep in (pipeline.STAMPED[i](scene) if i in pipeline.STAMPED else [i.format(**fmt)])]
    prereqs = [sc] + [f"{pk if n == 'pack' else r}/{pipeline.BY_NAME[n].output}" for n in st.needs] + inputs
    log = f"{r}/logs/{st.name}.txt"
    if st.name == "thermal_rock":
        return _thermal_rock_rules(scene, r, src, kc, prereqs)
    launch = _launch(scene) if st.name == "thermal" else ""
    extra = ""
    if st.name == "shear" and kc is not None and "{kc}" not in st.args:
        prereqs.append(kc)                               # [inrun] conduction with the calibrated k_c
        extra = f" --kc {kc}"
    cmd = f"{launch}$(PY) -m {st.cli} --scene {sc} {st.args.format(**fmt)}{extra} 2>&1 | tee {log}"
    return _rule(f"{r}/{st.output}", prereqs, ["@mkdir -p " + f"{r}/logs", cmd])


# the relative cost of one thermal_rock pass by boundary (measured: FEM rock about 29 s, chain
# 13 s, walls at 300 K 7 s on dry_H45), for the order make -j starts them in
PASS_COST = {"fem": 3, "chain": 2, "fixed": 1}


def _thermal_rock_rules(scene: dict, r: str, src: str, kc: str | None, prereqs: list[str]) -> str:
    """thermal_rock as independent file targets: one pass per boundary and velocity, the
    verification of the rock operators, then one gather step (so that make -j runs the
    passes side by side)."""
    from workflow.stages.thermal_rock import pass_files
    sc = f"{r}/scene.json"
    kc_arg = f" --kc {kc}" if kc else ""
    log = f"{r}/logs/thermal_rock"
    rules, files, cost = [], [], []
    for boundary, velocity, rel in pass_files(scene):
        files.append(f"{r}/{rel}")
        cost.append(PASS_COST.get(boundary, 0))
        rules.append(_rule(files[-1], prereqs, [
            f"@mkdir -p {r}/logs $(@D)",
            f"{_launch(scene)}$(PY) -m workflow.stages.thermal_rock pass --scene {sc} --store {src}/store.h5{kc_arg} "
            f"--boundary {boundary} --velocity {velocity!r} --orders {r}/rock/orders_{boundary}.npz --out $@ 2>&1 "
            f"| tee {log}_{boundary}_{velocity!r}.txt"]))
    verify = f"{r}/rock/verify.json"
    rules.append(_rule(verify, [sc, "fem/verify.py", "fem/coupled.py", "fem/mesh.py"], [
        f"@mkdir -p {r}/logs $(@D)",
        f"$(PY) -m workflow.stages.thermal_rock verify --scene {sc} --out $@ 2>&1 | tee {log}_verify.txt"]))
    # the longest passes first (make -j starts the prerequisites in this order: the FEM rocks
    # then end together instead of one running alone at the end)
    longest_first = [f for _, f in sorted(zip(cost, files), key=lambda t: -t[0])]
    rules.append(_rule(f"{r}/thermal_rock.h5", [sc, verify] + longest_first, [
        f"$(PY) -m workflow.stages.thermal_rock gather --scene {sc} --store {src}/store.h5{kc_arg} "
        f"--verify {verify} --passes {' '.join(files)} --out $@ 2>&1 | tee {log}.txt"]))
    return "".join(rules)


def make_rules(scene: dict, scene_file: Path, outdir: Path) -> str:
    """The scene's scene.mk: one rule per stage it lists (from the table of stages), its
    summary, and the inclusion of the scenes it reads from (a network scene's source store,
    the kc_calibration scene), so that one ``make`` builds what is missing of those too."""
    res = str(outdir.parent)
    r = str(outdir)
    name = scene["name"]
    stages = [pipeline.BY_NAME[s] for s in scene["scene"]["stages"]]
    others, kc = _sources(scene, scene_file, res)
    src = f"{res}/{scene['network']['source_scene']}" if others else r
    packing = scene["scene"]["packing_scene"]
    pk = f"{res}/{packing}" if packing else r
    if packing:
        others.append(packing)
    guard = f"SCENE_MK_{name}"
    out = [f"# written by workflow/stages/validate.py from {scene_file}: do not edit",
           f"ifndef {guard}", f"{guard} := 1"]
    out += [f"-include {res}/{o}/scene.mk" for o in others]
    outputs = []
    for st in stages:
        out.append(_stage_rules(st, scene, r, src, kc, pk).rstrip("\n"))
        outputs.append(f"{r}/{st.output}")
    out.append(f"SUMMARY_DEPS_{name} := {' '.join(outputs)}")
    out.append(_rule(f"{r}/summary.json", [f"{r}/scene.json", f"$(SUMMARY_DEPS_{name})"],
                     [f"$(PY) -m workflow.stages.summary --scene {r}/scene.json --out $@"]).rstrip("\n"))
    out.append("endif")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("scene_file", type=Path)
    p.add_argument("--outdir", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        scene = load_scene(args.scene_file)
        rules = make_rules({**scene, "_cluster": load_cluster(args.scene_file)}, args.scene_file, args.outdir)
    except SceneError as exc:
        print(f"scene error: {exc}", file=sys.stderr)
        return 2
    (args.outdir / "logs").mkdir(parents=True, exist_ok=True)
    # rewrite only what changed, so that downstream stages do not rerun for nothing
    for target, data in ((args.outdir / "scene.json", scene), (args.outdir / "dem.json", dem_part(scene))):
        if not target.exists() or json.loads(target.read_text()) != data:
            write_json(target, data)
    # scene.mk is written every time (Make remade it because the scene file is newer)
    mkfile = args.outdir / "scene.mk"
    tmp = mkfile.with_name("scene.mk.tmp")
    tmp.write_text(rules)
    tmp.replace(mkfile)
    print(f"scene {scene['name']}: valid; stages {', '.join(scene['scene']['stages'])}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
