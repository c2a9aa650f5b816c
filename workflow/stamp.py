"""Behaviour stamps of build/gouge-liggghts: a shear stage depends on what the binary does,
not on when it was built.

Every rebuild of the project's LIGGGHTS (a new fix keyword, a comment) would otherwise put
every shear out of date and rerun every campaign.  A stamp ``build/stamps/<feature>.sha`` is
the hash of a short canonical run of one feature set on the binary (the shear stage itself,
on a test scene's packing):

- ``dry``: tests/scenes/tiny.toml (friction heat, rolling resistance), 400 steps, stopped after
  its restart at 200 and resumed (the decks' resume path);
- ``melt``: tests/scenes/tiny_melt.toml (placed melt clusters), 400 steps;
- ``inrun``: tests/scenes/tiny_inrun.toml (conduction in the run), 400 steps;
- ``flash``: tests/scenes/tiny_flash_minerals.toml (the rock chain, minerals, melting on the
  fly through the first conversions), 6000 steps;
- ``clumps``: tests/scenes/tiny_clumps_inrun.toml (clumped grains under fix rigid, each one
  thermal node of the conduction in the run), 400 steps, stopped and resumed as ``dry``;
- ``flashc``: tests/scenes/tiny_clumps_flash.toml (clumps melting on the fly under fix
  rigid/clumps), 24 000 steps (11 clumps converted, the first before the restart at half
  way), stopped and resumed as ``dry`` (the restart's rigid file of the bodies still solid).

liggghts_ext/stamps/<feature>.sha is the committed reference (the hash of the sources' own
binary): the first stamp on a machine that matches it is given the oldest time, so results
made before the stamps existed, by a binary of that behaviour, stay up to date (on
2026-12-18 the dry, melt and inrun hashes of the session's first binary and of its last one
were equal).  The runs go through the pack and shear stages and the decks of liggghts_inputs/, so a stamp
covers the binary, pack.in, shear.in and common.in, and the stages' variables: the pack and
shear rules depend on the stamps instead of on those files' times (an edit of common.in
made every packing, and with it every run, out of date before).  Not covered: what no canonical run
takes (2 ranks, a scene option none of them sets); after changing such a path, remove
build/stamps (every shear reruns).  The stamp file is rewritten only when the hash changes, so Make (which looks at its time
again after its recipe) reruns the shears of a feature only when the binary behaves
differently for it.  A shear depends on ``dry`` and on the stamps of the features its scene
uses (coupling.pipeline.stamps_of).

    python -m workflow.stamp --feature dry --binary build/gouge-liggghts --out build/stamps/dry.sha
    python -m workflow.stamp --train --binary <a -fprofile-generate build>   (liggghts_ext/Makefile)
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the behaviour of the committed sources (the hashes their binary gave), for the first stamp
REFERENCE = ROOT / "liggghts_ext" / "stamps"
FEATURES = {"dry": ("tiny", 400), "melt": ("tiny_melt", 400), "inrun": ("tiny_inrun", 400),
            "flash": ("tiny_flash_minerals", 6000), "clumps": ("tiny_clumps_inrun", 400),
            "flashc": ("tiny_clumps_flash", 24000)}


def _stage(module: str, *args, env=None) -> None:
    proc = subprocess.run([sys.executable, "-m", f"workflow.stages.{module}", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"stage {module} failed:\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}")


def behaviour(feature: str, binary: Path, work: Path) -> str:
    """The hash of the feature's canonical run: wall series, flash series, the last grain
    and contact dumps (every digit LIGGGHTS printed)."""
    scene, steps = FEATURES[feature]
    out = work / feature
    _stage("validate", ROOT / "tests" / "scenes" / f"{scene}.toml", "--outdir", out)
    dem = json.loads((out / "dem.json").read_text())
    step_slip = dem["loading"]["velocity_m_per_s"] * dem["dem"]["timestep_s"]
    slip_um = steps * step_slip * 1e6
    dem["loading"]["slip_um"] = slip_um
    dem["dem"]["sample_every_um"] = slip_um
    dem["dem"]["restart_every_um"] = 10 * slip_um
    (out / "dem.json").write_text(json.dumps(dem))
    _stage("pack", "--scene", out / "dem.json", "--out", out / "packing.h5")
    env = dict(os.environ, GOUGE_LIGGGHTS=str(Path(binary).resolve()))
    resumed = feature in ("dry", "clumps", "flashc")
    if resumed:
        # the resume path too (common.in's restart branch): a restart half way, the run
        # stopped after it and resumed
        dem["dem"]["restart_every_um"] = 0.5 * slip_um
        (out / "dem.json").write_text(json.dumps(dem))
    _stage("shear", "--scene", out / "dem.json", "--packing", out / "packing.h5", "--out", out / "shear",
           "--no-resume", env=env)
    if resumed:
        shutil.move(out / "shear", out / "shear.failed")
        restarts = sorted((out / "shear.failed" / "restart").glob("shear.*.restart"),
                          key=lambda p: int(p.name.split(".")[1]))
        for r in restarts[1:]:
            r.unlink()
        (out / "shear.failed" / "manifest.json").unlink()
        _stage("shear", "--scene", out / "dem.json", "--packing", out / "packing.h5", "--out", out / "shear", env=env)
    h = hashlib.sha256()
    shear = out / "shear"
    last = lambda pattern: sorted(shear.glob(pattern), key=lambda p: int(p.name.split(".")[1]))[-1]
    for path in (shear / "wall.txt", shear / "flash.txt", last("grains.*.dump"), last("contacts.*.dump")):
        if path.exists():
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def train(binary: Path) -> int:
    """Every feature's canonical run on ``binary`` (a build with -fprofile-generate: each run
    adds its counts to the profile), nothing written but the profile; 1 if a run failed."""
    t0 = time.time()
    work = Path(tempfile.mkdtemp(prefix="stamp_train_", dir=ROOT / "build"))
    try:
        for feature in FEATURES:
            behaviour(feature, binary, work)
    except RuntimeError as e:
        print(f"[stamp] training FAILED: {e}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"[stamp] training: the canonical runs of {', '.join(FEATURES)} on {binary} ({time.time() - t0:.1f} s)",
          file=sys.stderr)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--feature", choices=sorted(FEATURES))
    p.add_argument("--binary", required=True)
    p.add_argument("--out")
    p.add_argument("--train", action="store_true",
                   help="run every feature's canonical run on the binary and write no stamp: the "
                        "training of the profile-guided build (liggghts_ext/Makefile)")
    a = p.parse_args(argv)
    if a.train:
        return train(Path(a.binary))
    if a.feature is None or a.out is None:
        p.error("--feature and --out are required (or --train)")
    t0 = time.time()
    out = Path(a.out)
    work = Path(tempfile.mkdtemp(prefix=f"stamp_{a.feature}_", dir=ROOT / "build"))
    try:
        digest = behaviour(a.feature, Path(a.binary), work)
    except RuntimeError as e:
        print(f"[stamp] FAILED ({a.feature}): {e}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(work, ignore_errors=True)
    old = out.read_text().strip() if out.exists() else None
    ref_file = REFERENCE / f"{a.feature}.sha"
    reference = ref_file.read_text().strip() if ref_file.exists() else None
    if old is None and digest == reference:
        # the first stamp on this machine, and the binary behaves as the committed reference:
        # results made by any binary of that behaviour stay up to date (the stamp as old as
        # anything)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(digest + "\n")
        os.utime(out, (0, 0))
        print(f"[stamp] {a.feature}: the binary behaves as the reference ({ref_file}; {time.time() - t0:.1f} s)",
              file=sys.stderr)
        return 0
    if digest != reference:
        print(f"[stamp] {a.feature}: the binary does not behave as {ref_file}: if the change is meant, "
              f"copy {out} there and commit it (a machine with another CPU can differ in the last digits "
              f"with the same sources: glibc's libm picks its code by CPU, and a DEM run amplifies them)",
              file=sys.stderr)
    if old == digest:
        print(f"[stamp] {a.feature}: the binary behaves as before ({time.time() - t0:.1f} s): {out} kept",
              file=sys.stderr)
        return 0
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(digest + "\n")
    tmp.replace(out)
    print(f"[stamp] {a.feature}: {'new' if old is None else 'changed'} behaviour ({time.time() - t0:.1f} s): "
          f"{out} written, its shears are out of date", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
