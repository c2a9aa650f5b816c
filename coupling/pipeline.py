"""The table of stages: what each stage reads and writes, and which scene key switches it on.

One table serves the scene schema (which stages a scene may list), ``validate`` (which
writes the Make rules of a scene, ``results/<scene>/scene.mk``, from it), ``summary``
(which stages' metrics it gathers, in pipeline order) and the README.  A scene switches a
stage on by naming it in ``[scene] stages``; a stage it does not name is not built.

File names are relative to ``results/<scene>/``.  ``{src}`` is the results folder of the
scene whose store a network stage reads (``network.source_scene``), ``{kc}`` the k_c file
the thermal passes use, ``{pk}`` the folder of the packing the shear stage starts from (the
scene's own, or that of ``scene.packing_scene``: the melt campaign shears dry_H45's packing).  Every stage is a file-in/file-out CLI, ``python -m <module>``,
that writes ``<stage>.json`` (its figures and wall-clock time) beside the scene.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    name: str
    output: str                          # the file that stands for the stage in Make
    args: str                            # CLI arguments after --scene (Make syntax, $@ = output)
    needs: tuple[str, ...] = ()          # stages of the same scene it reads the output of
    inputs: tuple[str, ...] = ()         # other files it reads (decks, binary, another scene's)
    scene_file: str = "scene.json"       # what it depends on of the scene: all, or dem.json
    group: str = "mechanics"             # "mechanics": the scene's own DEM run; "network": another scene's store
    doc: str = ""
    module: str = ""

    @property
    def cli(self) -> str:
        return self.module or f"workflow.stages.{self.name}"


DECKS = "liggghts_inputs"
BINARY = "build/gouge-liggghts"
#: the behaviour stamps of BINARY (workflow/stamp.py): a shear depends on these, not on its time
STAMPS = "build/stamps"


def stamps_of(scene: dict) -> list[str]:
    """The behaviour stamps a scene's shear depends on: dry always, and melt (placed clusters),
    inrun (conduction in the run), flash (melting on the fly), clumps (clumped grains), flashc
    (both: clumps melting on the fly) when the scene uses them."""
    out = ["dry"]
    if scene.get("melt", {}).get("fraction", 0) > 0:
        out.append("melt")
    if scene.get("inrun", {}).get("conduction"):
        out.append("inrun")
    if scene.get("flash", {}).get("melting"):
        out.append("flash")
    if scene.get("grains", {}).get("model") == "clumps":
        out.append("clumps")
        if scene.get("flash", {}).get("melting"):
            out.append("flashc")
    return [f"{STAMPS}/{f}.sha" for f in out]

#: stands for the pack decks in a stage's inputs: replaced by pack_stamps_of(scene)
PACK_DECKS = "liggghts_inputs/pack.in+common.in"


def pack_stamps_of(scene: dict) -> list[str]:
    """The behaviour stamps a scene's packing depends on: dry (its canonical run packs the
    tiny scene with pack.in and common.in, then shears it), and clumps for clumped grains."""
    out = ["dry"] + (["clumps"] if scene.get("grains", {}).get("model") == "clumps" else [])
    return [f"{STAMPS}/{f}.sha" for f in out]


#: the stage inputs that stand for behaviour stamps, and the stamps of a scene each gives
STAMPED = {BINARY: stamps_of, PACK_DECKS: pack_stamps_of}


STAGES: tuple[Stage, ...] = (
    # the decks through the behaviour stamps too (the canonical runs pack their scenes first)
    Stage("pack", "packing.h5", "--out $@", inputs=(PACK_DECKS,),
          scene_file="dem.json", doc="grains between two rough walls, compacted frictionless under sigma_n"),
    # the binary and the decks through their behaviour stamps (workflow/stamp.py, stamps_of)
    Stage("shear", "shear/manifest.json", "--packing {pk}/packing.h5 --out {r}/shear", needs=("pack",),
          inputs=(BINARY,), scene_file="dem.json",
          doc="the upper wall slides at V; heat of every contact inside the run (fix heat/friction)"),
    Stage("store", "store.h5", "--shear {r}/shear --out $@", needs=("shear",), scene_file="dem.json",
          doc="LIGGGHTS dumps and wall series -> one HDF5 store"),
    Stage("analyse", "analysis.h5", "--store {r}/store.h5 --out $@", needs=("store",),
          doc="friction, dilation, profiles, zones, energy audit, adiabatic temperatures"),
    Stage("render", "figures/index.json", "--store {r}/store.h5 --analysis {r}/analysis.h5 --out $@",
          needs=("store", "analyse"), doc="figures of the mechanics (off-screen)"),
    Stage("kc_calibration", "kc_calibration.json", "--store {src}/store.h5 --out $@",
          inputs=("{src}/store.h5",), group="network", doc="contact conductance k_c (SPEC 4 steps 1-4)"),
    Stage("thermal", "thermal.h5", "--store {src}/store.h5 --kc {kc} --out $@",
          inputs=("{src}/store.h5", "{kc}"), group="network",
          doc="second thermal pass over the stored run at every velocity, walls held at T0"),
    Stage("thermal_rock", "thermal_rock.h5", "", inputs=("{src}/store.h5", "{kc}"), group="network",
          doc="second pass with the wall rock (FEM, 1D chain, fixed): one file per boundary and velocity, then gather"),
)

BY_NAME = {s.name: s for s in STAGES}
NAMES = tuple(s.name for s in STAGES)
MECHANICS = tuple(s.name for s in STAGES if s.group == "mechanics")
NETWORK = tuple(s.name for s in STAGES if s.group == "network")
