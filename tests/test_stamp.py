"""Behaviour stamps (workflow/stamp.py): the shears depend on what the binary and the decks
do, not on when they were built or edited."""
import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT
from coupling import pipeline
from coupling.scene import load_scene


def test_a_scene_depends_on_the_stamps_of_the_features_it_uses():
    names = lambda s: [p.split("/")[-1] for p in pipeline.stamps_of(load_scene(ROOT / "workflow/scenes" / f"{s}.toml"))]
    assert names("dry_H45") == ["dry.sha"]
    assert names("melt_phi10") == ["dry.sha", "melt.sha"]
    assert names("inrun_H45_V1") == ["dry.sha", "inrun.sha"]
    assert names("flash_H45_V10") == ["dry.sha", "inrun.sha", "flash.sha"]
    clumped_flash = [p.split("/")[-1] for p in pipeline.stamps_of(load_scene(ROOT / "tests/scenes/tiny_clumps_flash.toml"))]
    assert clumped_flash == ["dry.sha", "inrun.sha", "flash.sha", "clumps.sha", "flashc.sha"]


def test_the_shear_rule_reads_stamps_not_the_binary_or_decks(tmp_path):
    subprocess.run([sys.executable, "-m", "workflow.stages.validate", str(ROOT / "workflow/scenes/melt_phi10.toml"),
                    "--outdir", str(tmp_path / "melt_phi10")], cwd=ROOT, check=True, capture_output=True)
    mk = (tmp_path / "melt_phi10" / "scene.mk").read_text()
    rule = next(line for line in mk.splitlines() if line.startswith(f"{tmp_path}/melt_phi10/shear/manifest.json:"))
    assert "build/stamps/dry.sha" in rule and "build/stamps/melt.sha" in rule
    assert "build/gouge-liggghts" not in rule and "shear.in" not in rule
    # the packing likewise: an edit of common.in that changes nothing repacks nothing
    for name, stamps in (("dry_H45", ["build/stamps/dry.sha"]), ("dryc_H45", ["build/stamps/dry.sha", "build/stamps/clumps.sha"])):
        subprocess.run([sys.executable, "-m", "workflow.stages.validate", str(ROOT / f"workflow/scenes/{name}.toml"),
                        "--outdir", str(tmp_path / name)], cwd=ROOT, check=True, capture_output=True)
        mk = (tmp_path / name / "scene.mk").read_text()
        pack = next(line for line in mk.splitlines() if line.startswith(f"{tmp_path}/{name}/packing.h5:"))
        assert pack.split(":", 1)[1].split() == [f"{tmp_path}/{name}/dem.json"] + stamps


@pytest.mark.slow
def test_a_stamp_keeps_its_time_while_the_behaviour_is_the_same(tmp_path):
    out = tmp_path / "dry.sha"
    cmd = [sys.executable, "-m", "workflow.stamp", "--feature", "dry", "--binary",
           os.environ.get("GOUGE_LIGGGHTS", str(ROOT / "build" / "gouge-liggghts")), "--out", str(out)]
    first = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr[-2000:]
    digest = out.read_text()
    os.utime(out, (1000.0, 1000.0))
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 0 and "behaves as before" in again.stderr
    assert out.read_text() == digest and out.stat().st_mtime == 1000.0     # same behaviour: time kept
    out.write_text("0" * 64 + "\n")                                       # as if another binary made it
    changed = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert "changed behaviour" in changed.stderr and out.read_text() == digest and out.stat().st_mtime > 1000.0
