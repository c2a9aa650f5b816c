"""Stage `store`: gather the raw LIGGGHTS output of a shear run into one HDF5 file
(layout: docs/store.md).  scene.json + shear/ -> store.h5 (+ store.json)."""
from __future__ import annotations

import sys
from pathlib import Path

from coupling import dem, material, stage, store
from coupling.scene import read_json


def run(args):
    scene = stage.load(args)
    s = dem.setup(scene)
    man = read_json(Path(args.shear) / "manifest.json")
    with stage.atomic_file(Path(args.out)) as tmp:
        info = store.build(args.shear, tmp, friction=scene["material"]["friction"], length=s.length,
                           slab=s.slab, normal_stress=s.normal_stress,
                           attrs={"scene": scene["name"], "timestep_s": s.dt, "velocity_m_per_s": s.velocity,
                                  "sample_every_steps": man["sample_every_steps"],
                                  "thermo_every_steps": man["thermo_every_steps"],
                                  "d50_m": s.d50, "density_kg_m3": s.density,
                                  "rolling_friction": scene["material"]["rolling_friction"],
                                  "mass_convention": man.get("mass_convention", material.LEGACY_MASS_CONVENTION)},
                           step_map=dem.StepMap.of(man.get("step_map")))
    return {"samples": info["samples"], "contacts_stored": info["contacts_stored"],
            "max_overlap_over_d50": round(info["max_overlap_m"] / s.d50, 5)}


def add_args(p):
    p.add_argument("--shear", required=True, help="shear/ folder of the shear stage")
    p.add_argument("--out", required=True, help="store file to write (HDF5)")


if __name__ == "__main__":
    sys.exit(stage.main("store", run, description=__doc__, add_args=add_args))
